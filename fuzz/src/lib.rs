//! Input decoding and the checked properties shared by the fuzz targets.
//!
//! Every target turns libFuzzer's bytes into structured data with [`Bytes`] (missing bytes
//! read as zero, so every input decodes), runs the code under test, and asserts its
//! contract. A failed assertion prints the decoded data in full precision (`{:?}` of an
//! `f64` round-trips), which is what a regression test in the root `tests/` replays.

use kestrel::kestrel_asmc::Adaptation;
use kestrel::{
    CascadeSettings, ControllerKind, PaperFlightController, Reference, ReferencePreview, State,
};
use kestrel_qp::{Activity, Bounds, Solution, Status, WorkingSet};
use nalgebra::{RealField, SMatrix, SVector, Vector3};

/// A cursor over the fuzzer's bytes.
#[derive(Debug)]
pub struct Bytes<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Bytes<'a> {
    /// Reads from `data`.
    pub fn new(data: &'a [u8]) -> Self {
        Self { data, pos: 0 }
    }

    /// The next byte, 0 past the end.
    pub fn u8(&mut self) -> u8 {
        let b = self.data.get(self.pos).copied().unwrap_or(0);
        self.pos += 1;
        b
    }

    /// The next two bytes as a little-endian `u16`.
    pub fn u16(&mut self) -> u16 {
        u16::from_le_bytes([self.u8(), self.u8()])
    }

    /// The next eight bytes as the bits of an `f64` (any value, NaN and infinities included).
    pub fn raw_f64(&mut self) -> f64 {
        let mut b = [0u8; 8];
        for x in &mut b {
            *x = self.u8();
        }
        f64::from_bits(u64::from_le_bytes(b))
    }

    /// The next four bytes as the bits of an `f32`.
    pub fn raw_f32(&mut self) -> f32 {
        let mut b = [0u8; 4];
        for x in &mut b {
            *x = self.u8();
        }
        f32::from_bits(u32::from_le_bytes(b))
    }

    /// A value in `[-1, 1]` on a grid of 2¹⁶ points.
    pub fn unit(&mut self) -> f64 {
        f64::from(self.u16()) / 32767.5 - 1.0
    }

    /// A value in `[lo, hi]`.
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * 0.5 * (self.unit() + 1.0)
    }

    /// An ordinary value in `[-scale, scale]`, or (one time in eight) a special one.
    pub fn value(&mut self, scale: f64) -> f64 {
        let tag = self.u8();
        if tag & 7 != 0 {
            return scale * self.unit();
        }
        match (tag >> 3) % 10 {
            0 => f64::NAN,
            1 => f64::INFINITY,
            2 => f64::NEG_INFINITY,
            3 => 1e30,
            4 => -1e30,
            5 => f64::MAX,
            6 => -0.0,
            7 => 1e-300,
            8 => 1e6 * self.unit(),
            _ => self.raw_f64(),
        }
    }
}

// ---------------------------------------------------------------------------------------
// QP solvers.

/// One fuzzed QP: `min ½ xᵀHx + fᵀx` s.t. `l ≤ x ≤ u`, `l_A ≤ Ax ≤ u_A`, with a warm start.
#[derive(Debug, Clone)]
pub struct QpCase<const N: usize, const M: usize> {
    /// Hessian (symmetric positive definite unless `raw_hessian`).
    pub h: SMatrix<f64, N, N>,
    /// Constraint rows.
    pub a: SMatrix<f64, M, N>,
    /// Linear cost.
    pub f: SVector<f64, N>,
    /// Bounds.
    pub bounds: Bounds<f64, N, M>,
    /// Warm-start working set (used when `Some`).
    pub warm: Option<WorkingSet<N, M>>,
    /// A second linear cost solved right after the first (the warm path of a controller).
    pub f2: SVector<f64, N>,
}

fn activity(bits: u8) -> Activity {
    match bits & 3 {
        1 => Activity::Lower,
        2 => Activity::Upper,
        _ => Activity::Inactive,
    }
}

