//! `cargo xtask firmware`: build the Cortex-M4F images in `firmware/`, run them in QEMU,
//! and check their figures against the committed snapshot and the budgets.
//!
//! Figures come from three places:
//! - `FIGURE <name> <value>` lines the images print (instruction counts, stack use);
//! - the section headers of the ELF files (`.text`, `.rodata`, `.data`, `.bss`);
//! - a second, short run of the golden image with QEMU's execution trace, which counts the
//!   calls into `libm` and soft-float functions made inside each tick bracketed by the
//!   probe markers (`PROBE <name>` lines name them).

use std::collections::BTreeMap;
use std::env;
use std::fs;
use std::path::PathBuf;
use std::process::Command;

use super::{Result, project_root};

mod c_image;
mod deadline;
mod elf;
mod no_panic;
mod rtic;
mod trace;

pub(crate) use c_image::test_step as c_image_test_step;
use elf::elf_sizes;
use trace::trace_calls;

pub(crate) const USAGE: &str = "\
cargo xtask firmware [--update] [--enforce-budgets]
cargo xtask firmware --no-panic [--profile NAME]
cargo xtask firmware --record-golden

Builds the firmware images (firmware/, thumbv7em-none-eabihf), runs them in QEMU
(qemu-system-arm, machine mps2-an386, -icount shift=6) and checks every figure against
firmware/snapshot.toml: it fails when a figure grew or shrank by more than 10 % (a count
of measured ticks, `…_ticks`, must match exactly), when a figure is
missing from the snapshot or the snapshot names one no image reports, and when any image
exits with a non-zero status (a golden-vector mismatch, a failed calibration, a panic).
It also compares the figures with the budgets (the firmware's goals) and marks those over
budget.

  --update            rewrite firmware/snapshot.toml with the figures just measured
  --enforce-budgets   fail when a figure is over its budget
  --profile NAME      build and measure with another cargo profile of firmware/Cargo.toml
                      (e.g. `size`); its figures are printed and compared with the
                      budgets, not with the snapshot (which holds `release` figures)
  --no-panic          only build the images and run the no-panic check (no QEMU)
  --record-golden     only rewrite firmware/golden/{paper,flight}_{asmc,smc}.bin: run the
                      paper scenario and scenarios/flight.toml with each controller in the
                      host simulator and replay their windows through the host f32 and f64
                      cascades of the paper and flight presets (firmware/golden-gen);
                      commit the files afterwards

Without qemu-system-arm the images are still built and their section sizes checked; the
QEMU run is skipped with a message, or fails when KESTREL_REQUIRE_QEMU=1 (as in CI).
";

/// Images in `firmware/src/bin/`, run in this order.
const IMAGES: &[&str] = &["selftest", "empty", "footprint", "budget", "golden"];
/// The image without controller code.
const EMPTY_IMAGE: &str = "empty";
/// The `empty` image plus the controller: the difference is `controller_flash_bytes`.
const FOOTPRINT_IMAGE: &str = "footprint";
/// The image whose ticks are traced for library calls.
const TRACE_IMAGE: &str = "golden";
/// Snapshot of the figures, relative to the project root.
const SNAPSHOT: &str = "firmware/snapshot.toml";
/// A figure may exceed its snapshot value by at most this much (percent).
const MAX_GROWTH_PERCENT: u64 = 10;
const TARGET: &str = "thumbv7em-none-eabihf";
const QEMU: &str = "qemu-system-arm";

/// A hard limit on a figure (the firmware's goals).
struct Budget {
    figure: &'static str,
    limit: u64,
    what: &'static str,
}

const BUDGETS: &[Budget] = &[
    Budget {
        figure: "outer_tick_instructions_worst",
        limit: 150_000,
        what: "worst outer (MPC) tick, instructions",
    },
    Budget {
        figure: "inner_tick_instructions_worst",
        limit: 5_000,
        what: "worst inner (attitude) tick, instructions",
    },
    Budget {
        figure: "step_outer_tick_instructions_worst",
        limit: 150_000,
        what: "worst outer tick, 2 m reference step with the work budget, instructions",
    },
    Budget {
        figure: "large_step_outer_tick_instructions_worst",
        limit: 150_000,
        what: "worst outer tick, 10 m reference step with the work budget, instructions",
    },
    Budget {
        figure: "stress_outer_tick_instructions_worst",
        limit: 150_000,
        what: "worst outer tick on the qp-worst stress inputs, with the work budget, instructions",
    },
    Budget {
        figure: "construction_stack_bytes",
        limit: 8 * 1024,
        what: "peak stack of configuring the controller in its static, bytes",
    },
    Budget {
        figure: "cascade_state_bytes",
        limit: 48 * 1024,
        what: "RAM of the f32 controller object, bytes",
    },
    Budget {
        figure: "budget_data_bytes",
        limit: 0,
        what: ".data of the budget image (the controller's static must be in .bss), bytes",
    },
    Budget {
        figure: "paper_outer_tick_instructions_worst",
        limit: 150_000,
        what: "worst outer tick, paper scenario windows, instructions",
    },
    Budget {
        figure: "paper_inner_tick_instructions_worst",
        limit: 5_000,
        what: "worst inner tick, paper scenario windows, instructions",
    },
    Budget {
        figure: "paper_cascade_stack_bytes",
        limit: 16 * 1024,
        what: "peak stack of a full tick, paper scenario windows, bytes",
    },
    Budget {
        figure: "flight_outer_tick_instructions_worst",
        limit: 150_000,
        what: "worst outer tick, flight preset windows, instructions",
    },
    Budget {
        figure: "flight_inner_tick_instructions_worst",
        limit: 5_000,
        what: "worst inner tick, flight preset windows, instructions",
    },
    Budget {
        figure: "flight_cascade_stack_bytes",
        limit: 16 * 1024,
        what: "peak stack of a full tick, flight preset windows, bytes",
    },
    Budget {
        figure: "asmc_tick_instructions_worst",
        limit: 5_000,
        what: "worst ASMC attitude step alone, instructions",
    },
    Budget {
        figure: "smc_tick_instructions_worst",
        limit: 5_000,
        what: "worst SMC attitude step alone, instructions",
    },
    Budget {
        figure: "asmc_tick_stack_bytes",
        limit: 16 * 1024,
        what: "peak stack of an ASMC step, bytes",
    },
    Budget {
        figure: "cascade_stack_bytes",
        limit: 16 * 1024,
        what: "peak stack of a full tick, bytes",
    },
    Budget {
        figure: "controller_flash_bytes",
        limit: 64 * 1024,
        what: "controller code in flash, bytes",
    },
];

type Figures = BTreeMap<String, u64>;

/// What `cargo xtask firmware` was asked to do.
struct Options {
    update: bool,
    enforce_budgets: bool,
    /// Cargo profile of the images; the snapshot holds `release` figures only.
    profile: String,
}

pub(crate) fn command(args: &[String]) -> Result<()> {
    let mut options = Options {
        update: false,
        enforce_budgets: false,
        profile: "release".into(),
    };
    let mut no_panic_only = false;
    let mut args = args.iter();
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--update" => options.update = true,
            "--enforce-budgets" => options.enforce_budgets = true,
            "--profile" => {
                options.profile = args.next().ok_or("--profile needs a name")?.clone();
            }
            "--record-golden" => return record_golden(),
            "--no-panic" => no_panic_only = true,
            "--help" | "-h" => {
                print!("{USAGE}");
                return Ok(());
            }
            other => return Err(format!("unknown firmware option `{other}`\n\n{USAGE}")),
        }
    }
    if options.update && options.profile != "release" {
        return Err("the snapshot holds release figures: --update takes no --profile".into());
    }
    if no_panic_only {
        return no_panic_check(&options.profile);
    }
    check(&options)
}

