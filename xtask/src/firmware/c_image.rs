//! The C firmware image (`firmware/c`): a C `main` for the Cortex-M4F, compiled with
//! `arm-none-eabi-gcc` and linked with newlib against the thumbv7em static library of
//! `crates/ffi`, replaying the golden vectors in QEMU.
//!
//! It passes when the image exits 0 (every output within the golden tolerances, no fault)
//! and its digest of all outputs equals the Rust `golden` image's: the C ABI gives the
//! Rust cascade's outputs bit for bit. It prints the C image's figures next to the Rust
//! image's (instructions per tick, stack, configuration, `.text`), which are reported, not
//! snapshotted: `firmware/snapshot.toml` holds the Rust images' figures only. The C
//! image's worst outer and inner tick and its tick stack are held to the Rust images'
//! budgets for the same figures ([`C_BUDGETED`]).

use std::env;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use super::{
    Figures, QEMU, TARGET, deadline, elf_path, elf_sizes, firmware_cargo, parse_figures,
    qemu_available, runner_command,
};
use crate::{Result, project_root};

const CC: &str = "arm-none-eabi-gcc";
/// Cortex-M4F with the single-precision FPU, hard-float ABI: the ABI of
/// thumbv7em-none-eabihf.
const CPU_FLAGS: &[&str] = &[
    "-mcpu=cortex-m4",
    "-mthumb",
    "-mfloat-abi=hard",
    "-mfpu=fpv4-sp-d16",
];
const SOURCES: &[&str] = &["main.c", "startup.c", "golden.S"];
/// Budgets of the Rust images (`super::BUDGETS`) the C image is held to, by the Rust
/// figure's name; the C image reports each with a `c_` prefix.
const C_BUDGETED: &[&str] = &[
    "paper_outer_tick_instructions_worst",
    "paper_inner_tick_instructions_worst",
    "paper_cascade_stack_bytes",
    "flight_outer_tick_instructions_worst",
    "flight_inner_tick_instructions_worst",
    "flight_cascade_stack_bytes",
];

