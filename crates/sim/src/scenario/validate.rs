//! [`Scenario::validate`]: the checks of every section, naming the offending field.

use kestrel::CascadeError;
use kestrel::kestrel_asmc::AsmcError;
use kestrel::kestrel_mpc::{EstimatorError, FlatnessSettings, MpcSettings};
use kestrel_plant::PlantError;

use super::{MAX_PULSES, Scalar, Scenario, ScenarioError};
use crate::bezier::MAX_CONTROL_POINTS;
use crate::run::ControllerKind;

/// Relative tolerance for "a whole multiple of".
const RATIO_TOLERANCE: f64 = 1e-6;

/// Longest simulated time a scenario may ask for, s (one day of flight).
pub const MAX_DURATION: f64 = 86_400.0;
/// Most plant steps a run may take (`duration / rates.plant_step`): about an hour of wall
/// time on a workstation.
pub const MAX_PLANT_STEPS: f64 = 1e9;
/// Longest measurement latency, s.
pub const MAX_LATENCY: f64 = 1.0;
/// Most inner ticks of measurements the latency may hold back.
pub const MAX_LATENCY_TICKS: f64 = 1e5;
/// Largest |ψ_d| of `reference.yaw_deg`, deg: one turn either way.
pub const MAX_YAW_DEG: f64 = 360.0;
/// Most `[[wind]]` entries of a scenario.
pub const MAX_WIND: usize = 8;
/// Largest magnitude ‖F‖ of one `[[wind]]` force, N (about seven times the QDrone2's
/// weight: more than any rotor set of this size can hold against).
pub const MAX_WIND_FORCE: f64 = 100.0;
/// Largest controller gain (`[mpc]` weights, `[asmc]` Λ, K₁, K₂, ρ, `[smc]` K₂).
pub const MAX_GAIN: f64 = 1e6;
/// Largest magnitude of any number in a scenario.
pub const MAX_MAGNITUDE: f64 = 1e12;

/// The gain fields [`MAX_GAIN`] bounds (dotted prefixes of the scenario's TOML form).
const GAIN_FIELDS: [&str; 11] = [
    "mpc.position_weight",
    "mpc.velocity_weight",
    "mpc.acceleration_weight",
    "mpc.acceleration_increment_weight",
    "asmc.lambda",
    "asmc.k1",
    "asmc.k2",
    "asmc.adaptation.rho0",
    "asmc.adaptation.rho1",
    "asmc.adaptation.rho2",
    "smc.switching_gain",
];

/// Every float of `value` with its dotted path (`a.b[2].c`).
fn floats(path: &str, value: &toml::Value, out: &mut Vec<(String, f64)>) {
    match value {
        toml::Value::Float(x) => out.push((path.to_owned(), *x)),
        toml::Value::Integer(i) => out.push((path.to_owned(), *i as f64)),
        toml::Value::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                floats(&format!("{path}[{i}]"), item, out);
            }
        }
        toml::Value::Table(table) => {
            for (key, item) in table {
                let sub = if path.is_empty() {
                    key.clone()
                } else {
                    format!("{path}.{key}")
                };
                floats(&sub, item, out);
            }
        }
        _ => {}
    }
}

/// Arrays of `given` (what a file said) whose length differs in `kept` (what was read from
/// it): extra elements would otherwise be dropped without a word.
pub(super) fn check_lengths(
    path: &str,
    given: &toml::Value,
    kept: &toml::Value,
) -> Result<(), ScenarioError> {
    match (given, kept) {
        (toml::Value::Array(g), toml::Value::Array(k)) => {
            if g.len() != k.len() {
                return Err(invalid(
                    path,
                    format!("has {} elements, expected {}", g.len(), k.len()),
                ));
            }
            for (i, (a, b)) in g.iter().zip(k).enumerate() {
                check_lengths(&format!("{path}[{i}]"), a, b)?;
            }
            Ok(())
        }
        (toml::Value::Table(g), toml::Value::Table(k)) => {
            for (key, a) in g {
                if let Some(b) = k.get(key) {
                    let sub = if path.is_empty() {
                        key.clone()
                    } else {
                        format!("{path}.{key}")
                    };
                    check_lengths(&sub, a, b)?;
                }
            }
            Ok(())
        }
        _ => Ok(()),
    }
}

