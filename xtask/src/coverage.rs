//! `cargo xtask coverage`: line coverage of the controller crates by their own tests and
//! the cascade's, measured with cargo-llvm-cov.
//!
//! Branch coverage needs cargo-llvm-cov's `--branch`, which needs a nightly compiler
//! (`-Z coverage-options=branch`); on the pinned stable toolchain only lines, functions and
//! regions are measured.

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

/// Lines and missed lines of one row of `cargo llvm-cov report --summary-only`:
/// `FILE regions missed cover functions missed cover lines missed cover ...`.
fn lines_of(row: &str) -> Option<(&str, u64, u64)> {
    let mut words = row.split_whitespace();
    let file = words.next()?;
    let numbers: Vec<&str> = words.collect();
    let lines = numbers.get(6)?.parse().ok()?;
    let missed = numbers.get(7)?.parse().ok()?;
    Some((file, lines, missed))
}

/// Sums the report's rows per crate: `(crate, lines, missed lines)`.
fn per_crate(report: &str, root: &str) -> Vec<(&'static str, u64, u64)> {
    CRATES
        .iter()
        .map(|&(name, folder)| {
            let (mut lines, mut missed) = (0, 0);
            for (file, l, m) in report.lines().filter_map(lines_of) {
                let relative = file.strip_prefix(root).unwrap_or(file);
                let relative = relative.trim_start_matches('/');
                let in_crate = relative.starts_with(folder)
                    && !relative[folder.len()..].starts_with("tests/")
                    && (folder != "src/" || !relative.starts_with("crates/"));
                if in_crate {
                    lines += l;
                    missed += m;
                }
            }
            (name, lines, missed)
        })
        .collect()
}

pub(super) fn coverage(extra: &[String]) -> Result<()> {
    let installed = Command::new("cargo")
        .args(["llvm-cov", "--version"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !installed {
        return Err(
            "cargo-llvm-cov is not installed: `cargo install cargo-llvm-cov` and \
                    `rustup component add llvm-tools-preview`"
                .into(),
        );
    }
    let mut c = cargo();
    c.args(["llvm-cov", "--no-report"]);
    for (name, _) in CRATES {
        c.args(["-p", name]);
    }
    c.args(extra);
    run(c)?;
    let mut c = cargo();
    c.args(["llvm-cov", "report", "--summary-only"]);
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
        "\n{:<14} {:>7} {:>7} {:>8}",
        "crate", "lines", "missed", "covered"
    );
    for (name, lines, missed) in per_crate(&report, &root) {
        let covered = if lines == 0 {
            0.0
        } else {
            100.0 * (lines - missed) as f64 / lines as f64
        };
        println!("{name:<14} {lines:>7} {missed:>7} {covered:>7.2}%");
    }
    println!("(line coverage; branch coverage needs a nightly toolchain)");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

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
                ("kestrel-qp", 150, 15),
                ("kestrel-mpc", 0, 0),
                ("kestrel-asmc", 40, 4),
                ("kestrel", 30, 3),
            ]
        );
    }
}
