//! Scenario files: everything one closed-loop run needs, read from TOML.
//!
//! A scenario names the vehicle (Table I), the controller settings, the loop rates, the
//! reference (the Bezier trajectory of Section IV), the disturbances injected at the plant
//! input (Table II, eq. (33)), the optional actuator and sensor-noise models, the seed, the
//! duration and the window over which the metrics of eq. (34)–(36) are taken.
//!
//! # One settings vocabulary
//!
//! The controller sections *are* the controller crates' settings types, with their field
//! names, units and defaults (their `serde` feature); the scenario adds no copy of them:
//!
//! | section | type | notes |
//! |---|---|---|
//! | `[vehicle]` | [`kestrel::Vehicle`] | the controller's model (Table I) |
//! | `[mpc]` | [`kestrel::kestrel_mpc::MpcSettings`] | `sample_time`: see below |
//! | `[flatness]` | [`kestrel::kestrel_mpc::FlatnessSettings`] | `mass`, `gravity`, `sample_time`: see below |
//! | `[asmc]`, `[asmc.adaptation]`, `[asmc.adaptation.initial]` | [`kestrel::kestrel_asmc::AsmcSettings`] | the MPC–ASMC inner loop |
//! | `[smc]` | [`SmcConfig`] | the MPC–SMC baseline: `asmc` with adaptation off and this K₂ |
//! | `[qp]`, `[qp.active_set]`, `[qp.admm]` | [`kestrel::kestrel_qp::FallbackSettings`] | fields override [`kestrel::kestrel_mpc::default_qp_settings`] |
//! | `[input_bounds]` | [`kestrel::InputBounds`] | plausibility bounds on the cascade's input |
//! | `[actuator]` | [`kestrel_plant::ActuatorSettings`] | the plant's rotor model |
//!
//! The rest is the simulator's own: `[plant]` (model mismatch), `[rates]`, `[reference]`,
//! `[[disturbances]]`, `[sensor_noise]`, `[metrics]`. Every section lists only what it
//! changes: an absent field takes its type's default. Units are SI throughout the
//! controller sections (angles in rad, thrust in N); the simulator's own sections say so
//! where they use degrees (`_deg`).
//!
//! A few fields of the controller types are fixed by another section, as in
//! [`kestrel::CascadeSettings`]: the MPC's and the flatness mapping's `sample_time` are
//! `rates.outer_period`, the flatness mapping's `mass` and `gravity` are the vehicle's. A
//! scenario leaves them out (or gives the same value); any other value is rejected.
//! The QP settings default to [`kestrel::kestrel_mpc::default_qp_settings`] in the
//! cascade's scalar type (its tolerances depend on it, e.g. `ε^0.7`), so `[qp]` holds only
//! the fields it overrides.
//!
//! Every section and field has a default, and the defaults *are* the paper's Section IV
//! scenario, so an empty file is the paper scenario. `scenarios/paper.toml` spells every
//! value out (a unit test checks that it equals [`Scenario::default`]). Unknown fields are
//! rejected, and [`Scenario::validate`] rejects values that parse but make no sense, naming
//! the field (`rates.inner_rate`, `asmc.boundary_layer`, `disturbances[1].duration`, ...)
//! and the reason. The controller sections are checked by their types' own `validate`.

use std::fmt;
use std::path::Path;