impl<const N: usize, const M: usize> QpCase<N, M> {
    /// Decodes a problem. The first byte chooses what may be irregular: a raw (possibly
    /// indefinite or non-finite) Hessian, raw bit patterns in `f` and the bounds, dependent
    /// rows, crossed bounds, a warm start.
    pub fn decode(bytes: &mut Bytes<'_>) -> Self {
        let mode = bytes.u8();
        let raw_hessian = mode & 1 != 0 && mode & 0x80 != 0;
        let raw_data = mode & 2 != 0 && mode & 0x40 != 0;
        let dependent_rows = mode & 4 != 0;
        let allow_crossed = mode & 8 != 0;
        let warm = mode & 16 != 0;

        let h = if raw_hessian {
            let mut h = SMatrix::<f64, N, N>::zeros();
            for c in 0..N {
                for r in c..N {
                    let v = bytes.value(10.0);
                    h[(r, c)] = v;
                    h[(c, r)] = v;
                }
            }
            h
        } else {
            // H = L Lᵀ + δ I: positive definite, condition number up to about 10⁵.
            let mut l = SMatrix::<f64, N, N>::zeros();
            for c in 0..N {
                for r in c..N {
                    l[(r, c)] = bytes.unit();
                }
            }
            let delta = 10f64.powf(bytes.range(-3.0, 1.0));
            l * l.transpose() + SMatrix::<f64, N, N>::identity() * delta
        };
        let mut a = SMatrix::<f64, M, N>::zeros();
        for j in 0..M {
            for i in 0..N {
                a[(j, i)] = bytes.unit();
            }
        }
        if dependent_rows && M >= 2 {
            // Row 1 a multiple of row 0, and the last row a copy of a variable's normal.
            let k = bytes.range(-2.0, 2.0);
            for i in 0..N {
                a[(1, i)] = k * a[(0, i)];
            }
            let axis = usize::from(bytes.u8()) % N;
            for i in 0..N {
                a[(M - 1, i)] = if i == axis { 1.0 } else { 0.0 };
            }
        }
        let mut f = SVector::<f64, N>::zeros();
        for i in 0..N {
            f[i] = if raw_data {
                bytes.value(100.0)
            } else {
                100.0 * bytes.unit()
            };
        }
        let side = |bytes: &mut Bytes<'_>| -> (f64, f64) {
            if raw_data {
                return (bytes.value(10.0), bytes.value(10.0));
            }
            let kind = bytes.u8();
            let center = 10.0 * bytes.unit();
            let half = bytes.range(0.0, 10.0);
            match kind % 8 {
                0 => (-1e20, 1e20),
                1 => (center, center),
                2 => (center - half, 1e20),
                3 => (-1e20, center + half),
                4 if allow_crossed => (center + half + 1e-3, center - half),
                _ => (center - half, center + half),
            }
        };
        let mut bounds = Bounds::new(
            SVector::zeros(),
            SVector::zeros(),
            SVector::zeros(),
            SVector::zeros(),
        );
        for i in 0..N {
            (bounds.lower[i], bounds.upper[i]) = side(bytes);
        }
        for j in 0..M {
            (bounds.row_lower[j], bounds.row_upper[j]) = side(bytes);
        }
        let warm = warm.then(|| {
            let mut w = WorkingSet::empty();
            for x in &mut w.bounds {
                *x = activity(bytes.u8());
            }
            for x in &mut w.rows {
                *x = activity(bytes.u8());
            }
            w
        });
        let mut f2 = f;
        for i in 0..N {
            f2[i] += 10.0 * bytes.unit();
        }
        Self {
            h,
            a,
            f,
            bounds,
            warm,
            f2,
        }
    }

    /// Whether `f` and every bound are finite (a solve must then not return `Err`).
    pub fn data_finite(&self, f: &SVector<f64, N>) -> bool {
        f.iter().all(|v| v.is_finite()) && self.bounds.validate().is_ok()
    }

    /// Largest bound magnitude, placeholders included.
    pub fn max_bound(&self) -> f64 {
        let b = &self.bounds;
        b.lower
            .iter()
            .chain(b.upper.iter())
            .chain(b.row_lower.iter())
            .chain(b.row_upper.iter())
            .fold(0.0, |m: f64, v| m.max(v.abs()))
    }

    /// Largest finite bound magnitude that is not a "no bound" placeholder (≥ 1e19).
    pub fn bound_scale(&self) -> f64 {
        let b = &self.bounds;
        b.lower
            .iter()
            .chain(b.upper.iter())
            .chain(b.row_lower.iter())
            .chain(b.row_upper.iter())
            .filter(|v| v.abs() < 1e19)
            .fold(0.0, |m: f64, v| m.max(v.abs()))
    }
}

