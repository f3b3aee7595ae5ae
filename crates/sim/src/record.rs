//! The simulator's typed records: what one logged instant holds ([`Sample`]), what the
//! cascade produced on an inner tick ([`ControlOutput`]), and how a whole run went
//! ([`RunSummary`]). The engine produces them, the reports (CSV, JSON, Markdown, figures)
//! read them.

use std::sync::Arc;

use kestrel::TickOutput;
use kestrel::kestrel_qp::{SolverKind, Status};
use nalgebra::{RealField, Vector3};
use serde::{Deserialize, Serialize};

use crate::metrics::MetricSample;

/// One logged instant. Angles in rad, rates in rad/s, GF entries in N and N m.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Time, s.
    pub time: f64,
    /// True position p, m.
    pub position: [f64; 3],
    /// True velocity v, m/s.
    pub velocity: [f64; 3],
    /// True Euler attitude η = [φ θ ψ], rad.
    pub attitude: [f64; 3],
    /// True body rate ω = [p q r], rad/s.
    pub body_rate: [f64; 3],
    /// Position reference p^r at this time, m.
    pub position_ref: [f64; 3],
    /// Velocity reference v^r at this time, m/s.
    pub velocity_ref: [f64; 3],
    /// What the controller last produced (held since its last inner tick).
    pub control: ControlOutput,
    /// Generalized-input disturbance dGF of eq. (33).
    pub disturbance: [f64; 4],
    /// GF reaching the plant: actuator output plus dGF (U_z relative to the controller's
    /// hover thrust, like the command).
    pub applied: [f64; 4],
    /// Rotor saturation bitmask of the actuator model (0 when off).
    pub rotor_saturation: u8,
    /// Inertial force of the `[[wind]]` forces on the plant, N.
    pub wind: [f64; 3],
    /// The plant's true translational acceleration `p̈`, eq. (4) with what reached the plant,
    /// m/s² (NaN when the plant could not evaluate it).
    pub acceleration: [f64; 3],
    /// The state the controller was given on its last inner tick (the true state through
    /// the sensor model: noise and latency), what a replay feeds the cascade.
    pub measured: MeasuredState,
}

/// A measured state as the cascade receives it (SI units, Euler angles Z-Y-X).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MeasuredState {
    /// Position p, m.
    pub position: [f64; 3],
    /// Velocity v, m/s.
    pub velocity: [f64; 3],
    /// Euler attitude η = [φ θ ψ], rad.
    pub attitude: [f64; 3],
    /// Body rate ω = [p q r], rad/s.
    pub body_rate: [f64; 3],
}

/// The MPC's plan of one outer tick: the input sequence of eq. (10) and the states the
/// prediction model, eq. (8)–(9), gives for it from the state the MPC planned from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MpcPlan {
    /// Time of the outer tick that made the plan, s.
    pub time: f64,
    /// The MPC's sample time T_s, the spacing of the plan's steps, s.
    pub sample_time: f64,
    /// Predicted positions at `t + k T_s`, k = 1..=N, m.
    pub position: [[f64; 3]; PLAN_LEN],
    /// Predicted velocities at `t + k T_s`, m/s.
    pub velocity: [[f64; 3]; PLAN_LEN],
    /// Planned accelerations `u_{k}`, k = 0..N−1, m/s² (the first, clamped, is `a_c`).
    pub acceleration: [[f64; 3]; PLAN_LEN],
    /// The reference preview the MPC was given, positions `p^r` at `t + k T_s`, m.
    pub reference_position: [[f64; 3]; PLAN_LEN],
    /// The reference preview, velocities `v^r` at `t + k T_s`, m/s.
    pub reference_velocity: [[f64; 3]; PLAN_LEN],
}

/// Steps of [`MpcPlan`]: the paper's horizon N = 20.
pub const PLAN_LEN: usize = kestrel::PAPER_HORIZON;

