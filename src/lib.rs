//! The cascaded MPC–ASMC quadrotor flight controller: the code that flight firmware links
//! and the host simulator runs, unchanged.
//!
//! [`FlightController`] takes the measured state and a reference preview in, and gives the
//! generalized input `GF = [U_z τ_φ τ_θ τ_ψ]` of eq. (1)/(7) out. It is multi-rate:
//!
//! - **Outer loop**, every `T_s` (0.02 s by default): the translational MPC of eq. (8)–(10)
//!   ([`kestrel_mpc::Mpc`]) computes the acceleration command `a_c`, and the flatness
//!   mapping of eq. (11)–(13) ([`kestrel_mpc::Flatness`]) turns it into the hover-relative
//!   thrust `U_z` and the attitude reference `u_c` of eq. (6), both held until the next
//!   outer tick.
//! - **Inner loop**, every call of [`FlightController::step`] (1 kHz by default): the
//!   attitude controller of eq. (14)–(21) ([`kestrel_asmc::AttitudeController`]) gives the
//!   torque. MPC–ASMC and the MPC–SMC baseline are the same type; [`ControllerKind`] picks
//!   the attitude settings (adaptation on or off).
//!
//! The paper fixes `T_s = 0.02 s` and `N = 20` but not the inner rate; 1 kHz is the default
//! here (20 inner ticks per outer tick) and [`CascadeSettings::inner_ticks_per_outer`] sets
//! it.
//!
//! # Real-time safety
//! - No heap, no `alloc`: every buffer is a fixed-size `nalgebra` matrix inside the
//!   controller, sized by const generics (`HORIZON`, `NV = 3·HORIZON`).
//! - Bounded time: the outer tick is a fixed amount of linear algebra plus one QP solve
//!   whose active-set and ADMM iteration caps bound it; the inner tick is a fixed number of
//!   floating-point operations.
//! - Never panics: a non-finite measurement or reference, an attitude near the Euler
//!   singularity, or a QP that fails gives a defined command (see [`FlightController::step`])
//!   and a [`Faults`] report; good input afterwards recovers on its own.
//!
//! # Example
//! ```
//! use kestrel::{CascadeSettings, ControllerKind, PaperFlightController, Reference};
//! use kestrel_plant::State;
//! use nalgebra::Vector3;
//!
//! let settings = CascadeSettings::<f64>::paper(ControllerKind::Asmc);
//! let mut controller = PaperFlightController::new(&settings)?;
//! let hover = Vector3::new(0.0, 0.0, 1.0);
//! let state = State::hover_at(hover);
//! let reference = Reference::hold(hover, 0.0);
//! let out = controller.step(&state, &reference);
//! // At rest on the reference: hover thrust (U_z = 0) and no torque.
//! assert!(out.command.thrust.abs() < 1e-9);
//! assert!(out.command.torque.norm() < 1e-9);
//! assert!(out.faults.is_empty());
//! # Ok::<(), kestrel::CascadeError>(())
//! ```
//!
//! # Features
//! - `std` (default): `std` support in the dependencies. Firmware builds with
//!   `default-features = false`.
//!
//! MSRV: Rust 1.95.
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

use core::fmt;

use kestrel_asmc::{AsmcDiagnostics, AsmcError, AsmcSettings, AttitudeController};
use kestrel_mpc::{
    Flatness, FlatnessError, FlatnessSettings, MpcDiagnostics, MpcError, MpcSettings,
    TranslationalState,
};
use nalgebra::{RealField, Vector3};

pub use kestrel_asmc;
pub use kestrel_mpc;
pub use kestrel_mpc::{AttitudeReference as ThrustAttitudeReference, ReferencePreview};
pub use kestrel_plant;
pub use kestrel_plant::{GeneralizedInput, State, Vehicle};
pub use kestrel_qp;

/// The paper's horizon, `N = 20`.
pub const PAPER_HORIZON: usize = kestrel_mpc::PAPER_HORIZON;

/// The cascade at the paper's size: `N = 20`, 60 decision variables.
pub type PaperFlightController<T> = FlightController<T, PAPER_HORIZON, { 3 * PAPER_HORIZON }>;

/// Which inner loop the cascade runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControllerKind {
    /// MPC–ASMC: adaptive switching gain, eq. (19)–(21).
    Asmc,
    /// MPC–SMC: the fixed-gain baseline (same surface, boundary layer and K₁).
    Smc,
}

/// Everything the cascade needs; plain data, validated by [`FlightController::new`].
#[derive(Clone, Copy, Debug, PartialEq)]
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

/// Why a [`FlightController`] could not be built.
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
}