/// Which solver a check is about (for messages and tolerances).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// The dual active set.
    ActiveSet,
    /// ADMM.
    Admm,
}

/// Checks one answer: finite point unless the solve failed numerically; the iteration cap;
/// ADMM's point within the simple bounds; `Optimal` ⇒ small KKT residuals relative to the
/// data's scale.
pub fn check_solution<const N: usize, const M: usize>(
    case: &QpCase<N, M>,
    f: &SVector<f64, N>,
    sol: &Solution<f64, N, M>,
    method: Method,
    max_iterations: usize,
    tolerance: f64,
) {
    let cert = &sol.certificate;
    assert!(
        cert.iterations <= max_iterations,
        "{method:?}: {} iterations > cap {max_iterations}\n{case:#?}",
        cert.iterations
    );
    // The point of an infeasible or failed solve is informational (an infeasible solve on
    // data near f64::MAX may overflow); the others must be finite.
    if matches!(cert.status, Status::Optimal | Status::MaxIterations) {
        assert!(
            sol.x.iter().all(|v| v.is_finite()),
            "{method:?}: non-finite x with status {:?}: {}\n{case:#?}",
            cert.status,
            sol.x
        );
    }
    if method == Method::Admm && case.bounds.is_consistent() {
        for i in 0..N {
            assert!(
                sol.x[i] >= case.bounds.lower[i] && sol.x[i] <= case.bounds.upper[i],
                "ADMM x[{i}] = {} outside [{}, {}]\n{case:#?}",
                sol.x[i],
                case.bounds.lower[i],
                case.bounds.upper[i]
            );
        }
    }
    if cert.status != Status::Optimal {
        return;
    }
    // The KKT oracle is applied where double precision can certify an optimum: moderate
    // data. Beyond that (|f| up to 1e30 and more) only the properties above are checked;
    // the root test `qp_active_set_huge_cost_entry_on_degenerate_problem` keeps one such
    // false certificate on record.
    // Bounds beyond 1e30 are excluded too: near f64::MAX the row scaling of the active
    // set overflows (`qp_active_set_row_bound_near_f64_max_is_not_ignored`).
    let moderate = f.amax() <= 1e6
        && case.bound_scale() <= 1e6
        && case.h.amax() <= 1e3
        && case.max_bound() <= 1e30;
    if !moderate {
        return;
    }
    let h_norm = case.h.amax();
    let a_norm = case.a.amax().max(1.0);
    let x_norm = sol.x.amax();
    let y_norm = sol.row_duals.amax().max(sol.bound_duals.amax());
    let data = 1.0 + case.bound_scale() + x_norm;
    let r = &cert.residuals;
    let primal_limit = tolerance * a_norm * data * N as f64;
    let stationarity_limit =
        tolerance * (1.0 + h_norm * x_norm + f.amax() + a_norm * y_norm) * (N + M) as f64;
    let complementarity_limit = tolerance * (1.0 + y_norm) * data * (N + M) as f64;
    // Complementarity recomputed here, not taken from the certificate: the certificate
    // multiplies a dual by its distance to the bound, so rounding noise (1e-15) in an
    // inactive constraint's ADMM dual times a 1e20 "no bound" side reads as 1e5. A dual
    // on such a side must itself be negligible instead.
    let complementarity = complementarity(case, sol, y_norm, tolerance);
    assert!(
        r.primal <= primal_limit
            && r.stationarity <= stationarity_limit
            && complementarity <= complementarity_limit,
        "{method:?} claims Optimal with residuals {r:?}, complementarity (recomputed) \
         {complementarity:e} (limits: primal {primal_limit:e}, stationarity \
         {stationarity_limit:e}, complementarity {complementarity_limit:e})\n\
         x = {:?}\nf = {f:?}\n{case:#?}",
        sol.x.as_slice()
    );
}