/// The firmware step of `cargo xtask test`: the snapshot check, never an update; budgets
/// are reported, not enforced.
pub(crate) fn test_step() -> Result<()> {
    build_golden_gen()?;
    libm_host_replay()?;
    check(&Options {
        update: false,
        enforce_budgets: true,
        profile: "release".into(),
    })
}

/// Golden vectors the `golden` image embeds, relative to the project root.
/// The golden files and the controller each is recorded for.
const GOLDEN_FILES: [(&str, &str, &str); 4] = [
    ("firmware/golden/paper_asmc.bin", "asmc", "paper"),
    ("firmware/golden/paper_smc.bin", "smc", "paper"),
    ("firmware/golden/flight_asmc.bin", "asmc", "flight"),
    ("firmware/golden/flight_smc.bin", "smc", "flight"),
];

/// Builds the golden-vector generator (its own workspace and lock, so the workspace build
/// does not see it) as `--record-golden` runs it, so a change that breaks it fails the
/// test step rather than the next recording.
fn build_golden_gen() -> Result<()> {
    let mut c = super::cargo();
    c.args([
        "build",
        "--release",
        "--locked",
        "--manifest-path",
        "firmware/golden-gen/Cargo.toml",
        "--target-dir",
        "firmware/target/golden-gen",
    ]);
    super::run(c)
}

