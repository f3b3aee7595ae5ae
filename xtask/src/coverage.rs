//! `cargo xtask coverage`: line and branch coverage of the controller crates by their own
//! tests and the cascade's, measured with cargo-llvm-cov.
//!
//! Branch coverage needs cargo-llvm-cov's `--branch`, which needs a nightly compiler
//! (`-Z coverage-options=branch`): `--branch` runs the measurement with `cargo +nightly`
//! (and nightly's `llvm-tools`). Without it, the pinned stable toolchain measures lines.

use std::collections::BTreeMap;
use std::process::Command;

use super::{Result, cargo, run};

/// The crates measured, and the source folders their figures are summed over (test
/// modules inside `src/`, `src/tests/`, are left out).
const CRATES: &[(&str, &str)] = &[
    ("kestrel-qp", "crates/qp/src/"),
    ("kestrel-mpc", "crates/mpc/src/"),
    ("kestrel-asmc", "crates/asmc/src/"),
    ("kestrel", "src/"),
];

/// Counts of one crate (or one file): lines and branches, each total and missed.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
struct Counts {
    lines: u64,
    missed_lines: u64,
    branches: u64,
    missed_branches: u64,
}

impl Counts {
    fn add(&mut self, other: Counts) {
        self.lines += other.lines;
        self.missed_lines += other.missed_lines;
        self.branches += other.branches;
        self.missed_branches += other.missed_branches;
    }
}

/// One row of `cargo llvm-cov report --summary-only`:
/// `FILE regions missed cover functions missed cover lines missed cover [branches missed
/// cover]` (the branch columns only with `--branch`).
fn counts_of(row: &str) -> Option<(&str, Counts)> {
    let mut words = row.split_whitespace();
    let file = words.next()?;
    let numbers: Vec<&str> = words.collect();
    let number = |i: usize| numbers.get(i).and_then(|w| w.parse::<u64>().ok());
    Some((
        file,
        Counts {
            lines: number(6)?,
            missed_lines: number(7)?,
            branches: number(9).unwrap_or(0),
            missed_branches: number(10).unwrap_or(0),
        },
    ))
}

fn percent(total: u64, missed: u64) -> f64 {
    if total == 0 {
        0.0
    } else {
        100.0 * (total - missed) as f64 / total as f64
    }
}

/// Whether `file` (absolute, under `root`) is controller code of the crate whose sources
/// are in `folder`: its `src/` minus the test modules in `src/tests/`.
fn in_crate(file: &str, root: &str, folder: &str) -> bool {
    let relative = file.strip_prefix(root).unwrap_or(file);
    let relative = relative.trim_start_matches('/');
    relative.starts_with(folder)
        && !relative[folder.len()..].starts_with("tests/")
        && (folder != "src/" || !relative.starts_with("crates/"))
}

/// Sums the report's rows per crate.
fn per_crate(report: &str, root: &str) -> Vec<(&'static str, Counts)> {
    CRATES
        .iter()
        .map(|&(name, folder)| {
            let mut sum = Counts::default();
            for (file, counts) in report.lines().filter_map(counts_of) {
                if in_crate(file, root, folder) {
                    sum.add(counts);
                }
            }
            (name, sum)
        })
        .collect()
}

/// Branch sides per crate read per source location from `cargo llvm-cov report --json
/// --branch`: `(sides, missed)`, a side counted as taken when any instantiation of the
/// (generic) code takes it. The summary report scores each function by its single best
/// instantiation instead, so a side that only the f32 build, or only another size, takes
/// counts as missed there.
fn sides_per_crate(json: &serde_json::Value, root: &str) -> Vec<(&'static str, u64, u64)> {
    let files = json["data"][0]["files"]
        .as_array()
        .map_or(&[][..], Vec::as_slice);
    CRATES
        .iter()
        .map(|&(name, folder)| {
            let (mut sides, mut missed) = (0u64, 0u64);
            for file in files {
                let path = file["filename"].as_str().unwrap_or("");
                if !in_crate(path, root, folder) {
                    continue;
                }
                // [line, column, end line, end column, true count, false count, ...]
                let mut taken: BTreeMap<[u64; 4], (u64, u64)> = BTreeMap::new();
                for branch in file["branches"].as_array().map_or(&[][..], Vec::as_slice) {
                    let n = |i: usize| branch[i].as_u64().unwrap_or(0);
                    let counts = taken.entry([n(0), n(1), n(2), n(3)]).or_default();
                    counts.0 += n(4);
                    counts.1 += n(5);
                }
                for (t, f) in taken.into_values() {
                    sides += 2;
                    missed += u64::from(t == 0) + u64::from(f == 0);
                }
            }
            (name, sides, missed)
        })
        .collect()
}

