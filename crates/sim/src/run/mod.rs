//! One closed-loop run: the cascade against the QDrone2 plant. No I/O here.
//!
//! [`run`] builds the flight controller of the scenario and drives the closed-loop
//! [`Engine`](crate::engine::Engine) with it (plant, actuators, the eq. (33) pulses and the
//! sensor model live there). Every `log_period` the signals are recorded in a [`Sample`];
//! the metrics of eq. (34)–(36) are computed from exactly those samples inside the
//! scenario's window.
//!
//! Here: the errors, the result, [`run`] and the cascade it flies. The loop itself (logging,
//! metrics, summary and verdict over every plant step) is in `closed_loop.rs`;
//! [`run_streaming`] and its thinned sample buffer are in `stream.rs`.

mod closed_loop;
mod stream;
#[cfg(test)]
#[allow(clippy::field_reassign_with_default, clippy::needless_range_loop)]
pub(crate) mod tests;

use std::fmt;

use kestrel::kestrel_mpc::TranslationalState;
use kestrel::{
    CascadeSettings, InputBounds, PAPER_HORIZON, PaperFlightController, Reference, ReferencePreview,
};
use kestrel_plant::{PlantError, State};
use nalgebra::{RealField, SVector, Vector3};
use serde::Serialize;
use serde::de::DeserializeOwned;

#[cfg(test)]
pub(crate) use self::closed_loop::simulate;
use self::closed_loop::simulate_into;
pub use self::stream::{SampleSink, run_streaming};
use crate::metrics::Metrics;
pub use crate::record::{ControlOutput, MeasuredState, MpcPlan, RunSummary, Sample};
use crate::record::{PLAN_LEN, control_output, f};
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
    let mut driver = CascadeDriver::<T>::new(scenario, controller)?;
    let yaw = [scenario.reference.yaw_deg.to_radians(), 0.0];
    simulate_into(scenario, controller, log, move |input| {
        driver.tick(
            input.time,
            input.measured,
            |i| {
                let r = input.preview.get(i).copied().unwrap_or_default();
                (r.position, r.velocity)
            },
            yaw,
        )
    })
}

/// The flight controller of a scenario and the reference it is handed, ticked with f64
/// data: what the simulator's closed loop and the replay of a recorded flight
/// ([`crate::replay`]) both run, so a replay runs exactly the simulator's code.
#[derive(Debug)]
pub struct CascadeDriver<T: RealField + Copy> {
    // Boxed: the cascade is large (QP matrices inline) and is moved into closures.
    cascade: Box<PaperFlightController<T>>,
    reference: Reference<T, PAPER_HORIZON>,
    latency: T,
    plan: Option<std::sync::Arc<MpcPlan>>,
}

