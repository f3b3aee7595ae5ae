//! The cascade on the host with the firmware's math library.
//!
//! Host builds take nalgebra's float functions (`sin`, `cos`, `atan2`, `asin`, `sqrt`, ...)
//! from the platform's math library; the firmware, built without `std`, takes them from the
//! `libm` crate. Built with the `libm-math` feature (nalgebra's `libm-force`), this test
//! runs the cascade on the host with `libm`, as the firmware does:
//!
//! `cargo test -p kestrel --features libm-math --test libm_math`
//!
//! It replays the windows of the golden files (`firmware/golden/paper_{asmc,smc}.bin`,
//! recorded by `firmware/golden-gen` on the host with the platform's math) through a fresh
//! `PaperFlightController` in f32 and in f64, as the firmware's `golden` image does, and
//! compares each `GF` with the recorded host run of the same precision.
//!
//! - With `libm-math`: the difference is what the math library alone makes. Measured on the
//!   committed files: f32 at most 7.15e-7 (N, N m; 803 of 10 200 ticks not bit-identical),
//!   f64 at most 1.33e-15 (7 891 ticks not bit-identical). The bounds below are those
//!   figures times two. The digest of the
//!   f32 outputs (FNV-1a of the bit patterns in replay order, as the firmware computes it)
//!   is printed: it equals the `golden digest` the firmware image prints, i.e. the f32
//!   cascade with `libm` on x86-64 gives the Cortex-M4F's outputs bit for bit.
//! - Without it (the workspace test run): the platform math reproduces the recording, so
//!   every output must be bit-identical, which also checks that the golden files are
//!   current.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use kestrel::{
    CascadeSettings, ControllerKind, PAPER_HORIZON, PaperFlightController, Reference,
    ReferencePreview, State,
};
use nalgebra::{RealField, Vector3};

/// Bound on `max |libm f32 − recorded f32|` per `GF` entry (N, N m): 2 × the measured
/// 7.15e-7.
#[cfg(feature = "libm-math")]
const F32_BOUND: f64 = 1.43e-6;
/// Bound on `max |libm f64 − recorded f64|`: 2 × the measured 1.33e-15.
#[cfg(feature = "libm-math")]
const F64_BOUND: f64 = 2.7e-15;
/// Bound on the ticks whose f32 `GF` is not bit-identical to the recording (measured: 803
/// of 10 200): the libm path must stay a last-bit effect on a minority of ticks, not
/// become a different trajectory.
#[cfg(feature = "libm-math")]
const F32_NOT_IDENTICAL_BOUND: usize = 1_600;

const FILES: [&str; 2] = [
    concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/firmware/golden/paper_asmc.bin"
    ),
    concat!(env!("CARGO_MANIFEST_DIR"), "/firmware/golden/paper_smc.bin"),
];

/// One tick of a golden window.
struct Tick {
    state: [f32; 12],
    host32: [f32; 4],
    host64: [f64; 4],
}

struct Window {
    references: Vec<[f32; 6]>,
    ticks: Vec<Tick>,
}

struct Golden {
    kind: ControllerKind,
    per_outer: usize,
    windows: Vec<Window>,
}

struct Reader<'a> {
    data: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take<const K: usize>(&mut self) -> [u8; K] {
        let bytes = self
            .data
            .get(self.at..self.at + K)
            .and_then(|b| <[u8; K]>::try_from(b).ok());
        self.at += K;
        bytes.unwrap_or_else(|| panic!("golden file truncated at byte {}", self.at - K))
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.take())
    }
    fn f64(&mut self) -> f64 {
        f64::from_le_bytes(self.take())
    }
}

