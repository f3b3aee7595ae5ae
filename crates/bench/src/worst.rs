//! Adversarial search for the outer tick's worst QP work (`cargo xtask qp-worst`).
//!
//! The benchmark corpus samples states and references; a worst case found by sampling is
//! only as bad as the samples. This module searches for it instead: random restarts, then
//! hill climbing (perturb the state, the last applied acceleration or part of the reference
//! preview; keep the candidate when its iterations do not drop) over the inputs of one cold
//! outer tick of the paper's MPC, inside a stated flight envelope. The objective is the
//! number of QP iterations of the tick (summed over the three axes, the quantity the work
//! budget `MpcSettings::iteration_budget` caps); the largest per-axis count is reported too.
//! Deterministic for a seed.

use kestrel_mpc::{
    Axis, MpcSettings, PAPER_HORIZON, PaperMpc, ReferencePreview, TranslationalState, WarmStart,
};
use nalgebra::Vector3;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use serde::Serialize;

use crate::BenchError;

const N: usize = PAPER_HORIZON;

/// The inputs searched over, per axis: `|p − p_ref,i| ≤ position_error`,
/// `|v|, |v_ref,i| ≤ speed`, the last acceleration within the MPC's box.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Envelope {
    /// Largest distance of a preview sample from the measured position, per axis, m.
    pub position_error: f64,
    /// Largest measured and reference speed, per axis, m/s.
    pub speed: f64,
}

impl Default for Envelope {
    /// 10 m and 5 m/s: beyond the paper's trajectory and the 10 m step of the firmware.
    fn default() -> Self {
        Self {
            position_error: 10.0,
            speed: 5.0,
        }
    }
}

/// How long to search.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct SearchConfig {
    /// Seed of every random draw.
    pub seed: u64,
    /// Independent random starts.
    pub restarts: usize,
    /// Hill-climbing steps per start.
    pub steps: usize,
    /// The inputs searched over.
    pub envelope: Envelope,
}

/// One tick's inputs.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TickInput {
    /// Measured position, m.
    pub position: [f64; 3],
    /// Measured velocity, m/s.
    pub velocity: [f64; 3],
    /// Last applied acceleration, m/s².
    pub last_acceleration: [f64; 3],
    /// Reference positions at `k+1 … k+N`, m.
    pub reference_position: [[f64; 3]; N],
    /// Reference velocities at `k+1 … k+N`, m/s.
    pub reference_velocity: [[f64; 3]; N],
}

/// What a cold tick cost.
#[derive(Debug, Clone, Copy, Serialize, PartialEq, Eq)]
pub struct TickWork {
    /// QP iterations per axis (x, y, z).
    pub per_axis: [usize; 3],
    /// Their sum, the tick's.
    pub total: usize,
}

/// The search's answer.
#[derive(Debug, Clone, Serialize)]
pub struct SearchResult {
    /// What was searched.
    pub config: SearchConfig,
    /// The worst tick found (largest total) and its inputs.
    pub worst_tick: (TickWork, TickInput),
    /// The largest per-axis count found, and the tick it came from.
    pub worst_axis: (usize, TickInput),
    /// Ticks evaluated.
    pub evaluations: usize,
    /// The same worst tick solved in `f32` (the firmware's scalar).
    pub worst_tick_f32: TickWork,
}

struct Draw(ChaCha8Rng);

