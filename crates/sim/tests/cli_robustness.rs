//! `kestrel-sim` as a user meets it: bad values, bad output folders, a closed pipe and a
//! kill at a random moment. Every case ends with exit code 0, 1 or 2, a message naming
//! the field or folder, and an output folder that holds one complete run.

// Helpers outside #[test] functions unwrap too (clippy's test allowance covers only those).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_kestrel-sim");

/// A scratch folder removed at the end of the test.
struct Scratch(PathBuf);

impl Scratch {
    fn new(tag: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("kestrel-cli-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }

    fn scenario(&self, name: &str, text: &str) -> PathBuf {
        let path = self.0.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A short hover-and-move scenario (`duration` s), everything else the paper's.
fn short(duration: f64, extra: &str) -> String {
    format!(
        "name = \"short\"\nduration = {duration:?}\ndisturbances = []\n\n[reference]\n\
         start_time = 0.1\nduration = {:?}\n{extra}",
        duration * 0.6
    )
}

fn sim(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn bad_values_are_errors_naming_the_field_and_the_reason() {
    let dir = Scratch::new("values");
    let top = "name = \"short\"\ndisturbances = []\n";
    let cases: [(&str, String, &str, &str); 9] = [
        (
            "huge duration",
            format!("{top}duration = 1e8\n"),
            "`duration`",
            "at most 86400",
        ),
        (
            "a billion seconds",
            format!("{top}duration = 1e9\n"),
            "`duration`",
            "at most 86400",
        ),
        (
            "too many plant steps",
            format!(
                "{top}duration = 80000.0\n[rates]\nplant_step = 0.00001\ninner_rate = 1000.0\n"
            ),
            "`duration`",
            "plant steps",
        ),
        (
            "latency of a million seconds",
            format!("{top}duration = 1.0\n[sensor_noise]\nlatency = 1e6\n"),
            "`sensor_noise.latency`",
            "at most 1 s",
        ),
        (
            "latency beyond the run",
            format!("{top}duration = 0.5\n[sensor_noise]\nlatency = 0.6\n"),
            "`sensor_noise.latency`",
            "shorter than duration",
        ),
        (
            "absurd gain",
            format!("{top}duration = 1.0\n[asmc]\nk1 = [1e300, 20.0, 10.0]\n"),
            "`asmc.k1[0]`",
            "at most",
        ),
        (
            "fourth inertia scale",
            format!("{top}duration = 1.0\n[plant]\ninertia_scale = [1.0, 1.0, 1.0, 2.0]\n"),
            "`plant.inertia_scale`",
            "has 4 elements, expected 3",
        ),
        (
            "160 turns of yaw",
            format!("{top}duration = 1.0\n[reference]\nyaw_deg = 60000.0\n"),
            "`reference.yaw_deg`",
            "within ±360",
        ),
        (
            "a fourth control-point coordinate",
            format!(
                "{top}duration = 1.0\n[reference]\ncontrol_points = [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 5.0]]\n"
            ),
            "`reference.control_points[1]`",
            "has 4 elements, expected 3",
        ),
    ];
    for (what, toml, field, reason) in cases {
        let path = dir.scenario("case.toml", &toml);
        let out = dir.0.join("out");
        let started = Instant::now();
        let o = sim(&[
            "--scenario",
            path.to_str().unwrap(),
            "--no-plots",
            "--out",
            out.to_str().unwrap(),
        ]);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{what}: {err}");
        assert!(err.contains(field) && err.contains(reason), "{what}: {err}");
        assert!(!err.contains("panicked"), "{what}: {err}");
        assert!(
            started.elapsed() < Duration::from_secs(20),
            "{what}: rejected late"
        );
        assert!(!out.exists(), "{what}: nothing is written");
    }
}

#[test]
fn usage_errors_and_help_have_their_exit_codes() {
    assert_eq!(sim(&["--help"]).status.code(), Some(0));
    let o = sim(&["--controller", "pid"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    let o = sim(&["--scenario", "/nonexistent/scenario.toml"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("cannot read scenario"));
}

#[test]
fn the_output_folder_is_checked_before_the_run() {
    let dir = Scratch::new("out");
    // The full paper scenario: a check after the run would take seconds and print the
    // metrics first.
    let file = dir.0.join("a-file");
    std::fs::write(&file, "not a folder").unwrap();
    let o = sim(&["--no-plots", "--out", file.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let err = text(&o.stderr);
    assert!(
        err.contains("a-file") && err.contains("not a folder"),
        "{err}"
    );
    assert!(
        o.stdout.is_empty(),
        "ran before failing: {}",
        text(&o.stdout)
    );
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "not a folder");

    // A folder holding something kestrel-sim does not write is left alone.
    let mixed = dir.0.join("mixed");
    std::fs::create_dir_all(&mixed).unwrap();
    std::fs::write(mixed.join("notes.md"), "mine").unwrap();
    let o = sim(&["--no-plots", "--out", mixed.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("notes.md"), "{}", text(&o.stderr));
    assert!(o.stdout.is_empty());

    // A parent that cannot be written (not checkable as root, who may write anywhere).
    let locked = dir.0.join("locked");
    std::fs::create_dir_all(&locked).unwrap();
    set_mode(&locked, 0o555);
    let writable = std::fs::write(locked.join("probe"), "x").is_ok();
    if !writable {
        let target = locked.join("run");
        let o = sim(&["--no-plots", "--out", target.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(1));
        assert!(
            text(&o.stderr).contains("cannot write beside it"),
            "{}",
            text(&o.stderr)
        );
        assert!(o.stdout.is_empty());
    }
    set_mode(&locked, 0o755);
}

fn set_mode(path: &Path, mode: u32) {
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode)).unwrap();
}

#[test]
fn a_closed_pipe_does_not_stop_the_run() {
    let dir = Scratch::new("pipe");
    let scenario = dir.scenario("short.toml", &short(0.5, ""));
    let out = dir.0.join("run");
    let mut child = Command::new(BIN)
        .args([
            "--scenario",
            scenario.to_str().unwrap(),
            "--no-plots",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // `| head -0`: the reader goes away before the first line.
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    for name in [
        "smc.csv",
        "asmc.csv",
        "results.json",
        "report.md",
        "scenario.toml",
    ] {
        assert!(out.join(name).is_file(), "{name}");
    }
}

#[test]
fn a_lost_run_says_so_at_a_glance() {
    let dir = Scratch::new("verdict");
    // A roll torque pulse far beyond what the cascade can counter, then a long hold: the
    // run completes, kilometres or not, and must not read as a success.
    let scenario = dir.scenario(
        "lost.toml",
        &short(
            3.0,
            "\n[[disturbances]]\nchannel = \"roll\"\nonset = 0.5\nduration = 0.5\namplitude = 40.0\n",
        )
        .replace("disturbances = []\n", ""),
    );
    let out = dir.0.join("run");
    let o = sim(&[
        "--scenario",
        scenario.to_str().unwrap(),
        "--no-plots",
        "--controller",
        "asmc",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    assert!(stdout.contains("lost control at"), "{stdout}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    let summary = &json["runs"][0]["summary"];
    assert_eq!(summary["in_control"], false);
    assert!(
        summary["verdict"]
            .as_str()
            .unwrap()
            .starts_with("lost control at")
    );
    assert!(summary["lost_control_at"].as_f64().unwrap() > 0.5);
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("| lost control at"), "{report}");
}

/// The files of a complete run, wall times taken out of `results.json` (they differ
/// from run to run) and the report left out (it carries them too).
fn snapshot(dir: &Path) -> Option<Vec<(String, Vec<u8>)>> {
    let json = std::fs::read_to_string(dir.join("results.json")).ok()?;
    let mut value: serde_json::Value = serde_json::from_str(&json).ok()?;
    for run in value["runs"].as_array_mut()? {
        run.as_object_mut()?.remove("wall_time_s");
    }
    let mut files = vec![("results.json".to_string(), value.to_string().into_bytes())];
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .ok()?
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    for name in names {
        match name.as_str() {
            "results.json" => {}
            "report.md" => files.push((name, Vec::new())),
            _ => files.push((name.clone(), std::fs::read(dir.join(&name)).ok()?)),
        }
    }
    Some(files)
}

#[test]
fn a_kill_at_any_moment_leaves_the_old_or_the_new_run() {
    use rand_chacha::ChaCha8Rng;
    use rand_chacha::rand_core::{Rng, SeedableRng};

    let dir = Scratch::new("kill");
    // Noise on, so the two seeds give different logs.
    let scenario = dir.scenario(
        "noisy.toml",
        &short(3.0, "\n[sensor_noise]\nenabled = true\n"),
    );
    let out = dir.0.join("run");
    let args = |seed: u64| -> Vec<String> {
        vec![
            "--scenario".into(),
            scenario.to_str().unwrap().into(),
            "--no-plots".into(),
            "--seed".into(),
            seed.to_string(),
            "--out".into(),
            out.to_str().unwrap().into(),
        ]
    };
    // The two complete runs, and how long one takes.
    let mut complete = Vec::new();
    let mut longest = Duration::ZERO;
    for seed in [1, 2] {
        let started = Instant::now();
        let o = Command::new(BIN).args(args(seed)).output().unwrap();
        assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
        longest = longest.max(started.elapsed());
        complete.push(snapshot(&out).unwrap());
    }
    assert_ne!(complete[0], complete[1]);

    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut outcomes = [0usize; 2];
    for round in 0..20 {
        let seed = 1 + (round % 2) as u64;
        let delay = longest.mul_f64((rng.next_u64() % 1000) as f64 / 1000.0);
        let mut child = Command::new(BIN)
            .args(args(seed))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(delay);
        let _ = child.kill();
        let _ = child.wait();
        let now = snapshot(&out).unwrap_or_else(|| panic!("round {round}: no complete run"));
        let which = complete
            .iter()
            .position(|c| *c == now)
            .unwrap_or_else(|| panic!("round {round} ({delay:?}): a mixture of runs"));
        outcomes[which] += 1;
    }
    // One more complete run clears what the killed ones left beside the folder.
    let o = Command::new(BIN).args(args(1)).output().unwrap();
    assert_eq!(o.status.code(), Some(0));
    let beside: Vec<String> = std::fs::read_dir(&dir.0)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("partial"))
        .collect();
    assert!(beside.is_empty(), "{beside:?}");
    assert_eq!(outcomes.iter().sum::<usize>(), 20);
}

#[test]
fn files_of_an_earlier_run_that_this_run_does_not_write_are_cleared_and_named() {
    let dir = Scratch::new("stale");
    let scenario = dir.scenario("short.toml", &short(0.5, ""));
    let out = dir.0.join("run");
    let run = |controller: &str| {
        sim(&[
            "--scenario",
            scenario.to_str().unwrap(),
            "--no-plots",
            "--controller",
            controller,
            "--out",
            out.to_str().unwrap(),
        ])
    };
    assert_eq!(run("both").status.code(), Some(0));
    assert!(out.join("smc.csv").is_file());
    let o = run("asmc");
    assert_eq!(o.status.code(), Some(0));
    assert!(
        !out.join("smc.csv").exists(),
        "a stale log would pass for this run's"
    );
    assert!(
        text(&o.stdout).contains("removed from the earlier run"),
        "{}",
        text(&o.stdout)
    );
    assert!(text(&o.stdout).contains("smc.csv"));
}
