//! A sweep split into shards and merged gives the files of the sweep run at once, byte for
//! byte; bad sweep flags are errors naming the flag.

// Helpers outside #[test] functions unwrap too (clippy's test allowance covers only those).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_kestrel-sweep");

struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn scratch(tag: &str) -> Scratch {
    let dir = std::env::temp_dir().join(format!("kestrel-sweep-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    Scratch(dir)
}

fn sweep(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn ok(o: &Output) {
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// A one-second base scenario, a handful of draws, a three-point grid and two bisection
/// steps: every part of a sweep, small.
fn small_sweep(dir: &Path, runs: &str) -> Vec<String> {
    let scenario = dir.join("base.toml");
    std::fs::write(
        &scenario,
        "name = \"small\"\nduration = 1.0\n\n[reference]\nstart_time = 0.2\nduration = 0.6\n\n\
         [[disturbances]]\nchannel = \"roll\"\nonset = 0.3\nduration = 0.4\namplitude = 1.3\n",
    )
    .unwrap();
    [
        "--scenario",
        scenario.to_str().unwrap(),
        "--runs",
        runs,
        "--max-scale",
        "1",
        "--grid-step",
        "0.5",
        "--bisection-max",
        "4",
        "--bisection-steps",
        "2",
        "--threads",
        "2",
    ]
    .map(String::from)
    .to_vec()
}

#[test]
fn three_shards_merged_equal_the_whole_sweep() {
    let dir = scratch("shards");
    let args = small_sweep(&dir.0, "7");
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let whole = dir.0.join("whole");
    let mut a = args.clone();
    a.extend(["--out", whole.to_str().unwrap()]);
    ok(&sweep(&a));

    let shards = dir.0.join("shards");
    // What a killed run of shard 1 left (no process has this id): removed by the next one.
    std::fs::create_dir_all(&shards).unwrap();
    let stale = shards.join(".shard-1-of-3.json.partial-4294967295");
    std::fs::write(&stale, "{\"half\":").unwrap();
    // Shards in any order, all into one shared folder.
    for k in ["2/3", "3/3", "1/3"] {
        let mut a = args.clone();
        a.extend(["--shard", k, "--out", shards.to_str().unwrap()]);
        ok(&sweep(&a));
    }
    assert!(!stale.exists());
    let partials: Vec<PathBuf> = (1..=3)
        .map(|k| shards.join(format!("shard-{k}-of-3.json")))
        .collect();
    let merged = dir.0.join("merged");
    let mut m = vec!["merge", "--out", merged.to_str().unwrap()];
    m.extend(partials.iter().rev().map(|p| p.to_str().unwrap()));
    let o = sweep(&m);
    ok(&o);

    for name in [
        "summary.md",
        "runs.csv",
        "grid.csv",
        "sweep.json",
        "rmse_vs_scale.png",
        "success_vs_scale.png",
        "survival_vs_scale.png",
    ] {
        let (w, s) = (
            std::fs::read(whole.join(name)).unwrap(),
            std::fs::read(merged.join(name)).unwrap(),
        );
        assert!(
            w == s,
            "{name} differs between the whole and the merged sweep"
        );
    }
    let summary = std::fs::read_to_string(merged.join("summary.md")).unwrap();
    assert!(summary.contains("## Monte Carlo: 7 draws"), "{summary}");
    assert!(summary.contains("--scenario "), "{summary}");
    assert!(summary.contains("known to 2.000"), "{summary}");
    assert!(
        summary.contains("## Survival against the rotors' torque authority"),
        "{summary}"
    );
    let survival = std::fs::read(merged.join("survival_vs_scale.png")).unwrap();
    assert_eq!(&survival[..8], b"\x89PNG\r\n\x1a\n");
    assert!(
        survival.len() > 10_000,
        "survival_vs_scale.png is suspiciously small"
    );

    // A missing shard, or one given twice, is an error naming it.
    let o = sweep(&[
        "merge",
        "--out",
        merged.to_str().unwrap(),
        partials[0].to_str().unwrap(),
        partials[1].to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing shard(s): 3/3"));
    let o = sweep(&[
        "merge",
        "--out",
        merged.to_str().unwrap(),
        partials[0].to_str().unwrap(),
        partials[0].to_str().unwrap(),
        partials[2].to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("given twice"));
    // The merged folder still holds the merged sweep.
    assert!(merged.join("summary.md").is_file());
}

#[test]
fn bad_sweep_flags_are_errors_naming_the_flag() {
    let dir = scratch("flags");
    let out = dir.0.join("out");
    let out = out.to_str().unwrap();
    let cases: [(&[&str], &str); 10] = [
        (&["--bisection-max", "NaN"], "--bisection-max"),
        (&["--bisection-max=-1"], "--bisection-max"),
        (&["--max-scale", "1e300"], "--max-scale"),
        (&["--grid-step", "1e-9"], "--grid-step"),
        (&["--runs", "100000000000"], "--runs"),
        (&["--bisection-steps", "0"], "--bisection-steps"),
        (&["--shard", "4/3"], "--shard"),
        (&["--motor-lag", "0.05,0.01"], "--motor-lag"),
        (&["--long-flight", "--duration", "1e12"], "--duration"),
        (&["--threads", "0"], "--threads"),
    ];
    for (flags, named) in cases {
        let mut a = flags.to_vec();
        a.extend(["--out", out]);
        let o = sweep(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{flags:?}: {err}");
        assert!(err.contains(named), "{flags:?}: {err}");
        assert!(!err.contains("panicked"), "{flags:?}: {err}");
        assert!(!Path::new(out).exists(), "{flags:?}: wrote before failing");
    }
    let o = sweep(&["--runs", "many"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn progress_is_printed_without_a_terminal() {
    let dir = scratch("progress");
    let args = small_sweep(&dir.0, "1");
    let mut a: Vec<&str> = args.iter().map(String::as_str).collect();
    let out = dir.0.join("out");
    a.extend(["--no-plots", "--out", out.to_str().unwrap()]);
    let o = sweep(&a);
    ok(&o);
    // stderr is a pipe here: progress comes as lines, the last one at 100 %.
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.lines()
            .any(|l| l.starts_with("sweep: ") && l.contains("(100 %)")),
        "{err}"
    );
}
