//! Every controller crate builds for a bare-metal Cortex-M4F target with its default
//! features off: the proof that they are no_std in practice. `thumbv7em-none-eabihf`
//! ships neither `std` nor a global allocator, so a crate that reached for either
//! fails this build.

use std::process::Command;

#[test]
fn controller_crates_build_for_thumbv7em_without_std() {
    let status = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .arg("no-std")
        .status()
        .expect("the xtask binary can be started");
    assert!(status.success(), "a no_std build failed: {status}");
}
