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
//! The loop is the simulator's [`Engine`] (RK4 plant at `plant_step`, the scenario's
//! actuator and sensor models, the cascade every inner period, disturbances at the plant
//! input, eq. (33)) flying a [`PingPong`] reference; it records only a sample per
//! `sample_period`, so an hour takes a few MB.

use kestrel::kestrel_asmc::{AdaptiveEstimates, Safeguard};
use kestrel::{PAPER_HORIZON, PaperFlightController, Reference, ReferencePreview};
use nalgebra::Vector3;
use serde::Serialize;

use crate::bezier::{BezierTrajectory, ReferenceSample};
use crate::engine::{End, Engine, ReferenceSource, tilt_deg};
use crate::run::{self, ControllerKind, SimError};
use crate::scenario::Scenario;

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

/// The scenario's trajectory over `[0, period]` forward, then backward; the Table II
/// pulses recur on every forward leg.
#[derive(Debug, Clone)]
pub struct PingPong {
    trajectory: BezierTrajectory,
    period: f64,
}

impl PingPong {
    /// `trajectory` flown over `[0, period]` and back, repeatedly.
    pub fn new(trajectory: BezierTrajectory, period: f64) -> Self {
        Self { trajectory, period }
    }

    fn phase(&self, t: f64) -> f64 {
        t.rem_euclid(2.0 * self.period)
    }
}

impl ReferenceSource for PingPong {
    fn sample(&self, t: f64) -> ReferenceSample {
        let phase = self.phase(t);
        if phase <= self.period {
            self.trajectory.sample(phase)
        } else {
            let mut r = self.trajectory.sample(2.0 * self.period - phase);
            r.velocity = r.velocity.map(|v| -v);
            r
        }
    }

    fn disturbance_time(&self, t: f64) -> f64 {
        self.phase(t)
    }
}

/// Checks a long flight's duration: positive, finite and at most
/// [`MAX_DURATION`](crate::scenario::MAX_DURATION).
///
/// # Errors
/// The reason, as text.
pub fn check_duration(duration: f64) -> Result<(), String> {
    let max = crate::scenario::MAX_DURATION;
    if duration.is_finite() && duration > 0.0 && duration <= max {
        Ok(())
    } else {
        Err(format!(
            "must be a number of seconds in (0, {max}] (one day of simulated flight), got \
             {duration}"
        ))
    }
}

/// Flies `scenario` (noise forced on; its rotor model, latency and everything else as
/// given) with MPC–ASMC under `law` for `duration` seconds, recording a [`GainSample`]
/// every `sample_period` seconds.
///
/// # Errors
/// An invalid scenario, duration (see [`check_duration`]) or sample period, or a flight
/// that cannot start.
pub fn fly(
    scenario: &Scenario,
    law: Law,
    duration: f64,
    sample_period: f64,
) -> Result<LongFlight, SimError> {
    check_duration(duration).map_err(|reason| {
        SimError::Scenario(crate::scenario::ScenarioError::Invalid {
            field: "long flight duration".into(),
            reason,
        })
    })?;
    if !(sample_period.is_finite() && sample_period > 0.0) {
        return Err(SimError::Scenario(
            crate::scenario::ScenarioError::Invalid {
                field: "long flight sample period".into(),
                reason: format!("must be a number of seconds > 0, got {sample_period}"),
            },
        ));
    }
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
    let reference = PingPong::new(scenario.reference.trajectory()?, scenario.duration);
    let dt = scenario.rates.plant_step;
    let per_sample = ((sample_period / dt).round() as usize).max(1);
    let steps = (duration / dt).round() as usize;
    let yaw = scenario.reference.yaw_deg.to_radians();
    let start = reference.sample(0.0);
    let mut engine = Engine::new(scenario, reference, steps)?;

    let mut target = Reference::<f64, PAPER_HORIZON>::hold(Vector3::from(start.position), yaw);
    let mut effective_gain = [0.0; 3];
    let mut flight = LongFlight {
        law,
        end_time: 0.0,
        failure: None,
        in_control: false,
        max_position_error: 0.0,
        max_tilt_deg: 0.0,
        last_period_rmse: 0.0,
        samples: Vec::new(),
    };
    let (mut last_sq, mut last_n) = (0.0, 0usize);
    let last_period_start = duration - 2.0 * scenario.duration;
    for k in 0.. {
        let step = engine.step(|input| {
            if input.outer {
                target.preview = ReferencePreview::from_fn(|i| {
                    let r = input.preview.get(i).copied().unwrap_or_default();
                    (Vector3::from(r.position), Vector3::from(r.velocity))
                });
            }
            let out = cascade.step(input.measured, &target);
            effective_gain = out.attitude.effective_gain.into();
            out.command
        });
        let step = match step {
            Ok(step) => step,
            Err(failure) => {
                flight.failure = Some(failure.reason);
                break;
            }
        };
        let (t, state) = (step.record.time, step.record.state);
        let r = engine.reference().sample(t);
        let error = (state.position - Vector3::from(r.position)).norm();
        let tilt = tilt_deg(&state.attitude);
        flight.max_position_error = flight.max_position_error.max(error);
        flight.max_tilt_deg = flight.max_tilt_deg.max(tilt);
        if t >= last_period_start {
            last_sq += error * error;
            last_n += 1;
        }
        if k % per_sample == 0 {
            let e = cascade.attitude_controller().estimates();
            flight.samples.push(GainSample {
                time: t,
                a0: e.a0.into(),
                a1: e.a1.into(),
                a2: e.a2.into(),
                effective_gain,
                position_error: error,
                tilt_deg: tilt,
            });
        }
        flight.end_time = t;
        match step.end {
            None => {}
            Some(End::Completed) => {
                flight.in_control = flight.max_position_error < run::LOSS_OF_CONTROL_POSITION_ERROR
                    && flight.max_tilt_deg < run::LOSS_OF_CONTROL_TILT_DEG;
                break;
            }
            Some(End::Failed(reason)) => {
                flight.failure = Some(reason);
                break;
            }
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
        let reference = PingPong::new(trajectory, period);
        let end = reference.sample(period);
        let after = reference.sample(period + 1e-6);
        for i in 0..3 {
            assert!((end.position[i] - after.position[i]).abs() < 1e-9);
        }
        let back = reference.sample(2.0 * period);
        let start = reference.sample(0.0);
        assert_eq!(back.position, start.position);
        // Halfway back along the path, the velocity is the forward one negated.
        let fwd = reference.sample(40.0);
        let bwd = reference.sample(2.0 * period - 40.0);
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
    fn the_scenario_rotor_model_and_latency_fly_along() {
        // Rotors limited below the hover share (m g / 4 = 3.69 N): the vehicle sinks.
        let mut s = Scenario::paper().unwrap();
        s.actuator.enabled = true;
        s.actuator.rotor_thrust_max = 3.0;
        let weak = fly(&s, Law::Safeguarded, 3.0, 1.0).unwrap();
        assert!(!weak.in_control, "{:?}", weak.max_position_error);
        assert!(weak.max_position_error > 1.0);
        // The same with the latency of the scenario: it reaches the controller too.
        let mut late = Scenario::paper().unwrap();
        late.sensor_noise.latency = 0.05;
        let a = fly(&late, Law::Safeguarded, 2.0, 1.0).unwrap();
        let b = fly(&Scenario::paper().unwrap(), Law::Safeguarded, 2.0, 1.0).unwrap();
        assert_ne!(a.samples, b.samples);
        // A duration beyond a day is an error, not an allocation.
        assert!(fly(&s, Law::Plain, 1e12, 1.0).is_err());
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