pub(super) fn coverage(args: &[String]) -> Result<()> {
    let branch = args.iter().any(|a| a == "--branch");
    let extra: Vec<&String> = args.iter().filter(|a| *a != "--branch").collect();
    // `cargo +nightly` goes through rustup's proxy; the `cargo` of `super::cargo()` is the
    // pinned toolchain's own binary, which would ignore the `+nightly`.
    let tool = || {
        if branch {
            let mut c = Command::new("cargo");
            c.arg("+nightly").current_dir(super::project_root());
            c
        } else {
            cargo()
        }
    };
    let installed = tool()
        .args(["llvm-cov", "--version"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !installed {
        return Err(format!(
            "cargo-llvm-cov is not installed{}: `cargo install cargo-llvm-cov` and \
             `rustup component add llvm-tools-preview{}`",
            if branch { " for nightly" } else { "" },
            if branch { " --toolchain nightly" } else { "" },
        ));
    }
    // The report reads every test binary under the coverage target directory: binaries
    // and profiles of earlier runs (a renamed test target, code changed since) would count
    // their stale regions as missed. Start from a clean directory.
    let mut c = tool();
    c.args(["llvm-cov", "clean", "--workspace"]);
    run(c)?;
    let mut c = tool();
    c.args(["llvm-cov", "--no-report"]);
    if branch {
        c.arg("--branch");
    }
    for (name, _) in CRATES {
        c.args(["-p", name]);
    }
    c.args(extra);
    run(c)?;
    let mut c = tool();
    c.args(["llvm-cov", "report", "--summary-only"]);
    if branch {
        c.arg("--branch");
    }
    for (name, _) in CRATES {
        c.args(["-p", name]);
    }
    eprintln!("$ {c:?}");
    let out = c
        .output()
        .map_err(|e| format!("cannot start cargo llvm-cov report: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "cargo llvm-cov report failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    let report = String::from_utf8_lossy(&out.stdout);
    let root = super::project_root();
    let root = root.to_string_lossy();
    println!(
        "\n{:<14} {:>7} {:>7} {:>8} {:>9} {:>7} {:>8}",
        "crate", "lines", "missed", "covered", "branches", "missed", "covered"
    );
    for (name, n) in per_crate(&report, &root) {
        let lines = percent(n.lines, n.missed_lines);
        if branch {
            let branches = percent(n.branches, n.missed_branches);
            println!(
                "{name:<14} {:>7} {:>7} {lines:>7.2}% {:>9} {:>7} {branches:>7.2}%",
                n.lines, n.missed_lines, n.branches, n.missed_branches
            );
        } else {
            println!(
                "{name:<14} {:>7} {:>7} {lines:>7.2}% {:>9} {:>7} {:>8}",
                n.lines, n.missed_lines, "-", "-", "-"
            );
        }
    }
    if !branch {
        println!("(branches: `cargo xtask coverage --branch`, on the nightly toolchain)");
        return Ok(());
    }
    // The same branches read per source location, over every instantiation.
    let mut c = tool();
    c.args(["llvm-cov", "report", "--json", "--branch"]);
    for (name, _) in CRATES {
        c.args(["-p", name]);
    }
    eprintln!("$ {c:?}");
    let out = c
        .output()
        .map_err(|e| format!("cannot start cargo llvm-cov report --json: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "cargo llvm-cov report --json failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    let json: serde_json::Value = serde_json::from_slice(&out.stdout)
        .map_err(|e| format!("cargo llvm-cov report --json: not JSON: {e}"))?;
    println!(
        "\nbranch sides per source location (taken by any instantiation of generic code;\n\
         the table above scores each function by its best single instantiation)"
    );
    println!(
        "{:<14} {:>7} {:>7} {:>8}",
        "crate", "sides", "missed", "covered"
    );
    for (name, sides, missed) in sides_per_crate(&json, &root) {
        println!(
            "{name:<14} {sides:>7} {missed:>7} {:>7.2}%",
            percent(sides, missed)
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn counts(lines: u64, missed_lines: u64, branches: u64, missed_branches: u64) -> Counts {
        Counts {
            lines,
            missed_lines,
            branches,
            missed_branches,
        }
    }

    #[test]
    fn rows_are_summed_per_crate_without_test_modules() {
        let report = "\
Filename                      Regions    Missed Regions     Cover   Functions  Missed Functions  Executed       Lines      Missed Lines     Cover
/r/crates/qp/src/admm.rs           10                 1    90.00%           2                 0   100.00%         100                 5    95.00%
/r/crates/qp/src/lib.rs            10                 1    90.00%           2                 0   100.00%          50                10    80.00%
/r/crates/asmc/src/tests/a.rs      10                 1    90.00%           2                 0   100.00%          70                70     0.00%
/r/crates/asmc/src/law.rs          10                 1    90.00%           2                 0   100.00%          40                 4    90.00%
/r/src/loops.rs                    10                 1    90.00%           2                 0   100.00%          30                 3    90.00%
TOTAL                              40                 4    90.00%           8                 0   100.00%         290                92    68.00%
";
        let rows = per_crate(report, "/r");
        assert_eq!(
            rows,
            vec![
                ("kestrel-qp", counts(150, 15, 0, 0)),
                ("kestrel-mpc", counts(0, 0, 0, 0)),
                ("kestrel-asmc", counts(40, 4, 0, 0)),
                ("kestrel", counts(30, 3, 0, 0)),
            ]
        );
    }

    #[test]
    fn branch_columns_are_read_when_present() {
        let report = "\
/r/crates/mpc/src/mpc.rs   10  1  90.00%  2  0  100.00%  100  5  95.00%  40  6  85.00%
/r/crates/mpc/src/box.rs   10  1  90.00%  2  0  100.00%   20  0 100.00%   8  1  87.50%
/r/src/lib.rs              10  1  90.00%  2  0  100.00%   10  1  90.00%   0  0   0.00%
";
        let rows = per_crate(report, "/r");
        assert_eq!(rows[1], ("kestrel-mpc", counts(120, 5, 48, 7)));
        assert_eq!(rows[3], ("kestrel", counts(10, 1, 0, 0)));
        assert!((percent(48, 7) - 85.416_666).abs() < 1e-3);
    }

    #[test]
    fn a_side_taken_by_any_instantiation_counts_as_taken() {
        // Two instantiations of one branch in qp (one takes only the true side, the other
        // only the false side), a branch of mpc whose false side nothing takes, and a test
        // module left out.
        let json: serde_json::Value = serde_json::from_str(
            r#"{"data": [{"files": [
                {"filename": "/r/crates/qp/src/admm.rs", "branches": [
                    [10, 5, 10, 9, 3, 0, 0, 0, 4],
                    [10, 5, 10, 9, 0, 2, 0, 0, 4]
                ]},
                {"filename": "/r/crates/mpc/src/axis.rs", "branches": [
                    [7, 1, 7, 4, 1, 0, 0, 0, 4],
                    [8, 1, 8, 4, 1, 1, 0, 0, 4]
                ]},
                {"filename": "/r/crates/mpc/src/tests/a.rs", "branches": [
                    [1, 1, 1, 2, 0, 0, 0, 0, 4]
                ]}
            ]}]}"#,
        )
        .unwrap();
        let rows = sides_per_crate(&json, "/r");
        assert_eq!(rows[0], ("kestrel-qp", 2, 0));
        assert_eq!(rows[1], ("kestrel-mpc", 4, 1));
        assert_eq!(rows[2], ("kestrel-asmc", 0, 0));
    }
}
