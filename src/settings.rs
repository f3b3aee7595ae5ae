//! What the cascade is built from: [`CascadeSettings`], the inner-loop choice
//! [`ControllerKind`], and why a build fails, [`CascadeError`].

use core::fmt;

use kestrel_asmc::{AdaptiveEstimates, AsmcError, AsmcSettings, Safeguard};
use kestrel_mpc::{
    EstimatorError, EstimatorSettings, FlatnessError, FlatnessSettings, MpcSettings,
    MpcSettingsError,
};
use kestrel_qp::FallbackSettings;
use nalgebra::{RealField, Vector3};

use crate::{InputBound, Vehicle};

/// `[x, y, z]` converted to `T` (rounded to nearest).
fn v3<T: RealField + Copy>(x: f64, y: f64, z: f64) -> Vector3<T> {
    Vector3::new(
        nalgebra::convert(x),
        nalgebra::convert(y),
        nalgebra::convert(z),
    )
}

/// `[x, y, z]` converted to `T` (rounded to nearest), as an array.
fn a3<T: RealField + Copy>(x: f64, y: f64, z: f64) -> [T; 3] {
    v3(x, y, z).into()
}

/// Which inner loop the cascade runs. In a scenario file: `"asmc"` or `"smc"`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum ControllerKind {
    /// MPC–ASMC: adaptive switching gain, eq. (19)–(21).
    Asmc,
    /// MPC–SMC: the fixed-gain baseline (same surface, boundary layer and K₁).
    Smc,
}

impl ControllerKind {
    /// Both, in the order of the paper's Table III.
    pub const BOTH: [Self; 2] = [Self::Smc, Self::Asmc];

    /// Short lowercase name (`asmc`, `smc`), as in file names and scenario files.
    pub fn id(self) -> &'static str {
        match self {
            Self::Asmc => "asmc",
            Self::Smc => "smc",
        }
    }

    /// The paper's label (`MPC–ASMC`, `MPC–SMC`).
    pub fn label(self) -> &'static str {
        match self {
            Self::Asmc => "MPC–ASMC",
            Self::Smc => "MPC–SMC",
        }
    }
}

impl fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.label())
    }
}

/// Everything the cascade needs; plain data, validated by
/// [`FlightController::new`](crate::FlightController::new).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct CascadeSettings<T: RealField + Copy> {
    /// The controller's model of the vehicle (mass, gravity, inertia). It may differ from
    /// the real vehicle; the simulator uses that to test model mismatch.
    pub vehicle: Vehicle<T>,
    /// Outer-loop MPC, eq. (8)–(10). Its `sample_time` is the outer period `T_s`.
    pub mpc: MpcSettings<T>,
    /// Flatness mapping and its limits, eq. (11)–(13). Its mass, gravity and sample time are
    /// overwritten from `vehicle` and `mpc` when the controller is built, so they cannot
    /// disagree.
    pub flatness: FlatnessSettings<T>,
    /// Inner-loop attitude control, eq. (14)–(21).
    pub attitude: AsmcSettings<T>,
    /// Inner ticks per outer tick, ≥ 1. The inner period is `T_s / inner_ticks_per_outer`.
    /// Default: 20 (1 kHz with `T_s = 0.02 s`).
    pub inner_ticks_per_outer: u32,
    /// The MPC's QP solvers (per axis on the default path): the active set's iteration cap
    /// and tolerances, and those of the ADMM fallback. The caps bound the outer tick's
    /// time; firmware sizes them for its outer period (see `docs/firmware.md`).
    /// Default: [`kestrel_mpc::default_qp_settings`].
    pub qp: FallbackSettings<T>,
    /// The offset-free estimator of the outer loop (`kestrel_mpc::estimator`): off by
    /// default, as in the paper. Absent from a settings file: off.
    #[cfg_attr(feature = "serde", serde(default = "EstimatorSettings::default"))]
    pub estimator: EstimatorSettings<T>,
    /// Rotor allocation on the controller side ([`RotorAllocation`]): off by default (the
    /// cascade ends at the generalized input, as in the paper). Absent from a settings
    /// file: off.
    #[cfg_attr(feature = "serde", serde(default = "RotorAllocation::default"))]
    pub rotors: RotorAllocation<T>,
    /// The delays between the controller and the vehicle that the cascade compensates
    /// ([`Delays`]): none by default (the paper's ideal loop). Absent from a settings
    /// file: none.
    #[cfg_attr(feature = "serde", serde(default = "Delays::default"))]
    pub delays: Delays<T>,
    /// The inner loop's torque-disturbance observer ([`TorqueObserver`]): off by default
    /// (the paper's law). Absent from a settings file: off.
    #[cfg_attr(feature = "serde", serde(default = "TorqueObserver::default"))]
    pub torque_observer: TorqueObserver<T>,
}

