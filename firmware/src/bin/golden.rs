//! The cascade in f32 on the Cortex-M4F over the golden vectors recorded by the host
//! simulator, written by `cargo xtask firmware --record-golden` (layout in
//! `firmware/golden-gen/src/main.rs`): `firmware/golden/paper_asmc.bin` and `paper_smc.bin`
//! for MPC–ASMC and the MPC–SMC baseline with the paper preset
//! (`CascadeSettings::paper`), `flight_asmc.bin` and `flight_smc.bin` for both with the
//! flight preset (`CascadeSettings::flight`: offset-free estimator with thrust scaling,
//! latency and motor-lag prediction, rotor allocation, the adaptation safeguards and the
//! QP work budget).
//!
//! Each window of a recorded flight (the Table II pulses: thrust at 25 s, roll torque at
//! 30 s, pitch torque at 40 s) is replayed through a fresh `PaperFlightController<f32>` with
//! the file's preset and controller: the measured state and the reference preview in, `GF`
//! out. Every output is compared with the host's f32 and f64 runs
//! of the same cascade on the same inputs; any difference beyond the tolerances below, or
//! any fault, fails the image (exit status 1).
//!
//! Tolerances, per `GF` channel, `|mcu − host| ≤ atol + rtol·|host|`:
//! - against the host **f32** run: `atol = 4e-6` (N, N m), `rtol = 5e-7`. The code and the
//!   f32 inputs are identical and both FPUs round every operation to nearest, so the only
//!   source of difference is the transcendental functions (`sinf`, `atan2f`, `asinf`, ... in
//!   the outer loop): `libm` on the target, the platform math library on the host, which may
//!   differ in the last bit. Measured differences are printed (`max |mcu − host f32|`).
//! - against the host **f64** run: `atol = 3e-5`, `rtol = 5e-6`: f32 rounding (unit
//!   roundoff 6e-8) accumulated through the QP solve, the estimator and the adaptation.
//!
//! Both are about twice the largest differences measured; the image prints the
//! differences and the largest share of each tolerance used.
//!
//! It prints the FNV-1a digest of the bit patterns of every `GF` in replay order
//! (`golden digest: …`); the C image of `firmware/c` prints the same digest of its outputs
//! through the C ABI, and `cargo xtask test` requires the two to be equal.
//!
//! Also measures the ticks of each preset: `paper_inner_tick_*`, `paper_outer_tick_*`,
//! `paper_cascade_stack_bytes`, and the same with `flight_`.
//!
//! With the host argument `trace` (`-semihosting-config ...,arg=trace`) it stops after
//! [`TRACE_TICKS`] ticks of the first window, with one outer and one inner tick bracketed
//! by the probe markers, for the library-call count of `cargo xtask firmware`.
#![no_std]
#![no_main]

use core::fmt::Write;

use cortex_m_rt::entry;
use kestrel::{
    CascadeSettings, ControllerKind, PAPER_HORIZON, PaperFlightController, Reference,
    ReferencePreview, State,
};
use kestrel_firmware::stats::TickStats;
use kestrel_firmware::workload::Meter;
use kestrel_firmware::{EXIT_CHECK_FAILED, EXIT_OK, fail, probe, report};
use nalgebra::Vector3;

/// The golden files: MPC–ASMC, then the MPC–SMC baseline, with the paper preset and then
/// the flight preset (the header says which).
static GOLDEN: [&[u8]; 4] = [
    include_bytes!("../../golden/paper_asmc.bin"),
    include_bytes!("../../golden/paper_smc.bin"),
    include_bytes!("../../golden/flight_asmc.bin"),
    include_bytes!("../../golden/flight_smc.bin"),
];

/// The tick figures of one preset.
struct PresetTicks {
    /// The figures' prefix.
    name: &'static str,
    /// The probe names of the traced outer and inner tick (trace mode).
    probes: (&'static str, &'static str),
    meter: Meter,
    inner: TickStats<MAX_TICKS>,
    outer: TickStats<{ MAX_TICKS / 20 }>,
}

