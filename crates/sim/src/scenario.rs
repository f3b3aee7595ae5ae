//! Scenario files: everything one closed-loop run needs, read from TOML.
//!
//! A scenario names the vehicle (Table I), the controller gains, the loop rates, the
//! reference (the Bezier trajectory of Section IV), the disturbances injected at the plant
//! input (Table II, eq. (33)), the optional actuator and sensor-noise models, the seed, the
//! duration and the window over which the metrics of eq. (34)–(36) are taken.
//!
//! Every section and field has a default, and the defaults *are* the paper's Section IV
//! scenario, so an empty file is the paper scenario. `scenarios/paper.toml` spells every
//! value out (a unit test checks that it equals [`Scenario::default`]). Unknown fields are
//! rejected, and [`Scenario::validate`] rejects values that parse but make no sense, naming
//! the field (`rates.inner_rate`, `disturbances[1].duration`, ...) and the reason.

use std::fmt;
use std::path::Path;

use kestrel::PAPER_HORIZON;
use kestrel::kestrel_asmc::{AsmcSettings, Safeguard};
use kestrel::kestrel_mpc::MpcSettings;
use kestrel_plant::{
    ActuatorSettings, Channel as PlantChannel, DisturbanceSchedule, HalfSinePulse, TABLE2_PULSES,
    Vehicle,
};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::bezier::{BezierTrajectory, MAX_CONTROL_POINTS};

/// The paper's Section IV scenario as shipped in `scenarios/paper.toml`.
pub const PAPER_SCENARIO_TOML: &str = include_str!("../../../scenarios/paper.toml");

/// Most disturbance pulses a scenario may list (capacity of the plant's schedule).
pub const MAX_PULSES: usize = 16;

/// One closed-loop experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Short name, used in reports and as the default output folder name. Default `"paper"`.
    pub name: String,
    /// One-line description for the report. Default: the paper's Section IV scenario.
    pub description: String,
    /// Seed of every random process of the run (sensor noise). Default 1.
    pub seed: u64,
    /// Simulated time, s. Default 75 s: 20 s hold, 50 s trajectory, 5 s hold.
    pub duration: f64,
    /// Scalar type the cascade runs in; the plant always runs in f64. Default `"f64"`.
    pub scalar: Scalar,
    /// Physical parameters the controller is designed with (Table I).
    pub vehicle: VehicleConfig,
    /// Differences between the simulated plant and the controller's model.
    pub plant: PlantConfig,
    /// Loop rates and logging period.
    pub rates: RatesConfig,
    /// Outer-loop MPC, eq. (8)–(10).
    pub mpc: MpcConfig,
    /// Flatness mapping limits, eq. (11)–(13).
    pub flatness: FlatnessConfig,
    /// Adaptive sliding-mode attitude controller, eq. (14)–(21).
    pub asmc: AsmcConfig,
    /// Fixed-gain SMC baseline (same surface and boundary layer as the ASMC).
    pub smc: SmcConfig,
    /// Position and yaw reference.
    pub reference: ReferenceConfig,
    /// Half-sine pulses added to the generalized input at the plant, eq. (33).
    /// Default: Table II. An explicit empty list (`disturbances = []`) means none.
    pub disturbances: Vec<DisturbancePulse>,
    /// Rotor-level actuator model (off by default: GF reaches the plant unchanged).
    pub actuator: ActuatorConfig,
    /// Measurement noise on the state the controller sees (off by default).
    pub sensor_noise: SensorNoiseConfig,
    /// Time window of the metrics, eq. (34)–(36).
    pub metrics: MetricWindow,
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: "paper".into(),
            description: "Section IV: Bezier trajectory under the Table II generalized-input \
                          disturbances"
                .into(),
            seed: 1,
            duration: 75.0,
            scalar: Scalar::F64,
            vehicle: VehicleConfig::default(),
            plant: PlantConfig::default(),
            rates: RatesConfig::default(),
            mpc: MpcConfig::default(),
            flatness: FlatnessConfig::default(),
            asmc: AsmcConfig::default(),
            smc: SmcConfig::default(),
            reference: ReferenceConfig::default(),
            disturbances: DisturbancePulse::table2(),
            actuator: ActuatorConfig::default(),
            sensor_noise: SensorNoiseConfig::default(),
            metrics: MetricWindow::default(),
        }
    }
}

/// Scalar type of the cascade.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scalar {
    /// Double precision (host default).
    F64,
    /// Single precision, as on the Cortex-M4F.
    F32,
}

impl fmt::Display for Scalar {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::F64 => "f64",
            Self::F32 => "f32",
        })
    }
}

/// QDrone2 physical parameters, Table I.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleConfig {
    /// Mass m, kg. Default 1.504.
    pub mass: f64,
    /// Principal inertias [J_x, J_y, J_z], kg m². Default [0.0177209, 0.0169101, 0.029448].
    pub inertia: [f64; 3],
    /// Roll arm length L_φ, m. Default 0.254.
    pub arm_roll: f64,
    /// Pitch arm length L_θ, m. Default 0.2032.
    pub arm_pitch: f64,
    /// Yaw torque ratio K_τ (rotor drag torque per unit thrust), m. Default 0.01454.
    pub yaw_torque_ratio: f64,
    /// Gravity acceleration g, m/s². Default 9.81.
    pub gravity: f64,
}

impl Default for VehicleConfig {
    /// `kestrel_plant::Vehicle::qdrone2()`.
    fn default() -> Self {
        Self::from_plant(&Vehicle::qdrone2())
    }
}

