//! The robustness campaign's commands: `fuzz` (the cargo-fuzz targets in `fuzz/`, on
//! nightly with cargo-fuzz, or on the pinned stable toolchain with `--stable`, which is
//! the short run of `cargo xtask test`) and `sweep` (the `kestrel-sweep` binary of
//! kestrel-sim, release).

use std::env;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use crate::{Result, cargo, project_root};

/// The fuzz targets of `fuzz/`, in the order they run.
const FUZZ_TARGETS: &[&str] = &["qp_active_set", "qp_admm", "qp_fallback", "cascade_step"];

const FUZZ_USAGE: &str = "\
cargo xtask fuzz [--stable] [--seconds N] [--target NAME]...

Runs each cargo-fuzz target of fuzz/ for N seconds (default 60) on the nightly toolchain
(`cargo +nightly fuzz run TARGET -- -max_total_time=N`), keeping the corpus in
fuzz/corpus/TARGET and any crash input in fuzz/artifacts/TARGET. Prints the executions of
each target and fails if one crashed. Needs cargo-fuzz (`cargo install cargo-fuzz --locked`).

With --stable: no nightly and no cargo-fuzz. The targets are built by the pinned
toolchain with the coverage instrumentation cargo-fuzz passes for `--sanitizer none`
(sanitizer-coverage through codegen flags, `--cfg fuzzing`, debug assertions and overflow
checks) into fuzz/target/stable, and each binary runs libFuzzer directly for N seconds:
new inputs go to fuzz/target/stable/corpus/TARGET, with fuzz/corpus/TARGET (when present)
as seeds, and a crash input to fuzz/artifacts/TARGET. `cargo xtask test` runs this for
5 s per target.

Targets: qp_active_set, qp_admm, qp_fallback, cascade_step (all by default).
";

/// Seconds per target of the fuzz run in `cargo xtask test`.
pub(crate) const TEST_FUZZ_SECONDS: u64 = 5;

/// The instrumentation cargo-fuzz gives libFuzzer with `--sanitizer none` (cargo-fuzz
/// `src/project.rs`), all of it stable codegen options: inline 8-bit edge counters, the
/// PC table and comparison tracing for the fuzzer's feedback, `cfg(fuzzing)`, and the
/// debug assertions and overflow checks of cargo-fuzz's default build.
const STABLE_FUZZ_RUSTFLAGS: &[&str] = &[
    "-Cpasses=sancov-module",
    "-Cllvm-args=-sanitizer-coverage-level=4",
    "-Cllvm-args=-sanitizer-coverage-inline-8bit-counters",
    "-Cllvm-args=-sanitizer-coverage-pc-table",
    "-Cllvm-args=-sanitizer-coverage-trace-compares",
    "--cfg",
    "fuzzing",
    "-Cdebug-assertions",
    "-Coverflow-checks",
];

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
    let mut stable = false;
    let mut it = args.iter();
    while let Some(arg) = it.next() {
        match arg.as_str() {
            "--stable" => stable = true,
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
    if stable {
        return fuzz_stable(&targets, seconds);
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
             fuzz/ and keep the input as a test in tests/cascade/fuzz_regressions.rs",
            crashed.join(", ")
        ))
    }
}

/// The fuzz step of `cargo xtask test`: every target for [`TEST_FUZZ_SECONDS`] on stable.
pub(crate) fn fuzz_test_step() -> Result<()> {
    let targets: Vec<String> = FUZZ_TARGETS.iter().map(|t| (*t).to_string()).collect();
    fuzz_stable(&targets, TEST_FUZZ_SECONDS)
}

/// The host triple of the pinned toolchain's rustc (`--target` keeps the instrumentation
/// flags off build scripts and proc macros, as cargo-fuzz does).
fn host_triple() -> Result<String> {
    let rustc = env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let out = Command::new(&rustc)
        .arg("-vV")
        .current_dir(project_root())
        .output()
        .map_err(|e| format!("cannot run `{rustc} -vV`: {e}"))?;
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .find_map(|l| l.strip_prefix("host: ").map(str::to_string))
        .ok_or_else(|| format!("`{rustc} -vV` names no host"))
}

