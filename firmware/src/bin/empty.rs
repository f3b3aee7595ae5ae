//! The smallest image: runtime, panic/fault handlers and exit, no controller code.
//!
//! `cargo xtask firmware` subtracts its flash footprint from the `footprint` image's to
//! obtain what linking the controller adds (`controller_flash_bytes`).
#![no_std]
#![no_main]

use core::ptr::{addr_of, addr_of_mut, read_volatile, write_volatile};

use cortex_m_rt::entry;
use kestrel_firmware::{EXIT_OK, report};

/// Stand-ins for sensor input and actuator output, as in `footprint`.
static mut INPUT: [f32; 12] = [0.0; 12];
static mut OUTPUT: [f32; 3] = [0.0; 3];

#[entry]
fn main() -> ! {
    for _ in 0..100 {
        // SAFETY: single-threaded access to plain statics, volatile so the loop is kept.
        let input = unsafe { read_volatile(addr_of!(INPUT)) };
        // SAFETY: as above.
        unsafe { write_volatile(addr_of_mut!(OUTPUT), [input[0], input[1], input[2]]) };
    }
    report::exit(EXIT_OK)
}
