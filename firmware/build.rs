//! Puts `memory.x` on the linker search path for cortex-m-rt's `link.x`, and links with
//! `link.x` (here rather than in `.cargo/config.toml`, whose `rustflags` would also apply,
//! joined with their own, to the crates in the folders below, such as `rtic-flight/`).

use std::env;
use std::fs;
use std::path::PathBuf;

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").unwrap_or_default());
    if let Err(e) = fs::write(out.join("memory.x"), include_bytes!("memory.x")) {
        println!("cargo::error=cannot write memory.x to OUT_DIR: {e}");
        return;
    }
    println!("cargo::rustc-link-search={}", out.display());
    println!("cargo::rustc-link-arg=-Tlink.x");
    println!("cargo::rerun-if-changed=memory.x");
    println!("cargo::rerun-if-changed=build.rs");
}