/// `cargo xtask fuzz --stable`: builds the targets on the pinned toolchain with the
/// instrumentation of [`STABLE_FUZZ_RUSTFLAGS`] and runs each binary for `seconds`.
fn fuzz_stable(targets: &[String], seconds: u64) -> Result<()> {
    let fuzz_dir = project_root().join("fuzz");
    let target_dir = fuzz_dir.join("target").join("stable");
    let triple = host_triple()?;
    let mut build = cargo();
    build
        .current_dir(&fuzz_dir)
        .args(["build", "--release", "--locked", "--bins", "--target"])
        .arg(&triple)
        .arg("--target-dir")
        .arg(&target_dir)
        .env("RUSTFLAGS", STABLE_FUZZ_RUSTFLAGS.join(" "))
        .env_remove("CARGO_ENCODED_RUSTFLAGS");
    for t in targets {
        build.args(["--bin", t]);
    }
    crate::run(build)?;
    let bin_dir = target_dir.join(&triple).join("release");

    let mut summary = Vec::new();
    let mut crashed = Vec::new();
    for target in targets {
        let corpus = target_dir.join("corpus").join(target);
        let seeds = fuzz_dir.join("corpus").join(target);
        let artifacts = fuzz_dir.join("artifacts").join(target);
        for dir in [&corpus, &artifacts] {
            std::fs::create_dir_all(dir)
                .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        }
        let binary = bin_dir.join(target);
        let mut c = Command::new(&binary);
        c.arg(&corpus);
        if seeds.is_dir() {
            c.arg(&seeds);
        }
        // `-len_control=0`: inputs up to the full `-max_len` (4096) from the start. By
        // default libFuzzer lets the input length grow slowly, and a run of seconds from an
        // empty corpus never gets past a few bytes (a handful of decoded numbers).
        c.arg(format!("-max_total_time={seconds}"))
            .arg("-len_control=0")
            .arg("-print_final_stats=1")
            .arg(format!("-artifact_prefix={}/", artifacts.display()));
        let outcome = run_libfuzzer(c)?;
        let executions = outcome
            .executions
            .map_or_else(|| "?".to_string(), |n| n.to_string());
        match outcome.crash {
            None => summary.push(format!(
                "{target:<14} {executions:>12} executions in {seconds} s, no crash"
            )),
            Some(input) => {
                summary.push(format!(
                    "{target:<14} {executions:>12} executions: CRASH, input {input}"
                ));
                crashed.push(format!(
                    "{target}: reproduce with `{} {input}`",
                    display_relative(&binary)
                ));
            }
        }
    }
    println!("\nfuzz summary (stable toolchain, {seconds} s per target):");
    for line in &summary {
        println!("  {line}");
    }
    if crashed.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "fuzz target(s) crashed:\n  {}\n(keep the input as a test in \
             tests/cascade/fuzz_regressions.rs once fixed)",
            crashed.join("\n  ")
        ))
    }
}

fn display_relative(path: &Path) -> String {
    path.strip_prefix(project_root())
        .unwrap_or(path)
        .display()
        .to_string()
}

/// What a libFuzzer run reported.
struct FuzzOutcome {
    executions: Option<u64>,
    /// The crash input libFuzzer wrote (`Test unit written to PATH`), or the exit status
    /// when it wrote none.
    crash: Option<String>,
}

/// Runs a libFuzzer binary, echoing its output without the periodic status lines.
fn run_libfuzzer(mut c: Command) -> Result<FuzzOutcome> {
    c.stderr(Stdio::piped());
    eprintln!("$ {c:?}");
    let mut child = c.spawn().map_err(|e| format!("cannot start {c:?}: {e}"))?;
    let mut executions = None;
    let mut written: Option<PathBuf> = None;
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
            if let Some((_, path)) = line.split_once("Test unit written to ") {
                written = Some(PathBuf::from(path.trim()));
            }
            let periodic = line.starts_with('#') && line.contains("cov:");
            if !periodic {
                eprintln!("{line}");
            }
        }
    }
    let status = child
        .wait()
        .map_err(|e| format!("the fuzz target did not finish: {e}"))?;
    let crash = if status.success() {
        None
    } else {
        Some(written.map_or_else(
            || format!("(no input written; exit status {status})"),
            |p| display_relative(&p),
        ))
    };
    Ok(FuzzOutcome { executions, crash })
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
