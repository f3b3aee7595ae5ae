//! Long flights: the paper trajectory flown back and forth for an hour with sensor noise,
//! to see whether the adaptive estimates of eq. (20)–(21) stay bounded.
//!
//! Under noise |s| never settles at zero, so the plain law of eq. (21) integrates a
//! positive rate for ever and its estimates (and the switching gain K_a of eq. (19))
//! grow; the flight safeguards (σ-modification leakage and a projection bound,
//! `kestrel_asmc::Adaptation::flight`) keep them bounded. This module measures both.
//!
//! The reference is the scenario's Bezier trajectory over `[0, duration]` played forward
//! and then backward (`p(2D − t)`, velocity negated), which is continuous because the
//! trajectory starts and ends at rest; the Table II pulses recur on every forward leg.
//! The loop is the same as [`run::run`]'s (RK4 plant at `plant_step`, the
//! cascade every inner period, disturbances at the plant input, eq. (33)) but records only
//! a sample per `sample_period`, so an hour takes a few MB.

use kestrel::kestrel_asmc::{AdaptiveEstimates, Safeguard};
use kestrel::{PAPER_HORIZON, PaperFlightController, Reference, ReferencePreview};
use kestrel_plant::{DisturbanceSchedule, GeneralizedInput, Quadrotor, State};
use nalgebra::Vector3;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use serde::Serialize;

use crate::bezier::ReferenceSample;
use crate::run::{self, ControllerKind, SimError};
use crate::scenario::{MAX_PULSES, Scenario};

/// Which adaptation law flies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Law {
    /// Eq. (21) as printed: no leakage, no bound.
    Plain,
    /// Leakage σ = 0.2 /s and the bound â₀ ≤ 50, â₁ ≤ 200, â₂ ≤ 20
    /// (`kestrel_asmc::Adaptation::flight`).
    Safeguarded,
}

impl Law {
    /// Both, plain first.
    pub const BOTH: [Law; 2] = [Law::Plain, Law::Safeguarded];

    /// Short name for files and tables.
    pub fn id(self) -> &'static str {
        match self {
            Law::Plain => "plain",
            Law::Safeguarded => "safeguarded",
        }
    }

    /// The scenario with this law in the ASMC settings.
    pub fn apply(self, scenario: &Scenario) -> Scenario {
        let mut s = scenario.clone();
        match self {
            Law::Plain => {
                s.asmc.adaptation.safeguard = Safeguard::Plain;
                s.asmc.adaptation.upper_bound = None;
            }
            Law::Safeguarded => {
                s.asmc.adaptation.safeguard = Safeguard::Leakage {
                    sigma: Vector3::repeat(0.2),
                };
                s.asmc.adaptation.upper_bound = Some(AdaptiveEstimates::uniform(50.0, 200.0, 20.0));
            }
        }
        s
    }
}

/// One recorded instant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GainSample {
    /// Time, s.
    pub time: f64,
    /// â₀ per axis (roll, pitch, yaw), rad/s².
    pub a0: [f64; 3],
    /// â₁ per axis, 1/s².
    pub a1: [f64; 3],
    /// â₂ per axis, 1/s.
    pub a2: [f64; 3],
    /// K_eff = K₂ + γ̂ of eq. (19)–(20) on this tick, rad/s².
    pub effective_gain: [f64; 3],
    /// ‖p − p^r‖, m.
    pub position_error: f64,
    /// Tilt from vertical, deg.
    pub tilt_deg: f64,
}

/// How one long flight went.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LongFlight {
    /// The adaptation law.
    pub law: Law,
    /// Simulated time reached, s.
    pub end_time: f64,
    /// Why the flight stopped early, if it did.
    pub failure: Option<String>,
    /// Position error < 1 m and tilt < 60° throughout, and the flight completed.
    pub in_control: bool,
    /// Largest position error, m.
    pub max_position_error: f64,
    /// Largest tilt, deg.
    pub max_tilt_deg: f64,
    /// RMS position error over the last forward-and-back period, m.
    pub last_period_rmse: f64,
    /// Samples every `sample_period`.
    pub samples: Vec<GainSample>,
}

