//! Instruction and stack budgets of the controller code, ticked in `f32` on the Cortex-M4F.
//!
//! Every workload reports `<name>_ticks`, `<name>_instructions_median`,
//! `<name>_instructions_worst` and `<name>_stack_bytes`. (The library calls of a tick are
//! counted on the `golden` image.)
//!
//! - `plant_rk4`: one RK4 step of the QDrone2 rigid body, eq. (4) (the model the
//!   controller crates share; the simulator integrates it at 1 kHz).
//! - `asmc_tick`, `smc_tick`: one inner tick of the attitude controller, eq. (14)-(21),
//!   with adaptation (MPC-ASMC) and without (the MPC-SMC baseline), in closed loop with the
//!   f32 plant on the target: roll/pitch references sweeping +-0.2 rad and a half-sine roll
//!   torque pulse of 1.3 N m (Table II's amplitude) that drives the adaptation.
//! - `inner_tick`, `outer_tick`: one call of `kestrel::FlightController::step` (the paper's
//!   MPC-ASMC, `N = 20`, 1 kHz inner rate) without and with the outer loop (MPC with its QP
//!   and the flatness mapping, then the attitude step); `cascade_stack_bytes` is the peak
//!   stack of either. Closed loop with the f32 plant: an 8 s flight from hover at
//!   `[0 0 1]` m to `[3 4 1.5]` m (minimum-jerk, 5 s) with the three half-sine pulses of
//!   Table II (amplitudes and 1.5 s duration as in the paper, onsets at 1, 3 and 5 s).
//!   Also `outer_tick_qp_iterations_worst`, `outer_tick_fallback_solves` (ADMM answers),
//!   the worst outer tick without and with active-set iterations, and
//!   `cascade_state_bytes`, the size of the `PaperFlightController<f32>` object.
//! - `construction_instructions`, `construction_stack_bytes`: configuring the object in a
//!   static, as firmware should: a `static` initialized with `PaperFlightController::EMPTY`
//!   (all zero bytes, in `.bss`), then `reinit` (validation, condensing, QP
//!   factorizations) in place.
//! - `step_...`: the same figures for a 2 m reference step in x at 0.2 s from hover (no
//!   disturbances, 4 s): the preview jumps, the acceleration saturates over much of the
//!   horizon, and the active set needs many iterations: the stress case of the outer tick.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use kestrel::kestrel_qp::SolverKind;
use static_cell::ConstStaticCell;

use kestrel::kestrel_mpc::MpcError;
use kestrel::{
    CascadeSettings, ControllerKind, Faults, PaperFlightController, Reference, ReferencePreview,
};
use kestrel_asmc::{AsmcSettings, AttitudeController, AttitudeReference};
use kestrel_firmware::clock::InstructionClock;
use kestrel_firmware::stats::TickStats;
use kestrel_firmware::stress;
use kestrel_firmware::workload::Meter;
use kestrel_firmware::workload::Workload;
use kestrel_firmware::{EXIT_OK, fail, report, stack};
use kestrel_plant::{
    Channel, DisturbanceSchedule, GeneralizedInput, HalfSinePulse, Quadrotor, State,
};
use nalgebra::Vector3;

/// Inner-loop and plant step (s): 1 kHz.
const DT: f32 = 1.0e-3;
/// Plant steps measured.
const PLANT_TICKS: usize = 400;
/// Attitude-loop ticks per controller variant (3 s at 1 kHz).
const ATTITUDE_TICKS: usize = 3000;

fn plant_rk4(clock: &mut InstructionClock) {
    let plant = Quadrotor::<f32>::qdrone2();
    let mut state = State::hover_at(Vector3::new(0.0, 0.0, 1.0));
    let mut work = Workload::<PLANT_TICKS>::new("plant_rk4");
    for k in 0..PLANT_TICKS {
        // A slow torque oscillation so that the attitude (the sin/cos arguments) changes.
        let phase = k as f32 * 0.05;
        let input = GeneralizedInput {
            thrust: 0.5,
            torque: Vector3::new(0.01 * libm::sinf(phase), 0.01 * libm::cosf(phase), 0.001),
        };
        let step = work.tick(clock, || plant.step(&mut state, &input, DT));
        if let Err(e) = step {
            fail(format_args!("plant step {k} failed: {e}"))
        }
    }
    work.report();
}

