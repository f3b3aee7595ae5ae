//! A time limit on every QEMU run: a hung image fails `cargo xtask firmware` (and so CI)
//! after [`limit`] instead of hanging it.

use std::env;
use std::io::Read;
use std::process::{Child, ChildStderr, ChildStdout, Command, Output, Stdio};
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant};

use crate::Result;

/// The limit of one QEMU run when `KESTREL_QEMU_TIMEOUT` (seconds) is not set.
const DEFAULT_LIMIT: Duration = Duration::from_secs(600);

/// The limit of one QEMU run: `KESTREL_QEMU_TIMEOUT` seconds, or [`DEFAULT_LIMIT`].
pub(super) fn limit() -> Result<Duration> {
    match env::var("KESTREL_QEMU_TIMEOUT") {
        Ok(v) => match v.trim().parse::<u64>() {
            Ok(s) if s > 0 => Ok(Duration::from_secs(s)),
            _ => Err(format!(
                "KESTREL_QEMU_TIMEOUT={v}: not a positive number of seconds"
            )),
        },
        Err(_) => Ok(DEFAULT_LIMIT),
    }
}

fn drain<R: Read + Send + 'static>(stream: Option<R>) -> JoinHandle<Vec<u8>> {
    thread::spawn(move || {
        let mut bytes = Vec::new();
        if let Some(mut s) = stream {
            let _ = s.read_to_end(&mut bytes);
        }
        bytes
    })
}

/// Kills the child's process group (the child and whatever it started, such as the QEMU
/// that `cargo run` starts as the runner), then the child itself.
fn kill_all(child: &mut Child) {
    let _ = Command::new("kill")
        .args(["-s", "KILL", "--", &format!("-{}", child.id())])
        .status();
    let _ = child.kill();
    let _ = child.wait();
}

/// `command.output()`, except that the command runs in its own process group, which is
/// killed when it has not finished within `limit`: an error naming `what`, with the output
/// so far on stderr. (Being its own group, it does not receive a Ctrl-C of the terminal;
/// the limit ends it.)
pub(super) fn output_within(command: &mut Command, limit: Duration, what: &str) -> Result<Output> {
    #[cfg(unix)]
    std::os::unix::process::CommandExt::process_group(command, 0);
    let mut child = command
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start {what}: {e}"))?;
    let stdout = drain::<ChildStdout>(child.stdout.take());
    let stderr = drain::<ChildStderr>(child.stderr.take());
    let start = Instant::now();
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break status,
            Ok(None) if start.elapsed() < limit => thread::sleep(Duration::from_millis(20)),
            Ok(None) => {
                kill_all(&mut child);
                for (name, stream) in [("stdout", stdout), ("stderr", stderr)] {
                    let text = stream.join().unwrap_or_default();
                    for line in String::from_utf8_lossy(&text).lines() {
                        eprintln!("  [{what}, {name}] {line}");
                    }
                }
                return Err(format!(
                    "{what} did not finish within {} s (KESTREL_QEMU_TIMEOUT) and was killed",
                    limit.as_secs()
                ));
            }
            Err(e) => {
                kill_all(&mut child);
                return Err(format!("waiting for {what}: {e}"));
            }
        }
    };
    Ok(Output {
        status,
        stdout: stdout.join().unwrap_or_default(),
        stderr: stderr.join().unwrap_or_default(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_command_past_its_limit_is_killed_with_its_children() {
        // A shell that starts a child and waits on it, as `cargo run` waits on QEMU.
        let mut c = Command::new("sh");
        c.args(["-c", "sleep 30 & wait"]);
        let start = Instant::now();
        let err = output_within(&mut c, Duration::from_millis(300), "sleeper")
            .err()
            .unwrap_or_default();
        assert!(err.contains("did not finish within"), "{err}");
        // The pipes closed (the grandchild `sleep` died too), so this returned promptly.
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "{:?}",
            start.elapsed()
        );
    }

    #[test]
    fn a_command_within_its_limit_gives_its_output() {
        let mut c = Command::new("sh");
        c.args(["-c", "echo out; echo err >&2; exit 3"]);
        let out = output_within(&mut c, Duration::from_secs(30), "echo");
        assert!(out.is_ok(), "{out:?}");
        let Ok(out) = out else { return };
        assert_eq!(String::from_utf8_lossy(&out.stdout), "out\n");
        assert_eq!(String::from_utf8_lossy(&out.stderr), "err\n");
        assert_eq!(out.status.code(), Some(3));
    }
}