impl VehicleConfig {
    /// From the plant crate's parameters.
    pub fn from_plant(v: &Vehicle<f64>) -> Self {
        Self {
            mass: v.mass,
            inertia: [v.inertia.x, v.inertia.y, v.inertia.z],
            arm_roll: v.roll_arm,
            arm_pitch: v.pitch_arm,
            yaw_torque_ratio: v.yaw_torque_ratio,
            gravity: v.gravity,
        }
    }

    /// As the plant crate's parameters, scaled by `mismatch` (the identity for the
    /// controller's model).
    pub fn to_plant(&self, mismatch: &PlantConfig) -> Vehicle<f64> {
        let j = self.inertia;
        let k = mismatch.inertia_scale;
        Vehicle {
            mass: self.mass * mismatch.mass_scale,
            inertia: Vector3::new(j[0] * k[0], j[1] * k[1], j[2] * k[2]),
            roll_arm: self.arm_roll,
            pitch_arm: self.arm_pitch,
            yaw_torque_ratio: self.yaw_torque_ratio,
            gravity: self.gravity,
        }
    }
}

/// How the simulated plant differs from the controller's model (model mismatch).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// Plant mass = `mass_scale` × `vehicle.mass`. Default 1 (no mismatch).
    pub mass_scale: f64,
    /// Plant inertias = `inertia_scale` ⊙ `vehicle.inertia`, per axis. Default [1, 1, 1].
    pub inertia_scale: [f64; 3],
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            mass_scale: 1.0,
            inertia_scale: [1.0; 3],
        }
    }
}

/// Loop rates.
///
/// The outer period must be a whole number of inner periods and the inner period a whole
/// number of plant steps; the logging period must be a whole number of plant steps.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RatesConfig {
    /// MPC and flatness sample time T_s, s. Default 0.02 (Section III-A).
    pub outer_period: f64,
    /// Attitude loop rate, Hz. Default 1000 (the paper leaves it open).
    pub inner_rate: f64,
    /// RK4 step of the plant, s. Default 0.001.
    pub plant_step: f64,
    /// Period of the logged samples, s; the metrics use exactly these samples. Default 0.01.
    pub log_period: f64,
}

impl Default for RatesConfig {
    fn default() -> Self {
        Self {
            outer_period: 0.02,
            inner_rate: 1000.0,
            plant_step: 0.001,
            log_period: 0.01,
        }
    }
}

impl RatesConfig {
    /// Inner-loop period, s.
    pub fn inner_period(&self) -> f64 {
        1.0 / self.inner_rate
    }

    /// Plant steps per inner tick (valid after [`Scenario::validate`]).
    pub fn plant_steps_per_inner(&self) -> usize {
        whole_ratio(self.inner_period(), self.plant_step).unwrap_or(1)
    }

    /// Inner ticks per outer tick (valid after [`Scenario::validate`]).
    pub fn inner_ticks_per_outer(&self) -> usize {
        whole_ratio(self.outer_period, self.inner_period()).unwrap_or(1)
    }

    /// Plant steps per logged sample (valid after [`Scenario::validate`]).
    pub fn plant_steps_per_log(&self) -> usize {
        whole_ratio(self.log_period, self.plant_step).unwrap_or(1)
    }
}

/// Outer-loop MPC settings, eq. (8)–(10) (mirrors `kestrel_mpc::MpcSettings`; the sample
/// time is `rates.outer_period`). Per-axis arrays are ordered [x, y, z].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcConfig {
    /// Prediction horizon N, steps. Default 20 (Section III-A).
    pub horizon: usize,
    /// Position weight Q_p (diagonal), 1/m². Default [10, 10, 10].
    pub position_weight: [f64; 3],
    /// Velocity weight Q_v (diagonal), s²/m². Default [1, 1, 1].
    pub velocity_weight: [f64; 3],
    /// Acceleration weight R (diagonal), s⁴/m². Default [0.01, 0.01, 0.01].
    pub acceleration_weight: [f64; 3],
    /// Acceleration-increment weight R_Δ (diagonal), s⁴/m². Default [0.01, 0.01, 0.01].
    pub acceleration_increment_weight: [f64; 3],
    /// Lower acceleration bound, m/s². Default [-4, -4, -4].
    pub acceleration_min: [f64; 3],
    /// Upper acceleration bound, m/s². Default [4, 4, 4].
    pub acceleration_max: [f64; 3],
    /// Acceleration-rate (jerk) limit, m/s³: |Δa| ≤ jerk_max · T_s per step. Default [40; 3].
    pub jerk_max: [f64; 3],
}

impl Default for MpcConfig {
    /// `kestrel_mpc::MpcSettings::default()` at the paper's horizon.
    fn default() -> Self {
        let d = MpcSettings::<f64>::default();
        Self {
            horizon: PAPER_HORIZON,
            position_weight: d.position_weight,
            velocity_weight: d.velocity_weight,
            acceleration_weight: d.acceleration_weight,
            acceleration_increment_weight: d.acceleration_increment_weight,
            acceleration_min: d.acceleration_min,
            acceleration_max: d.acceleration_max,
            jerk_max: d.jerk_max,
        }
    }
}

/// Limits of the flatness mapping, eq. (11)–(13) (mirrors `kestrel_mpc::FlatnessSettings`;
/// mass and gravity come from `vehicle`, the sample time from `rates.outer_period`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlatnessConfig {
    /// Largest tilt of the thrust axis from vertical, deg, in (0, 90). Default 35.
    pub max_tilt_deg: f64,
    /// Smallest total thrust as a multiple of m g. Default 0.1.
    pub min_thrust_ratio: f64,
    /// Largest total thrust as a multiple of m g. Default 2.
    pub max_thrust_ratio: f64,
    /// Floor of the vertical thrust acceleration g + a_z as a multiple of g. Default 0.2.
    pub min_vertical_acceleration_ratio: f64,
    /// Time constant of the filter giving φ̇_d, θ̇_d, s (0: backward difference). Default 0.02.
    pub rate_filter_time_constant: f64,
}