impl LongFlight {
    /// Growth rate of â₀ per axis over the second half of the flight (least-squares slope),
    /// rad/s² per hour.
    pub fn a0_growth_per_hour(&self) -> [f64; 3] {
        let half = self.end_time / 2.0;
        let tail: Vec<&GainSample> = self.samples.iter().filter(|s| s.time >= half).collect();
        let mut rate = [0.0; 3];
        if tail.len() < 2 {
            return rate;
        }
        let n = tail.len() as f64;
        let mean_t = tail.iter().map(|s| s.time).sum::<f64>() / n;
        for (axis, r) in rate.iter_mut().enumerate() {
            let mean_a = tail.iter().map(|s| s.a0[axis]).sum::<f64>() / n;
            let (mut num, mut den) = (0.0, 0.0);
            for s in &tail {
                num += (s.time - mean_t) * (s.a0[axis] - mean_a);
                den += (s.time - mean_t) * (s.time - mean_t);
            }
            *r = if den > 0.0 { num / den * 3600.0 } else { 0.0 };
        }
        rate
    }

    /// The last sample, if any.
    pub fn last(&self) -> Option<&GainSample> {
        self.samples.last()
    }
}

/// The trajectory over `[0, period]` forward, then backward: the reference at `t`.
fn ping_pong(trajectory: &crate::bezier::BezierTrajectory, period: f64, t: f64) -> ReferenceSample {
    let phase = t.rem_euclid(2.0 * period);
    if phase <= period {
        trajectory.sample(phase)
    } else {
        let mut r = trajectory.sample(2.0 * period - phase);
        r.velocity = r.velocity.map(|v| -v);
        r
    }
}

/// Seeded Gaussian noise (Box–Muller on ChaCha8), as the simulator's sensor model.
struct Noise {
    rng: ChaCha8Rng,
}

