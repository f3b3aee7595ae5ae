//! The robustness campaign's commands: `fuzz` (the cargo-fuzz targets in `fuzz/`, nightly)
//! and `sweep` (the `kestrel-sweep` binary of kestrel-sim, release).

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

use crate::{Result, cargo, project_root};

/// The fuzz targets of `fuzz/`, in the order they run.
const FUZZ_TARGETS: &[&str] = &["qp_active_set", "qp_admm", "qp_fallback", "cascade_step"];

const FUZZ_USAGE: &str = "\
cargo xtask fuzz [--seconds N] [--target NAME]...

Runs each cargo-fuzz target of fuzz/ for N seconds (default 60) on the nightly toolchain
(`cargo +nightly fuzz run TARGET -- -max_total_time=N`), keeping the corpus in
fuzz/corpus/TARGET and any crash input in fuzz/artifacts/TARGET. Prints the executions of
each target and fails if one crashed. Needs cargo-fuzz (`cargo install cargo-fuzz --locked`).

Targets: qp_active_set, qp_admm, qp_fallback, cascade_step (all by default).
";

/// A `cargo +nightly …` command in `fuzz/`, without the pinned toolchain's environment.
fn nightly_cargo() -> Command {
    // The rustup proxy, not `$CARGO` (that is the pinned stable cargo, which cannot run
    // `+nightly`); RUSTUP_TOOLCHAIN would override the `+nightly` of the inner cargo-fuzz.
    let mut c = Command::new("cargo");
    c.arg("+nightly")
        .current_dir(project_root().join("fuzz"))
        .env_remove("RUSTUP_TOOLCHAIN")
        .env_remove("CARGO")
        .env_remove("RUSTC")
        .env_remove("RUSTDOC");
    c
}

/// `cargo xtask fuzz`.
pub(crate) fn fuzz(args: &[String]) -> Result<()> {
    let mut seconds: u64 = 60;
    let mut targets: Vec<String> = Vec::new();
    let mut it = args.iter();
    while let Some(arg) = it.next() {
        match arg.as_str() {
            "--seconds" => {
                let value = it.next().ok_or("--seconds needs a value")?;
                seconds = value
                    .parse()
                    .map_err(|_| format!("--seconds: `{value}` is not a whole number"))?;
                if seconds == 0 {
                    return Err("--seconds must be at least 1".into());
                }
            }
            "--target" => {
                let value = it.next().ok_or("--target needs a value")?;
                if !FUZZ_TARGETS.contains(&value.as_str()) {
                    return Err(format!("unknown fuzz target `{value}`\n\n{FUZZ_USAGE}"));
                }
                targets.push(value.clone());
            }
            "--help" | "-h" => {
                print!("{FUZZ_USAGE}");
                return Ok(());
            }
            other => return Err(format!("unknown argument `{other}`\n\n{FUZZ_USAGE}")),
        }
    }
    if targets.is_empty() {
        targets = FUZZ_TARGETS.iter().map(|t| (*t).to_string()).collect();
    }

    let version = nightly_cargo().args(["fuzz", "--version"]).output();
    match version {
        Ok(out) if out.status.success() => {}
        _ => {
            return Err(
                "`cargo +nightly fuzz` is not available: install a nightly toolchain \
                        and cargo-fuzz (`cargo install cargo-fuzz --locked`)"
                    .into(),
            );
        }
    }
    let mut build = nightly_cargo();
    build.args(["fuzz", "build"]);
    crate::run(build)?;

    let mut summary = Vec::new();
    let mut crashed = Vec::new();
    for target in &targets {
        let corpus = project_root().join("fuzz").join("corpus").join(target);
        std::fs::create_dir_all(&corpus)
            .map_err(|e| format!("cannot create {}: {e}", corpus.display()))?;
        let mut c = nightly_cargo();
        c.args(["fuzz", "run", target, "--"])
            .arg(format!("-max_total_time={seconds}"))
            .arg("-print_final_stats=1")
            .stderr(Stdio::piped());
        eprintln!("$ {c:?}");
        let mut child = c
            .spawn()
            .map_err(|e| format!("cannot start cargo-fuzz: {e}"))?;
        let mut executions = None;
        let mut crash_line = None;
        if let Some(stderr) = child.stderr.take() {
            for line in BufReader::new(stderr)
                .lines()
                .map_while(std::result::Result::ok)
            {
                if let Some(n) = line
                    .strip_prefix("stat::number_of_executed_units:")
                    .and_then(|n| n.trim().parse::<u64>().ok())
                {
                    executions = Some(n);
                }
                if line.contains("Test unit written to") {
                    crash_line = Some(line.clone());
                }
                // The periodic status lines (`#N\tNEW cov: …`) are noise here.
                let periodic = line.starts_with('#') && line.contains("cov:");
                if !periodic {
                    eprintln!("{line}");
                }
            }
        }
        let status = child
            .wait()
            .map_err(|e| format!("cargo-fuzz did not finish: {e}"))?;
        let executions = executions.map_or_else(|| "?".to_string(), |n| n.to_string());
        if status.success() {
            summary.push(format!(
                "{target:<14} {executions:>12} executions in {seconds} s, no crash"
            ));
        } else {
            let artifact = crash_line.unwrap_or_else(|| format!("exit status {status}"));
            summary.push(format!(
                "{target:<14} {executions:>12} executions: CRASH ({artifact})"
            ));
            crashed.push(target.clone());
        }
    }
    println!("\nfuzz summary ({seconds} s per target):");
    for line in &summary {
        println!("  {line}");
    }
    if crashed.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "fuzz target(s) crashed: {}; replay with `cargo +nightly fuzz run TARGET FILE` in \
             fuzz/ and keep the input as a test in tests/fuzz_regressions.rs",
            crashed.join(", ")
        ))
    }
}

/// `cargo xtask sweep ARGS`: `cargo run --release -p kestrel-sim --bin kestrel-sweep --
/// ARGS`, from the repository root (outputs default to `out/sweep`, `out/long-flight`).
pub(crate) fn sweep(args: &[String]) -> Result<()> {
    let mut c = cargo();
    c.args([
        "run",
        "--release",
        "-p",
        "kestrel-sim",
        "--bin",
        "kestrel-sweep",
        "--",
    ])
    .args(args);
    crate::run(c)
}
