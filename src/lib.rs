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
//! Three parts beyond the paper, each off by default and a field of [`CascadeSettings`], make
//! the cascade fly a real vehicle: an offset-free estimator of the translational state and
//! of a force disturbance before the MPC ([`CascadeSettings::estimator`],
//! [`kestrel_mpc::DisturbanceEstimator`]); rotor allocation within the rotors' range with
//! roll–pitch first, thrust next, yaw last, after the attitude law
//! ([`CascadeSettings::rotors`], [`Mixer::allocate`]); and prediction over the measurement
//! latency and motor lag ([`CascadeSettings::delays`]). Each is a fixed number of
//! operations per tick.
//!
//! The paper fixes `T_s = 0.02 s` and `N = 20` but not the inner rate; 1 kHz is the default
//! here (20 inner ticks per outer tick) and [`CascadeSettings::inner_ticks_per_outer`] sets
//! it.
//!
//! Firmware that runs the MPC in a lower-priority task than the attitude loop takes the
//! two loops apart with [`FlightController::split_mut`]: [`OuterLoop::tick`] every `T_s`,
//! [`InnerLoop::tick`] every inner period, and the [`Setpoint`] (a small `Copy` value)
//! handed from one to the other; [`FlightController::step`] is exactly the two in turn.
//!
//! # Real-time safety
//! - No heap, no `alloc`: every buffer is a fixed-size `nalgebra` matrix inside the
//!   controller, sized by the const generic `HORIZON`. The controller can live in a
//!   `static` with a `const` initializer ([`FlightController::EMPTY`], in `.bss`) and be
//!   configured there by [`FlightController::reinit`] with a few KiB of stack.
//! - Bounded time: the outer tick is a fixed amount of linear algebra plus the QP solves,
//!   whose iterations are bounded per tick by the work budget
//!   ([`kestrel_mpc::MpcSettings::iteration_budget`], reported as
//!   [`kestrel_mpc::MpcError::BudgetExhausted`] when it runs out) and per axis by the
//!   solvers' caps ([`CascadeSettings::qp`]); the inner tick is a fixed number of
//!   floating-point operations.
//! - Never panics: a non-finite measurement or reference, an attitude near the Euler
//!   singularity, or a QP that fails gives a defined command (see [`FlightController::step`])
//!   and a [`Faults`] report; good input afterwards recovers on its own.
//!
//! # Example
//! ```
//! use kestrel::{CascadeSettings, ControllerKind, PaperFlightController, Reference};
//! use kestrel::State;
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
//! - `serde` (off): `Serialize`/`Deserialize` on [`CascadeSettings`] and [`InputBounds`] and
//!   on the settings of the controller crates, for settings files; `no_std`.
//!
//! MSRV: Rust 1.95.
#![cfg_attr(not(feature = "std"), no_std)]
// Test modules are left out of `cargo xtask coverage --branch` (nightly only).
#![cfg_attr(coverage_nightly, feature(coverage_attribute))]
#![deny(missing_docs)]

use kestrel_asmc::{AsmcDiagnostics, AttitudeController};
use kestrel_mpc::{DisturbanceEstimator, Flatness, FlatnessSettings, MpcSettingsError};

/// What [`FlightController::validated_parts`] builds: the flatness mapping, the attitude
/// controller and the estimator (when on).
type ValidatedParts<T> = (
    Flatness<T>,
    AttitudeController<T>,
    Option<DisturbanceEstimator<T>>,
    Option<(Mixer<T>, T, T)>,
    Option<Predictor<T>>,
);
use nalgebra::{RealField, Vector3};

pub use kestrel_asmc;
pub use kestrel_core;
pub use kestrel_core::{Allocation, AllocationLimits, GeneralizedInput, Mixer, State, Vehicle};
pub use kestrel_mpc;
pub use kestrel_mpc::{AttitudeReference as ThrustAttitudeReference, ReferencePreview};
pub use kestrel_qp;
pub use nalgebra;

mod input;
mod loops;
mod settings;
pub use input::{Faults, InputBound, InputBounds, InputFault, Reference};
use loops::Predictor;
pub use loops::{
    InnerLoop, InnerOutput, InnerTiming, OuterDiagnostics, OuterLoop, OuterOutput, Setpoint,
};
pub use settings::{
    CascadeError, CascadeSettings, ControllerKind, Delays, RotorAllocation, TorqueObserver,
};