use kestrel::kestrel_asmc::{AsmcError, AsmcSettings};
use kestrel::kestrel_mpc::{
    EstimatorError, EstimatorSettings, FlatnessSettings, MpcSettings, default_qp_settings,
};
use kestrel::kestrel_qp::{FallbackSettings, QpError};
use kestrel::{CascadeError, CascadeSettings, Delays, InputBounds, RotorAllocation};
use kestrel_plant::{
    ActuatorSettings, Channel as PlantChannel, DisturbanceSchedule, HalfSinePulse, PlantError,
    TABLE2_PULSES, Vehicle,
};
use nalgebra::{RealField, Vector3};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::bezier::{BezierTrajectory, MAX_CONTROL_POINTS};
use crate::run::ControllerKind;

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
    /// The controller's model of the vehicle (Table I). Default: the QDrone2.
    pub vehicle: Vehicle<f64>,
    /// Differences between the simulated plant and the controller's model.
    pub plant: PlantConfig,
    /// Loop rates and logging period.
    pub rates: RatesConfig,
    /// Outer-loop MPC, eq. (8)–(10). Its `sample_time` is `rates.outer_period`.
    pub mpc: MpcSettings<f64>,
    /// Flatness mapping limits, eq. (11)–(13). Its mass and gravity are the vehicle's, its
    /// sample time `rates.outer_period`.
    pub flatness: FlatnessSettings<f64>,
    /// Adaptive sliding-mode attitude controller, eq. (14)–(21) (the MPC–ASMC inner loop;
    /// `adaptation.enabled` must stay `true`).
    pub asmc: AsmcSettings<f64>,
    /// Fixed-gain SMC baseline (same surface and boundary layer as the ASMC).
    pub smc: SmcConfig,
    /// Fields of the MPC's QP solver settings ([`FallbackSettings`]) that differ from
    /// [`default_qp_settings`] in the cascade's scalar type; see [`Scenario::qp_settings`].
    /// Default: none (empty).
    #[serde(skip_serializing_if = "toml::Table::is_empty")]
    pub qp: toml::Table,
    /// Plausibility bounds on the cascade's measurements and references.
    pub input_bounds: InputBounds<f64>,
    /// The outer loop's offset-free estimator (off by default, as in the paper).
    pub estimator: EstimatorSettings<f64>,
    /// Rotor allocation on the controller side (off by default: the cascade ends at the
    /// generalized input). The plant's rotors are `[actuator]`.
    pub rotors: RotorAllocation<f64>,
    /// The delays the cascade compensates (none by default). The plant's own delays are
    /// `[actuator] motor_time_constant` and `[sensor_noise] latency`.
    pub delays: Delays<f64>,
    /// Position and yaw reference.
    pub reference: ReferenceConfig,
    /// Half-sine pulses added to the generalized input at the plant, eq. (33).
    /// Default: Table II. An explicit empty list (`disturbances = []`) means none.
    pub disturbances: Vec<DisturbancePulse>,
    /// Rotor-level actuator model of the plant (off by default: GF reaches the plant
    /// unchanged).
    pub actuator: ActuatorSettings<f64>,
    /// Measurement noise on the state the controller sees (off by default).
    pub sensor_noise: SensorNoiseConfig,
    /// Time window of the metrics, eq. (34)–(36).
    pub metrics: MetricWindow,
}

