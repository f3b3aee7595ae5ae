//! `cargo xtask coverage`: line and branch coverage of the controller crates by their own
//! tests and the cascade's, measured with cargo-llvm-cov.
//!
//! Branch coverage needs cargo-llvm-cov's `--branch`, which needs a nightly compiler
//! (`-Z coverage-options=branch`): `--branch` runs the measurement with `cargo +nightly`
//! (and nightly's `llvm-tools`). Without it, the pinned stable toolchain measures lines.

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

/// Sums the report's rows per crate.
fn per_crate(report: &str, root: &str) -> Vec<(&'static str, Counts)> {
    CRATES
        .iter()
        .map(|&(name, folder)| {
            let mut sum = Counts::default();
            for (file, counts) in report.lines().filter_map(counts_of) {
                let relative = file.strip_prefix(root).unwrap_or(file);
                let relative = relative.trim_start_matches('/');
                let in_crate = relative.starts_with(folder)
                    && !relative[folder.len()..].starts_with("tests/")
                    && (folder != "src/" || !relative.starts_with("crates/"));
                if in_crate {
                    sum.add(counts);
                }
            }
            (name, sum)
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
}