/// The paper's horizon, `N = 20`.
pub const PAPER_HORIZON: usize = kestrel_mpc::PAPER_HORIZON;

/// The cascade at the paper's size: `N = 20`, 60 decision variables.
pub type PaperFlightController<T> = FlightController<T, PAPER_HORIZON>;

/// The result of one inner tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TickOutput<T: RealField + Copy> {
    /// The generalized input to apply, eq. (7): `U_z` (N, hover-relative) and the body
    /// torques (N m).
    pub command: GeneralizedInput<T>,
    /// The four rotor thrusts of `command` and what was given up, when the cascade
    /// allocates ([`RotorAllocation`]).
    pub rotors: Option<kestrel_core::Allocation<T>>,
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
/// `HORIZON` is the MPC horizon `N`; the MPC solves three `N`-variable axis QPs
/// ([`kestrel_mpc::AxisQp`]) per outer tick.
///
/// It is an [`OuterLoop`] and an [`InnerLoop`] with a scheduler: [`Self::step`] runs both
/// at their rates from one call, [`Self::split_mut`] hands them out separately.
#[derive(Clone, Debug)]
pub struct FlightController<T: RealField + Copy, const HORIZON: usize> {
    outer: OuterLoop<T, HORIZON>,
    inner: InnerLoop<T>,
    inner_ticks_per_outer: u32,
    /// Inner ticks since the last outer tick; the outer loop runs when it is 0.
    phase: u32,
    input_bounds: InputBounds<T>,
}

impl<T: RealField + Copy, const HORIZON: usize> FlightController<T, HORIZON> {
    /// Builds the cascade: validates every setting, condenses and factorizes the MPC's QP.
    ///
    /// This is [`Self::reinit`] on a [`Self::zeroed_with`] placeholder, returned by value:
    /// the stack holds the object itself (`cascade_state_bytes` of `cargo xtask firmware`)
    /// and whatever the caller's move of the result costs. Firmware keeps the controller
    /// in a `static` instead, initialized with [`FlightController::EMPTY`] and configured
    /// there by [`Self::reinit`] (see [`Self::zeroed_with`]).
    ///
    /// # Errors
    /// As [`Self::reinit`].
    pub fn new(settings: &CascadeSettings<T>) -> Result<Self, CascadeError> {
        let mut controller = Self::zeroed_with(T::zero());
        controller.reinit(settings)?;
        Ok(controller)
    }

    /// The cascade holding nothing, every number `zero`: the value of a `static` before
    /// its first [`Self::reinit`], built in a `const` initializer ([`FlightController::EMPTY`]
    /// for `f32` and `f64`). It is all zero bytes, so such a `static` costs no flash (it
    /// lives in `.bss`), and configuring it with `reinit` needs only the stack of the
    /// condensing and the factorizations, not the object's size (`construction_stack_bytes`
    /// of `cargo xtask firmware`).
    ///
    /// Until a `reinit` succeeds every tick outputs zero torque and zero thrust (relative
    /// to hover) with [`Faults::mpc`] = [`kestrel_mpc::MpcError::NotConfigured`] and
    /// [`Faults::attitude`] = [`kestrel_asmc::AsmcError::NotConfigured`]: firmware must not
    /// arm on it.
    ///
    /// ```
    /// # use kestrel::{CascadeError, CascadeSettings, ControllerKind, PaperFlightController};
    /// // On the target: `static CONTROLLER: ConstStaticCell<PaperFlightController<f32>> =
    /// // ConstStaticCell::new(PaperFlightController::<f32>::EMPTY);` (the `static_cell` crate), and
    /// // `let controller = CONTROLLER.take();` in `main`. Here a heap box stands in for it.
    /// let mut controller = Box::new(PaperFlightController::<f32>::EMPTY);
    /// controller.reinit(&CascadeSettings::paper(ControllerKind::Asmc))?;
    /// # Ok::<(), CascadeError>(())
    /// ```
    pub const fn zeroed_with(zero: T) -> Self {
        Self {
            outer: OuterLoop::zeroed_with(zero),
            inner: InnerLoop::zeroed_with(zero),
            inner_ticks_per_outer: 0,
            phase: 0,
            input_bounds: InputBounds::zeroed_with(zero),
        }
    }