impl Default for FlatnessConfig {
    fn default() -> Self {
        Self {
            max_tilt_deg: 35.0,
            min_thrust_ratio: 0.1,
            max_thrust_ratio: 2.0,
            min_vertical_acceleration_ratio: 0.2,
            rate_filter_time_constant: 0.02,
        }
    }
}

/// What keeps the adaptive estimates from drifting (mirrors `kestrel_asmc::Safeguard`).
///
/// TOML: `safeguard = { kind = "plain" }`, `{ kind = "leakage", sigma = [..] }` or
/// `{ kind = "dead_zone", width = [..] }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum SafeguardConfig {
    /// The paper's law, eq. (21), unmodified.
    Plain,
    /// σ-modification with leakage rate `sigma` per axis, 1/s.
    Leakage {
        /// Leakage rate per axis, 1/s, > 0.
        sigma: [f64; 3],
    },
    /// No adaptation of an axis while |s_i| ≤ `width_i`, rad/s.
    DeadZone {
        /// Dead-zone half-width per axis, rad/s, in (0, boundary_layer].
        width: [f64; 3],
    },
}

/// Projection bound on the adaptive estimates â₀, â₁, â₂ (per axis).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimateBound {
    /// Bound on â₀, rad/s².
    pub a0: [f64; 3],
    /// Bound on â₁, 1/s².
    pub a1: [f64; 3],
    /// Bound on â₂, 1/s.
    pub a2: [f64; 3],
}

/// ASMC attitude gains, eq. (16)–(21) (mirrors `kestrel_asmc::AsmcSettings`).
/// Per-axis arrays are ordered [roll, pitch, yaw].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AsmcConfig {
    /// Sliding-surface slope Λ, eq. (16), 1/s. Default [8, 8, 4].
    pub lambda: [f64; 3],
    /// Linear reaching gain K_1, eq. (18), 1/s. Default [20, 20, 10].
    pub k1: [f64; 3],
    /// Nominal switching gain K_2, eq. (19), rad/s². Default [5, 5, 3].
    pub k2: [f64; 3],
    /// Boundary-layer width φ of sat_φ, eq. (18), rad/s. Default [0.25, 0.25, 0.3].
    pub boundary_layer: [f64; 3],
    /// ρ₀ per axis, eq. (21). Default (0.05, 0.07, 2.15) (Section III-B).
    pub rho0: [f64; 3],
    /// ρ₁ per axis, eq. (21). Default (0.70, 0.70, 1.10).
    pub rho1: [f64; 3],
    /// ρ₂ per axis, eq. (21). Default (0.07, 0.07, 0.50).
    pub rho2: [f64; 3],
    /// Adaptation safeguard. Default plain (the paper).
    pub safeguard: SafeguardConfig,
    /// Projection bound on the estimates; absent = none (the paper). Default absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub upper_bound: Option<EstimateBound>,
    /// Symmetric torque limit per axis, N m; absent = none (the paper). Default absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub torque_limit: Option<[f64; 3]>,
}

impl Default for AsmcConfig {
    /// `kestrel_asmc::AsmcSettings::default()`: the crate's QDrone2 gains and the paper's
    /// adaptation (plain law, no bound, no torque limit).
    fn default() -> Self {
        let d = AsmcSettings::<f64>::default();
        let a = d.adaptation;
        let arr = |v: Vector3<f64>| [v.x, v.y, v.z];
        Self {
            lambda: arr(d.lambda),
            k1: arr(d.k1),
            k2: arr(d.k2),
            boundary_layer: arr(d.boundary_layer),
            rho0: arr(a.rho0),
            rho1: arr(a.rho1),
            rho2: arr(a.rho2),
            safeguard: match a.safeguard {
                Safeguard::Leakage { sigma } => SafeguardConfig::Leakage { sigma: arr(sigma) },
                Safeguard::DeadZone { width } => SafeguardConfig::DeadZone { width: arr(width) },
                _ => SafeguardConfig::Plain,
            },
            upper_bound: a.upper_bound.map(|b| EstimateBound {
                a0: arr(b.a0),
                a1: arr(b.a1),
                a2: arr(b.a2),
            }),
            torque_limit: d.torque_limit.map(arr),
        }
    }
}

/// Fixed-gain SMC baseline: the `asmc` settings with adaptation off and this switching gain
/// in place of K_2 (same surface, boundary layer and K_1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SmcConfig {
    /// Fixed switching gain per axis [roll, pitch, yaw], rad/s². Default [5, 5, 3].
    pub switching_gain: [f64; 3],
}

impl Default for SmcConfig {
    /// K_2 of `kestrel_asmc::AsmcSettings::smc()`.
    fn default() -> Self {
        let k2 = AsmcSettings::<f64>::smc().k2;
        Self {
            switching_gain: [k2.x, k2.y, k2.z],
        }
    }
}

/// The Bezier position reference of Section IV and the yaw command.
///
/// The vehicle starts at rest, level, at the first control point. Before `start_time`
/// the reference holds the first control point, after `start_time + duration` the last.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReferenceConfig {
    /// Start of the trajectory t_s, s. Default 20.
    pub start_time: f64,
    /// Length of the trajectory t_f, s. Default 50.
    pub duration: f64,
    /// Yaw command ψ_d, deg (constant; ψ̇_d = 0). Default 0.
    pub yaw_deg: f64,
    /// Control points [x, y, z] in m; n+1 points give an n-th order curve per axis.
    /// Default: the twelve points of [`BezierTrajectory::PAPER_CONTROL_POINTS`].
    pub control_points: Vec<[f64; 3]>,
}

