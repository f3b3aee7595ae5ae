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

pub(crate) const USAGE: &str = "\
cargo xtask firmware [--update] [--enforce-budgets]
cargo xtask firmware --record-golden

Builds the firmware images (firmware/, thumbv7em-none-eabihf), runs them in QEMU
(qemu-system-arm, machine mps2-an386, -icount shift=6) and checks every figure against
firmware/snapshot.toml: it fails when a figure grew by more than 10 %, when a figure is
missing from the snapshot or the snapshot names one no image reports, and when any image
exits with a non-zero status (a golden-vector mismatch, a failed calibration, a panic).
It also compares the figures with the budgets (the goals of the firmware issue) and
marks those over budget.

  --update            rewrite firmware/snapshot.toml with the figures just measured
  --enforce-budgets   fail when a figure is over its budget
  --profile NAME      build and measure with another cargo profile of firmware/Cargo.toml
                      (e.g. `size`); its figures are printed and compared with the
                      budgets, not with the snapshot (which holds `release` figures)
  --record-golden     only rewrite firmware/golden/paper_{asmc,smc}.bin: run the paper
                      scenario with each controller in the host simulator and replay its
                      windows through the host f32 and f64 cascades (firmware/golden-gen);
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

/// A hard limit on a figure (the goals of the firmware issue).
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
        what: "worst outer tick, 2 m reference step (stress), instructions",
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
    let mut args = args.iter();
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--update" => options.update = true,
            "--enforce-budgets" => options.enforce_budgets = true,
            "--profile" => {
                options.profile = args.next().ok_or("--profile needs a name")?.clone();
            }
            "--record-golden" => return record_golden(),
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
    check(&options)
}

/// The firmware step of `cargo xtask test`: the snapshot check, never an update; budgets
/// are reported, not enforced.
pub(crate) fn test_step() -> Result<()> {
    check(&Options {
        update: false,
        enforce_budgets: false,
        profile: "release".into(),
    })
}

/// Golden vectors the `golden` image embeds, relative to the project root.
/// The golden files and the controller each is recorded for.
const GOLDEN_FILES: [(&str, &str); 2] = [
    ("firmware/golden/paper_asmc.bin", "asmc"),
    ("firmware/golden/paper_smc.bin", "smc"),
];