impl Default for Scenario {
    fn default() -> Self {
        let vehicle = Vehicle::qdrone2();
        Self {
            name: "paper".into(),
            description: "Section IV: Bezier trajectory under the Table II generalized-input \
                          disturbances"
                .into(),
            seed: 1,
            duration: 75.0,
            scalar: Scalar::F64,
            vehicle,
            plant: PlantConfig::default(),
            rates: RatesConfig::default(),
            mpc: MpcSettings::default(),
            flatness: FlatnessSettings::from_vehicle(&vehicle),
            asmc: AsmcSettings::asmc(),
            smc: SmcConfig::default(),
            qp: toml::Table::new(),
            input_bounds: InputBounds::default(),
            estimator: EstimatorSettings::default(),
            rotors: RotorAllocation::default(),
            delays: Delays::default(),
            reference: ReferenceConfig::default(),
            disturbances: DisturbancePulse::table2(),
            actuator: ActuatorSettings::default(),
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
    /// MPC and flatness sample time T_s, s (their `sample_time`). Default 0.02 (Section
    /// III-A).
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

        self.vehicle
            .validate()
            .map_err(|e| plant_setting("vehicle", e))?;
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

        self.validate_controller()?;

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

        self.actuator
            .validate()
            .map_err(|e| plant_setting("actuator", e))?;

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

    /// Checks the controller sections with their types' own `validate`, the fields fixed by
    /// another section, and the QP overrides (in the scenario's scalar type).
    fn validate_controller(&self) -> Result<(), ScenarioError> {
        MpcSettings {
            sample_time: self.rates.outer_period,
            ..self.mpc
        }
        .validate()
        .map_err(|e| invalid(prefixed("mpc", e.field()), e.to_string()))?;
        fixed_by(
            "mpc.sample_time",
            self.mpc.sample_time,
            MpcSettings::<f64>::default().sample_time,
            "rates.outer_period",
            self.rates.outer_period,
        )?;
        self.delays
            .validate(self.rates.outer_period)
            .map_err(|e| invalid("delays", e.to_string()))?;
        self.estimator.validate().map_err(|e| match e {
            EstimatorError::InvalidSetting(field) => {
                invalid(format!("estimator.{}", field.name()), e.to_string())
            }
            _ => invalid("estimator", e.to_string()),
        })?;
        if self.rotors.enabled {
            self.rotors
                .validate(self.vehicle.mass * self.vehicle.gravity)
                .map_err(|e| invalid("rotors", e.to_string()))?;
        }
        let d = FlatnessSettings::<f64>::default();
        let f = &self.flatness;
        fixed_by(
            "flatness.mass",
            f.mass,
            d.mass,
            "vehicle.mass",
            self.vehicle.mass,
        )?;
        fixed_by(
            "flatness.gravity",
            f.gravity,
            d.gravity,
            "vehicle.gravity",
            self.vehicle.gravity,
        )?;
        fixed_by(
            "flatness.sample_time",
            f.sample_time,
            d.sample_time,
            "rates.outer_period",
            self.rates.outer_period,
        )?;
        self.flatness_settings().validate().map_err(|e| {
            let field = match e.field() {
                Some("mass") => "vehicle.mass".to_owned(),
                Some("gravity") => "vehicle.gravity".to_owned(),
                Some("sample_time") => "rates.outer_period".to_owned(),
                other => prefixed("flatness", other),
            };
            invalid(field, e.to_string())
        })?;

        if !self.asmc.adaptation.enabled {
            return Err(invalid(
                "asmc.adaptation.enabled",
                "must be true: the `asmc` section is the adaptive inner loop (the fixed-gain \
                 baseline is the `smc` section)",
            ));
        }
        self.asmc
            .validate()
            .map_err(|e| attitude_setting("asmc", e))?;
        if let Err(e) = self.attitude(ControllerKind::Smc).validate() {
            return Err(match e {
                AsmcError::InvalidSetting(s) if s.field() == "k2" => {
                    invalid("smc.switching_gain", s.requirement())
                }
                other => attitude_setting("asmc", other),
            });
        }

        match self.scalar {
            Scalar::F64 => self.qp_settings::<f64>().map(drop)?,
            Scalar::F32 => self.qp_settings::<f32>().map(drop)?,
        }
        self.input_bounds.validate().map_err(|e| match e {
            CascadeError::InvalidInputBounds(b) => invalid(
                format!("input_bounds.{}", b.field()),
                "must be finite and > 0",
            ),
            other => invalid("input_bounds", other.to_string()),
        })
    }

    /// The model the plant simulates: `vehicle` with the `plant` mismatch applied.
    pub fn plant_vehicle(&self) -> Vehicle<f64> {
        let (v, m) = (&self.vehicle, &self.plant);
        let k = m.inertia_scale;
        Vehicle {
            mass: v.mass * m.mass_scale,
            inertia: Vector3::new(v.inertia.x * k[0], v.inertia.y * k[1], v.inertia.z * k[2]),
            ..*v
        }
    }

    /// The flatness settings the cascade uses: `flatness` with the vehicle's mass and
    /// gravity and the sample time `rates.outer_period` (as the cascade itself does).
    pub fn flatness_settings(&self) -> FlatnessSettings<f64> {
        FlatnessSettings {
            mass: self.vehicle.mass,
            gravity: self.vehicle.gravity,
            sample_time: self.rates.outer_period,
            ..self.flatness
        }
    }

    /// The attitude settings of one inner loop: `asmc` for MPC–ASMC; for MPC–SMC the same
    /// with adaptation off and `smc.switching_gain` as K₂ (as
    /// [`AsmcSettings::smc`] relates to [`AsmcSettings::asmc`]).
    pub fn attitude(&self, controller: ControllerKind) -> AsmcSettings<f64> {
        let mut a = self.asmc;
        if controller == ControllerKind::Smc {
            a.adaptation.enabled = false;
            a.k2 = Vector3::from(self.smc.switching_gain);
        }
        a
    }

    /// The MPC's QP solver settings in `T`: [`default_qp_settings`]`::<T>()` with the
    /// fields of `[qp]` in place of its own, validated.
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] naming `qp` (an unknown field or a value of the wrong
    /// type) or the offending field, e.g. `qp.active_set.max_iterations`.
    pub fn qp_settings<T>(&self) -> Result<FallbackSettings<T>, ScenarioError>
    where
        T: RealField + Copy + Serialize + DeserializeOwned,
    {
        let mut table = match toml::Value::try_from(default_qp_settings::<T>()) {
            Ok(toml::Value::Table(table)) => table,
            _ => return Err(invalid("qp", "the default QP settings are not a table")),
        };
        merge(&mut table, &self.qp);
        let settings: FallbackSettings<T> = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| invalid("qp", e.message().trim().to_owned()))?;
        settings.validate().map_err(|e| match e {
            QpError::InvalidSettings(s) => invalid(format!("qp.{}", s.field()), s.requirement()),
            other => invalid("qp", other.to_string()),
        })?;
        Ok(settings)
    }

    /// The settings of the cascade this scenario runs with `controller`, in `T`: the
    /// controller sections as they are (converted from f64 to `T` by rounding), the inner
    /// ticks per outer tick from `rates`, the QP settings of [`Scenario::qp_settings`].
    ///
    /// # Errors
    /// As [`Scenario::qp_settings`]; a scenario that passed [`Scenario::validate`] does
    /// not fail.
    pub fn cascade_settings<T>(
        &self,
        controller: ControllerKind,
    ) -> Result<CascadeSettings<T>, ScenarioError>
    where
        T: RealField + Copy + Serialize + DeserializeOwned,
    {
        let f64_settings = CascadeSettings {
            vehicle: self.vehicle,
            mpc: MpcSettings {
                sample_time: self.rates.outer_period,
                ..self.mpc
            },
            flatness: self.flatness_settings(),
            attitude: self.attitude(controller),
            inner_ticks_per_outer: u32::try_from(self.rates.inner_ticks_per_outer())
                .unwrap_or(u32::MAX),
            qp: default_qp_settings::<f64>(),
            estimator: self.estimator,
            rotors: self.rotors,
            delays: self.delays,
        };
        let mut settings: CascadeSettings<T> = convert(&f64_settings)?;
        settings.qp = self.qp_settings::<T>()?;
        Ok(settings)
    }
}

/// `value` converted through its serde form (f64 → f32 rounds to nearest, as `as` does).
fn convert<A: Serialize, B: DeserializeOwned>(value: &A) -> Result<B, ScenarioError> {
    let fail = |e: &dyn fmt::Display| invalid("scenario", format!("cannot convert: {e}"));
    let v = toml::Value::try_from(value).map_err(|e| fail(&e))?;
    v.try_into().map_err(|e: toml::de::Error| fail(&e))
}

/// `overrides` written over `base`, table by table.
fn merge(base: &mut toml::Table, overrides: &toml::Table) {
    for (key, value) in overrides {
        match (base.get_mut(key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            _ => {
                base.insert(key.clone(), value.clone());
            }
        }
    }
}

/// `section.field`, or `section` alone when the error names no field.
fn prefixed(section: &str, field: Option<&str>) -> String {
    match field {
        Some(f) => format!("{section}.{f}"),
        None => section.to_owned(),
    }
}

/// A rejected plant-crate setting of `section`.
fn plant_setting(section: &str, e: PlantError) -> ScenarioError {
    match e {
        PlantError::InvalidParameter { which } => {
            invalid(format!("{section}.{}", which.field()), which.describe())
        }
        other => invalid(section, other.to_string()),
    }
}

/// A rejected attitude-controller setting of `section`.
fn attitude_setting(section: &str, e: AsmcError) -> ScenarioError {
    match e {
        AsmcError::InvalidSetting(s) => {
            invalid(format!("{section}.{}", s.field()), s.requirement())
        }
        other => invalid(section, other.to_string()),
    }
}

/// A controller field whose value another section fixes: it must be left at its default
/// (left out) or equal the value of `home`.
fn fixed_by(
    field: &str,
    value: f64,
    default: f64,
    home: &str,
    home_value: f64,
) -> Result<(), ScenarioError> {
    if value == default || value == home_value {
        Ok(())
    } else {
        Err(invalid(
            field,
            format!("is {home} = {home_value} (leave it out), got {value}"),
        ))
    }
}
#[cfg(test)]
mod tests {
    use super::*;
    use kestrel::kestrel_asmc::Safeguard;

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
        assert_eq!(regime.reference, paper.reference);
        assert_eq!(regime.disturbances, paper.disturbances);
        let (ours, theirs) = (&regime.asmc.adaptation, &paper.asmc.adaptation);
        assert_eq!(ours.safeguard, theirs.safeguard);
        assert_eq!(ours.upper_bound, None);
        assert_eq!(regime.asmc.torque_limit, None);
        assert!(!regime.actuator.enabled && !regime.sensor_noise.enabled);
        // K_2 is not refitted: the same for both controllers as in the paper preset.
        assert_eq!(regime.asmc.k2, paper.asmc.k2);
        assert_eq!(regime.smc, paper.smc);
        // The paper's rho, scaled by one common factor (its units are not stated).
        let scale = ours.rho0[0] / theirs.rho0[0];
        for (ours, theirs) in [
            (ours.rho0, theirs.rho0),
            (ours.rho1, theirs.rho1),
            (ours.rho2, theirs.rho2),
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
    fn non_positive_inertia_rejected() {
        expect_invalid(
            "[vehicle]\ninertia = [0.01, 0.0, 0.02]\n",
            "vehicle.inertia",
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
        expect_invalid("[flatness]\nmax_tilt = 1.6\n", "flatness.max_tilt");
    }

    #[test]
    fn acceleration_limits_ordered() {
        expect_invalid(
            "[mpc]\nacceleration_min = [-1.0, 2.0, -1.0]\nacceleration_max = [1.0, 1.0, 1.0]\n",
            "mpc.acceleration_max",
        );
    }

    #[test]
    fn safeguard_variants_parse_and_validate() {
        let s = Scenario::from_toml_str(
            "[asmc.adaptation]\nsafeguard = { leakage = { sigma = [0.2, 0.2, 0.2] } }\n",
        )
        .unwrap();
        assert_eq!(
            s.asmc.adaptation.safeguard,
            Safeguard::Leakage {
                sigma: Vector3::repeat(0.2)
            }
        );
        let s = Scenario::from_toml_str("[asmc.adaptation]\nsafeguard = \"plain\"\n").unwrap();
        assert_eq!(s.asmc.adaptation.safeguard, Safeguard::Plain);
        expect_invalid(
            "[asmc.adaptation]\nsafeguard = { dead_zone = { width = [0.1, 0.5, 0.1] } }\n",
            "asmc.adaptation.safeguard.dead_zone.width",
        );
        let msg = Scenario::from_toml_str("[asmc.adaptation]\nsafeguard = \"magic\"\n")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("magic"), "{msg}");
    }

    #[test]
    fn controller_errors_name_the_field() {
        expect_invalid(
            "[asmc]\nboundary_layer = [0.25, 0.0, 0.3]\n",
            "asmc.boundary_layer",
        );
        expect_invalid(
            "[asmc.adaptation.initial]\na1 = [0.0, -1.0, 0.0]\n",
            "asmc.adaptation.initial",
        );
        expect_invalid(
            "[asmc]\nsingularity_margin = 2.0\n",
            "asmc.singularity_margin",
        );
        expect_invalid(
            "[asmc.adaptation]\nenabled = false\n",
            "asmc.adaptation.enabled",
        );
        expect_invalid(
            "[smc]\nswitching_gain = [1.0, -1.0, 1.0]\n",
            "smc.switching_gain",
        );
        expect_invalid(
            "[mpc]\nvelocity_weight = [1.0, -1.0, 1.0]\n",
            "mpc.velocity_weight",
        );
        expect_invalid("[mpc]\njerk_max = [40.0, 0.0, 40.0]\n", "mpc.jerk_max");
        expect_invalid("[vehicle]\ngravity = 0.0\n", "vehicle.gravity");
        expect_invalid("[flatness]\nmin_thrust = 40.0\n", "flatness.max_thrust");
        expect_invalid("[input_bounds]\nangle = 0.0\n", "input_bounds.angle");
        expect_invalid(
            "[qp.active_set]\nmax_iterations = 0\n",
            "qp.active_set.max_iterations",
        );
        expect_invalid("[qp.admm]\nalpha = 2.5\n", "qp.admm.alpha");
        expect_invalid("[qp.admm]\nalpha = \"big\"\n", "qp");
        expect_invalid("[qp]\nsolver = 1\n", "qp");
    }

    #[test]
    fn fields_fixed_by_another_section_must_agree() {
        expect_invalid("[mpc]\nsample_time = 0.01\n", "mpc.sample_time");
        expect_invalid("[flatness]\nmass = 2.0\n", "flatness.mass");
        expect_invalid("[flatness]\ngravity = 9.8\n", "flatness.gravity");
        expect_invalid("[flatness]\nsample_time = 0.01\n", "flatness.sample_time");
        // The value of the section that fixes it, or the type's default, is accepted.
        let s = Scenario::from_toml_str(
            "[rates]\nouter_period = 0.01\n[mpc]\nsample_time = 0.01\n[vehicle]\nmass = 2.0\n",
        )
        .unwrap();
        let c = s.cascade_settings::<f64>(ControllerKind::Asmc).unwrap();
        assert_eq!(c.mpc.sample_time, 0.01);
        assert_eq!(c.flatness.sample_time, 0.01);
        assert_eq!(c.flatness.mass, 2.0);
        assert_eq!(c.inner_ticks_per_outer, 10);
    }

    #[test]
    fn qp_overrides_keep_the_other_defaults_in_the_cascade_scalar() {
        let s = Scenario::from_toml_str("[qp.active_set]\nmax_iterations = 50\n").unwrap();
        let mut want64 = default_qp_settings::<f64>();
        want64.active_set.max_iterations = 50;
        assert_eq!(s.qp_settings::<f64>().unwrap(), want64);
        let mut want32 = default_qp_settings::<f32>();
        want32.active_set.max_iterations = 50;
        assert_eq!(s.qp_settings::<f32>().unwrap(), want32);
        // No `[qp]`: exactly the MPC's defaults.
        let paper = Scenario::default();
        assert_eq!(paper.qp_settings::<f64>().unwrap(), default_qp_settings());
        assert_eq!(paper.qp_settings::<f32>().unwrap(), default_qp_settings());
    }

    /// Every field of every controller settings type at a value other than its default,
    /// with the input bounds and the SMC baseline's gain.
    fn non_default_settings() -> (CascadeSettings<f64>, InputBounds<f64>, [f64; 3]) {
        use kestrel::kestrel_asmc::{Adaptation, AdaptiveEstimates};
        use kestrel::kestrel_qp::{ActiveSetSettings, AdmmSettings, Selection};
        let vehicle = Vehicle {
            mass: 1.7,
            inertia: Vector3::new(0.02, 0.021, 0.035),
            roll_arm: 0.26,
            pitch_arm: 0.21,
            yaw_torque_ratio: 0.015,
            gravity: 9.8,
        };
        let outer_period = 0.01;
        let settings = CascadeSettings {
            vehicle,
            mpc: MpcSettings {
                sample_time: outer_period,
                position_weight: [11.0, 12.0, 13.0],
                velocity_weight: [1.1, 1.2, 1.3],
                acceleration_weight: [0.011, 0.012, 0.013],
                acceleration_increment_weight: [0.021, 0.022, 0.023],
                acceleration_min: [-3.0, -3.5, -2.5],
                acceleration_max: [3.1, 3.6, 2.6],
                jerk_max: [30.0, 31.0, 32.0],
            },
            flatness: FlatnessSettings {
                mass: vehicle.mass,
                gravity: vehicle.gravity,
                max_tilt: 0.5,
                min_thrust: 2.0,
                max_thrust: 30.0,
                min_vertical_acceleration: 2.5,
                sample_time: outer_period,
                rate_filter_time_constant: 0.03,
            },
            attitude: AsmcSettings {
                lambda: Vector3::new(9.0, 9.5, 4.5),
                k1: Vector3::new(21.0, 22.0, 11.0),
                k2: Vector3::new(5.5, 5.6, 3.3),
                boundary_layer: Vector3::new(0.4, 0.45, 0.35),
                adaptation: Adaptation {
                    enabled: true,
                    rho0: Vector3::new(0.1, 0.2, 0.3),
                    rho1: Vector3::new(0.4, 0.5, 0.6),
                    rho2: Vector3::new(0.7, 0.8, 0.9),
                    initial: AdaptiveEstimates {
                        a0: Vector3::new(1.0, 2.0, 3.0),
                        a1: Vector3::new(4.0, 5.0, 6.0),
                        a2: Vector3::new(0.5, 0.6, 0.7),
                    },
                    upper_bound: Some(AdaptiveEstimates::uniform(60.0, 210.0, 25.0)),
                    safeguard: Safeguard::DeadZone {
                        width: Vector3::new(0.1, 0.2, 0.3),
                    },
                    freeze_when_limited: false,
                },
                torque_limit: Some(Vector3::new(1.0, 1.1, 0.5)),
                singularity_margin: 0.2,
            },
            inner_ticks_per_outer: 5,
            qp: FallbackSettings {
                active_set: ActiveSetSettings {
                    max_iterations: 123,
                    primal_tolerance: 1e-10,
                    dual_tolerance: 2e-10,
                    dependence_tolerance: 3e-9,
                    selection: Selection::LargestDistance,
                },
                admm: AdmmSettings {
                    rho: Some(0.5),
                    sigma: 2e-6,
                    alpha: 1.5,
                    max_iterations: 1234,
                    check_interval: 7,
                    eps_abs: 2e-6,
                    eps_rel: 3e-6,
                    eps_primal_infeasible: 4e-6,
                },
            },
            estimator: EstimatorSettings {
                enabled: true,
                position_std: 0.004,
                velocity_std: 0.02,
                acceleration_std: 0.6,
                disturbance_rate_std: 1.5,
                disturbance_limit: 4.0,
            },
            rotors: RotorAllocation {
                enabled: true,
                thrust_min: 0.5,
                thrust_max: 8.5,
            },
            delays: Delays {
                latency: 0.005,
                motor_time_constant: 0.02,
            },
        };
        let bounds = InputBounds {
            position: 500.0,
            velocity: 50.0,
            angle: 100.0,
            rate: 20.0,
        };
        (settings, bounds, [6.0, 6.5, 3.5])
    }

    /// A value through TOML text and back.
    fn round_trip<T: Serialize + DeserializeOwned + PartialEq + fmt::Debug>(value: &T) {
        let text = toml::to_string(value).unwrap();
        let back: T = toml::from_str(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert_eq!(&back, value, "{text}");
    }

    #[test]
    fn settings_types_round_trip_through_toml() {
        use kestrel::kestrel_asmc::{Adaptation, AdaptiveEstimates};
        use kestrel::kestrel_qp::{ActiveSetSettings, AdmmSettings, Selection};
        let (full, bounds, _) = non_default_settings();
        for c in [
            full,
            CascadeSettings::paper(kestrel::ControllerKind::Asmc),
            CascadeSettings::paper(kestrel::ControllerKind::Smc),
        ] {
            round_trip(&c);
            round_trip(&c.vehicle);
            round_trip(&c.mpc);
            round_trip(&c.flatness);
            round_trip(&c.attitude);
            round_trip(&c.attitude.adaptation);
            round_trip(&c.attitude.adaptation.initial);
            round_trip(&c.qp);
            round_trip(&c.qp.active_set);
            round_trip(&c.qp.admm);
            round_trip(&c.estimator);
            round_trip(&c.rotors);
            round_trip(&c.delays);
        }
        round_trip(&CascadeSettings::<f32>::paper(
            kestrel::ControllerKind::Asmc,
        ));
        round_trip(&bounds);
        round_trip(&InputBounds::<f32>::default());
        round_trip(&ActuatorSettings::<f64>::default());
        round_trip(&ActuatorSettings {
            enabled: true,
            rotor_thrust_min: 0.5,
            rotor_thrust_max: 8.0,
            motor_time_constant: 0.02,
        });
        for safeguard in [
            Safeguard::Plain,
            Safeguard::Leakage {
                sigma: Vector3::new(0.1, 0.2, 0.3),
            },
            Safeguard::DeadZone {
                width: Vector3::new(0.01, 0.02, 0.03),
            },
        ] {
            round_trip(&Adaptation {
                safeguard,
                upper_bound: None,
                ..Adaptation::<f64>::flight()
            });
        }
        round_trip(&AdaptiveEstimates::<f32>::uniform(1.0, 2.0, 3.0));
        for selection in [
            Selection::LargestViolation,
            Selection::LargestDistance,
            Selection::LargestDualGain,
        ] {
            round_trip(&ActiveSetSettings::<f64> {
                selection,
                ..ActiveSetSettings::default()
            });
        }
        round_trip(&AdmmSettings::<f32>::default());
        // Absent fields take the type's default; unknown fields are rejected.
        let a: AsmcSettings<f64> = toml::from_str("k1 = [1.0, 2.0, 3.0]").unwrap();
        assert_eq!(
            a,
            AsmcSettings {
                k1: Vector3::new(1.0, 2.0, 3.0),
                ..AsmcSettings::default()
            }
        );
        assert!(toml::from_str::<MpcSettings<f64>>("horizon = 20").is_err());
    }

    #[test]
    fn a_scenario_can_set_every_controller_setting() {
        let (full, bounds, smc_gain) = non_default_settings();
        // Each controller section serialized from the non-default settings (the fields
        // another section fixes agree with `vehicle` and `rates`).
        let mut file = toml::Table::new();
        let mut section = |name: &str, value: toml::Value| {
            file.insert(name.to_owned(), value);
        };
        let v = |x: &dyn erased::ToValue| x.to_value();
        section("vehicle", v(&full.vehicle));
        section("mpc", v(&full.mpc));
        section("flatness", v(&full.flatness));
        section("asmc", v(&full.attitude));
        section("qp", v(&full.qp));
        section("input_bounds", v(&bounds));
        section("estimator", v(&full.estimator));
        section("rotors", v(&full.rotors));
        section("delays", v(&full.delays));
        section(
            "smc",
            v(&SmcConfig {
                switching_gain: smc_gain,
            }),
        );
        section(
            "rates",
            v(&RatesConfig {
                outer_period: 0.01,
                inner_rate: 500.0,
                ..RatesConfig::default()
            }),
        );
        let text = toml::to_string(&file).unwrap();
        let s = Scenario::from_toml_str(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
        let asmc = s.cascade_settings::<f64>(ControllerKind::Asmc).unwrap();
        assert_eq!(asmc, full, "{text}");
        assert_eq!(s.input_bounds, bounds);
        let smc = s.cascade_settings::<f64>(ControllerKind::Smc).unwrap();
        assert_eq!(smc.attitude.k2, Vector3::from(smc_gain));
        assert!(!smc.attitude.adaptation.enabled);
        assert_eq!(
            smc.attitude.adaptation.initial,
            full.attitude.adaptation.initial
        );
        // No field of the settings is at its default, so none can have been dropped.
        let paper = CascadeSettings::<f64>::paper(kestrel::ControllerKind::Asmc);
        let v = |c: &CascadeSettings<f64>| toml::Value::try_from(c).unwrap();
        assert_no_equal_leaf("", &v(&full), &v(&paper));
        assert_no_equal_leaf(
            "input_bounds",
            &toml::Value::try_from(bounds).unwrap(),
            &toml::Value::try_from(InputBounds::<f64>::default()).unwrap(),
        );
    }

    /// Object-safe conversion to a TOML value, for the test above.
    mod erased {
        pub(super) trait ToValue {
            fn to_value(&self) -> toml::Value;
        }
        impl<T: serde::Serialize> ToValue for T {
            fn to_value(&self) -> toml::Value {
                toml::Value::try_from(self).unwrap()
            }
        }
    }

    /// Fails when a leaf value of `a` equals the one of `b` at the same path (entries of
    /// arrays compared as a whole).
    fn assert_no_equal_leaf(path: &str, a: &toml::Value, b: &toml::Value) {
        match (a, b) {
            (toml::Value::Table(a), toml::Value::Table(b)) => {
                for (k, va) in a {
                    if let Some(vb) = b.get(k) {
                        assert_no_equal_leaf(&format!("{path}.{k}"), va, vb);
                    }
                }
            }
            // The MPC–ASMC inner loop adapts by definition (the baseline is `smc`).
            _ if path == ".attitude.adaptation.enabled" => {}
            _ => assert_ne!(a, b, "{path} is at its default"),
        }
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