impl Default for ReferenceConfig {
    fn default() -> Self {
        Self {
            start_time: 20.0,
            duration: 50.0,
            yaw_deg: 0.0,
            control_points: BezierTrajectory::PAPER_CONTROL_POINTS.to_vec(),
        }
    }
}

impl ReferenceConfig {
    /// The trajectory this section describes (valid after [`Scenario::validate`]).
    pub fn trajectory(&self) -> Result<BezierTrajectory, ScenarioError> {
        BezierTrajectory::new(&self.control_points, self.start_time, self.duration).map_err(
            |reason| ScenarioError::Invalid {
                field: "reference.control_points".into(),
                reason: reason.into(),
            },
        )
    }
}

/// A generalized-input channel of eq. (1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Channel {
    /// Hover-relative thrust U_z, N.
    Thrust,
    /// Roll torque τ_φ, N m.
    Roll,
    /// Pitch torque τ_θ, N m.
    Pitch,
    /// Yaw torque τ_ψ, N m.
    Yaw,
}

impl Channel {
    /// Index in GF = [U_z τ_φ τ_θ τ_ψ].
    pub fn index(self) -> usize {
        match self {
            Self::Thrust => 0,
            Self::Roll => 1,
            Self::Pitch => 2,
            Self::Yaw => 3,
        }
    }
}

/// One half-sine pulse `amplitude · sin(π (t − onset) / duration)` on `onset ≤ t < onset +
/// duration`, added to one channel of the generalized input at the plant, eq. (33).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbancePulse {
    /// Channel the pulse acts on.
    pub channel: Channel,
    /// Start time, s.
    pub onset: f64,
    /// Length T_d, s (Table II: 1.5).
    pub duration: f64,
    /// Peak value, N for thrust, N m for torques (negative flips the pulse).
    pub amplitude: f64,
}

impl DisturbancePulse {
    /// The pulses of Table II, from `kestrel_plant::DisturbanceSchedule::table2()`.
    pub fn table2() -> Vec<Self> {
        DisturbanceSchedule::<f64, TABLE2_PULSES>::table2()
            .pulses()
            .iter()
            .map(Self::from_plant)
            .collect()
    }

    /// From the plant crate's pulse.
    pub fn from_plant(p: &HalfSinePulse<f64>) -> Self {
        Self {
            channel: match p.channel {
                PlantChannel::Thrust => Channel::Thrust,
                PlantChannel::RollTorque => Channel::Roll,
                PlantChannel::PitchTorque => Channel::Pitch,
                PlantChannel::YawTorque => Channel::Yaw,
            },
            onset: p.onset,
            duration: p.duration,
            amplitude: p.amplitude,
        }
    }

    /// As the plant crate's pulse.
    pub fn to_plant(&self) -> HalfSinePulse<f64> {
        HalfSinePulse {
            channel: match self.channel {
                Channel::Thrust => PlantChannel::Thrust,
                Channel::Roll => PlantChannel::RollTorque,
                Channel::Pitch => PlantChannel::PitchTorque,
                Channel::Yaw => PlantChannel::YawTorque,
            },
            onset: self.onset,
            duration: self.duration,
            amplitude: self.amplitude,
        }
    }
}

/// Rotor-level actuator model (mirrors `kestrel_plant::ActuatorSettings`, whose defaults
/// these are): GF → rotor thrusts (mixer), thrust limits and a first-order motor lag, back
/// to GF. Off by default: GF reaches the plant unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuatorConfig {
    /// Use the model. Default false.
    pub enabled: bool,
    /// Smallest thrust of one rotor, N. Default 0.
    pub rotor_thrust_min: f64,
    /// Largest thrust of one rotor, N. Default 9.
    pub rotor_thrust_max: f64,
    /// First-order motor time constant, s. Default 0.03.
    pub motor_time_constant: f64,
}

impl Default for ActuatorConfig {
    fn default() -> Self {
        let d = ActuatorSettings::<f64>::default();
        Self {
            enabled: d.enabled,
            rotor_thrust_min: d.rotor_thrust_min,
            rotor_thrust_max: d.rotor_thrust_max,
            motor_time_constant: d.motor_time_constant,
        }
    }
}

impl ActuatorConfig {
    /// As the plant crate's settings.
    pub fn to_plant(&self) -> ActuatorSettings<f64> {
        ActuatorSettings {
            enabled: self.enabled,
            rotor_thrust_min: self.rotor_thrust_min,
            rotor_thrust_max: self.rotor_thrust_max,
            motor_time_constant: self.motor_time_constant,
        }
    }
}

/// Zero-mean Gaussian noise on the measured state (seeded by `seed`). Off by default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorNoiseConfig {
    /// Use the model. Default false.
    pub enabled: bool,
    /// Standard deviation of each position component, m. Default 0.005.
    pub position_std: f64,
    /// Standard deviation of each velocity component, m/s. Default 0.01.
    pub velocity_std: f64,
    /// Standard deviation of each Euler angle, deg. Default 0.1.
    pub attitude_std_deg: f64,
    /// Standard deviation of each body rate, deg/s. Default 0.5.
    pub rate_std_deg: f64,
    /// Measurement latency, s, ≥ 0: the controller is given the measurement taken this
    /// long before, rounded to whole inner periods (independent of `enabled`). Default 0.
    pub latency: f64,
}