/// A torque-disturbance observer in the inner loop. It compares the measured body rate with
/// what the rotational dynamics of eq. (5), `J ω̇ = τ − ω × J ω + d`, predict from the torque
/// the rotors are producing (the commanded torque through the motor lag of
/// [`Delays::motor_time_constant`]), estimates the angular acceleration `d̂ = J⁻¹ d` that
/// explains the difference, and adds `−J d̂` to the attitude law's torque (eq. 15–21
/// unchanged). The attitude law then sees a vehicle whose torque disturbances are mostly
/// removed, as the offset-free estimator does for the outer loop.
///
/// The observer on each axis has states `ω̂` and `d̂` with both poles at `−bandwidth`:
/// `ω̂ ← ω̂ + dt (J⁻¹(τ̂ − ω × J ω) + d̂ + 2 L e)`, `d̂ ← d̂ + dt L² e` with `e = ω − ω̂`,
/// `L` = `bandwidth`; `d̂` is clamped to `±limit`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(
        deny_unknown_fields,
        default,
        bound(
            serialize = "T: nalgebra::Scalar + serde::Serialize",
            deserialize = "T: nalgebra::RealField + Copy + serde::Deserialize<'de>"
        )
    )
)]
pub struct TorqueObserver<T> {
    /// Observer bandwidth `L`, 1/s, ≥ 0 with `L · dt ≤ 0.5` at the inner period `dt`;
    /// 0 turns the observer off. Default 0.
    pub bandwidth: T,
    /// Largest estimate per axis, rad/s², > 0. Default 100 (about 1.7 N m on the QDrone2's
    /// roll axis).
    pub limit: T,
}

impl<T: RealField + Copy> Default for TorqueObserver<T> {
    fn default() -> Self {
        Self {
            bandwidth: T::zero(),
            limit: nalgebra::convert(100.0),
        }
    }
}

impl<T: RealField + Copy> TorqueObserver<T> {
    /// `bandwidth` finite, ≥ 0 and at most `0.5 / inner_period`; `limit` finite and > 0.
    ///
    /// # Errors
    /// [`CascadeError::InvalidTorqueObserver`].
    pub fn validate(&self, inner_period: T) -> Result<(), CascadeError> {
        let half: T = nalgebra::convert(0.5);
        let ok = self.bandwidth.is_finite()
            && self.bandwidth >= T::zero()
            && self.bandwidth * inner_period <= half
            && self.limit.is_finite()
            && self.limit > T::zero();
        if ok {
            Ok(())
        } else {
            Err(CascadeError::InvalidTorqueObserver)
        }
    }

    /// `true` when the observer runs.
    pub fn is_enabled(&self) -> bool {
        self.bandwidth > T::zero()
    }
}