    /// Configures the cascade in place for new settings: validates every setting, condenses
    /// eq. (10) and factorizes the three axis QPs, written into the existing object. The
    /// plausibility bounds set with [`Self::set_input_bounds`] and the MPC's warm-start
    /// policy are kept: they are not part of [`CascadeSettings`] (the first `reinit` of a
    /// [`Self::zeroed_with`] placeholder installs [`InputBounds::default`]). Its stack does
    /// not include the object, only one `N × N` block and its factor at a time.
    ///
    /// # Errors
    /// In this order: [`CascadeError::ZeroInnerTicks`]; an MPC setting out of range
    /// ([`CascadeError::Mpc`]); a QP solver setting out of range
    /// ([`CascadeError::Mpc`] with [`MpcSettingsError::Solver`]); [`CascadeError::Flatness`];
    /// [`CascadeError::InconsistentLimits`]; [`CascadeError::Attitude`]; the estimator,
    /// rotor and delay settings; then a failed factorization ([`CascadeError::Mpc`]).
    /// Every error except a failed factorization is found before anything is written: the
    /// controller is unchanged. After a failed factorization the MPC holds no QP: every
    /// outer tick reports [`Faults::mpc`] and applies the MPC's safe acceleration until a
    /// `reinit` succeeds; the rest of the controller is unchanged (a placeholder stays
    /// unconfigured).
    pub fn reinit(&mut self, settings: &CascadeSettings<T>) -> Result<(), CascadeError> {
        let (flatness, attitude, estimator, rotors, predictor) = Self::validated_parts(settings)?;
        let outer = &mut self.outer;
        outer
            .mpc
            .reinit(settings.mpc, settings.qp)
            .map_err(CascadeError::Mpc)?;
        outer.flatness = flatness;
        outer.estimating = estimator.is_some();
        if let Some(estimator) = estimator {
            outer.estimator = estimator;
        }
        outer.latency = settings.delays.latency;
        outer.last_acceleration = Vector3::zeros();
        outer.applied = Vector3::zeros();
        outer.decision = OuterDiagnostics::hover(flatness.hover(T::zero()));
        outer.faults = Faults::default();
        if !outer.configured {
            self.input_bounds = InputBounds::default();
            outer.input_bounds = self.input_bounds;
            outer.configured = true;
        }
        self.inner = InnerLoop {
            attitude,
            period: settings.inner_period(),
            outer_period: settings.mpc.sample_time,
            input_bounds: self.input_bounds,
            rotors,
            predictor,
        };
        self.inner_ticks_per_outer = settings.inner_ticks_per_outer;
        self.phase = 0;
        Ok(())
    }

    /// The checks of [`Self::new`] that need no condensing, and the small parts they build.
    fn validated_parts(settings: &CascadeSettings<T>) -> Result<ValidatedParts<T>, CascadeError> {
        if settings.inner_ticks_per_outer == 0 {
            return Err(CascadeError::ZeroInnerTicks);
        }
        settings.mpc.validate().map_err(CascadeError::Mpc)?;
        settings
            .qp
            .validate()
            .map_err(|e| CascadeError::Mpc(MpcSettingsError::Solver(e)))?;
        let flatness_settings = FlatnessSettings {
            mass: settings.vehicle.mass,
            gravity: settings.vehicle.gravity,
            sample_time: settings.mpc.sample_time,
            ..settings.flatness
        };
        let flatness = Flatness::new(flatness_settings).map_err(CascadeError::Flatness)?;
        let hover_thrust = settings.vehicle.mass * settings.vehicle.gravity;
        let box_holds_hover = (0..3).all(|axis| {
            settings.mpc.acceleration_min[axis] <= T::zero()
                && settings.mpc.acceleration_max[axis] >= T::zero()
        });
        if !box_holds_hover
            || flatness_settings.min_thrust > hover_thrust
            || flatness_settings.max_thrust < hover_thrust
        {
            return Err(CascadeError::InconsistentLimits);
        }
        let attitude = AttitudeController::new(settings.attitude, settings.vehicle.inertia)
            .map_err(CascadeError::Attitude)?;
        let estimator = if settings.estimator.enabled {
            Some(
                DisturbanceEstimator::new(&settings.estimator, settings.mpc.sample_time)
                    .map_err(CascadeError::Estimator)?,
            )
        } else {
            None
        };
        let rotors = if settings.rotors.enabled {
            settings.rotors.validate(hover_thrust)?;
            let mixer =
                Mixer::new(&settings.vehicle).map_err(|_| CascadeError::InvalidRotorLimits)?;
            Some((
                mixer,
                settings.rotors.thrust_min,
                settings.rotors.thrust_max,
            ))
        } else {
            None
        };
        settings.delays.validate(settings.mpc.sample_time)?;
        settings.torque_observer.validate(settings.inner_period())?;
        let predictor =
            (!settings.delays.is_none() || settings.torque_observer.is_enabled()).then(|| {
                Predictor::new(
                    &settings.delays,
                    &settings.torque_observer,
                    settings.inner_period(),
                    &settings.vehicle.inertia,
                )
            });
        Ok((flatness, attitude, estimator, rotors, predictor))
    }

