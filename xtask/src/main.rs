//! `cargo xtask`: the commands a Kestrel developer runs, and the ones CI runs.
//!
//! Kept nearly free of dependencies: it is compiled on every call. The one it has is
//! cbindgen (generating the C header, `ffi-header`). Heavy work is delegated to workspace
//! binaries (for example `kestrel-sim`) built in release mode.

use std::env;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

mod coverage;
mod ffi;
mod firmware;
mod mutants;
mod robustness;

type Result<T> = std::result::Result<T, String>;

const USAGE: &str = "\
cargo xtask <COMMAND> [ARGS...]

Commands:
  test        the full test suite: workspace tests (including the thumbv7em no_std
              builds), benchmark compilation, the fuzz targets built and run for 5 s
              each on stable (`fuzz --stable`), the C ABI's host test (gcc with
              ASan/UBSan), and the firmware run in QEMU when qemu-system-arm is
              installed (with the golden-vector generator built and the no-panic check
              of the linked images)
  ffi-header  regenerate crates/ffi/include/kestrel.h with cbindgen (`--check`: only
              compare)
  ffi-test    only the C ABI's host test (part of `test`)
  coverage    line coverage of kestrel-qp, kestrel-mpc, kestrel-asmc and the cascade by
              the tests of those crates (needs cargo-llvm-cov and llvm-tools-preview;
              not part of `test`); `--branch` adds branch coverage, measured on the
              nightly toolchain; other arguments go to `cargo llvm-cov`
  mutants     mutation testing of the same crates with cargo-mutants (not part of
              `test`): each mutant must be caught by its own crate's tests; prints
              caught/missed per crate and lists the missed mutants (`--crate NAME`,
              `--shard K/N` for every N-th mutant, `--jobs N`, `--out DIR`)
  no-std      only build every controller crate for thumbv7em-none-eabihf
  firmware    build the Cortex-M4F images, run them in QEMU, check instruction/stack/
              flash figures against firmware/snapshot.toml (`--update` rewrites it)
  sim         run the closed-loop simulator (release build); with no arguments it
              reproduces the paper's Section IV (scenarios/paper.toml, both
              controllers) into out/paper. Arguments go to kestrel-sim, e.g.
              `cargo xtask sim --scenario FILE --controller asmc|smc|both --out DIR
              --scalar f64|f32 --no-plots`; `cargo xtask sim --help` lists them
  replay      replay a recorded flight through the cascade open loop (release build of
              kestrel-replay): `cargo xtask replay --log FILE [--out DIR] [--scenario
              FILE] [--controller asmc|smc]`; the log is a CSV of time, state and
              reference or an MCAP log of `sim --mcap` (docs/flight-logs.md)
  fuzz        run each cargo-fuzz target of fuzz/ for a bounded time on nightly
              (`--seconds N`, default 60; `--target NAME` to pick); needs cargo-fuzz;
              `--stable` builds and runs them on the pinned toolchain instead
  sweep       Monte Carlo robustness sweep (release build of kestrel-sweep): both
              controllers over disturbance scale, sign and timing, mass/inertia
              mismatch, noise, latency, rotor model and inner rate, into out/sweep
              (`--runs N`, `--seed N`, `--out DIR`); `--shard K/N` flies one slice
              and writes a partial result, `cargo xtask sweep merge PARTIAL... --out
              DIR` combines the partials into the outputs one run gives
              (docs/sharded-sweeps.md); `--long-flight [--duration S]` flies an hour
              with noise, plain vs safeguarded adaptation; `--help`
  qp-corpus   generate the seeded MPC QP corpus (classes a-e, soft and stiff
              weightings) and write it as JSON lines into target/qp-corpus
              (`--out DIR`, `--seed N`, `--small`); release build of kestrel-bench
  bench-report
              time every QP path on every corpus instance, then write the table to
              docs/benchmarks.md (`--repeats N`, `--seed N`, `--out FILE`, `--small`);
              takes several minutes: run it on a quiet machine
  qp-worst    search for the outer tick with the most QP iterations (random restarts
              and hill climbing inside a flight envelope; `--seed N`, `--restarts N`,
              `--steps N`, `--position-error M`, `--speed M_S`, `--out FILE`); writes
              target/qp-worst.json, and with `--firmware firmware/src/stress.rs` the
              stress inputs the firmware's budget image replays
  help        this text
";