impl<T> CascadeDriver<T>
where
    T: RealField + Copy + Serialize + DeserializeOwned,
{
    /// The cascade of `scenario` with the inner law `controller`, and its input bounds.
    ///
    /// # Errors
    /// The scenario's settings or the controller reject them.
    pub fn new(scenario: &Scenario, controller: ControllerKind) -> Result<Self, SimError> {
        let settings = cascade_settings::<T>(scenario, controller)?;
        let mut cascade = Box::new(
            PaperFlightController::<T>::new(&settings)
                .map_err(|e| SimError::Controller(e.to_string()))?,
        );
        cascade
            .set_input_bounds(convert_bounds(&scenario.input_bounds))
            .map_err(|e| SimError::Controller(e.to_string()))?;
        Ok(Self {
            cascade,
            reference: Reference::hold(Vector3::zeros(), T::zero()),
            latency: settings.delays.latency,
            plan: None,
        })
    }

    /// Whether the next tick runs the outer loop (and reads the preview).
    pub fn outer_due(&self) -> bool {
        self.cascade.outer_due()
    }

    /// One inner tick at `time` (s) with the measured state: on an outer tick the preview
    /// is refreshed from `preview(i)` (position and velocity at `t + (i + 1) T_s`, m and
    /// m/s) and the yaw command `[ψ_d ψ̇_d]` (rad, rad/s) from `yaw`. Returns the tick's
    /// record with the MPC's plan (held between outer ticks).
    pub fn tick<P>(
        &mut self,
        time: f64,
        measured: &State<f64>,
        preview: P,
        yaw: [f64; 2],
    ) -> ControlOutput
    where
        P: Fn(usize) -> ([f64; 3], [f64; 3]),
    {
        let c = |x: f64| -> T { nalgebra::convert(x) };
        let c3 = |v: &Vector3<f64>| v.map(c);
        let mut given = None;
        if self.cascade.outer_due() {
            let mut samples = ([[0.0; 3]; PLAN_LEN], [[0.0; 3]; PLAN_LEN]);
            for (i, (p, v)) in samples.0.iter_mut().zip(samples.1.iter_mut()).enumerate() {
                (*p, *v) = preview(i);
            }
            self.reference.preview = ReferencePreview::from_fn(|i| {
                let (position, velocity) = match (samples.0.get(i), samples.1.get(i)) {
                    (Some(p), Some(v)) => (*p, *v),
                    _ => preview(i),
                };
                (c3(&Vector3::from(position)), c3(&Vector3::from(velocity)))
            });
            given = Some(samples);
            self.reference.yaw = c(yaw[0]);
            self.reference.yaw_rate = c(yaw[1]);
        }
        let m = measured;
        let measured = State {
            position: c3(&m.position),
            velocity: c3(&m.velocity),
            attitude: c3(&m.attitude),
            body_rate: c3(&m.body_rate),
        };
        let applied = self.cascade.outer_loop().applied_acceleration();
        let out = self.cascade.step(&measured, &self.reference);
        let mut record = control_output(&out);
        record.yaw_reference = [f(self.reference.yaw), f(self.reference.yaw_rate)];
        if out.outer_ran {
            let mut plan = mpc_plan(&self.cascade, &measured, &applied, self.latency, time);
            if let Some((position, velocity)) = given {
                plan.reference_position = position;
                plan.reference_velocity = velocity;
            }
            self.plan = Some(std::sync::Arc::new(plan));
        }
        record.plan = self.plan.clone();
        record
    }
}

/// The MPC's plan after an outer tick: its planned inputs and the states the prediction
/// model gives for them from the state it planned from (the measurement, or with the
/// estimator on its filtered state moved over the latency with the acceleration applied
/// before the tick, `applied`). Read from the cascade; changes nothing.
pub(crate) fn mpc_plan<T: RealField + Copy>(
    cascade: &PaperFlightController<T>,
    measured: &State<T>,
    applied: &Vector3<T>,
    latency: T,
    time: f64,
) -> MpcPlan {
    let outer = cascade.outer_loop();
    let planning = match outer.estimator() {
        Some(estimator) => estimator.predicted(applied, latency),
        None => TranslationalState::new(measured.position, measured.velocity),
    };
    let inputs = cascade.mpc().planned_inputs();
    let stacked = SVector::<T, { 3 * PAPER_HORIZON }>::from_fn(|i, _| {
        inputs
            .get(i / PAPER_HORIZON)
            .map_or_else(T::zero, |axis| axis[i % PAPER_HORIZON])
    });
    let prediction = cascade.mpc().condensing().predict(&planning, &stacked);
    let mut plan = MpcPlan {
        time,
        sample_time: f(cascade.mpc().settings().sample_time),
        ..MpcPlan::default()
    };
    let steps = plan
        .position
        .iter_mut()
        .zip(plan.velocity.iter_mut())
        .zip(plan.acceleration.iter_mut())
        .zip(prediction.position.iter().zip(&prediction.velocity));
    for (k, (((position, velocity), acceleration), (p, v))) in steps.enumerate() {
        *position = p.map(f).into();
        *velocity = v.map(f).into();
        *acceleration = [0, 1, 2].map(|a| inputs.get(a).map_or(f64::NAN, |u| f(u[k])));
    }
    plan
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