    /// Replaces the plausibility bounds on the input (default [`InputBounds::default`]).
    ///
    /// # Errors
    /// [`CascadeError::InvalidInputBounds`]; [`CascadeError::NotConfigured`] before the
    /// first successful [`Self::reinit`] of a [`Self::zeroed_with`] placeholder (which
    /// installs the defaults). Nothing changes.
    pub fn set_input_bounds(&mut self, bounds: InputBounds<T>) -> Result<(), CascadeError> {
        bounds.validate()?;
        if !self.outer.configured {
            return Err(CascadeError::NotConfigured);
        }
        self.input_bounds = bounds;
        self.outer.input_bounds = bounds;
        self.inner.input_bounds = bounds;
        Ok(())
    }

    /// Changes the MPC's acceleration box in flight; see [`OuterLoop::set_acceleration_limits`].
    ///
    /// # Errors
    /// As [`OuterLoop::set_acceleration_limits`]; nothing changes.
    pub fn set_acceleration_limits(
        &mut self,
        min: [T; 3],
        max: [T; 3],
    ) -> Result<(), CascadeError> {
        self.outer.set_acceleration_limits(min, max)
    }

    /// Changes the MPC's acceleration-rate limit in flight; see [`OuterLoop::set_jerk_limits`].
    ///
    /// # Errors
    /// As [`OuterLoop::set_jerk_limits`]; nothing changes.
    pub fn set_jerk_limits(&mut self, jerk_max: [T; 3]) -> Result<(), CascadeError> {
        self.outer.set_jerk_limits(jerk_max)
    }

    /// Chooses the MPC's warm-start policy in flight; see [`OuterLoop::set_warm_start`].
    pub fn set_warm_start(&mut self, policy: kestrel_mpc::WarmStart) {
        self.outer.set_warm_start(policy);
    }

    /// The plausibility bounds in use.
    pub fn input_bounds(&self) -> &InputBounds<T> {
        &self.input_bounds
    }

    /// Forgets all dynamic state: warm start, rate filter, adaptive estimates, phase.
    pub fn reset(&mut self) {
        self.outer.reset();
        self.inner.reset();
        self.phase = 0;
    }

    /// The inner-loop period, s: the time between two calls of [`Self::step`].
    pub fn inner_period(&self) -> T {
        self.inner.period
    }

    /// Whether the next call of [`Self::step`] runs the outer loop (and so reads the
    /// reference preview). Firmware may use it to compute the preview only when needed.
    pub fn outer_due(&self) -> bool {
        self.phase == 0
    }

    /// The MPC (for its settings and diagnostics).
    pub fn mpc(&self) -> &kestrel_mpc::Mpc<T, HORIZON> {
        &self.outer.mpc
    }

    /// The attitude controller (for its settings and adaptive estimates).
    pub fn attitude_controller(&self) -> &AttitudeController<T> {
        &self.inner.attitude
    }

    /// The outer loop (for its held decision).
    pub fn outer_loop(&self) -> &OuterLoop<T, HORIZON> {
        &self.outer
    }

    /// The inner loop.
    pub fn inner_loop(&self) -> &InnerLoop<T> {
        &self.inner
    }