/// The golden windows replayed on the host with the firmware's math library (`libm`
/// through nalgebra's `libm-force`): `tests/libm_math.rs` with the `libm-math` feature of
/// the root crate. A separate cargo invocation: the feature must not reach the workspace
/// test run, whose host tests use the platform's math.
fn libm_host_replay() -> Result<()> {
    let mut c = super::cargo();
    c.args([
        "test",
        "-p",
        "kestrel",
        "--features",
        "libm-math",
        "--test",
        "libm_math",
        "--",
        "--nocapture",
    ]);
    super::run(c)
}

/// Runs the host-side generator (its own workspace under `firmware/golden-gen`), from the
/// project root so that `firmware/.cargo/config.toml` (a thumbv7em target) does not apply.
fn record_golden() -> Result<()> {
    for (file, kind, preset) in GOLDEN_FILES {
        let mut c = super::cargo();
        c.args([
            "run",
            "--release",
            "--manifest-path",
            "firmware/golden-gen/Cargo.toml",
            "--target-dir",
            "firmware/target/golden-gen",
            "--",
            file,
            kind,
            preset,
        ]);
        super::run(c)?;
        println!("wrote {file}");
    }
    println!("run `cargo xtask firmware` to check the image against the golden files");
    Ok(())
}

/// The linked Rust images and the RTIC template, by name.
fn linked_images(profile: &str) -> Vec<(String, PathBuf)> {
    let mut linked: Vec<(String, PathBuf)> = IMAGES
        .iter()
        .map(|image| ((*image).to_string(), elf_path(image, profile)))
        .collect();
    linked.push(("rtic-flight".into(), rtic::elf_path(profile)));
    linked
}

/// `cargo xtask firmware --no-panic`: builds the images and runs only the no-panic check.
fn no_panic_check(profile: &str) -> Result<()> {
    let mut c = firmware_cargo();
    c.args(["build", "--profile", profile, "--bins"]);
    super::run(c)?;
    rtic::build(profile)?;
    no_panic::check(&linked_images(profile))
}

fn firmware_dir() -> PathBuf {
    project_root().join("firmware")
}

fn elf_path(image: &str, profile: &str) -> PathBuf {
    firmware_dir()
        .join("target")
        .join(TARGET)
        .join(profile)
        .join(image)
}

