//! One closed-loop run: the cascade against the QDrone2 plant. No I/O here.
//!
//! [`run`] builds the flight controller of the scenario and drives the closed-loop
//! [`Engine`] with it (plant, actuators, the eq. (33) pulses and the sensor model live
//! there). Every `log_period` the signals are recorded in a [`Sample`]; the metrics of
//! eq. (34)–(36) are computed from exactly those samples inside the scenario's window.

use std::fmt;

use kestrel::{
    CascadeSettings, InputBounds, PAPER_HORIZON, PaperFlightController, Reference, ReferencePreview,
};
use kestrel_plant::{GeneralizedInput, PlantError, State};
use nalgebra::{RealField, Vector3};
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::engine::{ControlInput, End, Engine, tilt_deg};
use crate::metrics::{Metrics, MetricsAccumulator};
use crate::record::control_output;
pub use crate::record::{ControlOutput, RunSummary, Sample};
use crate::scenario::{Scalar, Scenario, ScenarioError};

/// Position error from which a run counts as a loss of control, m.
pub const LOSS_OF_CONTROL_POSITION_ERROR: f64 = 1.0;
/// Tilt from which a run counts as a loss of control, deg.
pub const LOSS_OF_CONTROL_TILT_DEG: f64 = 60.0;

/// Inner-loop law of the cascade: the flight controller's own choice.
pub use kestrel::ControllerKind;

/// Why a run could not be carried out. A run that starts but diverges is not an error: it
/// ends early and says so in [`RunSummary`].
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum SimError {
    /// The scenario is invalid.
    Scenario(ScenarioError),
    /// The plant rejected its parameters.
    Plant(PlantError),
    /// The flight controller rejected its configuration.
    Controller(String),
    /// The simulator itself failed (thread could not start, or panicked).
    Internal(String),
    /// A logged sample could not be written (the streaming sink of [`run_streaming`]).
    Output(String),
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Scenario(e) => write!(f, "{e}"),
            Self::Plant(e) => write!(f, "plant: {e}"),
            Self::Controller(e) => write!(f, "flight controller: {e}"),
            Self::Internal(e) => write!(f, "simulator: {e}"),
            Self::Output(e) => write!(f, "writing the log: {e}"),
        }
    }
}

impl std::error::Error for SimError {}

impl From<ScenarioError> for SimError {
    fn from(e: ScenarioError) -> Self {
        Self::Scenario(e)
    }
}

/// Everything one run produced.
#[derive(Debug, Clone, PartialEq)]
pub struct RunResult {
    /// Inner-loop law.
    pub controller: ControllerKind,
    /// Scalar type the cascade ran in.
    pub scalar: Scalar,
    /// Logged samples, every `rates.log_period` ([`run_streaming`]: an evenly thinned
    /// subset of at most the number it was asked to keep, for the figures).
    pub samples: Vec<Sample>,
    /// Eq. (34)–(36) over the scenario's window.
    pub metrics: Metrics,
    /// Whole-run summary.
    pub summary: RunSummary,
}

/// Runs `scenario` with the given inner loop, in the scenario's scalar type.
///
/// Deterministic: the same scenario (including its seed) gives the same result.
///
/// The run executes on its own thread with a [`RUN_STACK_BYTES`] stack (the cascade holds
/// its QP matrices inline, which overflows the 2 MiB default of spawned threads in
/// unoptimised builds), so it may be called from test harness or worker-pool threads.
pub fn run(scenario: &Scenario, controller: ControllerKind) -> Result<RunResult, SimError> {
    let mut samples = Vec::new();
    let mut result = run_on_thread(scenario, controller, &mut |s: &Sample| {
        samples.push(s.clone());
        Ok(())
    })?;
    result.samples = samples;
    Ok(result)
}

/// Where [`run_streaming`] hands each logged sample.
pub type SampleSink<'a> = dyn FnMut(&Sample) -> std::io::Result<()> + Send + 'a;

/// As [`run`], in memory independent of the run's length: each logged sample goes to
/// `sink` (e.g. a CSV writer) as it is produced, the metrics are accumulated on the way,
/// and [`RunResult::samples`] keeps an evenly thinned subset of at most `keep` samples
/// (every 2^k-th, for the figures; all of them when the run has no more than `keep`).
///
/// # Errors
/// As [`run`], and [`SimError::Output`] when `sink` fails (the run stops there).
pub fn run_streaming(
    scenario: &Scenario,
    controller: ControllerKind,
    sink: &mut SampleSink<'_>,
    keep: usize,
) -> Result<RunResult, SimError> {
    let mut thinned = Thinned::new(keep);
    let mut result = run_on_thread(scenario, controller, &mut |s: &Sample| {
        sink(s)?;
        thinned.push(s);
        Ok(())
    })?;
    result.samples = thinned.samples;
    Ok(result)
}

