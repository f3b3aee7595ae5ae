//! What the cascade is built from: [`CascadeSettings`], the inner-loop choice
//! [`ControllerKind`], and why a build fails, [`CascadeError`].

use core::fmt;

use kestrel_asmc::{AsmcError, AsmcSettings};
use kestrel_mpc::{FlatnessError, FlatnessSettings, MpcError, MpcSettings};
use kestrel_qp::FallbackSettings;
use nalgebra::RealField;

use crate::{InputBound, Vehicle};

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
        }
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
    Mpc(MpcError),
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
        }
    }
}

impl core::error::Error for CascadeError {}