/// A cargo command run inside `firmware/`, so that `firmware/.cargo/config.toml` (target,
/// linker script, QEMU runner) applies.
fn firmware_cargo() -> Command {
    let mut c = Command::new(env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    c.current_dir(firmware_dir());
    // The images are read back from firmware/target: a CARGO_TARGET_DIR of the caller's
    // environment must not send them elsewhere.
    c.env("CARGO_TARGET_DIR", firmware_dir().join("target"));
    c
}

fn qemu_available() -> bool {
    Command::new(QEMU)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

fn check(options: &Options) -> Result<()> {
    let (update, profile) = (options.update, options.profile.as_str());
    // Other profiles (for example `size`) are measured and compared with the budgets only.
    let compare = profile == "release";
    let mut c = firmware_cargo();
    c.args(["build", "--profile", profile, "--bins"]);
    super::run(c)?;

    let mut figures = Figures::new();
    for image in IMAGES {
        let sizes =
            elf_sizes(&fs::read(elf_path(image, profile)).map_err(|e| {
                format!("cannot read {}: {e}", elf_path(image, profile).display())
            })?)?;
        for (name, value) in sizes {
            figures.insert(format!("{image}_{name}"), value);
        }
    }
    if let (Some(all), Some(base)) = (
        figures.get(&format!("{FOOTPRINT_IMAGE}_flash_bytes")),
        figures.get(&format!("{EMPTY_IMAGE}_flash_bytes")),
    ) {
        figures.insert("controller_flash_bytes".into(), all.saturating_sub(*base));
    }
    // The RTIC flight template (firmware/rtic-flight/), its own crate.
    let rtic_built = rtic::build(profile)?;
    figures.extend(rtic_built.clone());
    no_panic::check(&linked_images(profile))?;

    let ran = if qemu_available() {
        for image in IMAGES {
            figures.extend(run_image(image, profile)?);
        }
        figures.extend(trace_calls(TRACE_IMAGE, profile)?);
        figures.extend(rtic::run(profile, &rtic_built)?);
        true
    } else if env::var("KESTREL_REQUIRE_QEMU").is_ok_and(|v| v == "1") {
        return Err(format!(
            "{QEMU} not found and KESTREL_REQUIRE_QEMU=1: the firmware QEMU run cannot be skipped"
        ));
    } else {
        eprintln!(
            "firmware: SKIPPED the QEMU run ({QEMU} not found); only the image sizes are \
             checked. Install qemu-system-arm to run the golden-vector and budget images."
        );
        false
    };
    if update && !ran {
        return Err(format!("--update needs {QEMU}: nothing was measured"));
    }

    let snapshot_path = project_root().join(SNAPSHOT);
    let snapshot = if update || !compare {
        Figures::new()
    } else {
        let text = fs::read_to_string(&snapshot_path).map_err(|e| {
            format!("cannot read {SNAPSHOT}: {e} (create it with `cargo xtask firmware --update`)")
        })?;
        parse_snapshot(&text)?
    };

    let mut failures = Vec::new();
    println!(
        "\n{:<52} {:>10} {:>10} {:>8}",
        "figure", "measured", "snapshot", "change"
    );
    for (name, value) in &figures {
        let (old, change) = match snapshot.get(name) {
            Some(&old) => (old.to_string(), percent_change(old, *value)),
            None => ("-".to_string(), String::new()),
        };
        println!("{name:<52} {value:>10} {old:>10} {change:>8}");
        if update || !compare {
            continue;
        }
        match snapshot.get(name) {
            None => failures.push(format!("{name} = {value} is not in {SNAPSHOT}")),
            Some(&old) if name.ends_with("_ticks") && old != *value => failures.push(format!(
                "{name} changed: {old} -> {value} (a count of measured ticks must match: \
                 fewer would hide inputs that are no longer measured)"
            )),
            Some(&old) if grew_too_much(old, *value) => failures.push(format!(
                "{name} grew by more than {MAX_GROWTH_PERCENT} %: {old} -> {value}"
            )),
            Some(&old) if grew_too_much(*value, old) => failures.push(format!(
                "{name} shrank by more than {MAX_GROWTH_PERCENT} %: {old} -> {value} (the \
                 snapshot must state the current figure)"
            )),
            Some(_) => {}
        }
    }
    if !compare {
        println!(
            "\n(profile `{profile}`: figures not compared with {SNAPSHOT}, which holds `release`)"
        );
    }
    if !update && ran {
        for name in snapshot.keys() {
            if !figures.contains_key(name) {
                failures.push(format!("{name} is in {SNAPSHOT} but was not measured"));
            }
        }
    }

    println!("\nbudgets:");
    let mut over = Vec::new();
    for b in BUDGETS.iter().chain(rtic::BUDGETS) {
        match figures.get(b.figure) {
            Some(&v) if v <= b.limit => {
                println!(
                    "  ok    {:<52} {v:>8} <= {:>8}  ({})",
                    b.figure, b.limit, b.what
                )
            }
            Some(&v) => {
                println!(
                    "  OVER  {:<52} {v:>8} >  {:>8}  ({})",
                    b.figure, b.limit, b.what
                );
                over.push(format!("{} = {v} > {}", b.figure, b.limit));
            }
            None => println!(
                "  --    {:<52} not measured by the current images ({})",
                b.figure, b.what
            ),
        }
    }

    if !over.is_empty() {
        let list = over.join(", ");
        if options.enforce_budgets {
            failures.push(format!("over budget: {list}"));
        } else {
            println!("\nfirmware: OVER BUDGET (reported, not enforced): {list}");
        }
    }
    if update {
        fs::write(&snapshot_path, render_snapshot(&figures))
            .map_err(|e| format!("cannot write {SNAPSHOT}: {e}"))?;
        println!("\nwrote {SNAPSHOT}");
    }
    if failures.is_empty() {
        if ran {
            println!("\nfirmware: all checks passed");
        } else {
            println!("\nfirmware: size checks passed; the QEMU run was SKIPPED");
        }
        Ok(())
    } else {
        Err(format!(
            "firmware check failed:\n  {}\n(after an intended change: cargo xtask firmware --update, and commit {SNAPSHOT})",
            failures.join("\n  ")
        ))
    }
}

fn grew_too_much(old: u64, new: u64) -> bool {
    // new > old * (1 + p/100), in integers.
    u128::from(new) * 100 > u128::from(old) * u128::from(100 + MAX_GROWTH_PERCENT)
}

fn percent_change(old: u64, new: u64) -> String {
    if old == 0 {
        return if new == 0 {
            "0.0%".into()
        } else {
            "new>0".into()
        };
    }
    let pct = (new as f64 - old as f64) / old as f64 * 100.0;
    format!("{pct:+.1}%")
}

/// Runs one image with the QEMU runner of `firmware/.cargo/config.toml`, echoes its
/// output and returns its `FIGURE` lines.
fn run_image(image: &str, profile: &str) -> Result<Figures> {
    let mut c = firmware_cargo();
    c.args(["run", "--profile", profile, "--quiet", "--bin", image]);
    eprintln!("$ (firmware) cargo run --profile {profile} --quiet --bin {image}");
    let out = deadline::output_within(&mut c, deadline::limit()?, &format!("`{image}` in QEMU"))?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    for line in stdout.lines() {
        println!("  [{image}] {line}");
    }
    for line in stderr.lines() {
        eprintln!("  [{image}] {line}");
    }
    if !out.status.success() {
        return Err(format!("firmware image `{image}` failed: {}", out.status));
    }
    parse_figures(&stdout)
}

fn parse_figures(stdout: &str) -> Result<Figures> {
    let mut figures = Figures::new();
    for line in stdout.lines() {
        let Some(rest) = line.strip_prefix("FIGURE ") else {
            continue;
        };
        let mut parts = rest.split_whitespace();
        match (
            parts.next(),
            parts.next().map(str::parse::<u64>),
            parts.next(),
        ) {
            (Some(name), Some(Ok(value)), None) => {
                if figures.insert(name.to_string(), value).is_some() {
                    return Err(format!("figure `{name}` reported twice"));
                }
            }
            _ => return Err(format!("malformed figure line `{line}`")),
        }
    }
    Ok(figures)
}

/// The QEMU command of the cargo runner in `firmware/.cargo/config.toml` (one source of
/// truth for the machine options), without the ELF path.
fn runner_command() -> Result<Vec<String>> {
    let path = firmware_dir().join(".cargo").join("config.toml");
    let text =
        fs::read_to_string(&path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    for line in text.lines() {
        if let Some(rest) = line.trim().strip_prefix("runner") {
            let value = rest.trim_start().trim_start_matches('=').trim();
            let value = value.trim_matches('"');
            let words: Vec<String> = value.split_whitespace().map(str::to_string).collect();
            if words.first().map(String::as_str) == Some(QEMU) {
                return Ok(words);
            }
        }
    }
    Err(format!(
        "no `runner = \"{QEMU} ...\"` line in {}",
        path.display()
    ))
}

// ---------------------------------------------------------------------------------------
// The snapshot: `name = integer` lines (a TOML subset), comments with `#`.

fn parse_snapshot(text: &str) -> Result<Figures> {
    let mut figures = Figures::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() || line.starts_with('[') {
            continue;
        }
        let (name, value) = line
            .split_once('=')
            .ok_or_else(|| format!("{SNAPSHOT}:{}: expected `name = integer`", i + 1))?;
        let value = value
            .trim()
            .replace('_', "")
            .parse::<u64>()
            .map_err(|e| format!("{SNAPSHOT}:{}: {e}", i + 1))?;
        figures.insert(name.trim().to_string(), value);
    }
    Ok(figures)
}

fn render_snapshot(figures: &Figures) -> String {
    let mut s = String::from(
        "# Firmware figures measured by `cargo xtask firmware` (QEMU mps2-an386, Cortex-M4F,\n\
         # -icount shift=6; instruction counts are exact and deterministic).\n\
         # The check fails when a figure is more than 10 % above or below its value here.\n\
         # After an intended change: `cargo xtask firmware --update`, then commit this file.\n\
         [figures]\n",
    );
    for (name, value) in figures {
        s.push_str(&format!("{name} = {value}\n"));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn growth_threshold_is_ten_percent() {
        assert!(!grew_too_much(1000, 1100));
        assert!(grew_too_much(1000, 1101));
        assert!(!grew_too_much(1000, 500));
        assert!(grew_too_much(0, 1));
    }

    #[test]
    fn snapshot_round_trips() {
        let figures = Figures::from([("a_b".to_string(), 12), ("c".to_string(), 3_000_000)]);
        assert_eq!(parse_snapshot(&render_snapshot(&figures)).unwrap(), figures);
        assert!(parse_snapshot("x = nope").is_err());
    }

    #[test]
    fn figure_lines_are_parsed_and_checked() {
        let f = parse_figures("hello\nFIGURE a 1\nFIGURE b 22\n").unwrap();
        assert_eq!(f.get("b"), Some(&22));
        assert!(parse_figures("FIGURE a x").is_err());
        assert!(parse_figures("FIGURE a 1\nFIGURE a 2").is_err());
    }
}