/// The delays the cascade compensates by prediction. The outer loop moves its estimated
/// translational state forward over `latency` (with the estimator on); the inner loop
/// moves the measured attitude and body rate forward over `latency` with the torque the
/// rotors are producing, modelled as the commanded torque through a first-order lag of
/// `motor_time_constant`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(
        deny_unknown_fields,
        default,
        bound(
            serialize = "T: nalgebra::Scalar + serde::Serialize",
            deserialize = "T: nalgebra::RealField + Copy + serde::Deserialize<'de>"
        )
    )
)]
pub struct Delays<T> {
    /// Measurement latency, s, in `[0, T_s]`. Default 0 (no prediction).
    pub latency: T,
    /// Motor time constant τ_m of the rotors, s, ≥ 0. Default 0 (torque applied at once).
    pub motor_time_constant: T,
}

impl<T: RealField + Copy> Default for Delays<T> {
    fn default() -> Self {
        Self {
            latency: T::zero(),
            motor_time_constant: T::zero(),
        }
    }
}

impl<T: RealField + Copy> Delays<T> {
    /// `latency` in `[0, sample_time]` and `motor_time_constant` finite and ≥ 0.
    ///
    /// # Errors
    /// [`CascadeError::InvalidDelays`].
    pub fn validate(&self, sample_time: T) -> Result<(), CascadeError> {
        let ok = self.latency.is_finite()
            && self.latency >= T::zero()
            && self.latency <= sample_time
            && self.motor_time_constant.is_finite()
            && self.motor_time_constant >= T::zero();
        if ok {
            Ok(())
        } else {
            Err(CascadeError::InvalidDelays)
        }
    }

    /// `true` when there is nothing to compensate.
    pub fn is_none(&self) -> bool {
        self.latency == T::zero() && self.motor_time_constant == T::zero()
    }
}

/// Rotor allocation inside the cascade: the inner loop turns its generalized input into
/// four rotor thrusts within the rotors' range with the priority of
/// [`Mixer::allocate`](kestrel_core::Mixer::allocate) (roll–pitch torque, then collective
/// thrust, yaw last), outputs what those thrusts produce, and holds the adaptation of an
/// axis whose torque it had to give up.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(
        deny_unknown_fields,
        default,
        bound(
            serialize = "T: nalgebra::Scalar + serde::Serialize",
            deserialize = "T: nalgebra::RealField + Copy + serde::Deserialize<'de>"
        )
    )
)]
pub struct RotorAllocation<T> {
    /// Allocate (and limit) on the controller side. Default `false`.
    pub enabled: bool,
    /// Smallest rotor thrust, N, ≥ 0. Default 0.
    pub thrust_min: T,
    /// Largest rotor thrust, N, > `thrust_min`. Default 9 (the QDrone2's rotors).
    pub thrust_max: T,
}

impl<T: RealField + Copy> Default for RotorAllocation<T> {
    fn default() -> Self {
        Self {
            enabled: false,
            thrust_min: T::zero(),
            thrust_max: nalgebra::convert(9.0),
        }
    }
}

impl<T: RealField + Copy> RotorAllocation<T> {
    /// `thrust_min` finite and ≥ 0, `thrust_max` finite and above it, and four rotors at
    /// `thrust_max` lift the vehicle's weight `hover_thrust`.
    ///
    /// # Errors
    /// [`CascadeError::InvalidRotorLimits`].
    pub fn validate(&self, hover_thrust: T) -> Result<(), CascadeError> {
        let four: T = nalgebra::convert(4.0);
        let ok = self.thrust_min.is_finite()
            && self.thrust_max.is_finite()
            && self.thrust_min >= T::zero()
            && self.thrust_max > self.thrust_min
            && four * self.thrust_min <= hover_thrust
            && four * self.thrust_max >= hover_thrust;
        if ok {
            Ok(())
        } else {
            Err(CascadeError::InvalidRotorLimits)
        }
    }
}