impl Default for MpcPlan {
    fn default() -> Self {
        Self {
            time: 0.0,
            sample_time: 0.0,
            position: [[0.0; 3]; PLAN_LEN],
            velocity: [[0.0; 3]; PLAN_LEN],
            acceleration: [[0.0; 3]; PLAN_LEN],
            reference_position: [[0.0; 3]; PLAN_LEN],
            reference_velocity: [[0.0; 3]; PLAN_LEN],
        }
    }
}

/// What the cascade produces in one inner tick, as the simulator records it.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlOutput {
    /// Commanded GF = [U_z τ_φ τ_θ τ_ψ], eq. (7), N and N m.
    pub gf: [f64; 4],
    /// MPC acceleration command a_c, m/s² (held between outer ticks).
    pub acceleration_cmd: [f64; 3],
    /// Attitude reference [φ_d θ_d ψ_d] of eq. (6), rad.
    pub attitude_ref: [f64; 3],
    /// Euler-rate reference [φ̇_d θ̇_d ψ̇_d] of eq. (6), rad/s.
    pub attitude_rate_ref: [f64; 3],
    /// Sliding surface s, eq. (16), rad/s.
    pub sliding_surface: [f64; 3],
    /// Effective switching gain K_eff,i = K_2,i + γ̂_i, eq. (19), rad/s².
    pub switching_gain: [f64; 3],
    /// QP outcome of the last outer tick.
    pub qp_status: &'static str,
    /// Iterations of the last QP solve.
    pub qp_iterations: u32,
    /// Which solver answered the last QP.
    pub solver: &'static str,
    /// Fault reported this tick (`none` when healthy).
    pub fault: &'static str,
    /// The outer loop's disturbance estimate `d̂`, m/s² (zero without the estimator; held
    /// between outer ticks).
    pub disturbance_estimate: [f64; 3],
    /// The acceleration the flatness output asks for after its limits, `a_f` (the
    /// estimator's model is `p̈ = a_f + d`), m/s² (held between outer ticks).
    pub flatness_acceleration: [f64; 3],
    /// The outer loop ran on this inner tick.
    pub outer_ran: bool,
    /// The yaw command the cascade was given, `[ψ_d ψ̇_d]` of its reference, rad and
    /// rad/s.
    pub yaw_reference: [f64; 2],
    /// Rotor thrusts `f_0..f_3` the cascade allocated, N (`None` when it does not
    /// allocate, `[rotors] enabled = false`).
    pub rotor_thrusts: Option<[f64; 4]>,
    /// What the allocation gave up: bit 0 roll–pitch scaled, bit 1 thrust moved, bit 2
    /// yaw scaled (0 without allocation).
    pub allocation_limits: u8,
    /// The MPC's plan of the last outer tick (held between outer ticks; `None` before the
    /// first, and for control laws that are not the cascade). Shared: one allocation per
    /// outer tick, not a copy per inner tick.
    pub plan: Option<Arc<MpcPlan>>,
}

impl Default for ControlOutput {
    fn default() -> Self {
        Self {
            gf: [0.0; 4],
            acceleration_cmd: [0.0; 3],
            attitude_ref: [0.0; 3],
            attitude_rate_ref: [0.0; 3],
            sliding_surface: [0.0; 3],
            switching_gain: [0.0; 3],
            qp_status: "none",
            qp_iterations: 0,
            solver: "none",
            fault: "none",
            disturbance_estimate: [0.0; 3],
            flatness_acceleration: [0.0; 3],
            outer_ran: false,
            yaw_reference: [0.0; 2],
            rotor_thrusts: None,
            allocation_limits: 0,
            plan: None,
        }
    }
}