/// Roll/pitch reference: sweeps of +-0.2 rad (0.5 Hz roll, 0.7 Hz pitch) with their rates.
fn attitude_reference(t: f32) -> AttitudeReference<f32> {
    let (wr, wp) = (core::f32::consts::PI, 1.4 * core::f32::consts::PI);
    AttitudeReference::new(
        Vector3::new(0.2 * libm::sinf(wr * t), 0.2 * libm::sinf(wp * t), 0.0),
        Vector3::new(
            0.2 * wr * libm::cosf(wr * t),
            0.2 * wp * libm::cosf(wp * t),
            0.0,
        ),
    )
}

/// Half-sine roll torque pulse (N m) from 0.5 s to 2.0 s.
fn roll_pulse(t: f32) -> f32 {
    let (onset, duration) = (0.5, 1.5);
    if t > onset && t < onset + duration {
        1.3 * libm::sinf(core::f32::consts::PI * (t - onset) / duration)
    } else {
        0.0
    }
}

fn attitude_loop(clock: &mut InstructionClock, name: &'static str, settings: AsmcSettings<f32>) {
    let plant = Quadrotor::<f32>::qdrone2();
    let Ok(mut controller) = AttitudeController::new(settings, plant.vehicle().inertia) else {
        fail(format_args!("{name}: invalid settings"))
    };
    let mut state = State::hover_at(Vector3::new(0.0, 0.0, 1.0));
    let mut work = Workload::<ATTITUDE_TICKS>::new(name);
    for k in 0..ATTITUDE_TICKS {
        let t = k as f32 * DT;
        let reference = attitude_reference(t);
        let (attitude, body_rate) = (state.attitude, state.body_rate);
        let out = work.tick(clock, || {
            controller.step(attitude, body_rate, &reference, DT)
        });
        if let Some(fault) = out.fault {
            fail(format_args!("{name} tick {k}: {fault}"))
        }
        // eq. (33): the disturbance enters at the plant input.
        let input = GeneralizedInput {
            thrust: 0.0,
            torque: out.torque + Vector3::new(roll_pulse(t), 0.0, 0.0),
        };
        if let Err(e) = plant.step(&mut state, &input, DT) {
            fail(format_args!("{name} plant step {k}: {e}"))
        }
    }
    // The loop must have tracked: a controller that diverged would make the figures moot.
    // (Integers only in messages: float formatting would add its code to the flash figure.)
    let error = (state.attitude - attitude_reference(ATTITUDE_TICKS as f32 * DT).attitude).abs();
    if error.x.is_nan() || error.y.is_nan() || error.x >= 0.1 || error.y >= 0.1 {
        let mrad = |x: f32| (x * 1000.0) as i32;
        fail(format_args!(
            "{name}: attitude not tracked, final roll/pitch error {}/{} mrad",
            mrad(error.x),
            mrad(error.y)
        ))
    }
    work.report();
}

/// Cascade run length: 8 s at 1 kHz.
const CASCADE_TICKS: usize = 8000;
/// Start and end of the cascade's flight (m), and its timing (s).
const START: [f32; 3] = [0.0, 0.0, 1.0];
const GOAL: [f32; 3] = [3.0, 4.0, 1.5];
const MOVE_ONSET: f32 = 0.5;
const MOVE_DURATION: f32 = 5.0;

/// Minimum-jerk move from `START` to `GOAL`: position and velocity at `t`.
fn flight_reference(t: f32) -> (Vector3<f32>, Vector3<f32>) {
    let tau = ((t - MOVE_ONSET) / MOVE_DURATION).clamp(0.0, 1.0);
    let s = tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau);
    let ds = 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / MOVE_DURATION;
    let start = Vector3::from(START);
    let span = Vector3::from(GOAL) - start;
    (start + span * s, span * ds)
}