/// At most `cap` samples, evenly spaced: every `stride`-th of those offered, the stride
/// doubling whenever the buffer fills.
struct Thinned {
    cap: usize,
    stride: usize,
    offered: usize,
    samples: Vec<Sample>,
}

impl Thinned {
    fn new(cap: usize) -> Self {
        Self {
            cap,
            stride: 1,
            offered: 0,
            samples: Vec::new(),
        }
    }

    fn push(&mut self, s: &Sample) {
        let index = self.offered;
        self.offered += 1;
        if self.cap == 0 || !index.is_multiple_of(self.stride) {
            return;
        }
        if self.samples.len() == self.cap {
            // Keep every other one (the multiples of twice the stride).
            let mut i = 0;
            self.samples.retain(|_| {
                i += 1;
                (i - 1) % 2 == 0
            });
            self.stride *= 2;
            if !index.is_multiple_of(self.stride) {
                return;
            }
        }
        self.samples.push(s.clone());
    }
}

/// The run on its own thread, samples to `log`.
fn run_on_thread(
    scenario: &Scenario,
    controller: ControllerKind,
    log: &mut SampleSink<'_>,
) -> Result<RunResult, SimError> {
    scenario.validate()?;
    std::thread::scope(|scope| {
        let handle = std::thread::Builder::new()
            .name(format!("kestrel-sim-{}", controller.id()))
            .stack_size(RUN_STACK_BYTES)
            .spawn_scoped(scope, || match scenario.scalar {
                Scalar::F64 => run_cascade::<f64>(scenario, controller, log),
                Scalar::F32 => run_cascade::<f32>(scenario, controller, log),
            })
            .map_err(|e| SimError::Internal(format!("cannot start the run thread: {e}")))?;
        handle
            .join()
            .unwrap_or_else(|_| Err(SimError::Internal("the run thread panicked".into())))
    })
}

/// Stack size of the thread [`run`] uses, bytes (virtual; only touched pages are used).
pub const RUN_STACK_BYTES: usize = 64 << 20;

/// The cascade settings a scenario describes, in the cascade's scalar type
/// ([`Scenario::cascade_settings`]).
///
/// MPC–SMC is the MPC–ASMC configuration with adaptation off and `smc.switching_gain` as
/// K_2 (same surface, boundary layer and K_1), as in `kestrel_asmc::AsmcSettings::smc`.
///
/// # Errors
/// As [`Scenario::cascade_settings`].
pub fn cascade_settings<T>(
    scenario: &Scenario,
    controller: ControllerKind,
) -> Result<CascadeSettings<T>, ScenarioError>
where
    T: RealField + Copy + Serialize + DeserializeOwned,
{
    scenario.cascade_settings(controller)
}

/// `kestrel::PaperFlightController<T>` in the loop: the only control law the simulator runs.
fn run_cascade<T>(
    scenario: &Scenario,
    controller: ControllerKind,
    log: &mut SampleSink<'_>,
) -> Result<RunResult, SimError>
where
    T: RealField + Copy + Serialize + DeserializeOwned,
{
    let settings = cascade_settings::<T>(scenario, controller)?;
    // Boxed: the cascade is large (QP matrices inline) and is moved into the closure.
    let mut cascade = Box::new(
        PaperFlightController::<T>::new(&settings)
            .map_err(|e| SimError::Controller(e.to_string()))?,
    );
    cascade
        .set_input_bounds(convert_bounds(&scenario.input_bounds))
        .map_err(|e| SimError::Controller(e.to_string()))?;
    let c = |x: f64| -> T { nalgebra::convert(x) };
    let c3 = |v: &Vector3<f64>| v.map(c);
    let mut reference = Reference::<T, PAPER_HORIZON>::hold(
        Vector3::zeros(),
        c(scenario.reference.yaw_deg.to_radians()),
    );
    simulate_into(scenario, controller, log, move |input| {
        if cascade.outer_due() {
            reference.preview = ReferencePreview::from_fn(|i| {
                let r = input.preview.get(i).copied().unwrap_or_default();
                (
                    c3(&Vector3::from(r.position)),
                    c3(&Vector3::from(r.velocity)),
                )
            });
        }
        let m = input.measured;
        let measured = State {
            position: c3(&m.position),
            velocity: c3(&m.velocity),
            attitude: c3(&m.attitude),
            body_rate: c3(&m.body_rate),
        };
        let out = cascade.step(&measured, &reference);
        control_output(&out)
    })
}