impl PresetTicks {
    fn new(name: &'static str, meter: &'static str, probes: (&'static str, &'static str)) -> Self {
        Self {
            name,
            probes,
            meter: Meter::new(meter),
            inner: TickStats::new(),
            outer: TickStats::new(),
        }
    }
}

// Set from the largest differences measured over the four files (1.9e-6 against the host
// f32 run, 1.3e-5 against the f64 run): the image uses at most about half of each (it
// prints the share), so a change in rounding anywhere in the cascade shows, not only a
// change in behaviour.
const ATOL_F32: f32 = 4.0e-6;
const RTOL_F32: f32 = 5.0e-7;
const ATOL_F64: f64 = 3.0e-5;
const RTOL_F64: f64 = 5.0e-6;

/// Bytes of one tick record: 12 f32 state, 4 f32 host-f32 GF, 4 f64 host-f64 GF.
const TICK_BYTES: usize = 12 * 4 + 4 * 4 + 4 * 8;
/// Bytes of one reference sample: position and velocity, 6 f32.
const REFERENCE_BYTES: usize = 6 * 4;
/// Ticks of the first window of each preset's MPC–ASMC file replayed in trace mode, and the
/// two that are traced (the outer and inner code paths are the same on every tick; only
/// the QP iterations vary).
const TRACE_TICKS: u32 = 60;
const TRACED_OUTER_TICK: u32 = 40;
const TRACED_INNER_TICK: u32 = 50;
/// Capacity of the per-tick statistics of one preset (its two files hold 10 200 ticks).
const MAX_TICKS: usize = 16384;

/// Little-endian reader over a golden file; a read past the end yields `None`.
struct Reader {
    data: &'static [u8],
    at: usize,
}

impl Reader {
    fn bytes<const N: usize>(&mut self) -> Option<[u8; N]> {
        let b = self.data.get(self.at..self.at + N)?.try_into().ok()?;
        self.at += N;
        Some(b)
    }
    fn u32(&mut self) -> Option<u32> {
        self.bytes().map(u32::from_le_bytes)
    }
    fn f32(&mut self) -> Option<f32> {
        self.bytes().map(f32::from_le_bytes)
    }
    fn f64(&mut self) -> Option<f64> {
        self.bytes().map(f64::from_le_bytes)
    }
    fn vector(&mut self) -> Option<Vector3<f32>> {
        Some(Vector3::new(self.f32()?, self.f32()?, self.f32()?))
    }
}

fn truncated() -> ! {
    fail(format_args!("golden file truncated"))
}

/// FNV-1a (64 bit) over little-endian words.
struct Fnv1a(u64);