impl Default for SensorNoiseConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            position_std: 0.005,
            velocity_std: 0.01,
            attitude_std_deg: 0.1,
            rate_std_deg: 0.5,
            latency: 0.0,
        }
    }
}

/// Time window [start, end] of the metrics, eq. (34)–(36): the logged samples with
/// `start ≤ t ≤ end` are the N_s samples of eq. (35).
///
/// The paper does not state its window; the default is the whole run, [0, duration].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MetricWindow {
    /// First time included, s. Default 0.
    pub start: f64,
    /// Last time included, s; absent means the end of the run. Default: absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub end: Option<f64>,
}

impl Default for MetricWindow {
    fn default() -> Self {
        Self {
            start: 0.0,
            end: None,
        }
    }
}

/// Why a scenario was rejected.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The file could not be read.
    Io {
        /// The path as given.
        path: String,
        /// The operating system's message.
        reason: String,
    },
    /// The TOML did not parse or did not match the schema; the message names the field,
    /// the line and the reason.
    Parse(String),
    /// A value parsed but is not acceptable.
    Invalid {
        /// Dotted path of the field, e.g. `rates.inner_rate`.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { path, reason } => write!(f, "cannot read scenario `{path}`: {reason}"),
            Self::Parse(msg) => write!(f, "bad scenario file: {msg}"),
            Self::Invalid { field, reason } => write!(f, "bad scenario field `{field}`: {reason}"),
        }
    }
}

impl std::error::Error for ScenarioError {}

/// Relative tolerance for "a whole multiple of".
const RATIO_TOLERANCE: f64 = 1e-6;

/// `a / b` when it is (within [`RATIO_TOLERANCE`]) a positive whole number.
fn whole_ratio(a: f64, b: f64) -> Option<usize> {
    if !(a.is_finite() && b.is_finite() && a > 0.0 && b > 0.0) {
        return None;
    }
    let r = a / b;
    let n = r.round();
    if n >= 1.0 && (r - n).abs() <= RATIO_TOLERANCE * n && n < 1e12 {
        // In range by the checks above.
        Some(n as usize)
    } else {
        None
    }
}

fn invalid(field: impl Into<String>, reason: impl Into<String>) -> ScenarioError {
    ScenarioError::Invalid {
        field: field.into(),
        reason: reason.into(),
    }
}

fn positive(field: &str, v: f64) -> Result<(), ScenarioError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(
            field,
            format!("must be a finite number > 0, got {v}"),
        ))
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), ScenarioError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(invalid(
            field,
            format!("must be a finite number ≥ 0, got {v}"),
        ))
    }
}

fn finite(field: &str, v: f64) -> Result<(), ScenarioError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(invalid(field, format!("must be finite, got {v}")))
    }
}

fn each<const N: usize>(
    field: &str,
    v: &[f64; N],
    check: fn(&str, f64) -> Result<(), ScenarioError>,
) -> Result<(), ScenarioError> {
    v.iter()
        .enumerate()
        .try_for_each(|(i, &x)| check(&format!("{field}[{i}]"), x))
}

impl Scenario {
    /// The paper's Section IV scenario (`scenarios/paper.toml`, embedded at build time).
    pub fn paper() -> Result<Self, ScenarioError> {
        Self::from_toml_str(PAPER_SCENARIO_TOML)
    }

    /// Parses and validates a scenario.
    pub fn from_toml_str(text: &str) -> Result<Self, ScenarioError> {
        let scenario: Self =
            toml::from_str(text).map_err(|e| ScenarioError::Parse(e.to_string()))?;
        scenario.validate()?;
        Ok(scenario)
    }