impl fmt::Display for CascadeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Mpc(e) => write!(f, "MPC: {e}"),
            Self::Flatness(e) => write!(f, "flatness mapping: {e}"),
            Self::Attitude(e) => write!(f, "attitude controller: {e}"),
            Self::ZeroInnerTicks => f.write_str("inner_ticks_per_outer must be at least 1"),
        }
    }
}

impl core::error::Error for CascadeError {}

/// The reference for one tick: the MPC preview and the yaw command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference<T, const HORIZON: usize> {
    /// Reference positions and velocities at `k+1 … k+N` (outer-loop samples), eq. (10).
    pub preview: ReferencePreview<T, HORIZON>,
    /// Desired yaw `ψ_d`, rad.
    pub yaw: T,
    /// Desired yaw rate `ψ̇_d`, rad/s.
    pub yaw_rate: T,
}

impl<T: RealField + Copy, const HORIZON: usize> Reference<T, HORIZON> {
    /// Hold `position` at `yaw`: zero velocities and yaw rate.
    pub fn hold(position: Vector3<T>, yaw: T) -> Self {
        Self {
            preview: ReferencePreview::hold(position),
            yaw,
            yaw_rate: T::zero(),
        }
    }
}

/// Faults seen on one tick. Empty when everything was nominal.
///
/// Each field is the error of one stage; the stage still produced its defined output.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Faults {
    /// The outer loop could not use the measurement or reference, or its QP failed: the
    /// MPC's safe acceleration was used (and the warm start dropped).
    pub mpc: Option<MpcError>,
    /// The flatness mapping got a non-finite input: the hover reference was used.
    pub flatness: Option<FlatnessError>,
    /// The attitude loop got bad input (non-finite, or near the Euler singularity).
    pub attitude: Option<AsmcError>,
}

impl Faults {
    /// No fault on this tick.
    pub fn is_empty(&self) -> bool {
        self.mpc.is_none() && self.flatness.is_none() && self.attitude.is_none()
    }
}

/// What the outer loop decided at its last tick (held between outer ticks).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OuterDiagnostics<T> {
    /// Acceleration command `a_c` of the MPC (after any fault handling), m/s².
    pub acceleration: Vector3<T>,
    /// Thrust and attitude references from the flatness mapping, eq. (11)–(13).
    pub reference: ThrustAttitudeReference<T>,
    /// QP diagnostics of the last successful MPC solve on this outer tick, `None` when the
    /// MPC faulted.
    pub mpc: Option<MpcDiagnostics<T>>,
}

/// The result of one inner tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TickOutput<T: RealField + Copy> {
    /// The generalized input to apply, eq. (7): `U_z` (N, hover-relative) and the body
    /// torques (N m).
    pub command: GeneralizedInput<T>,
    /// Whether the outer loop ran on this tick.
    pub outer_ran: bool,
    /// The outer loop's current (held) decision.
    pub outer: OuterDiagnostics<T>,
    /// Attitude-loop diagnostics: `s`, `K_eff`, torque before and after limiting.
    pub attitude: AsmcDiagnostics<T>,
    /// Faults of this tick (outer faults are repeated on every inner tick they hold for).
    pub faults: Faults,
}

/// The cascaded MPC–ASMC (or MPC–SMC) flight controller; see the crate docs.
///
/// `HORIZON` is the MPC horizon `N` and `NV = 3·HORIZON` the number of QP variables (stable
/// Rust cannot write `3 * HORIZON` in a type; a mismatch fails to compile).
#[derive(Clone, Debug)]
pub struct FlightController<T: RealField + Copy, const HORIZON: usize, const NV: usize> {
    mpc: kestrel_mpc::Mpc<T, HORIZON, NV>,
    flatness: Flatness<T>,
    attitude: AttitudeController<T>,
    inner_ticks_per_outer: u32,
    inner_period: T,
    /// Inner ticks since the last outer tick; the outer loop runs when it is 0.
    phase: u32,
    /// The acceleration last sent on, for the Δu₀ term of eq. (10).
    last_acceleration: Vector3<T>,
    outer: OuterDiagnostics<T>,
    outer_faults: Faults,
}

impl<T: RealField + Copy, const HORIZON: usize, const NV: usize> FlightController<T, HORIZON, NV> {
    /// Builds the cascade: validates every setting, condenses and factorizes the MPC's QP.
    pub fn new(settings: &CascadeSettings<T>) -> Result<Self, CascadeError> {
        if settings.inner_ticks_per_outer == 0 {
            return Err(CascadeError::ZeroInnerTicks);
        }
        let mpc = kestrel_mpc::Mpc::new(settings.mpc).map_err(CascadeError::Mpc)?;
        let flatness_settings = FlatnessSettings {
            mass: settings.vehicle.mass,
            gravity: settings.vehicle.gravity,
            sample_time: settings.mpc.sample_time,
            ..settings.flatness
        };
        let flatness = Flatness::new(flatness_settings).map_err(CascadeError::Flatness)?;
        let attitude = AttitudeController::new(settings.attitude, settings.vehicle.inertia)
            .map_err(CascadeError::Attitude)?;
        let hover = flatness.hover(T::zero());
        Ok(Self {
            mpc,
            flatness,
            attitude,
            inner_ticks_per_outer: settings.inner_ticks_per_outer,
            inner_period: settings.inner_period(),
            phase: 0,
            last_acceleration: Vector3::zeros(),
            outer: OuterDiagnostics {
                acceleration: Vector3::zeros(),
                reference: hover,
                mpc: None,
            },
            outer_faults: Faults::default(),
        })
    }

