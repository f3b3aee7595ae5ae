//! Checks the measurement harness itself, so that the other images' figures can be trusted:
//!
//! - the SysTick calibration (as every image does, in `kestrel_firmware::start`);
//! - instruction counts of `subs`/`bne` loops of several lengths: `2 n` instructions plus
//!   the same fixed cost for every `n`;
//! - a region longer than the 24-bit counter reports an overflow instead of a wrong count;
//! - stack painting: a call that keeps a 1 KiB array on its stack is measured at 1 KiB plus
//!   a few saved registers, four nested calls at four times that, and a window smaller than
//!   the use reports an overflow.
//!
//! Exits with status 1 on the first failed check.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use kestrel_firmware::clock::{self, InstructionClock};
use kestrel_firmware::{EXIT_OK, fail, report, stack};

/// Uses `depth` frames of a 1 KiB array each.
#[inline(never)]
fn deep(depth: u32) -> u32 {
    let mut buf = [0u32; 256];
    core::hint::black_box(&mut buf);
    if depth <= 1 {
        buf[3]
    } else {
        deep(depth - 1).wrapping_add(buf[5])
    }
}

fn loop_instructions(clock: &mut InstructionClock, n: u32) -> u32 {
    match clock.measure(|| clock::known_loop(core::hint::black_box(n))) {
        Ok(((), instructions)) => instructions,
        Err(_) => fail(format_args!("a {n}-iteration loop overflowed")),
    }
}

#[entry]
fn main() -> ! {
    let mut clock = kestrel_firmware::start();

    let fixed = loop_instructions(&mut clock, 1).saturating_sub(2);
    for n in [10u32, 1_000, 100_000, 4_000_000] {
        let measured = loop_instructions(&mut clock, n);
        if measured != 2 * n + fixed {
            fail(format_args!(
                "loop of {n}: {measured} instructions, expected {} + {fixed}",
                2 * n
            ))
        }
    }
    report::figure("selftest_loop_fixed_cost_instructions", u64::from(fixed));
    // 6 million iterations = 12 million instructions = 19.2 million counts > 2^24.
    if clock
        .measure(|| clock::known_loop(core::hint::black_box(6_000_000)))
        .is_ok()
    {
        fail(format_args!(
            "a region past the 24-bit counter was not reported"
        ))
    }

    for depth in [1usize, 4] {
        let painted = stack::Painted::below_sp(16 * 1024);
        core::hint::black_box(deep(core::hint::black_box(depth as u32)));
        let Some(used) = painted.high_water() else {
            fail(format_args!("stack window overflowed at depth {depth}"))
        };
        // Each frame is the 1 KiB array plus a few saved registers.
        if !(depth * 1024..=depth * (1024 + 64)).contains(&used) {
            fail(format_args!(
                "{depth} frames of 1 KiB measured as {used} bytes"
            ))
        }
        if depth == 1 {
            report::figure("selftest_frame_bytes", used as u64);
        }
    }
    let painted = stack::Painted::below_sp(2 * 1024);
    core::hint::black_box(deep(core::hint::black_box(4)));
    if painted.high_water().is_some() {
        fail(format_args!(
            "a 4 KiB use in a 2 KiB window was not reported"
        ))
    }
    cortex_m_semihosting::hprintln!("selftest: all harness checks passed");
    report::exit(EXIT_OK)
}