/// A 2 m reference step in x at `STEP_TIME`: the preview jumps, the MPC saturates the
/// acceleration over much of the horizon and the active set works hardest.
fn step_reference(t: f32) -> (Vector3<f32>, Vector3<f32>) {
    step_of(t, STEP_SIZE)
}
fn large_step_reference(t: f32) -> (Vector3<f32>, Vector3<f32>) {
    step_of(t, LARGE_STEP_SIZE)
}
fn step_of(t: f32, size: f32) -> (Vector3<f32>, Vector3<f32>) {
    let start = Vector3::from(START);
    let goal = if t >= STEP_TIME {
        start + Vector3::new(size, 0.0, 0.0)
    } else {
        start
    };
    (goal, Vector3::zeros())
}
const STEP_TIME: f32 = 0.2;
const STEP_SIZE: f32 = 2.0;
const LARGE_STEP_SIZE: f32 = 10.0;
/// Step-response run length: 4 s at 1 kHz (8 s for the 10 m step).
const STEP_TICKS: usize = 4000;
/// The outer tick's work budget of the budgeted runs (`MpcSettings::iteration_budget`):
/// QP iterations per tick, summed over the axes.
const OUTER_BUDGET: usize = 4;

/// Which closed-loop cascade run.
struct CascadeRun {
    /// Prefix of the figures (`""` for the flight, `"step_"` for the step).
    prefix: &'static str,
    ticks: usize,
    reference: fn(f32) -> (Vector3<f32>, Vector3<f32>),
    /// Table II pulses at 1, 3 and 5 s.
    disturbed: bool,
    goal: Vector3<f32>,
    /// `MpcSettings::iteration_budget` of the run.
    budget: Option<usize>,
}

fn cascade(
    clock: &mut InstructionClock,
    controller: &mut PaperFlightController<f32>,
    run: &CascadeRun,
) {
    let p = run.prefix;
    let mut settings = CascadeSettings::<f32>::paper(ControllerKind::Asmc);
    settings.mpc.iteration_budget = run.budget;
    if controller.reinit(&settings).is_err() {
        fail(format_args!("cascade: invalid paper settings"))
    }
    let plant = Quadrotor::<f32>::qdrone2();
    let mut disturbances = DisturbanceSchedule::<f32, 3>::default();
    let pulses = [
        (Channel::Thrust, 1.0, 3.25),
        (Channel::RollTorque, 3.0, 1.30),
        (Channel::PitchTorque, 5.0, 1.30),
    ];
    for (channel, onset, amplitude) in pulses.into_iter().filter(|_| run.disturbed) {
        let pushed = HalfSinePulse::new(channel, onset, 1.5, amplitude)
            .and_then(|pulse| disturbances.push(pulse));
        if pushed.is_err() {
            fail(format_args!("cascade: invalid disturbance pulse"))
        }
    }
    let sample_time = settings.mpc.sample_time;
    let dt = controller.inner_period();
    let mut state = State::hover_at(Vector3::from(START));
    let mut meter = Meter::new("cascade");
    let mut inner = TickStats::<CASCADE_TICKS>::new();
    let mut outer = TickStats::<{ CASCADE_TICKS / 20 + 1 }>::new();
    let (mut qp_iterations_worst, mut fallback_solves, mut budget_exhausted) = (0usize, 0u64, 0u64);
    // Tracking: RMS distance to the reference over the run (the price of the budget).
    let mut squared_error = 0.0f32;
    // Worst outer tick whose QP needed no active-set iteration, and one that needed some.
    let (mut worst_no_iteration, mut worst_iterating) = (0u32, 0u32);
    for k in 0..run.ticks.min(CASCADE_TICKS) {
        let t = k as f32 * dt;
        let reference = Reference {
            preview: ReferencePreview::from_fn(|i| {
                (run.reference)(t + (i as f32 + 1.0) * sample_time)
            }),
            yaw: 0.0,
            yaw_rate: 0.0,
        };
        let measured = state;
        let error = (state.position - (run.reference)(t).0).norm();
        squared_error += error * error;
        let (out, instructions) =
            meter.tick(clock, None, || controller.step(&measured, &reference));
        if out.outer_ran {
            outer.record(instructions);
            if let Some(mpc) = out.outer.mpc {
                qp_iterations_worst = qp_iterations_worst.max(mpc.iterations);
                if mpc.iterations == 0 {
                    worst_no_iteration = worst_no_iteration.max(instructions);
                } else {
                    worst_iterating = worst_iterating.max(instructions);
                }
                fallback_solves += u64::from(mpc.solver == SolverKind::Admm);
            }
        } else {
            inner.record(instructions);
        }
        // A spent budget is reported (counted below); any other fault fails the run.
        let spent = out.faults.mpc == Some(MpcError::BudgetExhausted);
        budget_exhausted += u64::from(spent);
        let faults = Faults {
            mpc: out.faults.mpc.filter(|_| !spent),
            ..out.faults
        };
        if !faults.is_empty() {
            fail(format_args!("cascade tick {k}: fault {:?}", out.faults))
        }
        // eq. (33): the disturbance enters at the plant input.
        let input = out.command + disturbances.at(t);
        if let Err(e) = plant.step(&mut state, &input, dt) {
            fail(format_args!("cascade plant step {k}: {e}"))
        }
    }
    // The flight must have reached the goal: a diverged loop would make the figures moot.
    let miss = (state.position - run.goal).norm();
    if miss.is_nan() || miss >= 0.25 {
        fail(format_args!(
            "{p}cascade: ended {} mm from the goal",
            (miss * 1000.0) as i32
        ))
    }
    // A figure name that did not fit would be reported under a truncated name.
    let name = |n: &str| -> heapless::String<96> {
        let mut s = heapless::String::new();
        if s.push_str(p).is_err() || s.push_str(n).is_err() {
            fail(format_args!("figure name {p}{n} is too long"))
        }
        s
    };
    inner.report(&name("inner_tick"));
    outer.report(&name("outer_tick"));
    report::figure(&name("cascade_stack_bytes"), meter.stack_peak() as u64);
    report::figure(
        &name("outer_tick_qp_iterations_worst"),
        qp_iterations_worst as u64,
    );
    report::figure(&name("outer_tick_fallback_solves"), fallback_solves);
    report::figure(&name("outer_tick_budget_exhausted"), budget_exhausted);
    let rms = libm::sqrtf(squared_error / run.ticks as f32);
    report::figure(&name("tracking_rms_um"), (rms * 1.0e6) as u64);
    report::figure(
        &name("outer_tick_instructions_worst_without_qp_iteration"),
        u64::from(worst_no_iteration),
    );
    report::figure(
        &name("outer_tick_instructions_worst_with_qp_iterations"),
        u64::from(worst_iterating),
    );
}