/// Largest `|dual| · distance to its bound` over the constraints with a finite side below
/// 1e19; a dual on a side at or beyond 1e19 (a "no bound" placeholder) counts with its
/// size relative to the largest dual.
fn complementarity<const N: usize, const M: usize>(
    case: &QpCase<N, M>,
    sol: &Solution<f64, N, M>,
    y_norm: f64,
    tolerance: f64,
) -> f64 {
    let ax = case.a * sol.x;
    let b = &case.bounds;
    let mut worst: f64 = 0.0;
    let mut visit = |value: f64, lower: f64, upper: f64, dual: f64| {
        let side = if dual > 0.0 {
            upper
        } else if dual < 0.0 {
            lower
        } else {
            return;
        };
        if side.abs() >= 1e19 {
            if dual.abs() > tolerance * (1.0 + y_norm) {
                worst = f64::INFINITY;
            }
        } else {
            worst = worst.max(dual.abs() * (value - side).abs());
        }
    };
    for i in 0..N {
        visit(sol.x[i], b.lower[i], b.upper[i], sol.bound_duals[i]);
    }
    for j in 0..M {
        visit(ax[j], b.row_lower[j], b.row_upper[j], sol.row_duals[j]);
    }
    worst
}

// ---------------------------------------------------------------------------------------
// The cascade.

/// Preview length of the paper's cascade.
pub const HORIZON: usize = kestrel::PAPER_HORIZON;

/// Which controller a cascade case flies.
#[derive(Debug, Clone, Copy)]
pub struct CascadeSetup {
    /// MPC–ASMC or MPC–SMC.
    pub kind: ControllerKind,
    /// The paper's adaptation, or the flight safeguards (leakage, projection bound).
    pub flight_safeguards: bool,
    /// A symmetric torque limit of 2 N m on every axis.
    pub torque_limit: bool,
}

impl CascadeSetup {
    /// Decodes the setup from one byte.
    pub fn decode(bytes: &mut Bytes<'_>) -> Self {
        let b = bytes.u8();
        Self {
            kind: if b & 1 == 0 {
                ControllerKind::Asmc
            } else {
                ControllerKind::Smc
            },
            flight_safeguards: b & 2 != 0,
            torque_limit: b & 4 != 0,
        }
    }

    /// The cascade settings of this setup, in `T`.
    pub fn settings<T: RealField + Copy>(&self) -> CascadeSettings<T> {
        let mut s = CascadeSettings::paper(self.kind);
        if self.flight_safeguards && self.kind == ControllerKind::Asmc {
            s.attitude.adaptation = Adaptation::flight();
        }
        if self.torque_limit {
            s.attitude.torque_limit = Some(Vector3::repeat(nalgebra::convert(2.0)));
        }
        s
    }
}

/// The inputs of one tick (see [`decode_ticks`] for how they change from tick to tick).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick<T> {
    /// The measured state.
    pub state: State<T>,
    /// The reference.
    pub reference: Reference<T, HORIZON>,
}

