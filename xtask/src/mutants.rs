//! `cargo xtask mutants`: mutation testing of the controller crates with cargo-mutants.
//!
//! Every mutant (an operator swapped, a function body replaced by a default value, a
//! condition negated, ...) is built and must be caught by the tests of the crate it is in:
//! `.cargo/mutants.toml` sets `test_workspace = false`, so a mutant in kestrel-mpc counts as
//! caught only if kestrel-mpc's own tests fail, not the cascade's. The build uses the
//! `mutants` profile of the workspace (`opt-level = 1`, no debug info), whose tests run an
//! order of magnitude faster than in a debug build.
//!
//! The score is `caught / (caught + missed)`, with mutants that time out counted as caught
//! (an infinite loop is a detected change) and mutants that do not compile left out, as
//! cargo-mutants reports them. `--shard K/N` tests every N-th mutant only (round-robin over
//! the list, so the sample spreads over every file).

use std::path::Path;

use super::{Result, cargo, run};

/// The crates mutated, and the folder of each (the file paths cargo-mutants reports).
const CRATES: &[(&str, &str)] = &[
    ("kestrel-qp", "crates/qp/"),
    ("kestrel-mpc", "crates/mpc/"),
    ("kestrel-asmc", "crates/asmc/"),
    ("kestrel", "src/"),
];

/// Outcomes of the mutants of one crate.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
struct Tally {
    caught: usize,
    timeout: usize,
    missed: usize,
    unviable: usize,
    missed_list: Vec<String>,
}

impl Tally {
    fn score(&self) -> Option<f64> {
        let tested = self.caught + self.timeout + self.missed;
        (tested > 0).then(|| 100.0 * (self.caught + self.timeout) as f64 / tested as f64)
    }
}

/// The crate a reported mutant (`crates/mpc/src/box.rs:12:5: replace ...`) belongs to.
fn crate_of(line: &str) -> Option<usize> {
    CRATES
        .iter()
        .position(|(_, folder)| line.starts_with(folder))
}

/// Sums the outcome files of `mutants.out` (one mutant per line) per crate.
fn tally(caught: &str, timeout: &str, missed: &str, unviable: &str) -> Vec<Tally> {
    let mut tallies = vec![Tally::default(); CRATES.len()];
    let lines = |text: &str| {
        text.lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .map(str::to_owned)
            .collect::<Vec<_>>()
    };
    for l in lines(caught) {
        if let Some(i) = crate_of(&l) {
            tallies[i].caught += 1;
        }
    }
    for l in lines(timeout) {
        if let Some(i) = crate_of(&l) {
            tallies[i].timeout += 1;
        }
    }
    for l in lines(unviable) {
        if let Some(i) = crate_of(&l) {
            tallies[i].unviable += 1;
        }
    }
    for l in lines(missed) {
        if let Some(i) = crate_of(&l) {
            tallies[i].missed += 1;
            tallies[i].missed_list.push(l);
        }
    }
    tallies
}

fn read_outcome(dir: &Path, name: &str) -> Result<String> {
    let path = dir.join(name);
    std::fs::read_to_string(&path).map_err(|e| format!("cannot read {}: {e}", path.display()))
}

