//! Puts the memory layout on the linker search path as `memory.x` (cortex-m-rt's `link.x`
//! includes it): `memory-stm32f405.x` with the `stm32f405` feature, else the QEMU layout
//! `memory-mps2-an386.x`; and links with `link.x`.

use std::env;
use std::fs;
use std::path::PathBuf;

fn main() {
    let layout: &[u8] = if env::var_os("CARGO_FEATURE_STM32F405").is_some() {
        include_bytes!("memory-stm32f405.x")
    } else {
        include_bytes!("memory-mps2-an386.x")
    };
    let out = PathBuf::from(env::var_os("OUT_DIR").unwrap_or_default());
    if let Err(e) = fs::write(out.join("memory.x"), layout) {
        println!("cargo::error=cannot write memory.x to OUT_DIR: {e}");
        return;
    }
    println!("cargo::rustc-link-search={}", out.display());
    println!("cargo::rustc-link-arg=-Tlink.x");
    println!("cargo::rerun-if-changed=memory-stm32f405.x");
    println!("cargo::rerun-if-changed=memory-mps2-an386.x");
    println!("cargo::rerun-if-changed=build.rs");
}