/// Runs the host-side generator (its own workspace under `firmware/golden-gen`), from the
/// project root so that `firmware/.cargo/config.toml` (a thumbv7em target) does not apply.
fn record_golden() -> Result<()> {
    for (file, kind) in GOLDEN_FILES {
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
        ]);
        super::run(c)?;
        println!("wrote {file}");
    }
    println!("run `cargo xtask firmware` to check the image against the golden files");
    Ok(())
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

    let ran = if qemu_available() {
        for image in IMAGES {
            figures.extend(run_image(image, profile)?);
        }
        figures.extend(trace_calls(TRACE_IMAGE, profile)?);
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
            Some(&old) if grew_too_much(old, *value) => failures.push(format!(
                "{name} grew by more than {MAX_GROWTH_PERCENT} %: {old} -> {value}"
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
    for b in BUDGETS {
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
    let out = c
        .output()
        .map_err(|e| format!("cannot start cargo run for {image}: {e}"))?;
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

/// Which functions count as library calls in the trace.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum CallKind {
    Libm,
    SoftDouble,
    ProbeBegin,
    ProbeEnd,
}

fn call_kind(name: &str) -> Option<CallKind> {
    match name {
        "kestrel_probe_begin" => Some(CallKind::ProbeBegin),
        "kestrel_probe_end" => Some(CallKind::ProbeEnd),
        // Legacy (`_ZN4libm...`) or v0 (`..4libm4math..`) mangling of the libm crate.
        n if n.starts_with("_ZN4libm") || n.contains("4libm4math") => Some(CallKind::Libm),
        // The EABI entry points the compiler calls for f64 arithmetic and conversions;
        // the `__muldf3`-style bodies behind them are not counted twice.
        n if n.starts_with("__aeabi_d")
            || matches!(
                n,
                "__aeabi_f2d" | "__aeabi_i2d" | "__aeabi_ui2d" | "__aeabi_l2d" | "__aeabi_ul2d"
            ) =>
        {
            Some(CallKind::SoftDouble)
        }
        _ => None,
    }
}

/// Runs `image` again with the host argument `trace` (it then replays only a few ticks,
/// bracketing some with the probe markers) under QEMU's `-d exec,nochain` trace, and counts
/// for every `PROBE` region the entries into libm and soft-double functions.
///
/// The trace logs every translation block *before* it runs. Under `-icount` a block can be
/// abandoned before its first instruction (instruction budget refill) and started again,
/// which logs the same PC twice in a row; nothing else can run in between, and a function
/// entry is never its own loop head, so repeated entries of one PC count once.
fn trace_calls(image: &str, profile: &str) -> Result<Figures> {
    let elf_file = elf_path(image, profile);
    let elf =
        fs::read(&elf_file).map_err(|e| format!("cannot read {}: {e}", elf_file.display()))?;
    let mut entries: BTreeMap<u32, (CallKind, String)> = BTreeMap::new();
    // Every function by start address (Thumb addresses carry bit 0; the trace shows the
    // even PC), for the per-function instruction profile.
    let mut functions: BTreeMap<u32, (u32, String)> = BTreeMap::new();
    for sym in elf_functions(&elf)? {
        if let Some(kind) = call_kind(&sym.name) {
            entries.insert(sym.value & !1, (kind, sym.name.clone()));
        }
        functions.insert(sym.value & !1, (sym.size, sym.name));
    }
    let function_at = |pc: u32| -> String {
        match functions.range(..=pc).next_back() {
            Some((start, (size, name))) if pc < start + size.max(&1) => short_name(name),
            _ => format!("{pc:#x}"),
        }
    };
    if !entries.values().any(|(k, _)| *k == CallKind::ProbeBegin)
        || !entries.values().any(|(k, _)| *k == CallKind::ProbeEnd)
    {
        return Err(format!(
            "{image}: probe marker functions missing from the ELF"
        ));
    }
    let log = firmware_dir().join("target").join(format!("{image}.trace"));
    let mut words = runner_command()?;
    let program = words.remove(0);
    let semihosting = words
        .iter()
        .position(|w| w == "-semihosting-config")
        .and_then(|i| words.get_mut(i + 1))
        .ok_or("the runner has no `-semihosting-config` option")?;
    semihosting.push_str(",arg=");
    semihosting.push_str(image);
    semihosting.push_str(",arg=trace");
    let mut c = Command::new(program);
    // The runner ends with `-kernel`: the ELF comes first, the trace options after it.
    c.args(&words)
        .arg(&elf_file)
        .args(["-d", "in_asm,exec,nochain", "-D"])
        .arg(&log)
        .current_dir(firmware_dir());
    eprintln!(
        "$ {QEMU} ... {} -d exec,nochain (host argument `trace`)",
        elf_file.display()
    );
    let out = c
        .output()
        .map_err(|e| format!("cannot start {QEMU}: {e}"))?;
    if !out.status.success() {
        return Err(format!("traced run of `{image}` failed: {}", out.status));
    }
    let names: Vec<String> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.strip_prefix("PROBE ").map(|n| n.trim().to_string()))
        .collect();
    let text =
        fs::read_to_string(&log).map_err(|e| format!("cannot read {}: {e}", log.display()))?;
    let _ = fs::remove_file(&log);

    let mut regions: Vec<BTreeMap<String, (CallKind, u64)>> = Vec::new();
    let mut open: Option<BTreeMap<String, (CallKind, u64)>> = None;
    // Instructions per function inside each region, from the block sizes of `in_asm`.
    let mut profiles: Vec<BTreeMap<String, u64>> = Vec::new();
    let mut profile: BTreeMap<String, u64> = BTreeMap::new();
    // Host code pointer of a translated block -> its guest instruction count. A block is
    // logged by `in_asm` when translated, just before its first `Trace` line.
    let mut block_sizes: BTreeMap<String, u64> = BTreeMap::new();
    let mut translating: Option<u64> = None;
    let mut previous_pc = None;
    for line in text.lines() {
        if line.starts_with("IN:") {
            translating = Some(0);
            continue;
        }
        if line.starts_with("0x") && line.contains(":  ") {
            if let Some(n) = translating.as_mut() {
                *n += 1;
            }
            continue;
        }
        let Some(pc) = trace_pc(line) else { continue };
        let host = line.split_whitespace().nth(2).unwrap_or("").to_string();
        if let Some(n) = translating.take() {
            block_sizes.insert(host.clone(), n);
        }
        let repeated = previous_pc == Some(pc);
        previous_pc = Some(pc);
        if repeated {
            continue;
        }
        if open.is_some() {
            let n = block_sizes.get(&host).copied().unwrap_or(0);
            *profile.entry(function_at(pc)).or_insert(0) += n;
        }
        let Some((kind, name)) = entries.get(&pc) else {
            continue;
        };
        match (kind, open.as_mut()) {
            (CallKind::ProbeBegin, None) => {
                open = Some(BTreeMap::new());
                profile.clear();
            }
            (CallKind::ProbeBegin, Some(_)) => {
                return Err("nested probe regions in the trace".into());
            }
            (CallKind::ProbeEnd, Some(_)) => {
                regions.extend(open.take());
                profiles.push(std::mem::take(&mut profile));
            }
            (CallKind::ProbeEnd, None) => return Err("probe end without begin in the trace".into()),
            (_, Some(region)) => region.entry(short_name(name)).or_insert((*kind, 0)).1 += 1,
            (_, None) => {}
        }
    }
    if regions.len() != names.len() || regions.is_empty() {
        return Err(format!(
            "{image}: {} PROBE lines but {} traced regions",
            names.len(),
            regions.len()
        ));
    }
    let mut figures = Figures::new();
    for (name, region) in names.iter().zip(&regions) {
        let mut libm = 0;
        let mut soft = 0;
        let mut detail = Vec::new();
        for (func, (kind, n)) in region {
            match kind {
                CallKind::Libm => libm += n,
                CallKind::SoftDouble => soft += n,
                _ => {}
            }
            detail.push(format!("{func} x{n}"));
        }
        println!(
            "  [trace] {name}: {libm} libm calls, {soft} soft-double calls: {}",
            detail.join(", ")
        );
        figures.insert(format!("{name}_libm_calls"), libm);
        figures.insert(format!("{name}_soft_double_calls"), soft);
    }
    for (name, profile) in names.iter().zip(&profiles) {
        let total: u64 = profile.values().sum();
        let mut by_cost: Vec<(&String, &u64)> = profile.iter().collect();
        by_cost.sort_by(|a, b| b.1.cmp(a.1));
        println!(
            "  [profile] {name}: {total} instructions traced (the markers' calls included); largest:"
        );
        for (func, n) in by_cost.iter().take(8) {
            println!("  [profile]   {n:>8}  {}", readable(func));
        }
    }
    Ok(figures)
}

/// The guest PC of a `-d exec` line: `Trace 0: 0x... [cs_base/pc/flags/cflags] symbol`.
fn trace_pc(line: &str) -> Option<u32> {
    let inside = line.split_once('[')?.1.split_once(']')?.0;
    let pc = inside.split('/').nth(1)?;
    u32::from_str_radix(pc, 16).ok()
}

/// Undoes the `$LT$`-style escapes of legacy mangling, for display.
fn readable(name: &str) -> String {
    name.replace("$LT$", "<")
        .replace("$GT$", ">")
        .replace("$C$", ",")
        .replace("$u20$", " ")
        .replace("$RF$", "&")
        .replace("$u27$", "'")
        .replace("..", "::")
}

/// `_ZN4libm4math4cosf4cosf17h...E` -> `libm::math::cosf::cosf`; other names unchanged.
fn short_name(mangled: &str) -> String {
    let Some(mut rest) = mangled.strip_prefix("_ZN") else {
        return mangled.to_string();
    };
    let mut parts = Vec::new();
    while let Some(first) = rest.chars().next() {
        if !first.is_ascii_digit() {
            break;
        }
        let digits = rest.chars().take_while(char::is_ascii_digit).count();
        let Ok(len) = rest[..digits].parse::<usize>() else {
            break;
        };
        let Some(part) = rest.get(digits..digits + len) else {
            break;
        };
        rest = &rest[digits + len..];
        // Drop the trailing hash segment `h0123456789abcdef`.
        if !(part.len() == 17 && part.starts_with('h')) {
            parts.push(part);
        }
    }
    if parts.is_empty() {
        mangled.to_string()
    } else {
        parts.join("::")
    }
}

// ---------------------------------------------------------------------------------------
// A minimal reader for the little-endian ELF32 files the linker writes.

const SHF_WRITE: u32 = 0x1;
const SHF_ALLOC: u32 = 0x2;
const SHF_EXECINSTR: u32 = 0x4;
const SHT_SYMTAB: u32 = 2;
const SHT_NOBITS: u32 = 8;
const STT_FUNC: u8 = 2;

struct Section {
    kind: u32,
    flags: u32,
    offset: u32,
    size: u32,
    link: u32,
}

struct Symbol {
    name: String,
    value: u32,
    size: u32,
}

fn read_u16(data: &[u8], at: usize) -> Result<u16> {
    data.get(at..at + 2)
        .and_then(|b| b.try_into().ok())
        .map(u16::from_le_bytes)
        .ok_or_else(|| format!("ELF truncated at offset {at}"))
}

fn read_u32(data: &[u8], at: usize) -> Result<u32> {
    data.get(at..at + 4)
        .and_then(|b| b.try_into().ok())
        .map(u32::from_le_bytes)
        .ok_or_else(|| format!("ELF truncated at offset {at}"))
}

fn sections(elf: &[u8]) -> Result<Vec<Section>> {
    if elf.get(..6) != Some(&[0x7f, b'E', b'L', b'F', 1, 1]) {
        return Err("not a little-endian ELF32 file".into());
    }
    let shoff = read_u32(elf, 0x20)? as usize;
    let shentsize = usize::from(read_u16(elf, 0x2e)?);
    let shnum = usize::from(read_u16(elf, 0x30)?);
    if shentsize < 40 {
        return Err(format!("unexpected ELF section header size {shentsize}"));
    }
    (0..shnum)
        .map(|i| {
            let h = shoff + i * shentsize;
            Ok(Section {
                kind: read_u32(elf, h + 4)?,
                flags: read_u32(elf, h + 8)?,
                offset: read_u32(elf, h + 16)?,
                size: read_u32(elf, h + 20)?,
                link: read_u32(elf, h + 24)?,
            })
        })
        .collect()
}

fn c_string(data: &[u8], at: usize) -> Result<String> {
    let tail = data
        .get(at..)
        .ok_or_else(|| format!("ELF string offset {at} out of range"))?;
    let end = tail.iter().position(|&b| b == 0).unwrap_or(tail.len());
    Ok(String::from_utf8_lossy(&tail[..end]).into_owned())
}

/// `text_bytes` (executable), `rodata_bytes` (read-only data, vector table included),
/// `data_bytes` (initialised RAM, its image also in flash), `bss_bytes` (zeroed and
/// uninitialised RAM) and `flash_bytes` = text + rodata + data.
fn elf_sizes(elf: &[u8]) -> Result<Figures> {
    let (mut text, mut rodata, mut data, mut bss) = (0u64, 0u64, 0u64, 0u64);
    for s in sections(elf)? {
        if s.flags & SHF_ALLOC == 0 {
            continue;
        }
        let size = u64::from(s.size);
        if s.kind == SHT_NOBITS {
            bss += size;
        } else if s.flags & SHF_WRITE != 0 {
            data += size;
        } else if s.flags & SHF_EXECINSTR != 0 {
            text += size;
        } else {
            rodata += size;
        }
    }
    Ok(Figures::from([
        ("text_bytes".to_string(), text),
        ("rodata_bytes".to_string(), rodata),
        ("data_bytes".to_string(), data),
        ("bss_bytes".to_string(), bss),
        ("flash_bytes".to_string(), text + rodata + data),
    ]))
}

fn elf_functions(elf: &[u8]) -> Result<Vec<Symbol>> {
    let all = sections(elf)?;
    let symtab = all
        .iter()
        .find(|s| s.kind == SHT_SYMTAB)
        .ok_or("ELF has no symbol table")?;
    let strtab = all
        .get(symtab.link as usize)
        .ok_or("ELF symbol table has no string table")?;
    let mut out = Vec::new();
    let count = symtab.size as usize / 16;
    for i in 0..count {
        let at = symtab.offset as usize + i * 16;
        let info = *elf.get(at + 12).ok_or("ELF symbol table truncated")?;
        if info & 0xf != STT_FUNC {
            continue;
        }
        let name = c_string(elf, strtab.offset as usize + read_u32(elf, at)? as usize)?;
        out.push(Symbol {
            name,
            value: read_u32(elf, at + 4)?,
            size: read_u32(elf, at + 8)?,
        });
    }
    Ok(out)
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
         # The check fails when a figure exceeds its value here by more than 10 %.\n\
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

    /// A little-endian ELF32 with a null section, `.text` (alloc+exec, 100 B), `.rodata`
    /// (alloc, 20 B), `.data` (alloc+write, 8 B), `.bss` (alloc+write, NOBITS, 64 B) and a
    /// non-allocated `.comment` (5 B).
    fn synthetic_elf() -> Vec<u8> {
        let sections: [(u32, u32, u32); 6] = [
            (0, 0, 0),
            (1, SHF_ALLOC | SHF_EXECINSTR, 100),
            (1, SHF_ALLOC, 20),
            (1, SHF_ALLOC | SHF_WRITE, 8),
            (SHT_NOBITS, SHF_ALLOC | SHF_WRITE, 64),
            (1, 0, 5),
        ];
        let mut elf = vec![0u8; 52];
        elf[..6].copy_from_slice(&[0x7f, b'E', b'L', b'F', 1, 1]);
        elf[0x20..0x24].copy_from_slice(&52u32.to_le_bytes());
        elf[0x2e..0x30].copy_from_slice(&40u16.to_le_bytes());
        elf[0x30..0x32].copy_from_slice(&(sections.len() as u16).to_le_bytes());
        for (kind, flags, size) in sections {
            let mut h = [0u8; 40];
            h[4..8].copy_from_slice(&kind.to_le_bytes());
            h[8..12].copy_from_slice(&flags.to_le_bytes());
            h[20..24].copy_from_slice(&size.to_le_bytes());
            elf.extend_from_slice(&h);
        }
        elf
    }

    #[test]
    fn elf_sections_are_classified() {
        let sizes = elf_sizes(&synthetic_elf()).unwrap();
        assert_eq!(sizes["text_bytes"], 100);
        assert_eq!(sizes["rodata_bytes"], 20);
        assert_eq!(sizes["data_bytes"], 8);
        assert_eq!(sizes["bss_bytes"], 64);
        assert_eq!(sizes["flash_bytes"], 128);
        assert!(elf_sizes(b"\x7fELF\x02\x01").is_err());
        assert!(elf_sizes(&synthetic_elf()[..60]).is_err());
        assert!(elf_functions(&synthetic_elf()).is_err()); // no symbol table
    }

    #[test]
    fn trace_lines_and_names() {
        let line = "Trace 0: 0x7efb [00800400/000045c4/00000010/ff020200] kestrel_probe_end";
        assert_eq!(trace_pc(line), Some(0x45c4));
        assert_eq!(trace_pc("garbage"), None);
        assert_eq!(
            short_name("_ZN4libm4math4cosf4cosf17h60444aaca35a26c0E"),
            "libm::math::cosf::cosf"
        );
        assert_eq!(
            call_kind("_ZN4libm4math4cosf4cosf17h60444aaca35a26c0E"),
            Some(CallKind::Libm)
        );
        assert_eq!(call_kind("__aeabi_dmul"), Some(CallKind::SoftDouble));
        assert_eq!(call_kind("__aeabi_memcpy"), None);
    }
}