/// How the run went, beyond the windowed metrics. The maxima and the verdict are taken
/// over every plant step, not only the logged samples.
///
/// Non-finite values are written to JSON as `"NaN"`, `"inf"`, `"-inf"`
/// ([`crate::json_float`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// One line a reader needs first: `in control`, or when and how control was lost, or
    /// why the run stopped early.
    #[serde(default)]
    pub verdict: String,
    /// The run reached the scenario's duration (whether in control or not: see
    /// [`RunSummary::in_control`] and [`RunSummary::verdict`]).
    pub completed: bool,
    /// Simulated time reached, s.
    #[serde(with = "crate::json_float")]
    pub end_time: f64,
    /// Why the run stopped early (plant error), if it did.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
    /// First time the position error reached
    /// [`LOSS_OF_CONTROL_POSITION_ERROR`](crate::run::LOSS_OF_CONTROL_POSITION_ERROR) or
    /// the tilt [`LOSS_OF_CONTROL_TILT_DEG`](crate::run::LOSS_OF_CONTROL_TILT_DEG) (or the
    /// state stopped being finite), s; absent when that never happened.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lost_control_at: Option<f64>,
    /// Largest ‖p − p^r‖ over the whole run (every plant step), m.
    #[serde(with = "crate::json_float")]
    pub max_position_error: f64,
    /// ‖p − p^r‖ at the end of the run, m.
    #[serde(with = "crate::json_float", default = "nan")]
    pub final_position_error: f64,
    /// Largest tilt (angle of the body z axis from vertical) over the whole run (every
    /// plant step), deg.
    #[serde(with = "crate::json_float")]
    pub max_tilt_deg: f64,
    /// Position error stayed under [`LOSS_OF_CONTROL_POSITION_ERROR`](crate::run::LOSS_OF_CONTROL_POSITION_ERROR) and tilt under
    /// [`LOSS_OF_CONTROL_TILT_DEG`](crate::run::LOSS_OF_CONTROL_TILT_DEG) at every plant step, and the run completed.
    pub in_control: bool,
    /// Largest roll–pitch torque effort ‖[τ_φ τ_θ]‖ commanded, N m.
    #[serde(with = "crate::json_float")]
    pub max_roll_pitch_torque: f64,
    /// Inner ticks run.
    pub inner_ticks: u64,
    /// Inner ticks whose output reported a fault.
    pub fault_ticks: u64,
    /// Largest QP iteration count seen.
    pub max_qp_iterations: u32,
    /// Plant steps with at least one rotor at a thrust limit.
    pub saturated_steps: u64,
    /// Switching activity of the attitude loop: total variation of the commanded roll and
    /// pitch torques over the inner ticks, Σ_k (|Δτ_φ,k| + |Δτ_θ,k|), per second of
    /// simulated time, N m/s.
    #[serde(default, with = "crate::json_float")]
    pub torque_variation_rate: f64,
    /// Switching activity of the attitude loop: sign changes of sat_φ(s_φ) and sat_φ(s_θ)
    /// (i.e. of s_φ and s_θ) between consecutive inner ticks, both axes summed, per second of
    /// simulated time, 1/s.
    #[serde(default, with = "crate::json_float")]
    pub surface_sign_changes_rate: f64,
}

fn nan() -> f64 {
    f64::NAN
}

/// T → f64 (exact for f32 and f64).
pub(crate) fn f<T: RealField + Copy>(x: T) -> f64 {
    nalgebra::try_convert::<T, f64>(x).unwrap_or(f64::NAN)
}

fn f3<T: RealField + Copy>(v: &Vector3<T>) -> [f64; 3] {
    [f(v.x), f(v.y), f(v.z)]
}