    /// Forgets all dynamic state: warm start, rate filter, adaptive estimates, phase.
    pub fn reset(&mut self) {
        self.mpc.reset();
        self.flatness.reset();
        self.attitude.reset();
        self.phase = 0;
        self.last_acceleration = Vector3::zeros();
        self.outer.acceleration = Vector3::zeros();
        self.outer.reference = self.flatness.hover(T::zero());
        self.outer.mpc = None;
        self.outer_faults = Faults::default();
    }

    /// The inner-loop period, s: the time between two calls of [`Self::step`].
    pub fn inner_period(&self) -> T {
        self.inner_period
    }

    /// Whether the next call of [`Self::step`] runs the outer loop (and so reads the
    /// reference preview). Firmware may use it to compute the preview only when needed.
    pub fn outer_due(&self) -> bool {
        self.phase == 0
    }

    /// The MPC (for its settings and diagnostics).
    pub fn mpc(&self) -> &kestrel_mpc::Mpc<T, HORIZON, NV> {
        &self.mpc
    }

    /// The attitude controller (for its settings and adaptive estimates).
    pub fn attitude_controller(&self) -> &AttitudeController<T> {
        &self.attitude
    }

    /// One inner tick, to be called every [`Self::inner_period`] with the latest measured
    /// state; the outer loop runs on every `inner_ticks_per_outer`-th call, starting with the
    /// first.
    ///
    /// Defined output on bad input (never a panic, and the next good tick recovers):
    /// - a non-finite position, velocity or reference on an outer tick: the MPC's safe
    ///   acceleration (see [`kestrel_mpc::Mpc::safe_acceleration`]), which the flatness
    ///   mapping turns into a near-hover thrust and attitude reference;
    /// - a non-finite attitude or body rate: the attitude controller's fallback torque (zero
    ///   correction around the gyroscopic term, adaptation frozen);
    /// - an attitude near the Euler singularity is reported in [`Faults::attitude`].
    pub fn step(
        &mut self,
        measured: &State<T>,
        reference: &Reference<T, HORIZON>,
    ) -> TickOutput<T> {
        let outer_ran = self.phase == 0;
        if outer_ran {
            self.outer_tick(measured, reference);
        }
        self.phase += 1;
        if self.phase >= self.inner_ticks_per_outer {
            self.phase = 0;
        }

        let r = &self.outer.reference;
        let attitude_reference = kestrel_asmc::AttitudeReference::new(
            Vector3::new(r.roll, r.pitch, r.yaw),
            Vector3::new(r.roll_rate, r.pitch_rate, r.yaw_rate),
        );
        let inner = self.attitude.step(
            measured.attitude,
            measured.body_rate,
            &attitude_reference,
            self.inner_period,
        );
        let mut faults = self.outer_faults;
        faults.attitude = inner.fault;
        TickOutput {
            command: GeneralizedInput {
                thrust: r.hover_relative_thrust,
                torque: inner.torque,
            },
            outer_ran,
            outer: self.outer,
            attitude: inner.diagnostics,
            faults,
        }
    }

    fn outer_tick(&mut self, measured: &State<T>, reference: &Reference<T, HORIZON>) {
        let mut faults = Faults::default();
        let translational = TranslationalState::new(measured.position, measured.velocity);
        let (acceleration, diagnostics) =
            match self
                .mpc
                .step(&translational, &self.last_acceleration, &reference.preview)
            {
                Ok(out) => (out.acceleration, Some(out.diagnostics)),
                Err(fault) => {
                    faults.mpc = Some(fault.error);
                    (fault.safe_acceleration, None)
                }
            };
        self.last_acceleration = acceleration;
        let thrust_attitude =
            match self
                .flatness
                .map(&acceleration, reference.yaw, reference.yaw_rate)
            {
                Ok(r) => r,
                Err(fault) => {
                    faults.flatness = Some(fault.error);
                    fault.safe_reference
                }
            };
        self.outer = OuterDiagnostics {
            acceleration,
            reference: thrust_attitude,
            mpc: diagnostics,
        };
        self.outer_faults = faults;
    }
}