impl<T: RealField + Copy> CascadeSettings<T> {
    /// The paper's configuration for the QDrone2 (Table I) with the chosen inner loop.
    pub fn paper(kind: ControllerKind) -> Self {
        let vehicle = Vehicle::qdrone2();
        Self {
            vehicle,
            mpc: MpcSettings::default(),
            flatness: FlatnessSettings::from_vehicle(&vehicle),
            attitude: match kind {
                ControllerKind::Asmc => AsmcSettings::asmc(),
                ControllerKind::Smc => AsmcSettings::smc(),
            },
            inner_ticks_per_outer: 20,
            qp: kestrel_mpc::default_qp_settings(),
            estimator: EstimatorSettings::default(),
            rotors: RotorAllocation::default(),
            delays: Delays::default(),
            torque_observer: TorqueObserver::default(),
        }
    }

    /// The flight preset (`scenarios/flight.toml`, tuned in `docs/tuning.md`): the paper's
    /// cascade with the parts meant for a real vehicle switched on, for a vehicle with
    /// rotors of 0–9 N, about 30 ms of motor lag and 10 ms of measurement latency.
    ///
    /// - MPC, eq. (10): `Q_p` 50, `Q_v` 5, horizontal `R_Δ` 1 (vertical 0.1) for delay
    ///   margin, and a budget of 4 QP iterations per outer tick.
    /// - Attitude loop, eq. (15)–(21): `λ` = (10, 10, 6) 1/s, `K₁` = (30, 30, 18) 1/s,
    ///   boundary layer `φ` = (1, 1, 0.3) rad/s; adaptation (MPC–ASMC only) with
    ///   `ρ₀` = (100, 100, 2.15), the dead zone + leakage safeguard and the bound
    ///   `a₀` ≤ (10, 10, 20), `a₁` ≤ 200, `a₂` ≤ 20.
    /// - The offset-free estimator with thrust scaling, the latency and motor-lag
    ///   prediction, the torque-disturbance observer at 10 1/s, and rotor allocation
    ///   inside the cascade.
    ///
    /// The simulator's test `flight_preset` checks that this equals what
    /// `scenarios/flight.toml` builds for both inner loops (in f32 up to the last bit of the
    /// flatness limits derived from the vehicle).
    pub fn flight(kind: ControllerKind) -> Self {
        let mut s = Self::paper(kind);
        s.mpc.position_weight = a3(50.0, 50.0, 50.0);
        s.mpc.velocity_weight = a3(5.0, 5.0, 5.0);
        s.mpc.acceleration_increment_weight = a3(1.0, 1.0, 0.1);
        s.mpc.iteration_budget = Some(4);
        s.attitude.lambda = v3(10.0, 10.0, 6.0);
        s.attitude.k1 = v3(30.0, 30.0, 18.0);
        s.attitude.boundary_layer = v3(1.0, 1.0, 0.3);
        // The MPC–SMC keeps the same adaptation settings, switched off (as a scenario
        // file's `[asmc.adaptation]` applies to both inner loops).
        let adaptation = &mut s.attitude.adaptation;
        adaptation.rho0 = v3(100.0, 100.0, 2.15);
        adaptation.safeguard = Safeguard::DeadZoneLeakage {
            width: v3(0.15, 0.15, 0.1),
            sigma: v3(1.0, 1.0, 0.2),
        };
        adaptation.upper_bound = Some(AdaptiveEstimates {
            a0: v3(10.0, 10.0, 20.0),
            a1: v3(200.0, 200.0, 200.0),
            a2: v3(20.0, 20.0, 20.0),
        });
        s.estimator = EstimatorSettings {
            enabled: true,
            position_std: nalgebra::convert(0.005),
            velocity_std: nalgebra::convert(0.01),
            acceleration_std: nalgebra::convert(0.5),
            disturbance_rate_std: nalgebra::convert(0.1),
            disturbance_limit: nalgebra::convert(5.0),
            thrust_scaling: true,
        };
        s.delays = Delays {
            latency: nalgebra::convert(0.01),
            motor_time_constant: nalgebra::convert(0.03),
        };
        s.rotors = RotorAllocation {
            enabled: true,
            thrust_min: T::zero(),
            thrust_max: nalgebra::convert(9.0),
        };
        s.torque_observer = TorqueObserver {
            bandwidth: nalgebra::convert(10.0),
            ..TorqueObserver::default()
        };
        s
    }