/// The record of one tick of the cascade.
pub(crate) fn control_output<T: RealField + Copy>(out: &TickOutput<T>) -> ControlOutput {
    let r = &out.outer.reference;
    let (qp_status, qp_iterations, solver) = match &out.outer.mpc {
        Some(d) => (
            match d.status {
                Status::Optimal => "optimal",
                Status::MaxIterations => "max_iterations",
                Status::PrimalInfeasible => "primal_infeasible",
                Status::NumericalError => "numerical_error",
                _ => "other",
            },
            u32::try_from(d.iterations).unwrap_or(u32::MAX),
            match d.solver {
                SolverKind::ActiveSet => "active_set",
                SolverKind::Admm => "admm",
                _ => "other",
            },
        ),
        None => ("fault", 0, "none"),
    };
    // Every stage's fault, the input plausibility checks included.
    let fault = out.faults.label();
    ControlOutput {
        gf: [
            f(out.command.thrust),
            f(out.command.torque.x),
            f(out.command.torque.y),
            f(out.command.torque.z),
        ],
        acceleration_cmd: f3(&out.outer.acceleration),
        attitude_ref: [f(r.roll), f(r.pitch), f(r.yaw)],
        attitude_rate_ref: [f(r.roll_rate), f(r.pitch_rate), f(r.yaw_rate)],
        sliding_surface: f3(&out.attitude.sliding_surface),
        switching_gain: f3(&out.attitude.effective_gain),
        qp_status,
        qp_iterations,
        solver,
        fault,
        disturbance_estimate: f3(&out.outer.disturbance),
        flatness_acceleration: f3(&r.achieved_acceleration),
        outer_ran: out.outer_ran,
        yaw_reference: [0.0; 2],
        rotor_thrusts: out.rotors.map(|a| {
            [
                f(a.thrusts[0]),
                f(a.thrusts[1]),
                f(a.thrusts[2]),
                f(a.thrusts[3]),
            ]
        }),
        allocation_limits: out.rotors.map_or(0, |a| {
            u8::from(a.limits.roll_pitch)
                | u8::from(a.limits.thrust) << 1
                | u8::from(a.limits.yaw) << 2
        }),
        plan: None,
    }
}

impl Sample {
    /// A sample of zeros at t = 0 (the controller's default output).
    pub fn zero() -> Self {
        Self {
            time: 0.0,
            position: [0.0; 3],
            velocity: [0.0; 3],
            attitude: [0.0; 3],
            body_rate: [0.0; 3],
            position_ref: [0.0; 3],
            velocity_ref: [0.0; 3],
            control: ControlOutput::default(),
            disturbance: [0.0; 4],
            applied: [0.0; 4],
            rotor_saturation: 0,
            wind: [0.0; 3],
            acceleration: [0.0; 3],
            measured: MeasuredState::default(),
        }
    }

    /// The true disturbance in the estimator's units and model, m/s²: `d = p̈ − a_f`, what
    /// the plant's acceleration differs by from the acceleration the flatness output asked
    /// for (the wind, the eq. (33) pulses through the attitude and thrust they cause, the
    /// mass and inertia mismatch, the motor lag and the attitude loop's tracking error).
    pub fn true_disturbance(&self) -> [f64; 3] {
        let a = self.control.flatness_acceleration;
        [
            self.acceleration[0] - a[0],
            self.acceleration[1] - a[1],
            self.acceleration[2] - a[2],
        ]
    }

    /// ‖p − p^r‖, m (the CSV's `position_error_m`).
    pub fn position_error(&self) -> f64 {
        (0..3)
            .map(|i| (self.position[i] - self.position_ref[i]).powi(2))
            .sum::<f64>()
            .sqrt()
    }

    /// Tilt of the body z axis from vertical, acos(cos φ cos θ), deg (the CSV's `tilt_deg`).
    pub fn tilt_deg(&self) -> f64 {
        (self.attitude[0].cos() * self.attitude[1].cos())
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees()
    }

    /// Roll and pitch minus their references φ_d, θ_d, rad (the CSV's `roll_error_rad`,
    /// `pitch_error_rad`).
    pub fn roll_pitch_error(&self) -> [f64; 2] {
        [
            self.attitude[0] - self.control.attitude_ref[0],
            self.attitude[1] - self.control.attitude_ref[1],
        ]
    }

    /// The part of the sample the metrics use: roll/pitch against the attitude reference
    /// φ_d, θ_d the flatness mapping produced (what the inner loop tracks, Fig. 2).
    pub fn metric_sample(&self) -> MetricSample {
        MetricSample {
            time: self.time,
            position: self.position,
            position_ref: self.position_ref,
            roll_pitch: [self.attitude[0], self.attitude[1]],
            roll_pitch_ref: [self.control.attitude_ref[0], self.control.attitude_ref[1]],
        }
    }
}
