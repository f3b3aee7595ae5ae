//! The simulator's own scenario sections: `[plant]`, `[rates]`, `[smc]`, `[reference]`,
//! `[[disturbances]]`, `[[wind]]`, `[sensor_noise]`, `[metrics]`, and the scalar type of the
//! cascade.

use std::fmt;

use kestrel::kestrel_asmc::AsmcSettings;
use kestrel_plant::{Channel as PlantChannel, DisturbanceSchedule, HalfSinePulse, TABLE2_PULSES};
use serde::{Deserialize, Serialize};

use super::ScenarioError;
use super::validate::whole_ratio;
use crate::bezier::BezierTrajectory;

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

    /// Plant steps per inner tick (valid after [`Scenario::validate`](super::Scenario::validate)).
    pub fn plant_steps_per_inner(&self) -> usize {
        whole_ratio(self.inner_period(), self.plant_step).unwrap_or(1)
    }

    /// Inner ticks per outer tick (valid after [`Scenario::validate`](super::Scenario::validate)).
    pub fn inner_ticks_per_outer(&self) -> usize {
        whole_ratio(self.outer_period, self.inner_period()).unwrap_or(1)
    }

    /// Plant steps per logged sample (valid after
    /// [`Scenario::validate`](super::Scenario::validate)).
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
    /// The trajectory this section describes (valid after
    /// [`Scenario::validate`](super::Scenario::validate)).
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

/// A force on the rigid body in the inertial frame (z up), N: a constant wind. It is the
/// `d_p` of eq. (4), not a generalized input of eq. (33): it pushes the centre of mass
/// whatever the attitude.
///
/// Zero before `onset`; from `onset` it rises linearly to `force` over `ramp` seconds (a
/// step when `ramp = 0`) and is then held; with `end` it falls linearly from `end` over the
/// same `ramp` (a step back to zero when `ramp = 0`). The engine holds the force of the start
/// of each plant step over the step, as it holds the generalized input.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstantForce {
    /// Force [F_x, F_y, F_z] once fully on, N, inertial frame.
    pub force: [f64; 3],
    /// Time it starts to act, s.
    pub onset: f64,
    /// Rise (and fall) time, s, ≥ 0. Default 0: a step.
    #[serde(default)]
    pub ramp: f64,
    /// Time it starts to fall back to zero, s, ≥ `onset + ramp`; absent: held to the end of
    /// the run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end: Option<f64>,
}

impl ConstantForce {
    /// Share of `force` acting at time `t`, in [0, 1].
    pub fn share(&self, t: f64) -> f64 {
        let rise = if t < self.onset {
            0.0
        } else if self.ramp > 0.0 {
            ((t - self.onset) / self.ramp).min(1.0)
        } else {
            1.0
        };
        let fall = match self.end {
            Some(end) if t >= end => {
                if self.ramp > 0.0 {
                    (1.0 - (t - end) / self.ramp).max(0.0)
                } else {
                    0.0
                }
            }
            _ => 1.0,
        };
        rise.min(fall)
    }

    /// The force at time `t`, N.
    pub fn at(&self, t: f64) -> [f64; 3] {
        let k = self.share(t);
        self.force.map(|f| k * f)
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