/// The input bounds in `T` (rounded to nearest).
fn convert_bounds<T: RealField + Copy>(b: &InputBounds<f64>) -> InputBounds<T> {
    let c = |x: f64| -> T { nalgebra::convert(x) };
    InputBounds {
        position: c(b.position),
        velocity: c(b.velocity),
        angle: c(b.angle),
        yaw: c(b.yaw),
        rate: c(b.rate),
    }
}

/// The closed loop around any per-inner-tick control law, samples kept in memory
/// (tests).
#[cfg(test)]
pub(crate) fn simulate<F>(
    scenario: &Scenario,
    controller: ControllerKind,
    control: F,
) -> Result<RunResult, SimError>
where
    F: FnMut(&ControlInput<'_>) -> ControlOutput,
{
    let mut samples = Vec::new();
    let mut result = simulate_into(
        scenario,
        controller,
        &mut |s: &Sample| {
            samples.push(s.clone());
            Ok(())
        },
        control,
    )?;
    result.samples = samples;
    Ok(result)
}

/// ‖p − p^r‖ as the metrics compute it, m.
fn position_error(position: &[f64; 3], reference: &[f64; 3]) -> f64 {
    (0..3)
        .map(|i| (position[i] - reference[i]).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The closed loop around any per-inner-tick control law: the [`Engine`] of the scenario,
/// with every `log_period` a [`Sample`] handed to `log`, the metrics accumulated and the
/// [`RunSummary`] kept over every plant step. [`RunResult::samples`] is left empty.
pub(crate) fn simulate_into<F>(
    scenario: &Scenario,
    controller: ControllerKind,
    log: &mut SampleSink<'_>,
    mut control: F,
) -> Result<RunResult, SimError>
where
    F: FnMut(&ControlInput<'_>) -> ControlOutput,
{
    let mut engine = Engine::for_scenario(scenario)?;
    let per_log = scenario.rates.plant_steps_per_log();
    let (window_start, window_end) = scenario.metric_window();
    let mut metrics = MetricsAccumulator::new(window_start, window_end);
    let mut output = ControlOutput::default();
    let mut summary = RunSummary {
        verdict: String::new(),
        completed: false,
        end_time: 0.0,
        failure: None,
        lost_control_at: None,
        max_position_error: 0.0,
        final_position_error: f64::NAN,
        max_tilt_deg: 0.0,
        in_control: false,
        max_roll_pitch_torque: 0.0,
        inner_ticks: 0,
        fault_ticks: 0,
        max_qp_iterations: 0,
        saturated_steps: 0,
        torque_variation_rate: 0.0,
        surface_sign_changes_rate: 0.0,
    };
    // Why control was lost, first time only.
    let mut loss: Option<Loss> = None;
    // Switching-activity accumulators (roll and pitch), over the inner ticks.
    let (mut torque_variation, mut sign_changes) = (0.0_f64, 0u64);
    let mut previous: Option<ControlOutput> = None;

    for k in 0.. {
        let step = engine.step(|input| {
            output = control(input);
            GeneralizedInput::from_array(output.gf)
        });
        let step = match step {
            Ok(step) => step,
            Err(failure) => {
                summary.failure = Some(failure.reason);
                break;
            }
        };
        let record = &step.record;
        let t = record.time;
        if record.inner_tick {
            summary.inner_ticks += 1;
            if output.fault != "none" {
                summary.fault_ticks += 1;
            }
            summary.max_qp_iterations = summary.max_qp_iterations.max(output.qp_iterations);
            let [_, roll, pitch, _] = output.gf;
            summary.max_roll_pitch_torque = summary.max_roll_pitch_torque.max(roll.hypot(pitch));
            if let Some(p) = &previous {
                torque_variation += (roll - p.gf[1]).abs() + (pitch - p.gf[2]).abs();
                let roll_pitch = |x: &ControlOutput| [x.sliding_surface[0], x.sliding_surface[1]];
                for (before, now) in roll_pitch(p).into_iter().zip(roll_pitch(&output)) {
                    if (before > 0.0 && now < 0.0) || (before < 0.0 && now > 0.0) {
                        sign_changes += 1;
                    }
                }
            }
            previous = Some(output);
        }
        if !record.saturation.is_empty() {
            summary.saturated_steps += 1;
        }
        summary.end_time = t;

        // Every plant step: the verdict does not depend on the logging period.
        let state = &record.state;
        let logged = k % per_log == 0;
        let reference = if logged {
            Some(engine.reference().sample(t))
        } else {
            None
        };
        let reference_position = match &reference {
            Some(r) => r.position,
            None => engine.reference().position(t),
        };
        let position = [state.position.x, state.position.y, state.position.z];
        let error = position_error(&position, &reference_position);
        let tilt = tilt_deg(&state.attitude);
        metrics.push_step_error(t, error);
        summary.final_position_error = error;
        if error.is_finite() && tilt.is_finite() {
            summary.max_position_error = summary.max_position_error.max(error);
            summary.max_tilt_deg = summary.max_tilt_deg.max(tilt);
        } else {
            summary.max_position_error = f64::NAN;
            summary.max_tilt_deg = f64::NAN;
        }
        if loss.is_none() {
            loss = if !(error.is_finite() && tilt.is_finite()) {
                Some(Loss::NonFinite)
            } else if error >= LOSS_OF_CONTROL_POSITION_ERROR {
                Some(Loss::Position)
            } else if tilt >= LOSS_OF_CONTROL_TILT_DEG {
                Some(Loss::Tilt)
            } else {
                None
            };
            if loss.is_some() {
                summary.lost_control_at = Some(t);
            }
        }

        if let Some(reference) = reference {
            let sample = Sample {
                time: t,
                position: state.position.into(),
                velocity: state.velocity.into(),
                attitude: state.attitude.into(),
                body_rate: state.body_rate.into(),
                position_ref: reference.position,
                velocity_ref: reference.velocity,
                control: output,
                disturbance: record.disturbance.to_array(),
                applied: record.applied.to_array(),
                rotor_saturation: record.saturation.bits(),
            };
            metrics.push(&sample.metric_sample());
            log(&sample).map_err(|e| SimError::Output(e.to_string()))?;
        }
        match step.end {
            None => {}
            Some(End::Completed) => {
                summary.completed = true;
                break;
            }
            Some(End::Failed(reason)) => {
                summary.failure = Some(reason);
                break;
            }
        }
    }
    if summary.end_time > 0.0 {
        summary.torque_variation_rate = torque_variation / summary.end_time;
        summary.surface_sign_changes_rate = sign_changes as f64 / summary.end_time;
    }
    summary.in_control = summary.completed
        && loss.is_none()
        && summary.max_position_error < LOSS_OF_CONTROL_POSITION_ERROR
        && summary.max_tilt_deg < LOSS_OF_CONTROL_TILT_DEG;
    summary.verdict = verdict(&summary, loss);

    Ok(RunResult {
        controller,
        scalar: scenario.scalar,
        samples: Vec::new(),
        metrics: metrics.finish(),
        summary,
    })
}

/// What crossed a loss-of-control threshold first.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Loss {
    Position,
    Tilt,
    NonFinite,
}

/// The one-line verdict of a run.
fn verdict(summary: &RunSummary, loss: Option<Loss>) -> String {
    let mut text = match (summary.in_control, summary.lost_control_at, loss) {
        (true, _, _) => "in control".to_owned(),
        (false, Some(at), Some(Loss::Position)) => format!(
            "lost control at {at:.3} s: position error ≥ {LOSS_OF_CONTROL_POSITION_ERROR} m \
             (largest {:.3} m)",
            summary.max_position_error
        ),
        (false, Some(at), Some(Loss::Tilt)) => format!(
            "lost control at {at:.3} s: tilt ≥ {LOSS_OF_CONTROL_TILT_DEG}° (largest {:.1}°)",
            summary.max_tilt_deg
        ),
        (false, Some(at), Some(Loss::NonFinite)) => {
            format!("lost control at {at:.3} s: the state is no longer finite")
        }
        _ => "not in control".to_owned(),
    };
    if let Some(failure) = &summary.failure {
        text.push_str(&format!(
            "; stopped early at {:.3} s: {failure}",
            summary.end_time
        ));
    } else if !summary.in_control {
        text.push_str(&format!(
            "; ran to the end ({:.3} s), {:.3} m from the reference there",
            summary.end_time, summary.final_position_error
        ));
    }
    text
}

#[cfg(test)]
#[allow(clippy::field_reassign_with_default, clippy::needless_range_loop)]
pub(crate) mod tests {
    use super::*;

    /// A plain cascaded PD law, only to exercise the loop in tests (the simulator's real
    /// control law is the flight controller).
    pub(crate) fn pd_law(scenario: &Scenario) -> impl FnMut(&ControlInput<'_>) -> ControlOutput {
        let v = scenario.vehicle;
        move |input: &ControlInput<'_>| {
            let s = input.measured;
            let r = input.preview[0];
            let mut a = [0.0; 3];
            for i in 0..3 {
                a[i] =
                    4.0 * (r.position[i] - s.position[i]) + 4.0 * (r.velocity[i] - s.velocity[i]);
            }
            let thrust = v.mass * (v.gravity + a[2]) - v.mass * v.gravity;
            let pitch_ref = (a[0] / v.gravity).clamp(-0.3, 0.3);
            let roll_ref = (-a[1] / v.gravity).clamp(-0.3, 0.3);
            let att_ref = [roll_ref, pitch_ref, 0.0];
            let mut torque = [0.0; 3];
            for i in 0..3 {
                torque[i] =
                    v.inertia[i] * (1000.0 * (att_ref[i] - s.attitude[i]) - 60.0 * s.body_rate[i]);
            }
            ControlOutput {
                gf: [thrust, torque[0], torque[1], torque[2]],
                acceleration_cmd: a,
                attitude_ref: att_ref,
                qp_status: "test",
                solver: "pd",
                ..ControlOutput::default()
            }
        }
    }

    fn quick_scenario() -> Scenario {
        let mut s = Scenario::default();
        s.duration = 40.0;
        s.reference.start_time = 5.0;
        s.reference.duration = 30.0;
        s.disturbances = vec![];
        s
    }

    /// A yaw reference beyond the yaw plausibility bound (50° > 0.5 rad) is rejected by the
    /// cascade on every tick: the fault reaches every logged sample and the summary.
    #[test]
    fn input_plausibility_faults_reach_the_log_and_the_summary() {
        let mut s = quick_scenario();
        s.duration = 0.5;
        s.reference.yaw_deg = 50.0;
        s.input_bounds.yaw = 0.5;
        let r = run(&s, ControllerKind::Asmc).unwrap();
        assert_eq!(r.summary.fault_ticks, r.summary.inner_ticks);
        assert!(r.samples.iter().all(|x| x.control.fault == "input"));
        // Within the bound the same scenario has no fault.
        s.input_bounds.yaw = 1.0e4;
        let r = run(&s, ControllerKind::Asmc).unwrap();
        assert_eq!(r.summary.fault_ticks, 0);
        assert!(r.samples.iter().all(|x| x.control.fault == "none"));
    }

    #[test]
    fn streaming_keeps_a_bounded_even_subset_and_the_same_results() {
        let mut s = quick_scenario();
        s.duration = 2.0;
        s.reference.start_time = 0.5;
        s.reference.duration = 1.0;
        let full = run(&s, ControllerKind::Asmc).unwrap();
        let mut rows = Vec::new();
        let streamed = run_streaming(
            &s,
            ControllerKind::Asmc,
            &mut |x: &Sample| {
                rows.push(x.time);
                Ok(())
            },
            64,
        )
        .unwrap();
        assert_eq!(rows.len(), 201);
        assert_eq!(full.samples.len(), 201);
        assert_eq!(streamed.metrics, full.metrics);
        assert_eq!(streamed.summary, full.summary);
        // 201 samples into 64 slots: every 4th, from the first.
        assert_eq!(streamed.samples.len(), 51);
        for (i, x) in streamed.samples.iter().enumerate() {
            assert_eq!(*x, full.samples[4 * i]);
        }
        // A failing sink stops the run with an error.
        let err = run_streaming(
            &s,
            ControllerKind::Asmc,
            &mut |_: &Sample| Err(std::io::Error::other("disk full")),
            0,
        )
        .unwrap_err();
        assert!(
            matches!(err, SimError::Output(ref m) if m.contains("disk full")),
            "{err}"
        );
    }

    /// 1.5 × Table II on the paper scenario: control is lost (1.33 m) between logged
    /// samples 5 s apart; the verdict and the maxima see every plant step.
    #[test]
    fn a_coarse_log_period_does_not_hide_a_loss_of_control() {
        let mut s = Scenario::paper().unwrap();
        for d in &mut s.disturbances {
            d.amplitude *= 1.5;
        }
        s.rates.log_period = 5.0;
        let r = run(&s, ControllerKind::Smc).unwrap();
        assert_eq!(r.samples.len(), 16);
        assert!(r.metrics.position_max < 0.01, "{:?}", r.metrics);
        assert!(r.summary.completed);
        assert!(!r.summary.in_control, "{:?}", r.summary);
        assert!(r.summary.max_position_error > 1.3, "{:?}", r.summary);
        assert!(r.metrics.position_max_all_steps > 1.3, "{:?}", r.metrics);
        let at = r.summary.lost_control_at.unwrap();
        assert!((25.0..45.0).contains(&at), "{at}");
        assert!(
            r.summary.verdict.starts_with("lost control at"),
            "{}",
            r.summary.verdict
        );
    }

    #[test]
    fn hover_without_disturbance_stays_put() {
        let mut s = quick_scenario();
        s.duration = 2.0;
        s.reference.start_time = 10.0;
        let r = simulate(&s, ControllerKind::Asmc, |_| ControlOutput::default()).unwrap();
        assert!(r.summary.completed);
        assert_eq!(r.samples.len(), 201);
        assert_eq!(r.summary.inner_ticks, 2001);
        let last = r.samples.last().unwrap();
        assert_eq!(last.time, 2.0);
        assert_eq!(last.position, [0.0; 3]);
        assert_eq!(r.metrics.position_max, 0.0);
    }

    #[test]
    fn disturbance_reaches_plant_input() {
        // Open loop (GF_ctrl = 0) under a thrust pulse: dGF is logged and applied as is,
        // and the vehicle climbs by the doubly integrated pulse.
        let mut s = quick_scenario();
        s.duration = 3.0;
        s.reference.start_time = 10.0;
        s.disturbances = vec![crate::scenario::DisturbancePulse {
            channel: crate::scenario::Channel::Thrust,
            onset: 1.0,
            duration: 1.0,
            amplitude: 1.504,
        }];
        let r = simulate(&s, ControllerKind::Smc, |_| ControlOutput::default()).unwrap();
        let mid = r
            .samples
            .iter()
            .find(|x| (x.time - 1.5).abs() < 1e-9)
            .unwrap();
        assert!((mid.disturbance[0] - 1.504).abs() < 1e-12);
        assert_eq!(mid.applied, mid.disturbance);
        // ∫∫ sin(π τ) dτ over the pulse and then 1 s of coasting: z(3) = 2/π · 1 + 1/π.
        let z_end = r.samples.last().unwrap().position[2];
        let expected = 2.0 / std::f64::consts::PI + 1.0 / std::f64::consts::PI;
        assert!((z_end - expected).abs() < 1e-3, "{z_end} vs {expected}");
    }

    #[test]
    fn mass_mismatch_keeps_the_physical_thrust() {
        // The controller thinks m = 1.504 kg and commands hover (U_z = 0, U_T = m g); the
        // plant is 20 % heavier, so it sinks at g (1/1.2 − 1).
        let mut s = quick_scenario();
        s.duration = 1.0;
        s.plant.mass_scale = 1.2;
        let r = simulate(&s, ControllerKind::Asmc, |_| ControlOutput::default()).unwrap();
        let z = r.samples.last().unwrap().position[2];
        let expected = 0.5 * 9.81 * (1.0 / 1.2 - 1.0);
        assert!((z - expected).abs() < 1e-6, "{z} vs {expected}");
        assert_eq!(r.samples[10].applied, [0.0; 4]);
    }

    #[test]
    fn actuator_limits_saturate_and_are_reported() {
        // Rotor limit just above the hover share (m g / 4 = 3.69 N): the cascade's climb and
        // the Table II thrust pulse push rotors into the limit.
        let mut s = quick_scenario();
        s.duration = 8.0;
        s.reference.start_time = 1.0;
        s.reference.duration = 5.0;
        s.disturbances = crate::scenario::DisturbancePulse::table2();
        s.disturbances.truncate(1);
        s.disturbances[0].onset = 2.0;
        s.actuator.enabled = true;
        s.actuator.rotor_thrust_max = 3.9;
        let r = run(&s, ControllerKind::Asmc).unwrap();
        assert!(r.summary.completed);
        assert!(r.summary.saturated_steps > 0);
        let saturated = r.samples.iter().find(|x| x.rotor_saturation != 0).unwrap();
        let total_max = 4.0 * 3.9 - s.vehicle.mass * s.vehicle.gravity;
        assert!(saturated.applied[0] - saturated.disturbance[0] <= total_max + 1e-9);
    }

    #[test]
    fn zero_order_hold_between_inner_ticks() {
        let mut s = quick_scenario();
        s.duration = 0.1;
        s.rates.inner_rate = 100.0;
        s.rates.outer_period = 0.02;
        s.rates.log_period = 0.001;
        let mut calls = 0u32;
        let r = simulate(&s, ControllerKind::Asmc, |_| {
            calls += 1;
            ControlOutput {
                gf: [f64::from(calls), 0.0, 0.0, 0.0],
                ..ControlOutput::default()
            }
        })
        .unwrap();
        assert_eq!(calls, 11);
        for x in &r.samples {
            let tick = (x.time * 100.0 + 1e-9).floor() + 1.0;
            assert_eq!(x.control.gf[0], tick, "t = {}", x.time);
        }
    }

    #[test]
    fn switching_activity_is_counted_per_inner_tick() {
        // Roll torque alternating ±0.01 N m and s_φ alternating sign every inner tick, s_θ
        // constant: |Δτ_φ| = 0.02 N m and one sign change per tick, 1000 ticks per second.
        let mut s = quick_scenario();
        s.duration = 1.0;
        let mut tick = 0u32;
        let r = simulate(&s, ControllerKind::Asmc, |_| {
            tick += 1;
            let sign = if tick.is_multiple_of(2) { 1.0 } else { -1.0 };
            ControlOutput {
                gf: [0.0, 0.01 * sign, 0.0, 0.0],
                sliding_surface: [sign, 0.5, 0.0],
                ..ControlOutput::default()
            }
        })
        .unwrap();
        assert_eq!(r.summary.inner_ticks, 1001);
        assert!((r.summary.torque_variation_rate - 20.0).abs() < 1e-9);
        assert!((r.summary.surface_sign_changes_rate - 1000.0).abs() < 1e-9);
    }

    #[test]
    fn preview_refreshes_on_outer_ticks_only() {
        let s = quick_scenario();
        let mut seen = Vec::new();
        let mut s2 = s.clone();
        s2.duration = 6.0;
        simulate(&s2, ControllerKind::Asmc, |input| {
            seen.push(input.preview[0].position[0]);
            ControlOutput::default()
        })
        .unwrap();
        // Within an outer period (20 inner ticks) the preview is the same.
        let traj = s.reference.trajectory().unwrap();
        for (i, x) in seen.iter().enumerate() {
            let outer_start = (i / 20) as f64 * 0.02;
            let expected = traj.sample(outer_start + 0.02).position[0];
            assert!((x - expected).abs() < 1e-12, "tick {i}");
        }
    }

    #[test]
    fn tracks_with_a_simple_law_and_is_deterministic() {
        let mut s = quick_scenario();
        s.duration = 15.0;
        s.reference.start_time = 2.0;
        s.reference.duration = 10.0;
        s.disturbances = crate::scenario::DisturbancePulse::table2();
        for (pulse, onset) in s.disturbances.iter_mut().zip([3.0, 6.0, 9.0]) {
            pulse.onset = onset;
        }
        s.sensor_noise.enabled = true;
        let a = simulate(&s, ControllerKind::Asmc, pd_law(&s)).unwrap();
        let b = simulate(&s, ControllerKind::Asmc, pd_law(&s)).unwrap();
        assert_eq!(a, b);
        assert!(
            a.summary.completed && a.summary.in_control,
            "{:?}",
            a.summary
        );
        assert!(a.metrics.position_rmse < 0.2, "{:?}", a.metrics);
        assert_eq!(a.metrics.samples, 1501);
        let mut s3 = s.clone();
        s3.seed = 2;
        let c = simulate(&s3, ControllerKind::Asmc, pd_law(&s3)).unwrap();
        assert_ne!(a.metrics, c.metrics);
    }

    #[test]
    fn divergence_ends_the_run_without_error() {
        let mut s = quick_scenario();
        s.duration = 10.0;
        // A huge roll torque spins the vehicle into the Euler singularity or overflow.
        let r = simulate(&s, ControllerKind::Asmc, |_| ControlOutput {
            gf: [0.0, 0.0, 50.0, 0.0],
            ..ControlOutput::default()
        })
        .unwrap();
        assert!(!r.summary.completed);
        assert!(!r.summary.in_control);
        assert!(r.summary.failure.is_some());
        assert!(r.summary.end_time < 10.0);
    }

    #[test]
    fn paper_scenario_is_the_cascade_paper_configuration() {
        let s = Scenario::paper().unwrap();
        for kind in ControllerKind::BOTH {
            let k = match kind {
                ControllerKind::Asmc => kestrel::ControllerKind::Asmc,
                ControllerKind::Smc => kestrel::ControllerKind::Smc,
            };
            assert_eq!(
                cascade_settings::<f64>(&s, kind).unwrap(),
                CascadeSettings::<f64>::paper(k),
                "{kind}"
            );
            // In f32 the file's f64 values are rounded once; `paper()` computes the
            // thrust range and the vertical floor (0.1 m g, 2 m g, 0.2 g) in f32, which
            // may differ in the last bit.
            let mut f32_settings = cascade_settings::<f32>(&s, kind).unwrap();
            let f32_paper = CascadeSettings::<f32>::paper(k);
            let (a, b) = (&mut f32_settings.flatness, &f32_paper.flatness);
            for (x, y) in [
                (&mut a.min_thrust, b.min_thrust),
                (&mut a.max_thrust, b.max_thrust),
                (
                    &mut a.min_vertical_acceleration,
                    b.min_vertical_acceleration,
                ),
            ] {
                assert!((*x - y).abs() <= f32::EPSILON * y, "{kind}: {x} vs {y}");
                *x = y;
            }
            assert_eq!(f32_settings, f32_paper, "{kind}");
        }
    }

    #[test]
    fn smc_takes_its_switching_gain_and_no_adaptation() {
        let mut s = Scenario::default();
        s.smc.switching_gain = [7.0, 8.0, 9.0];
        let smc = cascade_settings::<f64>(&s, ControllerKind::Smc).unwrap();
        assert!(!smc.attitude.adaptation.enabled);
        assert_eq!(smc.attitude.k2, Vector3::new(7.0, 8.0, 9.0));
        let asmc = cascade_settings::<f64>(&s, ControllerKind::Asmc).unwrap();
        assert!(asmc.attitude.adaptation.enabled);
        assert_eq!(asmc.attitude.k2, s.asmc.k2);
        assert_eq!(asmc.inner_ticks_per_outer, 20);
    }

    #[test]
    fn cascade_holds_hover_and_is_deterministic() {
        let mut s = quick_scenario();
        s.duration = 1.0;
        s.reference.start_time = 10.0;
        for kind in ControllerKind::BOTH {
            let a = run(&s, kind).unwrap();
            assert!(a.summary.completed && a.summary.in_control);
            assert!(a.metrics.position_max < 1e-9, "{:?}", a.metrics);
            assert_eq!(a.summary.fault_ticks, 0);
            assert_eq!(a.samples[0].control.qp_status, "optimal");
            assert_eq!(a, run(&s, kind).unwrap());
        }
    }

    #[test]
    fn smc_uses_the_fixed_gain_and_asmc_adapts() {
        let mut s = quick_scenario();
        s.duration = 12.0;
        s.disturbances = crate::scenario::DisturbancePulse::table2()
            .into_iter()
            .map(|mut p| {
                p.onset -= 20.0;
                p
            })
            .collect();
        s.disturbances.retain(|p| p.onset >= 0.0);
        let smc = run(&s, ControllerKind::Smc).unwrap();
        let asmc = run(&s, ControllerKind::Asmc).unwrap();
        let k_smc: Vec<f64> = smc
            .samples
            .iter()
            .map(|x| x.control.switching_gain[0])
            .collect();
        assert!(k_smc.iter().all(|&k| k == s.smc.switching_gain[0]));
        let last = asmc.samples.last().unwrap().control.switching_gain[0];
        assert!(last > s.asmc.k2[0], "K_eff grew: {last}");
        assert!(smc.summary.in_control && asmc.summary.in_control);
    }

    #[test]
    fn f32_cascade_runs() {
        let mut s = quick_scenario();
        s.duration = 2.0;
        s.scalar = Scalar::F32;
        let r = run(&s, ControllerKind::Asmc).unwrap();
        assert_eq!(r.scalar, Scalar::F32);
        assert!(r.summary.completed && r.summary.in_control);
    }
}