/// Where [`construction`] builds the cascade: a static with a `const` initializer, as
/// firmware keeps it. [`PaperFlightController::EMPTY`] is all zero bytes, so the static is
/// in `.bss` (`budget_data_bytes` stays 0).
static CONTROLLER: ConstStaticCell<PaperFlightController<f32>> =
    ConstStaticCell::new(PaperFlightController::<f32>::EMPTY);

/// The construction of the cascade in its static: `reinit` (validation, condensing, the
/// QP factorizations) on the placeholder, measured for instructions and peak stack.
fn construction(clock: &mut InstructionClock, controller: &mut PaperFlightController<f32>) {
    let settings = CascadeSettings::<f32>::paper(ControllerKind::Asmc);
    let painted = stack::Painted::below_sp(CONSTRUCTION_STACK_WINDOW);
    let measured = clock.measure(|| controller.reinit(&settings));
    let Some(stack_bytes) = painted.high_water() else {
        fail(format_args!(
            "construction overflowed the {CONSTRUCTION_STACK_WINDOW}-byte stack window"
        ))
    };
    let Ok((built, instructions)) = measured else {
        fail(format_args!("construction: SysTick overflow"))
    };
    if built.is_err() {
        fail(format_args!(
            "construction: the paper settings were rejected"
        ))
    }
    report::figure("construction_instructions", u64::from(instructions));
    report::figure("construction_stack_bytes", stack_bytes as u64);
}
/// The outer tick on inputs chosen to be hard, with the work budget: the `qp-worst`
/// search's inputs (`firmware/src/stress.rs`, most QP iterations of a cold tick inside the
/// flight envelope), the same with the last acceleration at the other end of the box, a
/// non-finite state and a reference kilometres away. Each from a reset controller.
fn stress(clock: &mut InstructionClock, controller: &mut PaperFlightController<f32>) {
    let mut settings = CascadeSettings::<f32>::paper(ControllerKind::Asmc);
    settings.mpc.iteration_budget = Some(OUTER_BUDGET);
    if controller.reinit(&settings).is_err() {
        fail(format_args!("stress: invalid paper settings"))
    }
    let v3 = |a: [f32; 3]| Vector3::new(a[0], a[1], a[2]);
    let mut cases: heapless::Vec<(State<f32>, Reference<f32, 20>, Vector3<f32>), 8> =
        heapless::Vec::new();
    for input in [&stress::WORST_TICK, &stress::WORST_AXIS] {
        let state = State {
            velocity: v3(input.velocity),
            ..State::hover_at(v3(input.position))
        };
        let reference = Reference {
            preview: ReferencePreview::from_fn(|i| {
                (
                    v3(input.reference_position[i]),
                    v3(input.reference_velocity[i]),
                )
            }),
            yaw: 0.0,
            yaw_rate: 0.0,
        };
        let last = v3(input.last_acceleration);
        let _ = cases.push((state, reference, last));
        let _ = cases.push((state, reference, -last));
    }
    let hover = State::hover_at(Vector3::from(START));
    let far = Reference::hold(Vector3::new(5000.0, -5000.0, 1000.0), 0.0);
    let _ = cases.push((hover, far, Vector3::zeros()));
    let nan = State {
        position: Vector3::new(f32::NAN, 0.0, 1.0),
        ..hover
    };
    let _ = cases.push((
        nan,
        Reference::hold(Vector3::from(START), 0.0),
        Vector3::zeros(),
    ));
    let mut meter = Meter::new("stress");
    let mut outer = TickStats::<8>::new();
    let mut iterations_worst = 0usize;
    for (state, reference, last) in &cases {
        controller.reset();
        let (outer_loop, _) = controller.split_mut();
        if outer_loop.set_last_acceleration(*last).is_err() {
            fail(format_args!("stress: a non-finite last acceleration"))
        }
        let (out, instructions) = meter.tick(clock, None, || outer_loop.tick(state, reference));
        outer.record(instructions);
        if let Some(mpc) = out.decision.mpc {
            iterations_worst = iterations_worst.max(mpc.iterations);
        }
        let a = out.decision.acceleration;
        if !a.iter().all(|x| x.is_finite() && x.abs() <= 4.0) {
            fail(format_args!("stress: acceleration {a:?} outside the box"))
        }
    }
    outer.report("stress_outer_tick");
    report::figure(
        "stress_outer_tick_qp_iterations_worst",
        iterations_worst as u64,
    );
    report::figure("stress_cascade_stack_bytes", meter.stack_peak() as u64);
}