impl Fnv1a {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
    fn word(&mut self, w: u32) {
        for byte in w.to_le_bytes() {
            self.0 = (self.0 ^ u64::from(byte)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

/// The worst deviation seen, and where.
#[derive(Clone, Copy, Default)]
struct Deviation {
    worst: f64,
    /// The largest `|mcu − host| / (atol + rtol·|host|)`: above 1 fails the image.
    share: f64,
    file: usize,
    window: u32,
    tick: u32,
    channel: usize,
}

impl Deviation {
    fn update(
        &mut self,
        error: f64,
        tolerance: f64,
        at: (usize, u32, u32, usize),
    ) {
        let (file, window, tick, channel) = at;
        self.share = self.share.max(error / tolerance);
        if error > self.worst {
            *self = Deviation {
                worst: error,
                share: self.share,
                file,
                window,
                tick,
                channel,
            };
        }
    }
}

#[entry]
fn main() -> ! {
    let trace_mode = report::host_arg("trace");
    // In trace mode nothing is timed: no calibration and no stack painting, whose loops
    // would only lengthen QEMU's execution log.
    let mut clock = (!trace_mode).then(kestrel_firmware::start);
    let mut presets = [
        PresetTicks::new(
            "paper",
            "paper_cascade",
            ("paper_outer_tick", "paper_inner_tick"),
        ),
        PresetTicks::new(
            "flight",
            "flight_cascade",
            ("flight_outer_tick", "flight_inner_tick"),
        ),
    ];
    let (mut dev32, mut dev64) = (Deviation::default(), Deviation::default());
    let mut mismatches = 0u32;
    let mut not_bit_identical = 0u32;
    let mut ticks_total = 0u32;
    let mut windows_total = 0u32;
    let mut digest = Fnv1a::new();
    for (file, &data) in GOLDEN.iter().enumerate() {
        let mut r = Reader { data, at: 0 };
        if r.bytes::<4>() != Some(*b"KGV1") {
            fail(format_args!("golden file {file}: bad magic"))
        }
        let (Some(horizon), Some(per_outer), Some(windows), Some(inner_period), Some(kind)) =
            (r.u32(), r.u32(), r.u32(), r.f32(), r.u32())
        else {
            truncated()
        };
        let (paper, kind) = match kind {
            0 => (true, ControllerKind::Asmc),
            1 => (true, ControllerKind::Smc),
            2 => (false, ControllerKind::Asmc),
            3 => (false, ControllerKind::Smc),
            other => fail(format_args!(
                "golden file {file}: unknown controller {other}"
            )),
        };
        let (settings, preset) = if paper {
            (CascadeSettings::<f32>::paper(kind), &mut presets[0])
        } else {
            (CascadeSettings::<f32>::flight(kind), &mut presets[1])
        };
        if trace_mode && kind == ControllerKind::Smc {
            // The trace follows the MPC–ASMC file of each preset.
            continue;
        }
        if horizon as usize != PAPER_HORIZON
            || per_outer != settings.inner_ticks_per_outer
            || (inner_period - settings.inner_period()).abs() > 1e-6 * inner_period
        {
            fail(format_args!(
                "golden file {file} is for another cascade (N = {horizon}, R = {per_outer})"
            ))
        }
        windows_total += windows;
        for window in 0..windows {
            let (Some(ticks), Some(start)) = (r.u32(), r.f32()) else {
                truncated()
            };
            let outer_ticks = ticks.div_ceil(per_outer) as usize;
            let references = r.at;
            r.at += (outer_ticks + PAPER_HORIZON - 1) * REFERENCE_BYTES;
            if data.len() < r.at + ticks as usize * TICK_BYTES {
                truncated()
            }
            let Ok(mut controller) = PaperFlightController::<f32>::new(&settings) else {
                fail(format_args!(
                    "the {} cascade settings were rejected",
                    preset.name
                ))
            };
            let mut reference = Reference::<f32, PAPER_HORIZON>::hold(Vector3::zeros(), 0.0);
            let ticks = if trace_mode {
                ticks.min(TRACE_TICKS)
            } else {
                ticks
            };
            for k in 0..ticks {
                let outer_due = k % per_outer == 0;
                if outer_due {
                    let j = (k / per_outer) as usize;
                    reference.preview = ReferencePreview::from_fn(|i| {
                        let mut at = Reader {
                            data,
                            at: references + (j + i) * REFERENCE_BYTES,
                        };
                        let nan = Vector3::repeat(f32::NAN);
                        (at.vector().unwrap_or(nan), at.vector().unwrap_or(nan))
                    });
                }
                let (Some(p), Some(v), Some(eta), Some(omega)) =
                    (r.vector(), r.vector(), r.vector(), r.vector())
                else {
                    truncated()
                };
                let measured = State {
                    position: p,
                    velocity: v,
                    attitude: eta,
                    body_rate: omega,
                };
                let mut host32 = [0.0f32; 4];
                for x in &mut host32 {
                    *x = r.f32().unwrap_or_else(|| truncated());
                }
                let mut host64 = [0.0f64; 4];
                for x in &mut host64 {
                    *x = r.f64().unwrap_or_else(|| truncated());
                }

                let out = match clock.as_mut() {
                    Some(clock) => {
                        let (out, instructions) = preset
                            .meter
                            .tick(clock, None, || controller.step(&measured, &reference));
                        if out.outer_ran {
                            preset.outer.record(instructions);
                        } else {
                            preset.inner.record(instructions);
                        }
                        out
                    }
                    None => match k {
                        TRACED_OUTER_TICK => probe::traced(preset.probes.0, || {
                            controller.step(&measured, &reference)
                        }),
                        TRACED_INNER_TICK => probe::traced(preset.probes.1, || {
                            controller.step(&measured, &reference)
                        }),
                        _ => controller.step(&measured, &reference),
                    },
                };
                if out.outer_ran != outer_due {
                    fail(format_args!(
                        "window {window} tick {k}: outer loop out of phase"
                    ))
                }
                ticks_total += 1;

                let gf = out.command.to_array();
                for x in gf {
                    digest.word(x.to_bits());
                }
                let mut bad = !out.faults.is_empty();
                not_bit_identical += u32::from(gf != host32);
                for c in 0..4 {
                    let e32 = (gf[c] - host32[c]).abs();
                    let e64 = (f64::from(gf[c]) - host64[c]).abs();
                    let tol32 = ATOL_F32 + RTOL_F32 * host32[c].abs();
                    let tol64 = ATOL_F64 + RTOL_F64 * host64[c].abs();
                    dev32.update(f64::from(e32), f64::from(tol32), (file, window, k, c));
                    dev64.update(e64, tol64, (file, window, k, c));
                    let ok32 = e32 <= tol32;
                    let ok64 = e64 <= tol64;
                    bad |= !(ok32 && ok64);
                }
                if bad {
                    if mismatches < 5 {
                        cortex_m_semihosting::hprintln!(
                            "MISMATCH file {} window {} (t0 = {} s) tick {}: mcu {:?} host f32 {:?} host f64 {:?} faults {:?}",
                            file,
                            window,
                            start,
                            k,
                            gf,
                            host32,
                            host64,
                            out.faults
                        );
                    }
                    mismatches += 1;
                }
            }
            if trace_mode {
                break;
            }
        }
        if trace_mode {
            continue;
        }
        if r.at != data.len() {
            fail(format_args!(
                "golden file {file}: {} trailing bytes",
                data.len() - r.at
            ))
        }
    }

    if trace_mode {
        report::exit(if mismatches == 0 {
            EXIT_OK
        } else {
            EXIT_CHECK_FAILED
        })
    }
    for (label, d) in [("host f32", dev32), ("host f64", dev64)] {
        cortex_m_semihosting::hprintln!(
            "max |mcu - {}| = {:e} (GF channel {}, file {}, window {}, tick {}); largest share of the tolerance used {:.3}",
            label,
            d.worst,
            d.channel,
            d.file,
            d.window,
            d.tick,
            d.share
        );
    }
    cortex_m_semihosting::hprintln!("golden digest: {:016x}", digest.0);
    cortex_m_semihosting::hprintln!(
        "golden: {} ticks in {} windows of {} files, {} not bit-identical to the host f32 run, {} outside tolerance",
        ticks_total,
        windows_total,
        GOLDEN.len(),
        not_bit_identical,
        mismatches
    );
    report::figure("golden_ticks", u64::from(ticks_total));
    for p in &mut presets {
        let mut name = heapless::String::<24>::new();
        let _ = write!(name, "{}_inner_tick", p.name);
        p.inner.report(&name);
        name.clear();
        let _ = write!(name, "{}_outer_tick", p.name);
        p.outer.report(&name);
        p.meter.report();
    }
    report::exit(if mismatches == 0 && ticks_total > 0 {
        EXIT_OK
    } else {
        EXIT_CHECK_FAILED
    })
}
