//! The C ABI (`crates/ffi`): its generated header and its host C test.
//!
//! - `cargo xtask ffi-header` regenerates `crates/ffi/include/kestrel.h` with cbindgen (a
//!   library dependency of xtask, configured by `crates/ffi/cbindgen.toml`); the test
//!   `checked_in_header_is_fresh` fails when the checked-in header differs from a fresh
//!   generation.
//! - [`test_step`] (part of `cargo xtask test`) builds the host static library, compiles
//!   the C test of `crates/ffi/tests/c/` with gcc under AddressSanitizer and
//!   UndefinedBehaviorSanitizer (`-fno-sanitize-recover=all`: the first finding aborts)
//!   and runs it on the golden vectors of `firmware/golden/`; then the C firmware image of
//!   `firmware/c` in QEMU against the Rust golden image (`firmware::c_image`).

use std::env;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use super::{Result, project_root};

pub(crate) const USAGE: &str = "\
cargo xtask ffi-header [--check]

Regenerates crates/ffi/include/kestrel.h from crates/ffi with cbindgen
(crates/ffi/cbindgen.toml). With --check, only compares and fails when the checked-in
header is not what the generator produces.
";

/// The checked-in header, relative to the project root.
pub(crate) const HEADER: &str = "crates/ffi/include/kestrel.h";
const CRATE_DIR: &str = "crates/ffi";
/// The C sources of the host test, relative to the project root.
const C_TEST_DIR: &str = "crates/ffi/tests/c";
/// The C compiler of the host test (`CC` overrides it).
const DEFAULT_CC: &str = "gcc";

/// The header cbindgen generates from the crate now.
pub(crate) fn generate_header() -> Result<String> {
    let dir = project_root().join(CRATE_DIR);
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml"))
        .map_err(|e| format!("cannot read {CRATE_DIR}/cbindgen.toml: {e}"))?;
    let bindings = cbindgen::Builder::new()
        .with_crate(&dir)
        .with_config(config)
        .generate()
        .map_err(|e| format!("cbindgen failed on {CRATE_DIR}: {e}"))?;
    let mut out = Vec::new();
    bindings.write(&mut out);
    String::from_utf8(out).map_err(|e| format!("cbindgen wrote non-UTF-8: {e}"))
}

/// Whether the checked-in header is what the generator produces; the error names the
/// first differing line.
pub(crate) fn check_header() -> Result<()> {
    let fresh = generate_header()?;
    let path = project_root().join(HEADER);
    let checked_in = fs::read_to_string(&path).map_err(|e| format!("cannot read {HEADER}: {e}"))?;
    if fresh == checked_in {
        return Ok(());
    }
    let first = fresh
        .lines()
        .zip(checked_in.lines())
        .position(|(a, b)| a != b)
        .unwrap_or_else(|| fresh.lines().count().min(checked_in.lines().count()));
    let line = |text: &str| {
        text.lines()
            .nth(first)
            .unwrap_or("<end of file>")
            .to_string()
    };
    Err(format!(
        "{HEADER} is stale: line {} is `{}` in the checked-in header but `{}` when \
         generated now. Run `cargo xtask ffi-header` and commit the header.",
        first + 1,
        line(&checked_in),
        line(&fresh)
    ))
}

pub(crate) fn header_command(args: &[String]) -> Result<()> {
    match args.first().map(String::as_str) {
        None => {
            let text = generate_header()?;
            fs::write(project_root().join(HEADER), text)
                .map_err(|e| format!("cannot write {HEADER}: {e}"))?;
            println!("wrote {HEADER}");
            Ok(())
        }
        Some("--check") => {
            check_header()?;
            println!("{HEADER} is up to date");
            Ok(())
        }
        Some("--help" | "-h") => {
            print!("{USAGE}");
            Ok(())
        }
        Some(other) => Err(format!("unknown ffi-header option `{other}`\n\n{USAGE}")),
    }
}

/// The cargo target directory of the host build (`CARGO_TARGET_DIR` or `target/`).
fn target_dir() -> PathBuf {
    match env::var_os("CARGO_TARGET_DIR") {
        Some(dir) => {
            let dir = PathBuf::from(dir);
            if dir.is_absolute() {
                dir
            } else {
                project_root().join(dir)
            }
        }
        None => project_root().join("target"),
    }
}

fn c_sources(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut sources: Vec<PathBuf> = fs::read_dir(dir)
        .map_err(|e| format!("cannot read {}: {e}", dir.display()))?
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "c"))
        .collect();
    sources.sort();
    if sources.is_empty() {
        return Err(format!("no C sources in {}", dir.display()));
    }
    Ok(sources)
}

/// The host C test: static library, gcc with ASan and UBSan, run on the golden vectors.
pub(crate) fn test_step() -> Result<()> {
    check_header()?;
    let mut c = super::cargo();
    c.args(["build", "-p", "kestrel-ffi"]);
    super::run(c)?;
    let lib = target_dir().join("debug").join("libkestrel_ffi.a");
    if !lib.is_file() {
        return Err(format!("{} was not built", lib.display()));
    }
    let root = project_root();
    let out_dir = target_dir().join("ffi-c-test");
    fs::create_dir_all(&out_dir)
        .map_err(|e| format!("cannot create {}: {e}", out_dir.display()))?;
    let exe = out_dir.join("kestrel_c_test");
    let cc = env::var("CC").unwrap_or_else(|_| DEFAULT_CC.into());
    let mut c = Command::new(&cc);
    c.current_dir(&root)
        .args([
            "-std=c11",
            "-O1",
            "-g",
            "-Wall",
            "-Wextra",
            "-Wpedantic",
            "-Werror",
            "-fno-omit-frame-pointer",
            "-fsanitize=address,undefined",
            "-fno-sanitize-recover=all",
            "-I",
            "crates/ffi/include",
        ])
        .args(c_sources(&root.join(C_TEST_DIR))?)
        .args(c_sources(&root.join(C_TEST_DIR).join("guides"))?)
        .arg(&lib)
        .args(["-lpthread", "-ldl", "-lm", "-o"])
        .arg(&exe);
    super::run(c)?;
    let mut c = Command::new(&exe);
    c.current_dir(&root)
        .env("ASAN_OPTIONS", "detect_leaks=1:abort_on_error=1")
        .env("UBSAN_OPTIONS", "print_stacktrace=1:halt_on_error=1")
        .args([
            "firmware/golden/paper_asmc.bin",
            "firmware/golden/paper_smc.bin",
            "firmware/golden/flight_asmc.bin",
            "firmware/golden/flight_smc.bin",
        ]);
    super::run(c)?;
    super::firmware::c_image_test_step()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checked_in_header_is_fresh() {
        if let Err(e) = check_header() {
            panic!("{e}");
        }
    }
}