pub(super) fn mutants(args: &[String]) -> Result<()> {
    let mut crates: Vec<String> = Vec::new();
    let mut shard: Option<String> = None;
    let mut jobs = String::from("1");
    let mut out = String::from("out/mutants");
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = |name: &str| {
            it.next()
                .cloned()
                .ok_or_else(|| format!("{name} needs a value"))
        };
        match a.as_str() {
            "--crate" => {
                let name = value("--crate")?;
                if !CRATES.iter().any(|(c, _)| *c == name) {
                    return Err(format!(
                        "--crate {name}: not one of {}",
                        CRATES
                            .iter()
                            .map(|(c, _)| *c)
                            .collect::<Vec<_>>()
                            .join(", ")
                    ));
                }
                crates.push(name);
            }
            "--shard" => {
                let s = value("--shard")?;
                let valid = s
                    .split_once('/')
                    .and_then(|(k, n)| Some((k.parse::<u32>().ok()?, n.parse::<u32>().ok()?)))
                    .is_some_and(|(k, n)| n > 0 && k < n);
                if !valid {
                    return Err(format!("--shard {s}: expected K/N with 0 <= K < N"));
                }
                shard = Some(s);
            }
            "--jobs" => jobs = value("--jobs")?,
            "--out" => out = value("--out")?,
            other => return Err(format!("mutants: unknown argument {other}")),
        }
    }
    if crates.is_empty() {
        crates = CRATES.iter().map(|(c, _)| (*c).to_owned()).collect();
    }
    let installed = cargo()
        .args(["mutants", "--version"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !installed {
        return Err(
            "cargo-mutants is not installed: `cargo install cargo-mutants --locked`".into(),
        );
    }
    let mut c = cargo();
    c.args(["mutants", "--no-shuffle", "--jobs", &jobs, "--output", &out]);
    for name in &crates {
        c.args(["--package", name]);
    }
    if let Some(s) = &shard {
        c.args(["--sharding", "round-robin", "--shard", s]);
    }
    // cargo-mutants exits non-zero when a mutant is missed: the table below says which.
    let status = run(c);
    let dir = super::project_root().join(&out).join("mutants.out");
    let tallies = tally(
        &read_outcome(&dir, "caught.txt")?,
        &read_outcome(&dir, "timeout.txt")?,
        &read_outcome(&dir, "missed.txt")?,
        &read_outcome(&dir, "unviable.txt")?,
    );
    println!(
        "\n{:<14} {:>7} {:>8} {:>7} {:>9} {:>8}",
        "crate", "caught", "timeout", "missed", "unviable", "score"
    );
    for ((name, _), t) in CRATES.iter().zip(&tallies) {
        if !crates.iter().any(|c| c == name) {
            continue;
        }
        let score = t
            .score()
            .map_or_else(|| "-".to_owned(), |s| format!("{s:.1}%"));
        println!(
            "{name:<14} {:>7} {:>8} {:>7} {:>9} {score:>8}",
            t.caught, t.timeout, t.missed, t.unviable
        );
    }
    for ((name, _), t) in CRATES.iter().zip(&tallies) {
        if !t.missed_list.is_empty() {
            println!("\nmissed in {name}:");
            for m in &t.missed_list {
                println!("  {m}");
            }
        }
    }
    if let Some(s) = shard {
        println!("\n(shard {s}: every N-th mutant of the list)");
    }
    match status {
        Ok(()) => Ok(()),
        Err(_) if tallies.iter().any(|t| t.missed > 0) => {
            Err("some mutants were not caught (listed above)".into())
        }
        Err(e) => Err(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outcomes_are_tallied_per_crate() {
        let caught = "crates/qp/src/active_set.rs:10:5: replace a with b\n\
                      crates/qp/src/admm.rs:3:1: replace f -> bool with true\n\
                      src/loops.rs:40:9: delete !\n";
        let timeout = "crates/mpc/src/lib.rs:7:7: replace < with <=\n";
        let missed = "crates/mpc/src/lib.rs:9:7: replace + with -\n\
                      crates/asmc/src/law.rs:2:2: replace * with /\n\n";
        let unviable = "crates/qp/src/lib.rs:1:1: replace f -> T with Default::default()\n\
                        crates/plant/src/lib.rs:1:1: not a measured crate\n";
        let t = tally(caught, timeout, missed, unviable);
        assert_eq!((t[0].caught, t[0].unviable, t[0].missed), (2, 1, 0));
        assert_eq!((t[1].timeout, t[1].missed), (1, 1));
        assert_eq!(
            t[1].missed_list,
            vec!["crates/mpc/src/lib.rs:9:7: replace + with -"]
        );
        assert_eq!(t[2].missed, 1);
        assert_eq!(t[3].caught, 1);
        assert_eq!(t[0].score(), Some(100.0));
        assert_eq!(t[1].score(), Some(50.0));
        assert_eq!(t[2].score(), Some(0.0));
        assert_eq!(Tally::default().score(), None);
    }
}