impl Noise {
    fn normal(&mut self) -> f64 {
        let mut uniform =
            || ((self.rng.next_u64() >> 11) as f64 + 1.0) * (1.0 / (1u64 << 53) as f64);
        let (u1, u2) = (uniform(), uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    fn vector(&mut self, std: f64) -> Vector3<f64> {
        Vector3::new(self.normal(), self.normal(), self.normal()) * std
    }
}

/// Flies `scenario` (noise forced on) with MPC–ASMC under `law` for `duration` seconds,
/// recording a [`GainSample`] every `sample_period` seconds.
pub fn fly(
    scenario: &Scenario,
    law: Law,
    duration: f64,
    sample_period: f64,
) -> Result<LongFlight, SimError> {
    let mut scenario = law.apply(scenario);
    scenario.sensor_noise.enabled = true;
    scenario.validate()?;
    std::thread::scope(|scope| {
        std::thread::Builder::new()
            .name(format!("kestrel-long-{}", law.id()))
            .stack_size(run::RUN_STACK_BYTES)
            .spawn_scoped(scope, || {
                fly_on_thread(&scenario, law, duration, sample_period)
            })
            .map_err(|e| SimError::Internal(format!("cannot start the flight thread: {e}")))?
            .join()
            .unwrap_or_else(|_| Err(SimError::Internal("the flight thread panicked".into())))
    })
}

fn fly_on_thread(
    scenario: &Scenario,
    law: Law,
    duration: f64,
    sample_period: f64,
) -> Result<LongFlight, SimError> {
    let settings = run::cascade_settings::<f64>(scenario, ControllerKind::Asmc)?;
    let mut cascade = Box::new(
        PaperFlightController::<f64>::new(&settings)
            .map_err(|e| SimError::Controller(e.to_string()))?,
    );
    cascade
        .set_input_bounds(scenario.input_bounds)
        .map_err(|e| SimError::Controller(e.to_string()))?;
    let trajectory = scenario.reference.trajectory()?;
    let period = scenario.duration;
    let plant = Quadrotor::new(scenario.plant_vehicle()).map_err(SimError::Plant)?;
    let mut schedule = DisturbanceSchedule::<f64, MAX_PULSES>::new();
    for pulse in &scenario.disturbances {
        schedule.push(pulse.to_plant()).map_err(SimError::Plant)?;
    }
    let hover_offset = GeneralizedInput::from_array([
        (scenario.vehicle.mass - plant.vehicle().mass) * scenario.vehicle.gravity,
        0.0,
        0.0,
        0.0,
    ]);
    let noise_config = scenario.sensor_noise;
    let mut noise = Noise {
        rng: ChaCha8Rng::seed_from_u64(scenario.seed),
    };
    let rates = &scenario.rates;
    let dt = rates.plant_step;
    let per_inner = rates.plant_steps_per_inner();
    let per_outer = rates.inner_ticks_per_outer();
    let per_sample = ((sample_period / dt).round() as usize).max(1);
    let steps = (duration / dt).round() as usize;
    let yaw = scenario.reference.yaw_deg.to_radians();

    let start = ping_pong(&trajectory, period, 0.0);
    let mut state = State::hover_at(Vector3::from(start.position));
    let mut reference = Reference::<f64, PAPER_HORIZON>::hold(Vector3::from(start.position), yaw);
    let mut command = GeneralizedInput::zero();
    let mut effective_gain = [0.0; 3];
    let mut flight = LongFlight {
        law,
        end_time: 0.0,
        failure: None,
        in_control: false,
        max_position_error: 0.0,
        max_tilt_deg: 0.0,
        last_period_rmse: 0.0,
        samples: Vec::with_capacity(steps / per_sample + 1),
    };
    let (mut last_sq, mut last_n) = (0.0, 0usize);
    let last_period_start = duration - 2.0 * period;
    for k in 0..=steps {
        let t = k as f64 * dt;
        if k.is_multiple_of(per_inner) {
            if (k / per_inner).is_multiple_of(per_outer) {
                reference.preview = ReferencePreview::from_fn(|i| {
                    let r = ping_pong(&trajectory, period, t + (i + 1) as f64 * rates.outer_period);
                    (Vector3::from(r.position), Vector3::from(r.velocity))
                });
            }
            let c = &noise_config;
            let measured = State {
                position: state.position + noise.vector(c.position_std),
                velocity: state.velocity + noise.vector(c.velocity_std),
                attitude: state.attitude + noise.vector(c.attitude_std_deg.to_radians()),
                body_rate: state.body_rate + noise.vector(c.rate_std_deg.to_radians()),
            };
            let out = cascade.step(&measured, &reference);
            command = out.command;
            effective_gain = [
                out.attitude.effective_gain.x,
                out.attitude.effective_gain.y,
                out.attitude.effective_gain.z,
            ];
        }
        let r = ping_pong(&trajectory, period, t);
        let error = (state.position - Vector3::from(r.position)).norm();
        let tilt = (state.attitude.x.cos() * state.attitude.y.cos())
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees();
        flight.max_position_error = flight.max_position_error.max(error);
        flight.max_tilt_deg = flight.max_tilt_deg.max(tilt);
        if t >= last_period_start {
            last_sq += error * error;
            last_n += 1;
        }
        if k.is_multiple_of(per_sample) {
            let e = cascade.attitude_controller().estimates();
            flight.samples.push(GainSample {
                time: t,
                a0: [e.a0.x, e.a0.y, e.a0.z],
                a1: [e.a1.x, e.a1.y, e.a1.z],
                a2: [e.a2.x, e.a2.y, e.a2.z],
                effective_gain,
                position_error: error,
                tilt_deg: tilt,
            });
        }
        flight.end_time = t;
        if k == steps {
            flight.in_control = flight.max_position_error < run::LOSS_OF_CONTROL_POSITION_ERROR
                && flight.max_tilt_deg < run::LOSS_OF_CONTROL_TILT_DEG;
            break;
        }
        // The Table II pulses recur on every forward leg.
        let phase = t.rem_euclid(2.0 * period);
        let applied = command + hover_offset + schedule.at(phase);
        if let Err(e) = plant.step(&mut state, &applied, dt) {
            flight.failure = Some(format!("plant at t = {t:.3} s: {e}"));
            break;
        }
    }
    if last_n > 0 {
        flight.last_period_rmse = (last_sq / last_n as f64).sqrt();
    }
    Ok(flight)
}

/// CSV of the recorded samples of both flights, one row per instant and law.
pub fn samples_csv(flights: &[LongFlight]) -> String {
    use std::fmt::Write as _;
    let mut out = String::from(
        "law,time_s,a0_roll,a0_pitch,a0_yaw,a1_roll,a1_pitch,a1_yaw,a2_roll,a2_pitch,a2_yaw,\
         k_eff_roll,k_eff_pitch,k_eff_yaw,position_error_m,tilt_deg\n",
    );
    for f in flights {
        for s in &f.samples {
            let _ = writeln!(
                out,
                "{},{:.3},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.4}",
                f.law.id(),
                s.time,
                s.a0[0],
                s.a0[1],
                s.a0[2],
                s.a1[0],
                s.a1[1],
                s.a1[2],
                s.a2[0],
                s.a2[1],
                s.a2[2],
                s.effective_gain[0],
                s.effective_gain[1],
                s.effective_gain[2],
                s.position_error,
                s.tilt_deg
            );
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ping_pong_is_continuous_and_returns() {
        let scenario = Scenario::paper().unwrap();
        let trajectory = scenario.reference.trajectory().unwrap();
        let period = scenario.duration;
        let end = ping_pong(&trajectory, period, period);
        let after = ping_pong(&trajectory, period, period + 1e-6);
        for i in 0..3 {
            assert!((end.position[i] - after.position[i]).abs() < 1e-9);
        }
        let back = ping_pong(&trajectory, period, 2.0 * period);
        let start = ping_pong(&trajectory, period, 0.0);
        assert_eq!(back.position, start.position);
        // Halfway back along the path, the velocity is the forward one negated.
        let fwd = ping_pong(&trajectory, period, 40.0);
        let bwd = ping_pong(&trajectory, period, 2.0 * period - 40.0);
        for i in 0..3 {
            assert!((fwd.position[i] - bwd.position[i]).abs() < 1e-12);
            assert!((fwd.velocity[i] + bwd.velocity[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn short_noisy_hover_grows_the_plain_estimates_only() {
        // 10 s of the hover hold at the start of the paper trajectory, with noise: the
        // plain law integrates |s| > 0 all the time; leakage holds the estimates near 0.
        let scenario = Scenario::paper().unwrap();
        let plain = fly(&scenario, Law::Plain, 10.0, 1.0).unwrap();
        let guarded = fly(&scenario, Law::Safeguarded, 10.0, 1.0).unwrap();
        assert!(plain.in_control && guarded.in_control);
        let (p, g) = (plain.last().unwrap(), guarded.last().unwrap());
        for axis in 0..3 {
            assert!(p.a0[axis] > 0.0, "{:?}", p.a0);
            assert!(g.a0[axis] < p.a0[axis], "{:?} vs {:?}", g.a0, p.a0);
        }
        // Monotone: the plain law never decreases an estimate.
        for w in plain.samples.windows(2) {
            assert!(w[1].a0.iter().zip(&w[0].a0).all(|(b, a)| b >= a));
        }
    }

    #[test]
    fn growth_rate_of_a_ramp() {
        let samples = (0..=100)
            .map(|i| GainSample {
                time: 36.0 * f64::from(i),
                a0: [f64::from(i), 0.0, 2.0],
                a1: [0.0; 3],
                a2: [0.0; 3],
                effective_gain: [0.0; 3],
                position_error: 0.0,
                tilt_deg: 0.0,
            })
            .collect();
        let flight = LongFlight {
            law: Law::Plain,
            end_time: 3600.0,
            failure: None,
            in_control: true,
            max_position_error: 0.0,
            max_tilt_deg: 0.0,
            last_period_rmse: 0.0,
            samples,
        };
        // a0 grows by 1 every 36 s: 100 per hour.
        let rate = flight.a0_growth_per_hour();
        assert!((rate[0] - 100.0).abs() < 1e-9, "{rate:?}");
        assert!(rate[1].abs() < 1e-12 && rate[2].abs() < 1e-12);
    }
}
