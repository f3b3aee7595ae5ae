//! The harness alone: calibration, stack painting and reporting, no controller code.
//!
//! `cargo xtask firmware` subtracts this image's flash footprint from the budget image's
//! to obtain the controller's.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use kestrel_firmware::{EXIT_OK, STACK_WINDOW, report, stack, stats::TickStats};

#[entry]
fn main() -> ! {
    let mut clock = kestrel_firmware::start();
    let mut stats = TickStats::<8>::new();
    let painted = stack::Painted::below_sp(STACK_WINDOW);
    for _ in 0..8 {
        match clock.measure(|| core::hint::black_box(0u32)) {
            Ok((_, n)) => stats.record(n),
            Err(_) => kestrel_firmware::fail(format_args!("empty region overflowed")),
        }
    }
    let Some(stack_bytes) = painted.high_water() else {
        kestrel_firmware::fail(format_args!("stack window overflowed"))
    };
    stats.report("baseline_empty");
    report::figure("baseline_stack_bytes", stack_bytes as u64);
    report::exit(EXIT_OK)
}