    /// Reads, parses and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Io {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        Self::from_toml_str(&text).map_err(|e| match e {
            ScenarioError::Parse(msg) => ScenarioError::Parse(format!("{}: {msg}", path.display())),
            other => other,
        })
    }

    /// The scenario as TOML (what `results.json` and the report refer to).
    pub fn to_toml_string(&self) -> Result<String, ScenarioError> {
        toml::to_string(self).map_err(|e| ScenarioError::Parse(e.to_string()))
    }

    /// Number of plant steps of the run (valid after [`Scenario::validate`]).
    pub fn plant_steps(&self) -> usize {
        let n = (self.duration / self.rates.plant_step).round();
        if n.is_finite() && n >= 0.0 {
            n as usize
        } else {
            0
        }
    }

    /// The metric window as a closed interval [start, end], s.
    pub fn metric_window(&self) -> (f64, f64) {
        (
            self.metrics.start,
            self.metrics.end.unwrap_or(self.duration),
        )
    }

    /// Checks every value; the error names the first offending field.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        if self.name.is_empty()
            || !self
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
        {
            return Err(invalid(
                "name",
                "must be non-empty and use only ASCII letters, digits, `-` and `_` \
                 (it names the output folder)",
            ));
        }
        positive("duration", self.duration)?;

        let v = &self.vehicle;
        positive("vehicle.mass", v.mass)?;
        each("vehicle.inertia", &v.inertia, positive)?;
        positive("vehicle.arm_roll", v.arm_roll)?;
        positive("vehicle.arm_pitch", v.arm_pitch)?;
        positive("vehicle.yaw_torque_ratio", v.yaw_torque_ratio)?;
        positive("vehicle.gravity", v.gravity)?;
        positive("plant.mass_scale", self.plant.mass_scale)?;
        each("plant.inertia_scale", &self.plant.inertia_scale, positive)?;

        let r = &self.rates;
        positive("rates.outer_period", r.outer_period)?;
        positive("rates.inner_rate", r.inner_rate)?;
        positive("rates.plant_step", r.plant_step)?;
        positive("rates.log_period", r.log_period)?;
        if whole_ratio(r.inner_period(), r.plant_step).is_none() {
            return Err(invalid(
                "rates.inner_rate",
                format!(
                    "the inner period 1/{} s must be a whole multiple of rates.plant_step = {} s",
                    r.inner_rate, r.plant_step
                ),
            ));
        }
        if whole_ratio(r.outer_period, r.inner_period()).is_none() {
            return Err(invalid(
                "rates.outer_period",
                format!(
                    "must be a whole multiple of the inner period 1/{} s, got {} s",
                    r.inner_rate, r.outer_period
                ),
            ));
        }
        if whole_ratio(r.log_period, r.plant_step).is_none() {
            return Err(invalid(
                "rates.log_period",
                format!(
                    "must be a whole multiple of rates.plant_step = {} s, got {} s",
                    r.plant_step, r.log_period
                ),
            ));
        }
        if whole_ratio(self.duration, r.plant_step).is_none() {
            return Err(invalid(
                "duration",
                format!(
                    "must be a whole multiple of rates.plant_step = {} s, got {} s",
                    r.plant_step, self.duration
                ),
            ));
        }

        let m = &self.mpc;
        if m.horizon != PAPER_HORIZON {
            return Err(invalid(
                "mpc.horizon",
                format!(
                    "the simulator links the cascade built for N = {PAPER_HORIZON}, got {}",
                    m.horizon
                ),
            ));
        }
        each("mpc.position_weight", &m.position_weight, non_negative)?;
        each("mpc.velocity_weight", &m.velocity_weight, non_negative)?;
        each(
            "mpc.acceleration_weight",
            &m.acceleration_weight,
            non_negative,
        )?;
        each(
            "mpc.acceleration_increment_weight",
            &m.acceleration_increment_weight,
            non_negative,
        )?;
        each("mpc.acceleration_min", &m.acceleration_min, finite)?;
        each("mpc.acceleration_max", &m.acceleration_max, finite)?;
        for i in 0..3 {
            if m.acceleration_min[i] > m.acceleration_max[i] {
                return Err(invalid(
                    format!("mpc.acceleration_max[{i}]"),
                    "must not be below mpc.acceleration_min",
                ));
            }
        }
        each("mpc.jerk_max", &m.jerk_max, positive)?;

        let f = &self.flatness;
        if !(f.max_tilt_deg.is_finite() && f.max_tilt_deg > 0.0 && f.max_tilt_deg < 90.0) {
            return Err(invalid(
                "flatness.max_tilt_deg",
                format!("must be in (0, 90) deg, got {}", f.max_tilt_deg),
            ));
        }
        non_negative("flatness.min_thrust_ratio", f.min_thrust_ratio)?;
        positive("flatness.max_thrust_ratio", f.max_thrust_ratio)?;
        if f.max_thrust_ratio <= f.min_thrust_ratio.max(1.0) {
            return Err(invalid(
                "flatness.max_thrust_ratio",
                "must exceed 1 (hover) and flatness.min_thrust_ratio",
            ));
        }
        positive(
            "flatness.min_vertical_acceleration_ratio",
            f.min_vertical_acceleration_ratio,
        )?;
        non_negative(
            "flatness.rate_filter_time_constant",
            f.rate_filter_time_constant,
        )?;

        let a = &self.asmc;
        each("asmc.lambda", &a.lambda, positive)?;
        each("asmc.k1", &a.k1, positive)?;
        each("asmc.k2", &a.k2, non_negative)?;
        each("asmc.boundary_layer", &a.boundary_layer, positive)?;
        each("asmc.rho0", &a.rho0, non_negative)?;
        each("asmc.rho1", &a.rho1, non_negative)?;
        each("asmc.rho2", &a.rho2, non_negative)?;
        match &a.safeguard {
            SafeguardConfig::Plain => {}
            SafeguardConfig::Leakage { sigma } => each("asmc.safeguard.sigma", sigma, positive)?,
            SafeguardConfig::DeadZone { width } => {
                each("asmc.safeguard.width", width, positive)?;
                for (i, (w, phi)) in width.iter().zip(&a.boundary_layer).enumerate() {
                    if w > phi {
                        return Err(invalid(
                            format!("asmc.safeguard.width[{i}]"),
                            "must not exceed asmc.boundary_layer",
                        ));
                    }
                }
            }
        }
        if let Some(b) = &a.upper_bound {
            each("asmc.upper_bound.a0", &b.a0, positive)?;
            each("asmc.upper_bound.a1", &b.a1, positive)?;
            each("asmc.upper_bound.a2", &b.a2, positive)?;
        }
        if let Some(limit) = &a.torque_limit {
            each("asmc.torque_limit", limit, positive)?;
        }
        each("smc.switching_gain", &self.smc.switching_gain, non_negative)?;

        let rf = &self.reference;
        non_negative("reference.start_time", rf.start_time)?;
        positive("reference.duration", rf.duration)?;
        finite("reference.yaw_deg", rf.yaw_deg)?;
        if rf.control_points.len() < 2 || rf.control_points.len() > MAX_CONTROL_POINTS {
            return Err(invalid(
                "reference.control_points",
                format!(
                    "needs between 2 and {MAX_CONTROL_POINTS} points, got {}",
                    rf.control_points.len()
                ),
            ));
        }
        for (i, p) in rf.control_points.iter().enumerate() {
            each(&format!("reference.control_points[{i}]"), p, finite)?;
        }

        if self.disturbances.len() > MAX_PULSES {
            return Err(invalid(
                "disturbances",
                format!(
                    "at most {MAX_PULSES} pulses, got {}",
                    self.disturbances.len()
                ),
            ));
        }
        for (i, d) in self.disturbances.iter().enumerate() {
            non_negative(&format!("disturbances[{i}].onset"), d.onset)?;
            positive(&format!("disturbances[{i}].duration"), d.duration)?;
            finite(&format!("disturbances[{i}].amplitude"), d.amplitude)?;
        }

        let act = &self.actuator;
        non_negative("actuator.rotor_thrust_min", act.rotor_thrust_min)?;
        positive("actuator.rotor_thrust_max", act.rotor_thrust_max)?;
        positive("actuator.motor_time_constant", act.motor_time_constant)?;
        if act.rotor_thrust_max <= act.rotor_thrust_min {
            return Err(invalid(
                "actuator.rotor_thrust_max",
                "must be greater than actuator.rotor_thrust_min",
            ));
        }

        let n = &self.sensor_noise;
        non_negative("sensor_noise.position_std", n.position_std)?;
        non_negative("sensor_noise.velocity_std", n.velocity_std)?;
        non_negative("sensor_noise.attitude_std_deg", n.attitude_std_deg)?;
        non_negative("sensor_noise.rate_std_deg", n.rate_std_deg)?;
        non_negative("sensor_noise.latency", n.latency)?;

        non_negative("metrics.start", self.metrics.start)?;
        let (start, end) = self.metric_window();
        finite("metrics.end", end)?;
        if end <= start || end > self.duration + 1e-9 {
            return Err(invalid(
                "metrics.end",
                format!(
                    "the window [{start}, {end}] s must be non-empty and end by duration = {} s",
                    self.duration
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn expect_invalid(text: &str, field: &str) {
        match Scenario::from_toml_str(text) {
            Err(ScenarioError::Invalid { field: f, reason }) => {
                assert_eq!(f, field, "reason: {reason}");
                let msg = ScenarioError::Invalid { field: f, reason }.to_string();
                assert!(msg.contains(field), "{msg}");
            }
            other => panic!("expected Invalid({field}), got {other:?}"),
        }
    }

    #[test]
    fn paper_file_equals_defaults() {
        let paper = Scenario::paper().unwrap();
        assert_eq!(paper, Scenario::default());
        assert_eq!(paper.plant_steps(), 75_000);
        assert_eq!(paper.rates.plant_steps_per_inner(), 1);
        assert_eq!(paper.rates.inner_ticks_per_outer(), 20);
        assert_eq!(paper.rates.plant_steps_per_log(), 10);
        assert_eq!(paper.metric_window(), (0.0, 75.0));
    }

    #[test]
    fn flatness_defaults_match_the_crate() {
        use kestrel::kestrel_mpc::FlatnessSettings;
        let d = FlatnessSettings::<f64>::default();
        let f = FlatnessConfig::default();
        let mg = d.mass * d.gravity;
        assert!((f.max_tilt_deg.to_radians() - d.max_tilt).abs() < 1e-12);
        assert!((f.min_thrust_ratio * mg - d.min_thrust).abs() < 1e-12);
        assert!((f.max_thrust_ratio * mg - d.max_thrust).abs() < 1e-12);
        assert!(
            (f.min_vertical_acceleration_ratio * d.gravity - d.min_vertical_acceleration).abs()
                < 1e-12
        );
        assert_eq!(f.rate_filter_time_constant, d.rate_filter_time_constant);
    }

    #[test]
    fn horizon_must_match_the_linked_cascade() {
        expect_invalid("[mpc]\nhorizon = 10\n", "mpc.horizon");
    }

    #[test]
    fn shipped_scenarios_are_valid() {
        let tuned = Scenario::from_toml_str(include_str!("../../../scenarios/tuned.toml")).unwrap();
        assert_eq!(tuned.name, "tuned");
        assert_eq!(tuned.disturbances, Scenario::default().disturbances);
        assert_eq!(tuned.reference, Scenario::default().reference);
    }

    #[test]
    fn paper_regime_keeps_every_value_the_paper_states() {
        let text = include_str!("../../../scenarios/paper-regime.toml");
        let regime = Scenario::from_toml_str(text).unwrap();
        let paper = Scenario::default();
        assert_eq!(regime.name, "paper-regime");
        assert_eq!(regime.vehicle, paper.vehicle);
        assert_eq!(regime.plant, paper.plant);
        assert_eq!(regime.rates, paper.rates);
        assert_eq!(regime.mpc.horizon, paper.mpc.horizon);
        assert_eq!(regime.reference, paper.reference);
        assert_eq!(regime.disturbances, paper.disturbances);
        assert_eq!(regime.asmc.safeguard, paper.asmc.safeguard);
        assert_eq!(regime.asmc.upper_bound, None);
        assert_eq!(regime.asmc.torque_limit, None);
        assert!(!regime.actuator.enabled && !regime.sensor_noise.enabled);
        // K_2 is not refitted: the same for both controllers as in the paper preset.
        assert_eq!(regime.asmc.k2, paper.asmc.k2);
        assert_eq!(regime.smc, paper.smc);
        // The paper's rho, scaled by one common factor (its units are not stated).
        let scale = regime.asmc.rho0[0] / paper.asmc.rho0[0];
        for (ours, theirs) in [
            (regime.asmc.rho0, paper.asmc.rho0),
            (regime.asmc.rho1, paper.asmc.rho1),
            (regime.asmc.rho2, paper.asmc.rho2),
        ] {
            for i in 0..3 {
                assert!((ours[i] - scale * theirs[i]).abs() < 1e-9 * ours[i]);
            }
        }
        // Lambda and K_1 scaled together by one factor.
        let stiffness = regime.asmc.lambda[0] / paper.asmc.lambda[0];
        for i in 0..3 {
            assert!((regime.asmc.lambda[i] - stiffness * paper.asmc.lambda[i]).abs() < 1e-12);
            assert!((regime.asmc.k1[i] - stiffness * paper.asmc.k1[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn empty_file_is_the_paper_scenario() {
        assert_eq!(Scenario::from_toml_str("").unwrap(), Scenario::default());
    }

    #[test]
    fn round_trips_through_toml() {
        let s = Scenario::default();
        let text = s.to_toml_string().unwrap();
        assert_eq!(Scenario::from_toml_str(&text).unwrap(), s);
    }

    #[test]
    fn explicit_empty_disturbances_mean_none() {
        let s = Scenario::from_toml_str("disturbances = []").unwrap();
        assert!(s.disturbances.is_empty());
    }

    #[test]
    fn unknown_field_is_named() {
        let err = Scenario::from_toml_str("[rates]\ninner_hz = 500.0\n").unwrap_err();
        let msg = err.to_string();
        assert!(matches!(err, ScenarioError::Parse(_)));
        assert!(msg.contains("inner_hz"), "{msg}");
    }

    #[test]
    fn wrong_type_is_named() {
        let err = Scenario::from_toml_str("[vehicle]\nmass = \"heavy\"\n").unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("mass"), "{msg}");
    }

    #[test]
    fn bad_channel_is_named() {
        let text = "[[disturbances]]\nchannel = \"lift\"\nonset = 1.0\nduration = 1.0\n\
                    amplitude = 1.0\n";
        let msg = Scenario::from_toml_str(text).unwrap_err().to_string();
        assert!(msg.contains("lift"), "{msg}");
    }

    #[test]
    fn negative_duration_rejected() {
        expect_invalid("duration = -1.0", "duration");
    }

    #[test]
    fn duration_not_multiple_of_step_rejected() {
        expect_invalid("duration = 75.0005", "duration");
    }

    #[test]
    fn inner_rate_not_multiple_of_plant_step_rejected() {
        expect_invalid("[rates]\ninner_rate = 300.0\n", "rates.inner_rate");
    }

    #[test]
    fn outer_period_not_multiple_of_inner_rejected() {
        expect_invalid(
            "[rates]\ninner_rate = 500.0\nouter_period = 0.005\n",
            "rates.outer_period",
        );
    }

    #[test]
    fn log_period_not_multiple_rejected() {
        expect_invalid("[rates]\nlog_period = 0.0015\n", "rates.log_period");
    }

    #[test]
    fn non_positive_inertia_rejected_with_index() {
        expect_invalid(
            "[vehicle]\ninertia = [0.01, 0.0, 0.02]\n",
            "vehicle.inertia[1]",
        );
    }

    #[test]
    fn bad_pulse_rejected_with_index() {
        let text = "[[disturbances]]\nchannel = \"roll\"\nonset = 1.0\nduration = 1.0\n\
                    amplitude = 1.0\n[[disturbances]]\nchannel = \"yaw\"\nonset = 2.0\n\
                    duration = 0.0\namplitude = 1.0\n";
        expect_invalid(text, "disturbances[1].duration");
    }

    #[test]
    fn too_few_control_points_rejected() {
        expect_invalid(
            "[reference]\ncontrol_points = [[0.0, 0.0, 0.0]]\n",
            "reference.control_points",
        );
    }

    #[test]
    fn metric_window_beyond_run_rejected() {
        expect_invalid("[metrics]\nstart = 10.0\nend = 80.0\n", "metrics.end");
        expect_invalid("[metrics]\nstart = 10.0\nend = 5.0\n", "metrics.end");
    }

    #[test]
    fn tilt_limit_range_checked() {
        expect_invalid("[flatness]\nmax_tilt_deg = 95.0\n", "flatness.max_tilt_deg");
    }

    #[test]
    fn acceleration_limits_ordered() {
        expect_invalid(
            "[mpc]\nacceleration_min = [-1.0, 2.0, -1.0]\nacceleration_max = [1.0, 1.0, 1.0]\n",
            "mpc.acceleration_max[1]",
        );
    }

    #[test]
    fn safeguard_variants_parse_and_validate() {
        let s = Scenario::from_toml_str(
            "[asmc]\nsafeguard = { kind = \"leakage\", sigma = [0.2, 0.2, 0.2] }\n",
        )
        .unwrap();
        assert_eq!(
            s.asmc.safeguard,
            SafeguardConfig::Leakage { sigma: [0.2; 3] }
        );
        expect_invalid(
            "[asmc]\nsafeguard = { kind = \"dead_zone\", width = [0.1, 0.5, 0.1] }\n",
            "asmc.safeguard.width[1]",
        );
        let msg = Scenario::from_toml_str("[asmc]\nsafeguard = { kind = \"magic\" }\n")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("magic"), "{msg}");
    }

    #[test]
    fn actuator_limits_ordered() {
        expect_invalid(
            "[actuator]\nrotor_thrust_min = 5.0\nrotor_thrust_max = 4.0\n",
            "actuator.rotor_thrust_max",
        );
    }

    #[test]
    fn name_must_be_a_folder_name() {
        expect_invalid("name = \"../x\"", "name");
    }

    #[test]
    fn whole_ratio_checks() {
        assert_eq!(whole_ratio(0.02, 0.001), Some(20));
        assert_eq!(whole_ratio(1.0 / 1000.0, 0.001), Some(1));
        assert_eq!(whole_ratio(0.0015, 0.001), None);
        assert_eq!(whole_ratio(0.0005, 0.001), None);
        assert_eq!(whole_ratio(-1.0, 0.001), None);
    }
}