/// Reads a golden file (layout in `firmware/golden-gen/src/main.rs`).
fn read(path: &str) -> Golden {
    let data = std::fs::read(path).unwrap_or_else(|e| panic!("cannot read {path}: {e}"));
    let mut r = Reader { data: &data, at: 0 };
    assert_eq!(&r.take::<4>(), b"KGV1", "{path}: bad magic");
    let horizon = r.u32() as usize;
    assert_eq!(horizon, PAPER_HORIZON, "{path}: another horizon");
    let per_outer = r.u32() as usize;
    let count = r.u32();
    let _inner_period = r.f32();
    let kind = match r.u32() {
        0 => ControllerKind::Asmc,
        1 => ControllerKind::Smc,
        other => panic!("{path}: unknown controller {other}"),
    };
    let windows = (0..count)
        .map(|_| {
            let ticks = r.u32() as usize;
            let _start = r.f32();
            let references = (0..ticks.div_ceil(per_outer) + PAPER_HORIZON - 1)
                .map(|_| std::array::from_fn(|_| r.f32()))
                .collect();
            let ticks = (0..ticks)
                .map(|_| Tick {
                    state: std::array::from_fn(|_| r.f32()),
                    host32: std::array::from_fn(|_| r.f32()),
                    host64: std::array::from_fn(|_| r.f64()),
                })
                .collect();
            Window { references, ticks }
        })
        .collect();
    assert_eq!(r.at, data.len(), "{path}: trailing bytes");
    Golden {
        kind,
        per_outer,
        windows,
    }
}

/// Replays a window through a fresh cascade in `T`, as the firmware's `golden` image does.
fn replay<T: RealField + Copy>(w: &Window, per_outer: usize, kind: ControllerKind) -> Vec<[T; 4]> {
    let settings = CascadeSettings::<T>::paper(kind);
    let mut controller =
        Box::new(PaperFlightController::<T>::new(&settings).expect("the paper settings"));
    let c = |x: f32| -> T { nalgebra::convert(f64::from(x)) };
    let v3 = |a: &[f32]| Vector3::new(c(a[0]), c(a[1]), c(a[2]));
    let mut reference = Reference::<T, PAPER_HORIZON>::hold(Vector3::zeros(), T::zero());
    let mut out = Vec::with_capacity(w.ticks.len());
    for (k, tick) in w.ticks.iter().enumerate() {
        if k % per_outer == 0 {
            let j = k / per_outer;
            reference.preview = ReferencePreview::from_fn(|i| {
                let r = &w.references[j + i];
                (v3(&r[0..3]), v3(&r[3..6]))
            });
        }
        let s = &tick.state;
        let measured = State {
            position: v3(&s[0..3]),
            velocity: v3(&s[3..6]),
            attitude: v3(&s[6..9]),
            body_rate: v3(&s[9..12]),
        };
        let step = controller.step(&measured, &reference);
        assert!(step.faults.is_empty(), "tick {k}: {:?}", step.faults);
        out.push(step.command.to_array());
    }
    out
}

/// What the replays of every golden window gave against the recording.
#[derive(Debug, Default)]
struct Comparison {
    ticks: usize,
    f32_worst: f64,
    f64_worst: f64,
    f32_not_identical: usize,
    f64_not_identical: usize,
    /// FNV-1a of the bit patterns of every f32 `GF`, in replay order (the firmware's).
    f32_digest: u64,
    /// The largest share of the `golden` image's tolerances the f32 outputs use: against
    /// the recorded f32 (`4e-6 + 5e-7·|host|`) and against the recorded f64
    /// (`3e-5 + 5e-6·|host|`). Printed only: the tolerances are the image's.
    share_of_image_f32_tolerance: f64,
    share_of_image_f64_tolerance: f64,
    /// `max |f32 − recorded f64|`.
    f32_vs_f64_worst: f64,
}

