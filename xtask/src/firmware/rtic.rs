//! The RTIC flight template (`firmware/rtic-flight/`) in the firmware check.
//!
//! The template is its own crate (its own workspace, lock file and QEMU runner), so it is
//! built and run here apart from the images of `firmware/src/bin/`:
//! - linked once for the STM32F405 memory map (`--features stm32f405`): a link and size
//!   check (`rtic_stm32f405_…`), the image is not run;
//! - linked for QEMU's mps2-an386 layout (`rtic_text_bytes` … `rtic_flash_bytes`) and run
//!   in QEMU with the time limit of every image; its `FIGURE` lines are the flight's
//!   figures (`rtic_…`), and `rtic_ram_bytes` is its `.data` + `.bss` + the stack it used.
//!
//! The image checks its own flight (deadlines, preemption, the stale-setpoint fault and
//! the safe command) and exits non-zero when a check fails, which fails this step.

use std::path::PathBuf;
use std::process::Command;
use std::{env, fs};

use super::elf::elf_sizes;
use super::{Budget, Figures, Result, TARGET, deadline, firmware_dir, parse_figures};

/// The crate's folder under `firmware/`.
const CRATE_DIR: &str = "rtic-flight";
/// Its binary.
const BIN: &str = "kestrel-rtic-flight";
/// The feature that links for the STM32F405 memory map.
const STM32F405: &str = "stm32f405";

/// One attitude period at the template's `-icount shift=3` (8 ns per instruction): 1 ms.
const INNER_PERIOD_INSTRUCTIONS: u64 = 125_000;

pub(super) const BUDGETS: &[Budget] = &[
    Budget {
        figure: "rtic_flash_bytes",
        limit: 128 * 1024,
        what: "RTIC template, .text + .rodata + .data (QEMU layout), bytes",
    },
    Budget {
        figure: "rtic_stm32f405_flash_bytes",
        limit: 128 * 1024,
        what: "RTIC template linked for the STM32F405, .text + .rodata + .data, bytes",
    },
    Budget {
        figure: "rtic_ram_bytes",
        limit: 96 * 1024,
        what: "RTIC template, .data + .bss + stack used, bytes",
    },
    Budget {
        figure: "rtic_missed_deadlines",
        limit: 0,
        what: "RTIC template, attitude and MPC releases that missed their deadline",
    },
    // The attitude task has the highest priority: only the SysTick interrupt, RTIC's
    // dispatch and the short critical sections of the lower tasks (copying a setpoint or
    // a state under a lock) can delay it, a few hundred instructions. 1 000 instructions
    // (8 us, 0.8 % of the period) bounds that with room; an attitude task that has to wait
    // for the MPC task is far above it (docs/firmware.md, "RTIC flight template").
    Budget {
        figure: "rtic_inner_period_jitter_instructions_worst",
        limit: 1_000,
        what: "RTIC template, |attitude period - 1 ms| while the MPC runs, instructions",
    },
    Budget {
        figure: "rtic_inner_release_latency_instructions_worst",
        limit: 1_000,
        what: "RTIC template, attitude release to task start, instructions",
    },
    Budget {
        figure: "rtic_inner_task_instructions_worst",
        limit: INNER_PERIOD_INSTRUCTIONS * 8 / 10,
        what: "RTIC template, one attitude release with the plant model (80 % of 1 ms), instructions",
    },
    Budget {
        figure: "rtic_inner_tick_instructions_worst",
        limit: 5_000,
        what: "RTIC template, InnerLoop::tick_timed, instructions",
    },
    Budget {
        figure: "rtic_outer_tick_instructions_worst",
        limit: 150_000,
        what: "RTIC template, OuterLoop::tick_timed without preemption, instructions",
    },
    // The cascade raises the fault on the first attitude tick whose setpoint is older than
    // two outer periods (40 ms): at most one attitude period (1 ms) later, plus the
    // release-latency budget (1 000 instructions, 8 us).
    Budget {
        figure: "rtic_stale_setpoint_detect_age_us",
        limit: 41_008,
        what: "RTIC template, setpoint age when StaleSetpoint was first raised, us",
    },
];

fn crate_dir() -> PathBuf {
    firmware_dir().join(CRATE_DIR)
}

pub(super) fn elf_path(profile: &str) -> PathBuf {
    crate_dir()
        .join("target")
        .join(TARGET)
        .join(profile)
        .join(BIN)
}

/// A cargo command run inside the template's folder, so that its `.cargo/config.toml`
/// (target, QEMU runner) applies, with its own target folder.
fn template_cargo() -> Command {
    let mut c = Command::new(env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    c.current_dir(crate_dir());
    c.env("CARGO_TARGET_DIR", crate_dir().join("target"));
    c
}

fn sizes(profile: &str) -> Result<Figures> {
    let path = elf_path(profile);
    elf_sizes(&fs::read(&path).map_err(|e| format!("cannot read {}: {e}", path.display()))?)
}

/// Builds the template for the STM32F405 memory map, then for QEMU's layout (last, so that
/// the run uses it unchanged), and returns the section figures of both.
pub(super) fn build(profile: &str) -> Result<Figures> {
    let mut figures = Figures::new();
    let mut c = template_cargo();
    c.args(["build", "--profile", profile, "--features", STM32F405]);
    crate::run(c)?;
    let f405 = sizes(profile)?;
    for name in ["flash_bytes", "data_bytes", "bss_bytes"] {
        if let Some(v) = f405.get(name) {
            figures.insert(format!("rtic_stm32f405_{name}"), *v);
        }
    }
    let mut c = template_cargo();
    c.args(["build", "--profile", profile]);
    crate::run(c)?;
    for (name, value) in sizes(profile)? {
        figures.insert(format!("rtic_{name}"), value);
    }
    Ok(figures)
}

/// Runs the template in QEMU; returns its figures and `rtic_ram_bytes` (the statics of
/// `built`, from [`build`], plus the stack the run used).
pub(super) fn run(profile: &str, built: &Figures) -> Result<Figures> {
    let mut c = template_cargo();
    c.args(["run", "--profile", profile, "--quiet"]);
    eprintln!("$ (firmware/{CRATE_DIR}) cargo run --profile {profile} --quiet");
    let what = format!("`{CRATE_DIR}` in QEMU");
    let out = deadline::output_within(&mut c, deadline::limit()?, &what)?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    for line in stdout.lines() {
        println!("  [{CRATE_DIR}] {line}");
    }
    for line in stderr.lines() {
        eprintln!("  [{CRATE_DIR}] {line}");
    }
    if !out.status.success() {
        return Err(format!(
            "firmware image `{CRATE_DIR}` failed: {}",
            out.status
        ));
    }
    let mut figures = parse_figures(&stdout)?;
    let statics = ["rtic_data_bytes", "rtic_bss_bytes"]
        .iter()
        .map(|name| {
            built
                .get(*name)
                .copied()
                .ok_or_else(|| format!("{name} was not measured"))
        })
        .sum::<Result<u64>>()?;
    let stack = figures
        .get("rtic_stack_bytes")
        .copied()
        .ok_or("the RTIC template reported no rtic_stack_bytes")?;
    figures.insert("rtic_ram_bytes".into(), statics + stack);
    Ok(figures)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn budget_names_are_rtic_figures_and_unique() {
        let mut names: Vec<_> = BUDGETS.iter().map(|b| b.figure).collect();
        assert!(names.iter().all(|n| n.starts_with("rtic_")));
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), BUDGETS.len());
    }
}