fn tool_available(tool: &str) -> bool {
    Command::new(tool)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

fn target_dir() -> PathBuf {
    match env::var_os("CARGO_TARGET_DIR") {
        Some(dir) if Path::new(&dir).is_absolute() => PathBuf::from(dir),
        Some(dir) => project_root().join(dir),
        None => project_root().join("target"),
    }
}

/// The static library as a firmware build would make it: the `release` profile of the
/// firmware images (opt-level "s", fat LTO, one codegen unit, panic = abort), in its own
/// target directory so the workspace's release artifacts are not rebuilt.
fn build_static_library() -> Result<PathBuf> {
    let dir = target_dir().join("ffi-thumbv7em");
    let mut c = crate::cargo();
    c.args([
        "build",
        "-p",
        "kestrel-ffi",
        "--release",
        "--target",
        TARGET,
    ])
    .env("CARGO_TARGET_DIR", &dir)
    .env("CARGO_PROFILE_RELEASE_OPT_LEVEL", "s")
    .env("CARGO_PROFILE_RELEASE_LTO", "fat")
    .env("CARGO_PROFILE_RELEASE_CODEGEN_UNITS", "1")
    .env("CARGO_PROFILE_RELEASE_PANIC", "abort")
    .env("CARGO_PROFILE_RELEASE_DEBUG", "1");
    crate::run(c)?;
    Ok(dir.join(TARGET).join("release").join("libkestrel_ffi.a"))
}

fn build_image(lib: &Path) -> Result<PathBuf> {
    let out = target_dir().join("ffi-c-image");
    fs::create_dir_all(&out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let elf = out.join("kestrel_c.elf");
    let root = project_root();
    let mut c = Command::new(CC);
    c.current_dir(root.join("firmware/c"))
        .args(CPU_FLAGS)
        .args([
            "-std=c11",
            "-Os",
            "-g",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-ffunction-sections",
            "-fdata-sections",
            "-I",
            "../../crates/ffi/include",
            "-I",
            "../golden",
            "-nostartfiles",
            "-T",
            "link.ld",
            "-Wl,--gc-sections",
            // newlib's qsort object carries no .note.GNU-stack; nothing here executes the
            // stack.
            "-Wl,--no-warn-execstack",
        ])
        .arg(format!("-Wl,-Map={}", out.join("kestrel_c.map").display()))
        .args(SOURCES)
        // The Rust library first: its compiler_builtins defines memcpy, memset, memmove
        // and memcmp as weak symbols, so the link has one definition of each whatever
        // newlib brings (docs/c-api.md, "Linking with newlib").
        .arg(lib)
        .args(["-lm", "-lc", "-lgcc", "-o"])
        .arg(&elf);
    crate::run(c)?;
    Ok(elf)
}

/// Runs an ELF in QEMU with the runner of `firmware/.cargo/config.toml`; its stdout.
fn run_in_qemu(elf: &Path, what: &str) -> Result<(String, bool)> {
    let words = runner_command()?;
    let (program, args) = words
        .split_first()
        .ok_or("empty runner command in firmware/.cargo/config.toml")?;
    let mut c = Command::new(program);
    c.args(args).arg(elf);
    eprintln!("$ {c:?}");
    let out = deadline::output_within(&mut c, deadline::limit()?, what)?;
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    for line in stdout.lines() {
        println!("  [{what}] {line}");
    }
    for line in String::from_utf8_lossy(&out.stderr).lines() {
        eprintln!("  [{what}] {line}");
    }
    Ok((stdout, out.status.success()))
}

fn digest(stdout: &str, what: &str) -> Result<String> {
    stdout
        .lines()
        .find_map(|l| l.strip_prefix("golden digest: "))
        .map(|d| d.trim().to_string())
        .ok_or_else(|| format!("{what} printed no `golden digest:` line"))
}

fn get(figures: &Figures, name: &str) -> Result<u64> {
    figures
        .get(name)
        .copied()
        .ok_or_else(|| format!("figure `{name}` was not reported"))
}

/// Builds and runs the C image and the Rust `golden` image; see the module docs.
pub(crate) fn test_step() -> Result<()> {
    let require = env::var("KESTREL_REQUIRE_QEMU").is_ok_and(|v| v == "1");
    let missing: Vec<&str> = [CC, QEMU]
        .into_iter()
        .filter(|tool| {
            if *tool == QEMU {
                !qemu_available()
            } else {
                !tool_available(tool)
            }
        })
        .collect();
    if !missing.is_empty() {
        let message = format!(
            "C firmware image: {} not found; the image is not built or run",
            missing.join(" and ")
        );
        if require {
            return Err(format!("{message} (KESTREL_REQUIRE_QEMU=1)"));
        }
        eprintln!("{message}: SKIPPED");
        return Ok(());
    }
    let lib = build_static_library()?;
    let elf = build_image(&lib)?;
    super::no_panic::check(&[("c-image".to_string(), elf.clone())])?;
    let mut c = firmware_cargo();
    c.args(["build", "--release", "--bin", "golden"]);
    crate::run(c)?;
    let rust_elf = elf_path("golden", "release");

    let (c_out, c_ok) = run_in_qemu(&elf, "C image")?;
    let (rust_out, rust_ok) = run_in_qemu(&rust_elf, "Rust golden image")?;
    if !c_ok {
        return Err("the C firmware image failed (see its output above)".into());
    }
    if !rust_ok {
        return Err("the Rust golden image failed (see its output above)".into());
    }
    let (c_digest, rust_digest) = (digest(&c_out, "C image")?, digest(&rust_out, "Rust image")?);
    if c_digest != rust_digest {
        return Err(format!(
            "the C image's outputs differ from the Rust image's: digest {c_digest} vs {rust_digest}"
        ));
    }
    let cf = parse_figures(&c_out)?;
    let rf = parse_figures(&rust_out)?;
    if get(&cf, "c_golden_ticks")? != get(&rf, "golden_ticks")? {
        return Err("the C and Rust images replayed different tick counts".into());
    }
    // The C image meets the Rust image's budgets (the same figure, `c_` prefixed).
    let mut over = Vec::new();
    for rust_figure in C_BUDGETED {
        let limit = super::BUDGETS
            .iter()
            .find(|b| b.figure == *rust_figure)
            .ok_or_else(|| format!("no budget named {rust_figure}"))?
            .limit;
        let value = get(&cf, &format!("c_{rust_figure}"))?;
        let verdict = if value <= limit { "ok" } else { "OVER" };
        println!("  {verdict:<5} c_{rust_figure:<46} {value:>8} <= {limit:>8}");
        if value > limit {
            over.push(format!("c_{rust_figure} = {value} > {limit}"));
        }
    }
    if !over.is_empty() {
        return Err(format!("the C image is over budget: {}", over.join(", ")));
    }
    let c_text = *elf_sizes(&fs::read(&elf).map_err(|e| format!("cannot read the C ELF: {e}"))?)?
        .get("text_bytes")
        .ok_or("no .text in the C image")?;
    let rust_text =
        *elf_sizes(&fs::read(&rust_elf).map_err(|e| format!("cannot read the Rust ELF: {e}"))?)?
            .get("text_bytes")
            .ok_or("no .text in the Rust image")?;
    println!(
        "\nC image vs Rust golden image: outputs bit-identical (digest {c_digest}, {} ticks)",
        get(&cf, "c_golden_ticks")?
    );
    println!(
        "{:<40} {:>10} {:>10} {:>9}",
        "figure", "C (ABI)", "Rust", "C - Rust"
    );
    let mut rows: Vec<(String, u64, u64)> = Vec::new();
    for preset in ["paper", "flight"] {
        for (what, figure) in [
            (
                "inner tick, instructions (median)",
                "inner_tick_instructions_median",
            ),
            (
                "inner tick, instructions (worst)",
                "inner_tick_instructions_worst",
            ),
            (
                "outer tick, instructions (median)",
                "outer_tick_instructions_median",
            ),
            (
                "outer tick, instructions (worst)",
                "outer_tick_instructions_worst",
            ),
            ("tick stack, bytes (peak)", "cascade_stack_bytes"),
        ] {
            rows.push((
                format!("{preset}: {what}"),
                get(&cf, &format!("c_{preset}_{figure}"))?,
                get(&rf, &format!("{preset}_{figure}"))?,
            ));
        }
    }
    rows.push(("image .text, bytes".into(), c_text, rust_text));
    rows.push((
        "controller object, bytes".into(),
        get(&cf, "c_controller_storage_bytes")?,
        0,
    ));
    rows.push((
        "configuration, instructions".into(),
        get(&cf, "c_construction_instructions")?,
        0,
    ));
    for (name, c_value, rust_value) in rows {
        if rust_value == 0 {
            println!("{name:<40} {c_value:>10} {:>10} {:>9}", "-", "-");
        } else {
            let delta = i128::from(c_value) - i128::from(rust_value);
            println!("{name:<40} {c_value:>10} {rust_value:>10} {delta:>+9}");
        }
    }
    Ok(())
}