    /// Which inner loop these settings select.
    pub fn kind(&self) -> ControllerKind {
        if self.attitude.adaptation.enabled {
            ControllerKind::Asmc
        } else {
            ControllerKind::Smc
        }
    }

    /// The inner-loop period, s.
    pub fn inner_period(&self) -> T {
        self.mpc.sample_time / T::from_u32(self.inner_ticks_per_outer.max(1)).unwrap_or(T::one())
    }
}

/// Why a [`FlightController`](crate::FlightController) could not be built.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum CascadeError {
    /// The MPC settings are invalid, or its QP could not be factorized.
    Mpc(MpcSettingsError),
    /// The flatness settings are invalid.
    Flatness(FlatnessError),
    /// The attitude-controller settings or the inertia are invalid.
    Attitude(AsmcError),
    /// `inner_ticks_per_outer` is zero.
    ZeroInnerTicks,
    /// The MPC's acceleration box and the flatness thrust range contradict: the box must
    /// contain hover (zero acceleration) on every axis and the thrust range must contain
    /// `m g`, or the MPC would plan accelerations the vehicle cannot fly.
    InconsistentLimits,
    /// An [`InputBounds`](crate::InputBounds) field is not finite and positive.
    InvalidInputBounds(InputBound),
    /// The estimator settings are invalid.
    Estimator(EstimatorError),
    /// The rotor range of [`RotorAllocation`] is not `0 ≤ thrust_min < thrust_max`
    /// (finite) with hover `m g` inside `[4 thrust_min, 4 thrust_max]`.
    InvalidRotorLimits,
    /// [`Delays::latency`] is not in `[0, T_s]` or the motor time constant is negative or
    /// not finite.
    InvalidDelays,
    /// [`TorqueObserver::bandwidth`] is negative, not finite or above `0.5 / dt`, or its
    /// `limit` is not finite and positive.
    InvalidTorqueObserver,
    /// The call needs a configured controller: run [`FlightController::reinit`](
    /// crate::FlightController::reinit) on the placeholder first.
    NotConfigured,
}

impl fmt::Display for CascadeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Mpc(e) => write!(f, "MPC: {e}"),
            Self::Flatness(e) => write!(f, "flatness mapping: {e}"),
            Self::Attitude(e) => write!(f, "attitude controller: {e}"),
            Self::ZeroInnerTicks => f.write_str("inner_ticks_per_outer must be at least 1"),
            Self::InconsistentLimits => f.write_str(
                "the MPC acceleration box must contain 0 on every axis and the thrust range \
                 must contain m g",
            ),
            Self::InvalidInputBounds(b) => {
                write!(f, "input bound {} must be finite and positive", b.field())
            }
            Self::Estimator(e) => write!(f, "{e}"),
            Self::InvalidDelays => f.write_str(
                "delays.latency must be finite and in [0, T_s], delays.motor_time_constant \
                 finite and >= 0",
            ),
            Self::InvalidTorqueObserver => f.write_str(
                "torque_observer.bandwidth must be finite, >= 0 and at most 0.5 / inner \
                 period; torque_observer.limit finite and > 0",
            ),
            Self::InvalidRotorLimits => f.write_str(
                "rotors.thrust_min and rotors.thrust_max must be finite with \
                 0 <= thrust_min < thrust_max and m g within [4 thrust_min, 4 thrust_max]",
            ),
            Self::NotConfigured => {
                f.write_str("the controller is not configured yet: call reinit first")
            }
        }
    }
}

impl core::error::Error for CascadeError {}
