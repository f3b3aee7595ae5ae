//! Class e: the QPs of one closed-loop run of the paper's Section IV scenario, in order.
//!
//! The run is the cascade `kestrel::FlightController` (MPC–ASMC, the paper settings with
//! the corpus weighting) against the `kestrel_plant::Quadrotor`, set up exactly as the
//! simulator's paper scenario (`kestrel_sim::scenario::Scenario::default()`): the 11th-order
//! Bezier reference, the Table II half-sine pulses added at the plant input (eq. (33)),
//! RK4 at 1 kHz, the attitude loop at 1 kHz and the MPC at `T_s = 0.02 s`, no actuator model
//! and no sensor noise. The loop is the simulator's closed-loop engine
//! (`kestrel_sim::engine::Engine`) with the cascade as its control law, recording every
//! outer tick, because the QP of each outer tick is read directly from the MPC:
//! [`kestrel_mpc::Mpc::condensed_qp`] is called with the measured state, the
//! acceleration applied since the last outer tick and the reference preview, which are
//! exactly the inputs the cascade hands to its MPC on that tick.

use kestrel::{CascadeSettings, ControllerKind, PaperFlightController, Reference};
use kestrel_asmc::AttitudeReference;
use kestrel_mpc::{ReferencePreview, TranslationalState};
use kestrel_plant::State;
use kestrel_sim::bezier::ReferenceSample;
use kestrel_sim::engine::{End, Engine};
use kestrel_sim::scenario::Scenario;
use nalgebra::Vector3;

use crate::corpus::{HORIZON, Weighting};
use crate::error::BenchError;

/// What the cascade saw and did on one outer tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OuterTick {
    /// Time, s.
    pub time: f64,
    /// Measured (here: true) plant state at the tick.
    pub state: State<f64>,
    /// Reference preview at `t + T_s … t + N T_s`.
    pub preview: ReferencePreview<f64, HORIZON>,
    /// Acceleration applied since the previous outer tick (the `u_prev` of eq. (10)), m/s².
    pub last_acceleration: Vector3<f64>,
    /// The MPC's acceleration command of this tick, m/s².
    pub acceleration: Vector3<f64>,
    /// The attitude reference the flatness mapping produced on this tick (eq. (11)–(13)).
    pub attitude_reference: AttitudeReference<f64>,
    /// QP iterations the cascade's own solve reported (`None` on an MPC fault).
    pub mpc_iterations: Option<usize>,
}

impl OuterTick {
    /// The translational part of the state, as the MPC sees it.
    pub fn translational(&self) -> TranslationalState<f64> {
        TranslationalState::new(self.state.position, self.state.velocity)
    }
}

/// One closed-loop run of the paper scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct ClosedLoopRun {
    /// Every outer tick, in order.
    pub ticks: Vec<OuterTick>,
    /// Largest position error ‖p − p^r‖ over the run (plant steps), m.
    pub max_position_error: f64,
    /// Inner ticks that reported a fault.
    pub fault_ticks: usize,
}

fn preview_from(samples: &[ReferenceSample]) -> ReferencePreview<f64, HORIZON> {
    ReferencePreview::from_fn(|i| {
        let s = samples.get(i).copied().unwrap_or_default();
        (Vector3::from(s.position), Vector3::from(s.velocity))
    })
}

/// Runs the paper scenario with the MPC weighting `weighting`, for `duration` seconds
/// (`None`: the scenario's 75 s).
///
/// # Errors
/// [`BenchError::ClosedLoop`] when the scenario, the plant or the controller reject their
/// parameters, or the plant integration fails.
pub fn run_paper_scenario(
    weighting: Weighting,
    duration: Option<f64>,
) -> Result<ClosedLoopRun, BenchError> {
    let scenario = Scenario::default();
    let fail =
        |what: &str, e: &dyn std::fmt::Display| BenchError::ClosedLoop(format!("{what}: {e}"));
    scenario.validate().map_err(|e| fail("scenario", &e))?;
    let trajectory = scenario
        .reference
        .trajectory()
        .map_err(|e| fail("reference", &e))?;
    let duration = duration.unwrap_or(scenario.duration);
    let steps = (duration / scenario.rates.plant_step).round() as usize;
    let mut engine = Engine::new(&scenario, trajectory, steps).map_err(|e| fail("scenario", &e))?;

    let rates = scenario.rates;
    let mut settings = CascadeSettings::<f64>::paper(ControllerKind::Asmc);
    settings.mpc = weighting.mpc_settings();
    settings.mpc.sample_time = rates.outer_period;
    let per_outer = u32::try_from(rates.inner_ticks_per_outer())
        .map_err(|_| BenchError::ClosedLoop("inner ticks per outer tick overflow".into()))?;
    settings.inner_ticks_per_outer = per_outer;
    let mut controller =
        PaperFlightController::<f64>::new(&settings).map_err(|e| fail("controller", &e))?;

    let yaw = scenario.reference.yaw_deg.to_radians();
    let start = engine.state().position;
    let mut reference = Reference::hold(start, yaw);
    let mut last_acceleration = Vector3::zeros();
    let per_tick = rates.plant_steps_per_inner() * per_outer as usize;
    let mut run = ClosedLoopRun {
        ticks: Vec::with_capacity(engine.steps() / per_tick.max(1) + 1),
        max_position_error: 0.0,
        fault_ticks: 0,
    };
    while !engine.finished() {
        let step = engine
            .step(|input| {
                if input.outer {
                    reference.preview = preview_from(input.preview);
                }
                let out = controller.step(input.measured, &reference);
                if !out.faults.is_empty() {
                    run.fault_ticks += 1;
                }
                if out.outer_ran {
                    let r = &out.outer.reference;
                    run.ticks.push(OuterTick {
                        time: input.time,
                        state: *input.measured,
                        preview: reference.preview,
                        last_acceleration,
                        acceleration: out.outer.acceleration,
                        attitude_reference: AttitudeReference::new(
                            Vector3::new(r.roll, r.pitch, r.yaw),
                            Vector3::new(r.roll_rate, r.pitch_rate, r.yaw_rate),
                        ),
                        mpc_iterations: out.outer.mpc.map(|d| d.iterations),
                    });
                    last_acceleration = out.outer.acceleration;
                }
                out.command
            })
            .map_err(|e| fail("closed loop", &e.reason))?;
        let record = &step.record;
        let target = engine.reference().sample(record.time).position;
        let error = (record.state.position - Vector3::from(target)).norm();
        run.max_position_error = run.max_position_error.max(error);
        if let Some(End::Failed(reason)) = step.end {
            return Err(fail("closed loop", &reason));
        }
    }
    Ok(run)
}