/// A scalar the cascade runs in, with its raw-bits reader.
pub trait Scalar: RealField + Copy {
    /// A value from raw bits.
    fn raw(bytes: &mut Bytes<'_>) -> Self;
}

impl Scalar for f64 {
    fn raw(bytes: &mut Bytes<'_>) -> Self {
        bytes.raw_f64()
    }
}

impl Scalar for f32 {
    fn raw(bytes: &mut Bytes<'_>) -> Self {
        bytes.raw_f32()
    }
}

fn decode_value<T: Scalar>(bytes: &mut Bytes<'_>, scale: f64) -> T {
    let tag = bytes.u8();
    if tag & 3 == 0 {
        T::raw(bytes)
    } else {
        nalgebra::convert(bytes.value(scale))
    }
}

fn decode_vector<T: Scalar>(bytes: &mut Bytes<'_>, scale: f64) -> Vector3<T> {
    Vector3::new(
        decode_value(bytes, scale),
        decode_value(bytes, scale),
        decode_value(bytes, scale),
    )
}

/// Decodes up to `max_ticks` ticks: a byte of flags per tick, then the changed fields.
pub fn decode_ticks<T: Scalar>(bytes: &mut Bytes<'_>, max_ticks: usize) -> Vec<Tick<T>> {
    let hover = Vector3::new(T::zero(), T::zero(), T::one());
    let mut tick = Tick {
        state: State::hover_at(hover),
        reference: Reference::hold(hover, T::zero()),
    };
    let count = 1 + usize::from(bytes.u8()) % max_ticks;
    let mut ticks = Vec::with_capacity(count);
    for _ in 0..count {
        let flags = bytes.u8();
        // Bits 0–3: position, velocity, attitude, body rate; bit 4: one preview entry;
        // bit 5: yaw and yaw rate; bit 6: the whole preview at once; bit 7: back to hover.
        if flags & 0x80 != 0 && flags & 0x7f == 0 {
            tick.state = State::hover_at(hover);
            tick.reference = Reference::hold(hover, T::zero());
        }
        if flags & 1 != 0 {
            tick.state.position = decode_vector(bytes, 10.0);
        }
        if flags & 2 != 0 {
            tick.state.velocity = decode_vector(bytes, 5.0);
        }
        if flags & 4 != 0 {
            tick.state.attitude = decode_vector(bytes, 2.0);
        }
        if flags & 8 != 0 {
            tick.state.body_rate = decode_vector(bytes, 10.0);
        }
        if flags & 16 != 0 {
            let i = usize::from(bytes.u8()) % HORIZON;
            tick.reference.preview.position[i] = decode_vector(bytes, 10.0);
            tick.reference.preview.velocity[i] = decode_vector(bytes, 5.0);
        }
        if flags & 32 != 0 {
            tick.reference.yaw = decode_value(bytes, 4.0);
            tick.reference.yaw_rate = decode_value(bytes, 2.0);
        }
        if flags & 64 != 0 {
            let p = decode_vector(bytes, 10.0);
            let v = decode_vector(bytes, 5.0);
            let ts: T = nalgebra::convert(0.02);
            tick.reference.preview = ReferencePreview::from_fn(|i| {
                let steps: T = nalgebra::convert(i as f64 + 1.0);
                (p + v * (ts * steps), v)
            });
        }
        ticks.push(tick);
    }
    ticks
}

/// Runs the ticks through a fresh cascade and checks, on every tick: a finite command; the
/// thrust within the flatness range; the torque within its limit when one is set; a
/// non-finite attitude or body rate reported by the attitude loop, and a non-finite
/// position, velocity or preview reported by the MPC on an outer tick.
pub fn check_cascade<T: Scalar>(setup: &CascadeSetup, ticks: &[Tick<T>]) {
    let settings = setup.settings::<T>();
    let Ok(controller) = PaperFlightController::<T>::new(&settings) else {
        panic!("the paper settings are rejected: {setup:?}");
    };
    // The controller is a few hundred kB: keep it off the (fuzzer's) stack.
    let mut controller = Box::new(controller);
    let m_g = settings.vehicle.mass * settings.vehicle.gravity;
    let thrust_min = settings.flatness.min_thrust - m_g;
    let thrust_max = settings.flatness.max_thrust - m_g;
    let slack: T = nalgebra::convert(1e-3);
    let finite3 = |v: &Vector3<T>| v.iter().all(|x| x.is_finite());
    for (k, tick) in ticks.iter().enumerate() {
        let outer = controller.outer_due();
        let out = controller.step(&tick.state, &tick.reference);
        let command = &out.command;
        let finite = command.thrust.is_finite() && finite3(&command.torque);
        assert!(
            finite,
            "tick {k}: non-finite command {command:?}\n{setup:?}\n{ticks:#?}"
        );
        assert!(
            command.thrust >= thrust_min - slack && command.thrust <= thrust_max + slack,
            "tick {k}: U_z = {:?} outside [{thrust_min:?}, {thrust_max:?}]\n{setup:?}\n{ticks:#?}",
            command.thrust
        );
        if let Some(limit) = settings.attitude.torque_limit {
            for i in 0..3 {
                assert!(
                    command.torque[i].abs() <= limit[i],
                    "tick {k}: τ = {:?} beyond the limit\n{ticks:#?}",
                    command.torque
                );
            }
        }
        let s = &tick.state;
        if !(finite3(&s.attitude) && finite3(&s.body_rate)) {
            assert!(
                out.faults.attitude.is_some(),
                "tick {k}: non-finite attitude/body rate not reported\n{ticks:#?}"
            );
        }
        if outer
            && !(finite3(&s.position) && finite3(&s.velocity) && tick.reference.preview.is_finite())
        {
            // The MPC reports a non-finite value, unless another input was already
            // rejected by the cascade's plausibility bounds (then the MPC does not run).
            assert!(
                out.faults.mpc.is_some() || out.faults.input.is_some(),
                "tick {k}: non-finite position/velocity/preview not reported\n{ticks:#?}"
            );
        }
    }
}