fn compare_all() -> Comparison {
    let mut result = Comparison {
        f32_digest: 0xcbf2_9ce4_8422_2325,
        ..Comparison::default()
    };
    for path in FILES {
        let golden = read(path);
        for w in &golden.windows {
            let out32 = replay::<f32>(w, golden.per_outer, golden.kind);
            let out64 = replay::<f64>(w, golden.per_outer, golden.kind);
            for ((tick, g32), g64) in w.ticks.iter().zip(&out32).zip(&out64) {
                result.ticks += 1;
                result.f32_not_identical += usize::from(*g32 != tick.host32);
                result.f64_not_identical += usize::from(*g64 != tick.host64);
                for c in 0..4 {
                    let e32 = (f64::from(g32[c]) - f64::from(tick.host32[c])).abs();
                    let e64 = (g64[c] - tick.host64[c]).abs();
                    result.f32_worst = result.f32_worst.max(e32);
                    result.f64_worst = result.f64_worst.max(e64);
                    let e32_64 = (f64::from(g32[c]) - tick.host64[c]).abs();
                    result.f32_vs_f64_worst = result.f32_vs_f64_worst.max(e32_64);
                    let tol32 = 4e-6 + 5e-7 * f64::from(tick.host32[c].abs());
                    let tol64 = 3e-5 + 5e-6 * tick.host64[c].abs();
                    result.share_of_image_f32_tolerance =
                        result.share_of_image_f32_tolerance.max(e32 / tol32);
                    result.share_of_image_f64_tolerance =
                        result.share_of_image_f64_tolerance.max(e32_64 / tol64);
                    for byte in g32[c].to_bits().to_le_bytes() {
                        result.f32_digest = (result.f32_digest ^ u64::from(byte))
                            .wrapping_mul(0x0000_0100_0000_01b3);
                    }
                }
            }
        }
    }
    println!(
        "{} ticks: max |f32 - recorded f32| = {:.3e} ({} ticks not bit-identical), \
         max |f64 - recorded f64| = {:.3e} ({} ticks not bit-identical), f32 digest {:016x}",
        result.ticks,
        result.f32_worst,
        result.f32_not_identical,
        result.f64_worst,
        result.f64_not_identical,
        result.f32_digest
    );
    println!(
        "f32 outputs against the golden image's tolerances: max |f32 - recorded f32| uses \
         {:.4} of 4e-6 + 5e-7|host|; max |f32 - recorded f64| = {:.3e} uses {:.4} of \
         3e-5 + 5e-6|host|",
        result.share_of_image_f32_tolerance,
        result.f32_vs_f64_worst,
        result.share_of_image_f64_tolerance
    );
    result
}

#[cfg(feature = "libm-math")]
#[test]
fn libm_path_stays_within_the_measured_difference_of_the_platform_math() {
    let r = compare_all();
    assert_eq!(r.ticks, 10_200, "the paper golden files changed size");
    assert!(
        r.f32_worst <= F32_BOUND,
        "f32 with libm: {:.3e} > {F32_BOUND:.1e}",
        r.f32_worst
    );
    assert!(
        r.f64_worst <= F64_BOUND,
        "f64 with libm: {:.3e} > {F64_BOUND:.1e}",
        r.f64_worst
    );
    assert!(
        r.f32_not_identical <= F32_NOT_IDENTICAL_BOUND,
        "f32 with libm: {} ticks not bit-identical > {F32_NOT_IDENTICAL_BOUND}",
        r.f32_not_identical
    );
    // The math library is the only difference: it must show (else this build did not
    // switch to libm and the bounds above prove nothing).
    assert!(
        r.f32_not_identical > 0,
        "no f32 output differs from the platform-math recording: is libm in use?"
    );
}

#[cfg(not(feature = "libm-math"))]
#[test]
fn platform_math_reproduces_the_golden_recording_bit_for_bit() {
    let r = compare_all();
    assert_eq!(r.ticks, 10_200, "the paper golden files changed size");
    assert_eq!(
        (r.f32_not_identical, r.f64_not_identical),
        (0, 0),
        "the host cascade no longer gives the recorded outputs (max |Δ| f32 {:.3e}, f64 \
         {:.3e}): re-record with `cargo xtask firmware --record-golden`",
        r.f32_worst,
        r.f64_worst
    );
}