impl Draw {
    fn unit(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    fn symmetric(&mut self, r: f64) -> f64 {
        r * (2.0 * self.unit() - 1.0)
    }

    fn below(&mut self, n: usize) -> usize {
        ((self.unit() * n as f64) as usize).min(n.saturating_sub(1))
    }
}

/// Clamps every component into the envelope (and the box of `settings`).
fn clamp_into(input: &mut TickInput, envelope: &Envelope, settings: &MpcSettings<f64>) {
    for axis in 0..3 {
        let (e, s) = (envelope.position_error, envelope.speed);
        input.velocity[axis] = input.velocity[axis].clamp(-s, s);
        input.last_acceleration[axis] = input.last_acceleration[axis].clamp(
            settings.acceleration_min[axis],
            settings.acceleration_max[axis],
        );
        let p = input.position[axis];
        for i in 0..N {
            input.reference_position[i][axis] =
                input.reference_position[i][axis].clamp(p - e, p + e);
            input.reference_velocity[i][axis] = input.reference_velocity[i][axis].clamp(-s, s);
        }
    }
}

fn random_input(draw: &mut Draw, envelope: &Envelope, settings: &MpcSettings<f64>) -> TickInput {
    let (e, s) = (envelope.position_error, envelope.speed);
    let mut input = TickInput {
        position: [0.0; 3],
        velocity: [0.0; 3],
        last_acceleration: [0.0; 3],
        reference_position: [[0.0; 3]; N],
        reference_velocity: [[0.0; 3]; N],
    };
    for axis in 0..3 {
        input.velocity[axis] = draw.symmetric(s);
        input.last_acceleration[axis] = settings.acceleration_min[axis]
            + draw.unit() * (settings.acceleration_max[axis] - settings.acceleration_min[axis]);
        // A step, a ramp or noise: the shapes a preview takes, mixed.
        let (offset, slope, jump_at, jump) = (
            draw.symmetric(e),
            draw.symmetric(s),
            draw.below(N),
            draw.symmetric(e),
        );
        for i in 0..N {
            let t = (i + 1) as f64 * settings.sample_time;
            let stepped = if i >= jump_at { jump } else { 0.0 };
            input.reference_position[i][axis] = offset + slope * t + stepped;
            input.reference_velocity[i][axis] = draw.symmetric(s);
        }
    }
    clamp_into(&mut input, envelope, settings);
    input
}

fn perturb(
    draw: &mut Draw,
    input: &TickInput,
    envelope: &Envelope,
    settings: &MpcSettings<f64>,
) -> TickInput {
    let mut next = *input;
    let axis = draw.below(3);
    let scale = 0.1 * (1.0 + 9.0 * draw.unit());
    match draw.below(4) {
        0 => next.velocity[axis] += draw.symmetric(scale * envelope.speed),
        1 => next.last_acceleration[axis] += draw.symmetric(scale * 8.0),
        2 => {
            // A run of preview samples moved together (a step edge, a plateau).
            let from = draw.below(N);
            let shift = draw.symmetric(scale * envelope.position_error);
            for sample in next.reference_position.iter_mut().skip(from) {
                sample[axis] += shift;
            }
        }
        _ => {
            let i = draw.below(N);
            next.reference_velocity[i][axis] += draw.symmetric(scale * envelope.speed);
            next.reference_position[i][axis] += draw.symmetric(scale * envelope.position_error);
        }
    }
    clamp_into(&mut next, envelope, settings);
    next
}

/// One cold tick of `mpc` on `input` (scalar `T`).
fn cold_tick<T: nalgebra::RealField + Copy>(
    mpc: &mut PaperMpc<T>,
    input: &TickInput,
) -> Result<TickWork, BenchError> {
    let c = |x: f64| -> T { nalgebra::convert(x) };
    let v3 = |a: [f64; 3]| Vector3::new(c(a[0]), c(a[1]), c(a[2]));
    mpc.reset();
    let state = TranslationalState::new(v3(input.position), v3(input.velocity));
    let preview = ReferencePreview::<T, N>::from_fn(|i| {
        (
            v3(input.reference_position[i]),
            v3(input.reference_velocity[i]),
        )
    });
    mpc.step(&state, &v3(input.last_acceleration), &preview)
        .map_err(|fault| BenchError::Mpc(fault.error))?;
    let per_axis = Axis::ALL.map(|axis| {
        let qp = mpc.axis(axis);
        if qp.answered_unconstrained() {
            0
        } else {
            qp.solution().certificate.iterations
        }
    });
    Ok(TickWork {
        per_axis,
        total: per_axis.iter().sum(),
    })
}

/// Runs the search.
///
/// # Errors
/// [`BenchError::MpcSettings`] if the paper's MPC cannot be built, [`BenchError::Mpc`] if
/// it faults on an input inside the
/// envelope (it should not).
pub fn search(config: &SearchConfig) -> Result<SearchResult, BenchError> {
    let settings = MpcSettings::<f64>::default();
    let mut mpc = Box::new(PaperMpc::<f64>::new(settings).map_err(BenchError::MpcSettings)?);
    mpc.set_warm_start(WarmStart::Cold);
    let mut draw = Draw(ChaCha8Rng::seed_from_u64(config.seed));
    let envelope = config.envelope;
    let mut evaluations = 0usize;
    let mut worst_tick: Option<(TickWork, TickInput)> = None;
    let mut worst_axis: Option<(usize, TickInput)> = None;
    let mut note = |work: TickWork, input: &TickInput| {
        if worst_tick
            .as_ref()
            .is_none_or(|(w, _)| work.total > w.total)
        {
            worst_tick = Some((work, *input));
        }
        let axis_max = work.per_axis.iter().copied().max().unwrap_or(0);
        if worst_axis.as_ref().is_none_or(|(w, _)| axis_max > *w) {
            worst_axis = Some((axis_max, *input));
        }
    };
    for _ in 0..config.restarts {
        let mut current = random_input(&mut draw, &envelope, &settings);
        let mut current_work = cold_tick(&mut mpc, &current)?;
        evaluations += 1;
        note(current_work, &current);
        for _ in 0..config.steps {
            let candidate = perturb(&mut draw, &current, &envelope, &settings);
            let work = cold_tick(&mut mpc, &candidate)?;
            evaluations += 1;
            note(work, &candidate);
            if work.total >= current_work.total {
                current = candidate;
                current_work = work;
            }
        }
    }
    let (Some(worst_tick), Some(worst_axis)) = (worst_tick, worst_axis) else {
        return Err(BenchError::ClosedLoop(
            "qp-worst: nothing was searched".into(),
        ));
    };
    let mut mpc32 = Box::new(
        PaperMpc::<f32>::new(MpcSettings::<f32>::default()).map_err(BenchError::MpcSettings)?,
    );
    mpc32.set_warm_start(WarmStart::Cold);
    let worst_tick_f32 = cold_tick(&mut mpc32, &worst_tick.1)?;
    Ok(SearchResult {
        config: *config,
        worst_tick,
        worst_axis,
        evaluations,
        worst_tick_f32,
    })
}

/// The worst tick and the worst axis's tick as Rust source for the firmware's `budget`
/// image (`firmware/src/stress.rs`): `f32` inputs the image replays through the budgeted
/// outer loop.
pub fn firmware_source(result: &SearchResult) -> String {
    let f = |v: f64| format!("{:?}", v as f32);
    let v3 = |a: [f64; 3]| format!("[{}, {}, {}]", f(a[0]), f(a[1]), f(a[2]));
    let input = |name: &str, what: &str, i: &TickInput| {
        let rows = |m: &[[f64; 3]; N]| {
            m.iter()
                .map(|r| format!("        {},\n", v3(*r)))
                .collect::<String>()
        };
        format!(
            "/// {what}\npub const {name}: StressInput = StressInput {{\n    position: {},\n    \
             velocity: {},\n    last_acceleration: {},\n    reference_position: [\n{}    ],\n    \
             reference_velocity: [\n{}    ],\n}};\n",
            v3(i.position),
            v3(i.velocity),
            v3(i.last_acceleration),
            rows(&i.reference_position),
            rows(&i.reference_velocity),
        )
    };
    let c = &result.config;
    format!(
        "//! Stress inputs of the outer tick, found by `cargo xtask qp-worst --seed {} \
         --restarts {} --steps {} --position-error {} --speed {} --firmware \
         firmware/src/stress.rs`\n//! (generated: do not edit). Cold, unbounded, in f64 the \
         worst tick took {} QP iterations and the worst axis {}.\n\n\
         /// One outer tick's inputs (the MPC's frames and units).\npub struct StressInput {{\n    \
         /// Measured position, m.\n    pub position: [f32; 3],\n    \
         /// Measured velocity, m/s.\n    pub velocity: [f32; 3],\n    \
         /// Last applied acceleration, m/s².\n    pub last_acceleration: [f32; 3],\n    \
         /// Reference positions at k+1 … k+N, m.\n    pub reference_position: [[f32; 3]; {N}],\n    \
         /// Reference velocities at k+1 … k+N, m/s.\n    pub reference_velocity: [[f32; 3]; {N}],\n\
         }}\n\n{}\n{}",
        c.seed,
        c.restarts,
        c.steps,
        c.envelope.position_error,
        c.envelope.speed,
        result.worst_tick.0.total,
        result.worst_axis.0,
        input(
            "WORST_TICK",
            "The tick with the most QP iterations.",
            &result.worst_tick.1
        ),
        input(
            "WORST_AXIS",
            "The tick of the axis with the most QP iterations.",
            &result.worst_axis.1
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_search_climbs_above_its_random_starts_and_repeats_for_a_seed() {
        let config = SearchConfig {
            seed: 3,
            restarts: 2,
            steps: 150,
            envelope: Envelope::default(),
        };
        let a = search(&config).unwrap();
        let b = search(&config).unwrap();
        assert_eq!(a.worst_tick.0, b.worst_tick.0);
        let starts_only = search(&SearchConfig { steps: 0, ..config }).unwrap();
        assert!(a.worst_tick.0.total >= starts_only.worst_tick.0.total);
        assert!(a.worst_tick.0.total > 0);
        assert_eq!(a.evaluations, 2 * 151);
    }
}