const CONSTRUCTION_STACK_WINDOW: usize = 64 * 1024;

#[entry]
fn main() -> ! {
    let mut clock = kestrel_firmware::start();
    let controller = CONTROLLER.take();
    construction(&mut clock, controller);
    let runs = [
        CascadeRun {
            prefix: "",
            ticks: CASCADE_TICKS,
            reference: flight_reference,
            disturbed: true,
            goal: Vector3::from(GOAL),
            budget: Some(OUTER_BUDGET),
        },
        CascadeRun {
            prefix: "step_",
            ticks: STEP_TICKS,
            reference: step_reference,
            disturbed: false,
            goal: Vector3::from(START) + Vector3::new(STEP_SIZE, 0.0, 0.0),
            budget: Some(OUTER_BUDGET),
        },
        CascadeRun {
            prefix: "large_step_",
            ticks: CASCADE_TICKS,
            reference: large_step_reference,
            disturbed: false,
            goal: Vector3::from(START) + Vector3::new(LARGE_STEP_SIZE, 0.0, 0.0),
            budget: Some(OUTER_BUDGET),
        },
        CascadeRun {
            prefix: "unbounded_step_",
            ticks: STEP_TICKS,
            reference: step_reference,
            disturbed: false,
            goal: Vector3::from(START) + Vector3::new(STEP_SIZE, 0.0, 0.0),
            budget: None,
        },
    ];
    for run in &runs {
        cascade(&mut clock, controller, run);
    }
    stress(&mut clock, controller);
    // RAM the controller object itself occupies (QP matrices, factors, warm start, estimates).
    let state_bytes = core::mem::size_of::<PaperFlightController<f32>>();
    report::figure("cascade_state_bytes", state_bytes as u64);
    plant_rk4(&mut clock);
    attitude_loop(&mut clock, "asmc_tick", AsmcSettings::asmc());
    attitude_loop(&mut clock, "smc_tick", AsmcSettings::smc());
    report::exit(EXIT_OK)
}