/// `a / b` when it is (within [`RATIO_TOLERANCE`]) a positive whole number.
pub(super) fn whole_ratio(a: f64, b: f64) -> Option<usize> {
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

pub(super) fn invalid(field: impl Into<String>, reason: impl Into<String>) -> ScenarioError {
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
        if self.duration > MAX_DURATION {
            return Err(invalid(
                "duration",
                format!(
                    "at most {MAX_DURATION} s (one day of simulated flight), got {} s",
                    self.duration
                ),
            ));
        }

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
        let steps = self.duration / r.plant_step;
        if steps > MAX_PLANT_STEPS {
            return Err(invalid(
                "duration",
                format!(
                    "{} s at rates.plant_step = {} s is {steps:.3e} plant steps; at most \
                     {MAX_PLANT_STEPS:.0e} (about an hour of wall time)",
                    self.duration, r.plant_step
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
        if rf.yaw_deg.abs() > MAX_YAW_DEG {
            return Err(invalid(
                "reference.yaw_deg",
                format!(
                    "must be within ±{MAX_YAW_DEG}° (give the heading modulo one turn: the \
                     cascade compares yaw unwrapped), got {}°",
                    rf.yaw_deg
                ),
            ));
        }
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

        self.validate_wind()?;

        self.actuator
            .validate()
            .map_err(|e| plant_setting("actuator", e))?;

        let n = &self.sensor_noise;
        non_negative("sensor_noise.position_std", n.position_std)?;
        non_negative("sensor_noise.velocity_std", n.velocity_std)?;
        non_negative("sensor_noise.attitude_std_deg", n.attitude_std_deg)?;
        non_negative("sensor_noise.rate_std_deg", n.rate_std_deg)?;
        non_negative("sensor_noise.latency", n.latency)?;
        if n.latency > MAX_LATENCY || n.latency >= self.duration {
            return Err(invalid(
                "sensor_noise.latency",
                format!(
                    "must be at most {MAX_LATENCY} s and shorter than duration = {} s (the \
                     controller would fly on the first measurement alone), got {} s",
                    self.duration, n.latency
                ),
            ));
        }
        let latency_ticks = (n.latency * r.inner_rate).round();
        if latency_ticks > MAX_LATENCY_TICKS {
            return Err(invalid(
                "sensor_noise.latency",
                format!(
                    "{} s at rates.inner_rate = {} Hz is {latency_ticks:e} inner ticks of \
                     measurements held back; at most {MAX_LATENCY_TICKS:e}",
                    n.latency, r.inner_rate
                ),
            ));
        }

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
        self.validate_magnitudes()
    }

    /// The `[[wind]]` forces: few enough, finite, bounded, with a consistent timing.
    fn validate_wind(&self) -> Result<(), ScenarioError> {
        if self.wind.len() > MAX_WIND {
            return Err(invalid(
                "wind",
                format!("at most {MAX_WIND} forces, got {}", self.wind.len()),
            ));
        }
        for (i, w) in self.wind.iter().enumerate() {
            each(&format!("wind[{i}].force"), &w.force, finite)?;
            let norm = w.force.iter().map(|f| f * f).sum::<f64>().sqrt();
            if norm > MAX_WIND_FORCE {
                return Err(invalid(
                    format!("wind[{i}].force"),
                    format!("magnitude at most {MAX_WIND_FORCE} N, got {norm} N"),
                ));
            }
            non_negative(&format!("wind[{i}].onset"), w.onset)?;
            non_negative(&format!("wind[{i}].ramp"), w.ramp)?;
            if let Some(end) = w.end {
                finite(&format!("wind[{i}].end"), end)?;
                if end < w.onset + w.ramp {
                    return Err(invalid(
                        format!("wind[{i}].end"),
                        format!(
                            "must be at least onset + ramp = {} s (the force falls only \
                             once fully on), got {end} s",
                            w.onset + w.ramp
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Every number finite and within [`MAX_MAGNITUDE`], the gains within [`MAX_GAIN`].
    fn validate_magnitudes(&self) -> Result<(), ScenarioError> {
        let value = toml::Value::try_from(self)
            .map_err(|e| invalid("scenario", format!("cannot be represented: {e}")))?;
        let mut all = Vec::new();
        floats("", &value, &mut all);
        for (path, x) in all {
            if !x.is_finite() {
                return Err(invalid(path, format!("must be finite, got {x}")));
            }
            if x.abs() > MAX_MAGNITUDE {
                return Err(invalid(
                    path,
                    format!("magnitude at most {MAX_MAGNITUDE:e}, got {x:e}"),
                ));
            }
            let is_gain = GAIN_FIELDS.iter().any(|g| {
                path.strip_prefix(g)
                    .is_some_and(|rest| rest.starts_with('['))
            });
            if is_gain && x.abs() > MAX_GAIN {
                return Err(invalid(
                    path,
                    format!(
                        "a gain of at most {MAX_GAIN:e} (larger ones command torques and \
                         accelerations no vehicle produces and overflow the cascade's \
                         arithmetic), got {x:e}"
                    ),
                ));
            }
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
        self.torque_observer
            .validate(self.rates.inner_period())
            .map_err(|e| invalid("torque_observer", e.to_string()))?;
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
