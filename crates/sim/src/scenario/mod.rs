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
//! | `[estimator]`, `[rotors]`, `[delays]`, `[torque_observer]` | [`kestrel::kestrel_mpc::EstimatorSettings`], [`kestrel::RotorAllocation`], [`kestrel::Delays`], [`kestrel::TorqueObserver`] | the flight parts of the cascade (off by default) |
//! | `[actuator]` | [`kestrel_plant::ActuatorSettings`] | the plant's rotor model |
//!
//! The rest is the simulator's own: `[plant]` (model mismatch), `[rates]`, `[reference]`,
//! `[[disturbances]]`, `[[wind]]` (inertial forces on the plant), `[sensor_noise]`,
//! `[metrics]`. Every section lists only what it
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

use kestrel::kestrel_asmc::AsmcSettings;
use kestrel::kestrel_mpc::{EstimatorSettings, FlatnessSettings, MpcSettings, default_qp_settings};
use kestrel::kestrel_qp::{FallbackSettings, QpError};
use kestrel::{CascadeSettings, Delays, InputBounds, RotorAllocation, TorqueObserver};
use kestrel_plant::{ActuatorSettings, Vehicle};
use nalgebra::{RealField, Vector3};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::run::ControllerKind;

mod sections;
#[cfg(test)]
mod tests;
mod validate;

pub use sections::{
    Channel, ConstantForce, DisturbancePulse, MetricWindow, PlantConfig, RatesConfig,
    ReferenceConfig, Scalar, SensorNoiseConfig, SmcConfig,
};
use validate::invalid;
pub use validate::{
    MAX_DURATION, MAX_GAIN, MAX_LATENCY, MAX_LATENCY_TICKS, MAX_MAGNITUDE, MAX_PLANT_STEPS,
    MAX_WIND, MAX_WIND_FORCE, MAX_YAW_DEG,
};

/// The paper's Section IV scenario as shipped in `scenarios/paper.toml`.
pub const PAPER_SCENARIO_TOML: &str = include_str!("../../../../scenarios/paper.toml");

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
    /// The inner loop's torque-disturbance observer (off by default, as in the paper).
    pub torque_observer: TorqueObserver<f64>,
    /// Position and yaw reference.
    pub reference: ReferenceConfig,
    /// Half-sine pulses added to the generalized input at the plant, eq. (33).
    /// Default: Table II. An explicit empty list (`disturbances = []`) means none.
    pub disturbances: Vec<DisturbancePulse>,
    /// Forces on the rigid body in the inertial frame (wind), `d_p` of eq. (4), summed.
    /// Default: none.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub wind: Vec<ConstantForce>,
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
            torque_observer: TorqueObserver::default(),
            reference: ReferenceConfig::default(),
            disturbances: DisturbancePulse::table2(),
            wind: Vec::new(),
            actuator: ActuatorSettings::default(),
            sensor_noise: SensorNoiseConfig::default(),
            metrics: MetricWindow::default(),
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

impl Scenario {
    /// The paper's Section IV scenario (`scenarios/paper.toml`, embedded at build time).
    pub fn paper() -> Result<Self, ScenarioError> {
        Self::from_toml_str(PAPER_SCENARIO_TOML)
    }

    /// Parses and validates a scenario.
    ///
    /// Arrays must have the length of their field (a fourth inertia is an error, not
    /// dropped).
    pub fn from_toml_str(text: &str) -> Result<Self, ScenarioError> {
        let given: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| ScenarioError::Parse(e.to_string()))?;
        let scenario: Self =
            toml::from_str(text).map_err(|e| ScenarioError::Parse(e.to_string()))?;
        let kept = toml::Value::try_from(&scenario)
            .map_err(|e| invalid("scenario", format!("cannot be represented: {e}")))?;
        validate::check_lengths("", &toml::Value::Table(given), &kept)?;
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
            torque_observer: self.torque_observer,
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