    /// The two loops as separate parts, for firmware that runs them at different
    /// priorities: [`OuterLoop::tick`] every `T_s` in a lower-priority task (its QP may
    /// take longer than one inner period), [`InnerLoop::tick`] every inner period in the
    /// higher-priority one, with the latest [`OuterLoop::setpoint`] handed over as a
    /// `Copy` value (see `docs/firmware.md`). Calling `outer.tick` and then `inner.tick`
    /// with its setpoint is exactly what [`Self::step`] does on an outer tick.
    ///
    /// The parts share nothing but the setpoint; the controller's phase counter is not
    /// used (the caller's scheduler sets the rates).
    pub fn split_mut(&mut self) -> (&mut OuterLoop<T, HORIZON>, &mut InnerLoop<T>) {
        (&mut self.outer, &mut self.inner)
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
    /// - a finite measurement or reference beyond [`InputBounds`] ([`Faults::input`]): an
    ///   implausible attitude or body rate gives zero torque with adaptation frozen; an
    ///   implausible position, velocity or reference makes the outer tick apply the MPC's
    ///   safe acceleration at the previous yaw reference, without running the QP;
    /// - an attitude near the Euler singularity is reported in [`Faults::attitude`].
    pub fn step(
        &mut self,
        measured: &State<T>,
        reference: &Reference<T, HORIZON>,
    ) -> TickOutput<T> {
        let rotational = self.input_bounds.check_rotational(measured);
        let translational = self.input_bounds.check_translational(measured);
        let outer_ran = self.phase == 0;
        if outer_ran {
            let rejected = self.input_bounds.check_outer(measured, reference);
            self.outer.run(measured, reference, rejected);
        }
        self.phase += 1;
        if self.phase >= self.inner_ticks_per_outer {
            self.phase = 0;
        }
        let inner = self
            .inner
            .run(measured, &self.outer.decision.reference, rotational);
        let mut faults = self.outer.faults;
        faults.attitude = inner.faults.attitude;
        if let Some(fault) = rotational.or(translational) {
            faults.input = Some(fault);
        }
        TickOutput {
            command: inner.command,
            rotors: inner.rotors,
            outer_ran,
            outer: self.outer.decision,
            attitude: inner.attitude,
            faults,
        }
    }
}

impl<const HORIZON: usize> FlightController<f32, HORIZON> {
    /// The `f32` placeholder of [`FlightController::zeroed_with`], for a `static`'s `const`
    /// initializer on the microcontroller.
    pub const EMPTY: Self = Self::zeroed_with(0.0);
}

impl<const HORIZON: usize> FlightController<f64, HORIZON> {
    /// The `f64` placeholder of [`FlightController::zeroed_with`].
    pub const EMPTY: Self = Self::zeroed_with(0.0);
}

#[cfg(test)]
#[cfg_attr(coverage_nightly, coverage(off))]
mod tests {
    use super::*;

    /// Runs `f` on a thread with a stack large enough for several `f64` controllers by
    /// value (about 216 KB each) in an unoptimized build.
    fn with_large_stack(f: impl FnOnce() + Send + 'static) {
        let handle = std::thread::Builder::new()
            .stack_size(64 * 1024 * 1024)
            .spawn(f)
            .unwrap();
        handle.join().unwrap();
    }

    /// Every tick's output over two outer periods on a 1 m step, compared exactly.
    fn outputs(controller: &mut PaperFlightController<f64>) -> Vec<TickOutput<f64>> {
        let state = State::hover_at(Vector3::new(0.0, 0.0, 1.0));
        let reference = Reference::hold(Vector3::new(1.0, 0.0, 1.0), 0.1);
        (0..45)
            .map(|_| controller.step(&state, &reference))
            .collect()
    }

    #[test]
    fn reinit_rebuilds_exactly_what_new_builds() {
        with_large_stack(|| {
            let mut settings = CascadeSettings::<f64>::paper(ControllerKind::Asmc);
            settings.inner_ticks_per_outer = 10;
            settings.mpc.position_weight = [20.0, 20.0, 5.0];
            let expected = outputs(&mut PaperFlightController::new(&settings).unwrap());
            assert!(expected.iter().all(|out| out.faults.is_empty()));

            // From the placeholder.
            let mut controller = PaperFlightController::<f64>::EMPTY;
            controller.reinit(&settings).unwrap();
            assert_eq!(outputs(&mut controller), expected);

            // From a controller built and run with other settings and input bounds.
            let other = CascadeSettings::<f64>::paper(ControllerKind::Smc);
            let mut reused = PaperFlightController::new(&other).unwrap();
            reused
                .set_input_bounds(InputBounds {
                    position: 10.0,
                    ..InputBounds::default()
                })
                .unwrap();
            outputs(&mut reused);
            reused.reinit(&settings).unwrap();
            // The user's bounds survive the rebuild, in both loops.
            let kept = InputBounds {
                position: 10.0,
                ..InputBounds::default()
            };
            assert_eq!(*reused.input_bounds(), kept);
            assert_eq!(reused.outer_loop().input_bounds, kept);
            assert_eq!(reused.inner_loop().input_bounds, kept);
            assert_eq!(outputs(&mut reused), expected);
            // ...and are used: a position beyond them is rejected after the rebuild.
            let far = State::hover_at(Vector3::new(20.0, 0.0, 1.0));
            let out = reused.step(&far, &Reference::hold(Vector3::new(0.0, 0.0, 1.0), 0.0));
            assert_eq!(out.faults.input, Some(InputFault::Position));
        });
    }