fn main() -> ExitCode {
    match try_main() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn try_main() -> Result<()> {
    let mut args = env::args().skip(1);
    let cmd = args.next();
    let rest: Vec<String> = args.collect();
    match cmd.as_deref() {
        Some("test") => test(&rest),
        Some("coverage") => coverage::coverage(&rest),
        Some("mutants") => mutants::mutants(&rest),
        Some("no-std") => no_std_builds(),
        Some("firmware") => firmware::command(&rest),
        Some("ffi-header") => ffi::header_command(&rest),
        Some("ffi-test") => ffi::test_step(),
        Some("sim") => sim(&rest),
        Some("replay") => sim_binary("kestrel-replay", &rest),
        Some("fuzz") => robustness::fuzz(&rest),
        Some("sweep") => robustness::sweep(&rest),
        Some("qp-corpus") => kestrel_bench("corpus", &rest),
        Some("bench-report") => kestrel_bench("report", &rest),
        Some("qp-worst") => kestrel_bench("worst", &rest),
        Some("help") | Some("--help") | Some("-h") | None => {
            print!("{USAGE}");
            Ok(())
        }
        Some(other) => Err(format!("unknown command `{other}`\n\n{USAGE}")),
    }
}

/// The controller crates that firmware links; each must build for a bare-metal target.
const NO_STD_CRATES: &[&str] = &[
    "kestrel-core",
    "kestrel-plant",
    "kestrel-qp",
    "kestrel-mpc",
    "kestrel-asmc",
    "kestrel",
    "kestrel-ffi",
];

/// The bare-metal target that proves no_std (Cortex-M4F, single-precision FPU).
const EMBEDDED_TARGET: &str = "thumbv7em-none-eabihf";

fn project_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."))
}

fn cargo() -> Command {
    let mut c = Command::new(env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    c.current_dir(project_root());
    c
}

fn run(mut cmd: Command) -> Result<()> {
    eprintln!("$ {cmd:?}");
    let status = cmd
        .status()
        .map_err(|e| format!("cannot start {cmd:?}: {e}"))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("{cmd:?} failed with {status}"))
    }
}

fn no_std_builds() -> Result<()> {
    for krate in NO_STD_CRATES {
        let mut c = cargo();
        c.args([
            "build",
            "-p",
            krate,
            "--no-default-features",
            "--target",
            EMBEDDED_TARGET,
        ]);
        run(c)?;
    }
    Ok(())
}

/// The proptest seed of `cargo xtask test` when `PROPTEST_RNG_SEED` is not set: the
/// default of `kestrel_oracle::seeded` (its tests check the two agree), so that the property
/// tests with their own configuration inside the crates are seeded too.
const PROPTEST_SEED: &str = "7738718478678715392";

fn test(extra: &[String]) -> Result<()> {
    let seed = env::var("PROPTEST_RNG_SEED").unwrap_or_else(|_| PROPTEST_SEED.into());
    eprintln!("property tests: PROPTEST_RNG_SEED={seed}");
    let mut c = cargo();
    c.args(["test", "--workspace"])
        .args(extra)
        .env("PROPTEST_RNG_SEED", &seed);
    run(c).map_err(|e| {
        format!("{e}\n(property tests ran with PROPTEST_RNG_SEED={seed}: set it to reproduce)")
    })?;
    let mut c = cargo();
    c.args(["bench", "--workspace", "--no-run"]);
    run(c)?;
    robustness::fuzz_test_step()?;
    ffi::test_step()?;
    firmware::test_step()?;
    Ok(())
}

/// `cargo run --release -p kestrel-sim --bin kestrel-sim -- ARGS`, from the caller's
/// directory (so relative `--scenario`/`--out` paths mean what the caller typed).
fn sim(args: &[String]) -> Result<()> {
    sim_binary("kestrel-sim", args)
}

/// `cargo run --release -p kestrel-sim --bin BIN -- ARGS`, from the caller's directory.
fn sim_binary(bin: &str, args: &[String]) -> Result<()> {
    let mut c = Command::new(env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    c.arg("run")
        .arg("--manifest-path")
        .arg(project_root().join("Cargo.toml"))
        .args(["--release", "-p", "kestrel-sim", "--bin", bin, "--"])
        .args(args);
    run(c)
}

/// Runs `kestrel-bench SUBCOMMAND ARGS...` in release mode from the repository root, so
/// relative paths (`docs/benchmarks.md`, `target/qp-corpus`) land in the repository.
fn kestrel_bench(subcommand: &str, args: &[String]) -> Result<()> {
    let mut c = cargo();
    c.args([
        "run",
        "--release",
        "-p",
        "kestrel-bench",
        "--bin",
        "kestrel-bench",
        "--",
        subcommand,
    ])
    .args(args);
    run(c)
}