    /// The last applied acceleration of the next outer tick is the MPC's own command,
    /// also while the flatness mapping saturates (and the achieved acceleration differs).
    #[test]
    fn the_mpc_command_is_fed_back_as_the_last_acceleration() {
        with_large_stack(|| {
            let mut settings = CascadeSettings::<f64>::paper(ControllerKind::Asmc);
            settings.flatness.max_tilt = 5.0_f64.to_radians();
            let mut controller = PaperFlightController::new(&settings).unwrap();
            let state = State::hover_at(Vector3::new(0.0, 0.0, 1.0));
            let reference = Reference::hold(Vector3::new(5.0, 0.0, 1.0), 0.0);
            let mut saturated = 0;
            for _ in 0..200 {
                let out = controller.step(&state, &reference);
                if out.outer_ran {
                    let last = controller.outer_loop().last_acceleration();
                    assert_eq!(last, out.outer.acceleration);
                    let achieved = out.outer.reference.achieved_acceleration;
                    if (achieved - last).amax() > 1e-3 {
                        saturated += 1;
                    }
                }
            }
            assert!(saturated > 0, "the tilt limit never saturated");
        });
    }

    #[test]
    fn unconfigured_controller_faults_on_every_outer_tick_with_a_safe_command() {
        with_large_stack(|| {
            let settings = CascadeSettings::<f64>::paper(ControllerKind::Asmc);
            let mut controller = PaperFlightController::<f64>::EMPTY;
            let hover = Vector3::new(0.0, 0.0, 1.0);
            let state = State::hover_at(hover);
            let reference = Reference::hold(hover + Vector3::new(1.0, 0.0, 0.0), 0.0);
            for out in outputs(&mut controller) {
                assert_eq!(out.faults.mpc, Some(kestrel_mpc::MpcError::NotConfigured));
                assert_eq!(
                    out.faults.attitude,
                    Some(kestrel_asmc::AsmcError::NotConfigured)
                );
                assert_eq!(out.outer.acceleration, Vector3::zeros());
                assert_eq!(out.command.thrust, 0.0);
                assert_eq!(out.command.torque, Vector3::zeros());
            }
            assert_eq!(
                controller.set_input_bounds(InputBounds::default()),
                Err(CascadeError::NotConfigured)
            );
            controller.reinit(&settings).unwrap();
            let out = controller.step(&state, &reference);
            assert!(out.faults.is_empty());
            assert!(out.outer.acceleration.x > 0.0);
        });
    }

    #[test]
    fn reinit_with_rejected_settings_keeps_the_controller() {
        with_large_stack(|| {
            let settings = CascadeSettings::<f64>::paper(ControllerKind::Asmc);
            let expected = outputs(&mut PaperFlightController::new(&settings).unwrap());
            let mut controller = PaperFlightController::new(&settings).unwrap();
            let mut zero_ticks = settings;
            zero_ticks.inner_ticks_per_outer = 0;
            assert_eq!(
                controller.reinit(&zero_ticks).unwrap_err(),
                CascadeError::ZeroInnerTicks
            );
            let mut singular = settings;
            singular.mpc.position_weight[2] = 0.0;
            singular.mpc.velocity_weight[2] = 0.0;
            singular.mpc.acceleration_weight[2] = 0.0;
            singular.mpc.acceleration_increment_weight[2] = 0.0;
            assert_eq!(
                controller.reinit(&singular).unwrap_err(),
                CascadeError::Mpc(MpcSettingsError::HessianNotPositiveDefinite)
            );
            let mut heavy = settings;
            heavy.vehicle.mass = -1.0;
            assert!(controller.reinit(&heavy).is_err());
            assert_eq!(outputs(&mut controller), expected);
        });
    }
}
