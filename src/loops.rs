//! The two loops of the cascade as separate parts, for firmware that runs them at different
//! interrupt priorities ([`FlightController::split_mut`](crate::FlightController::split_mut)).
//!
//! [`OuterLoop`]: MPC, eq. (8)–(10), then flatness, eq. (11)–(13), every `T_s`; its output
//! is the [`Setpoint`] (hover-relative thrust `U_z` and the attitude reference `u_c` of
//! eq. (6) with its rates), held until its next tick. [`InnerLoop`]: the attitude law of
//! eq. (14)–(21) every inner period, tracking the latest setpoint. The setpoint is a small
//! `Copy` value: the only data the two priorities share.
//!
//! [`FlightController::step`](crate::FlightController::step) is these two parts called in
//! turn; split use gives the same commands bit for bit (tested).

use kestrel_asmc::{AsmcDiagnostics, AttitudeController};
use kestrel_mpc::{
    DisturbanceEstimator, Flatness, Mpc, MpcDiagnostics, MpcError, TranslationalState, WarmStart,
    thrust_effectiveness,
};
use kestrel_qp::{KktResiduals, SolverKind, Status};
use nalgebra::{RealField, Vector3};

use kestrel_core::{Allocation, Mixer};

use crate::{CascadeError, Faults, GeneralizedInput, InputBounds, InputFault, Reference, State};

/// What the outer loop hands the inner loop: the hover-relative thrust `U_z` and the
/// attitude reference with its rates (the flatness output of eq. (11)–(13)).
pub type Setpoint<T> = kestrel_mpc::AttitudeReference<T>;

/// What the outer loop decided at its last tick (held between outer ticks).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OuterDiagnostics<T> {
    /// Acceleration command `a_c` of the MPC (after any fault handling), m/s².
    pub acceleration: Vector3<T>,
    /// Thrust and attitude references from the flatness mapping, eq. (11)–(13): the
    /// [`Setpoint`] of the inner loop.
    pub reference: Setpoint<T>,
    /// QP diagnostics of the last successful MPC solve on this outer tick, `None` when the
    /// MPC faulted.
    pub mpc: Option<MpcDiagnostics<T>>,
    /// The disturbance estimate `d̂` the flatness command `a_c − d̂` compensated, m/s²
    /// (zero without the estimator).
    pub disturbance: Vector3<T>,
}

impl<T: RealField + Copy> OuterDiagnostics<T> {
    /// Every number `zero`: the held decision of a loop that is not configured yet.
    pub(crate) const fn zeroed_with(zero: T) -> Self {
        Self {
            acceleration: kestrel_qp::const_zeros(zero),
            reference: Setpoint::zeroed_with(zero),
            mpc: None,
            disturbance: kestrel_qp::const_zeros(zero),
        }
    }

    /// The decision before the first tick: hover, no MPC solve, no disturbance.
    pub(crate) fn hover(reference: Setpoint<T>) -> Self {
        Self {
            acceleration: Vector3::zeros(),
            reference,
            mpc: None,
            disturbance: Vector3::zeros(),
        }
    }
}

/// The result of one outer tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OuterOutput<T> {
    /// The decision, with the setpoint for the inner loop in `decision.reference`.
    pub decision: OuterDiagnostics<T>,
    /// Faults of the outer loop: `input` (position, velocity or reference beyond
    /// [`InputBounds`]), `mpc`, `flatness`. `attitude` is always `None`.
    pub faults: Faults,
}

/// The result of one inner tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InnerOutput<T: RealField + Copy> {
    /// The generalized input to apply, eq. (7): the setpoint's `U_z` and the torque, or,
    /// with rotor allocation on, what the allocated rotor thrusts produce.
    pub command: GeneralizedInput<T>,
    /// The rotor allocation of `command`, when the cascade allocates
    /// ([`RotorAllocation`](crate::RotorAllocation)).
    pub rotors: Option<Allocation<T>>,
    /// Attitude-loop diagnostics: `s`, `K_eff`, torque before and after limiting.
    pub attitude: AsmcDiagnostics<T>,
    /// Faults of the inner loop: `input` (attitude or body rate beyond [`InputBounds`])
    /// and `attitude`. The outer fields are always `None`.
    pub faults: Faults,
}

/// The outer loop: the translational MPC, eq. (8)–(10), and the flatness mapping,
/// eq. (11)–(13), every `T_s`. Built as part of a
/// [`FlightController`](crate::FlightController) and handed out by
/// [`FlightController::split_mut`](crate::FlightController::split_mut); its output, the
/// [`Setpoint`], is held until its next tick.
#[derive(Clone, Debug)]
pub struct OuterLoop<T: RealField + Copy, const HORIZON: usize> {
    pub(crate) mpc: Mpc<T, HORIZON>,
    pub(crate) flatness: Flatness<T>,
    /// The offset-free estimator, used when `estimating` (off in the paper's design). Not
    /// an `Option`: `None` of one is not zero bytes, and the placeholder must be.
    pub(crate) estimator: DisturbanceEstimator<T>,
    pub(crate) estimating: bool,
    /// The acceleration last sent on, for the Δu₀ term of eq. (10).
    pub(crate) last_acceleration: Vector3<T>,
    /// The acceleration the last flatness output asks for (after its limits): the input of
    /// the estimator's prediction.
    pub(crate) applied: Vector3<T>,
    /// The measurement latency the estimator's state is moved forward over, s.
    pub(crate) latency: T,
    pub(crate) decision: OuterDiagnostics<T>,
    pub(crate) faults: Faults,
    pub(crate) input_bounds: InputBounds<T>,
    /// `false` until the first successful
    /// [`FlightController::reinit`](crate::FlightController::reinit) of a
    /// [`FlightController::zeroed_with`](crate::FlightController::zeroed_with) placeholder:
    /// every tick then holds the zero decision with [`MpcError::NotConfigured`].
    pub(crate) configured: bool,
}

impl<T: RealField + Copy, const HORIZON: usize> OuterLoop<T, HORIZON> {
    /// The placeholder loop, every number `zero` (see
    /// [`FlightController::zeroed_with`](crate::FlightController::zeroed_with)).
    pub(crate) const fn zeroed_with(zero: T) -> Self {
        Self {
            mpc: Mpc::zeroed_with(zero),
            flatness: kestrel_mpc::Flatness::zeroed_with(zero),
            estimator: DisturbanceEstimator::zeroed_with(zero),
            estimating: false,
            last_acceleration: kestrel_qp::const_zeros(zero),
            applied: kestrel_qp::const_zeros(zero),
            latency: zero,
            // Not the zero decision (whose `mpc` is `None`, a non-zero byte in the niche of
            // a `bool`): diagnostics of zero iterations with status `NumericalError`, zero
            // bytes. The first tick or `reinit` replaces it.
            decision: OuterDiagnostics {
                mpc: Some(MpcDiagnostics {
                    status: Status::NumericalError,
                    solver: SolverKind::ActiveSet,
                    iterations: 0,
                    active_set_outcome: (Status::NumericalError, 0),
                    cost: zero,
                    residuals: KktResiduals {
                        stationarity: zero,
                        primal: zero,
                        complementarity: zero,
                    },
                    active_constraints: 0,
                    warm_started: false,
                    budget_exhausted: false,
                }),
                ..OuterDiagnostics::zeroed_with(zero)
            },
            faults: Faults::NONE,
            input_bounds: InputBounds::zeroed_with(zero),
            configured: false,
        }
    }

    /// One outer tick, every `T_s`: MPC on the measured position and velocity and the
    /// reference preview, then flatness. Reads only `measured.position` and
    /// `measured.velocity`. Defined output on bad input as for
    /// [`FlightController::step`](crate::FlightController::step): a non-finite input gives
    /// the MPC's safe acceleration ([`Faults::mpc`]); a finite one beyond [`InputBounds`]
    /// gives the safe acceleration at the previous yaw reference without running the QP
    /// ([`Faults::input`]).
    pub fn tick(
        &mut self,
        measured: &State<T>,
        reference: &Reference<T, HORIZON>,
    ) -> OuterOutput<T> {
        let rejected = self.input_bounds.check_outer(measured, reference);
        self.run(measured, reference, rejected);
        self.output()
    }

    /// [`OuterLoop::tick`] with the measurement's age (s, now minus the time it was
    /// sampled): a measurement older than one outer period `T_s` (or with a negative or
    /// non-finite age) is not used: the MPC's safe acceleration at the previous yaw
    /// reference, without running the QP, [`InputFault::StaleMeasurement`].
    pub fn tick_timed(
        &mut self,
        measured: &State<T>,
        reference: &Reference<T, HORIZON>,
        measurement_age: T,
    ) -> OuterOutput<T> {
        let limit = self.mpc.settings().sample_time;
        let fresh =
            measurement_age.is_finite() && measurement_age >= T::zero() && measurement_age <= limit;
        let rejected = if fresh {
            self.input_bounds.check_outer(measured, reference)
        } else {
            Some(InputFault::StaleMeasurement)
        };
        self.run(measured, reference, rejected);
        self.output()
    }

    /// The held decision and faults of the last tick.
    pub fn output(&self) -> OuterOutput<T> {
        OuterOutput {
            decision: self.decision,
            faults: self.faults,
        }
    }

    /// The held setpoint (hover thrust and level attitude before the first tick).
    pub fn setpoint(&self) -> &Setpoint<T> {
        &self.decision.reference
    }

    /// The acceleration the next outer tick takes as the last applied one (`u_{m,k−1}` of
    /// the Δu₀ term of eq. (10) and of the first rate row), m/s².
    pub fn last_acceleration(&self) -> Vector3<T> {
        self.last_acceleration
    }

    /// The acceleration the last flatness output asks for (after its limits, scaled by the
    /// thrust effectiveness), m/s²: what the estimator's prediction over the latency uses on
    /// the next outer tick. Read only, for logs that redraw the MPC's plan.
    pub fn applied_acceleration(&self) -> Vector3<T> {
        self.applied
    }

    /// Sets the acceleration the next outer tick takes as the last applied one (the
    /// `u_{m,k−1}` of the Δu₀ term and the first rate row), m/s²: for a bumpless takeover
    /// from another controller, which hands over the acceleration it was commanding.
    ///
    /// # Errors
    /// [`MpcError::NonFiniteLastAcceleration`] for a non-finite value; nothing changes.
    pub fn set_last_acceleration(&mut self, acceleration: Vector3<T>) -> Result<(), MpcError> {
        if !acceleration.iter().all(|a| a.is_finite()) {
            return Err(MpcError::NonFiniteLastAcceleration);
        }
        self.last_acceleration = acceleration;
        Ok(())
    }

    /// The MPC (for its settings and diagnostics).
    pub fn mpc(&self) -> &Mpc<T, HORIZON> {
        &self.mpc
    }

    /// Changes the MPC's acceleration box (m/s², per axis x, y, z) in flight; takes effect
    /// on the next outer tick. The box must contain hover (0 on every axis), as at
    /// construction.
    ///
    /// # Errors
    /// [`CascadeError::InconsistentLimits`] for a box without 0, [`CascadeError::Mpc`] for
    /// one that is not finite or has `min > max`; nothing changes.
    pub fn set_acceleration_limits(
        &mut self,
        min: [T; 3],
        max: [T; 3],
    ) -> Result<(), CascadeError> {
        let holds_hover = (0..3).all(|axis| min[axis] <= T::zero() && max[axis] >= T::zero());
        let settings = self.mpc.settings();
        let previous = (settings.acceleration_min, settings.acceleration_max);
        self.mpc
            .set_acceleration_limits(min, max)
            .map_err(CascadeError::Mpc)?;
        if !holds_hover {
            // Valid for the MPC but not for the flatness mapping: back to the previous box
            // (valid, so this cannot fail).
            let _ = self.mpc.set_acceleration_limits(previous.0, previous.1);
            return Err(CascadeError::InconsistentLimits);
        }
        Ok(())
    }

    /// Changes the MPC's acceleration-rate (jerk) limit (m/s³, per axis) in flight.
    ///
    /// # Errors
    /// [`CascadeError::Mpc`] for a limit that is not finite and positive; nothing changes.
    pub fn set_jerk_limits(&mut self, jerk_max: [T; 3]) -> Result<(), CascadeError> {
        self.mpc
            .set_jerk_limits(jerk_max)
            .map_err(CascadeError::Mpc)
    }

    /// Chooses the MPC's warm-start policy in flight (default
    /// [`WarmStart::PreviousWorkingSet`]).
    pub fn set_warm_start(&mut self, policy: WarmStart) {
        self.mpc.set_warm_start(policy);
    }

    /// The offset-free estimator, when the settings turn it on.
    pub fn estimator(&self) -> Option<&DisturbanceEstimator<T>> {
        self.estimating.then_some(&self.estimator)
    }

    /// Forgets the warm start, the rate filter, the estimate and the held decision (back
    /// to hover).
    pub fn reset(&mut self) {
        self.mpc.reset();
        self.flatness.reset();
        if self.estimating {
            self.estimator.reset();
        }
        self.last_acceleration = Vector3::zeros();
        self.applied = Vector3::zeros();
        self.decision = OuterDiagnostics::hover(self.flatness.hover(T::zero()));
        self.faults = Faults::default();
    }

    /// The outer loop: estimator (when on), MPC, then flatness. `rejected` names a finite
    /// but implausible translational measurement or reference, for which neither the
    /// estimator nor the MPC is run: the MPC's safe acceleration is applied (warm start
    /// dropped), at the previous yaw reference.
    ///
    /// With the estimator, the MPC plans from the filtered state predicted over the
    /// measurement latency, and the flatness mapping is asked for `a_c − d̂`; a measurement
    /// the estimator cannot use (not finite) goes to the MPC as is, which reports it.
    pub(crate) fn run(
        &mut self,
        measured: &State<T>,
        reference: &Reference<T, HORIZON>,
        rejected: Option<InputFault>,
    ) {
        if !self.configured {
            self.decision = OuterDiagnostics::zeroed_with(T::zero());
            self.faults = Faults {
                mpc: Some(MpcError::NotConfigured),
                ..Faults::NONE
            };
            return;
        }
        let mut faults = Faults {
            input: rejected,
            ..Faults::default()
        };
        let raw = TranslationalState::new(measured.position, measured.velocity);
        let (planning, disturbance) = match self.estimating.then_some(&mut self.estimator) {
            Some(estimator) => {
                let used = rejected.is_none()
                    && estimator.update(&measured.position, &measured.velocity, &self.applied);
                let planning = if used {
                    estimator.predicted(&self.applied, self.latency)
                } else {
                    raw
                };
                (planning, Some(estimator.disturbance()))
            }
            None => (raw, None),
        };
        let (acceleration, diagnostics, yaw, yaw_rate) = if rejected.is_some() {
            self.mpc.reset();
            let yaw = self.decision.reference.yaw;
            (self.mpc.safe_acceleration(), None, yaw, T::zero())
        } else {
            let (acceleration, diagnostics) =
                match self
                    .mpc
                    .step(&planning, &self.last_acceleration, &reference.preview)
                {
                    Ok(out) => {
                        if out.diagnostics.budget_exhausted {
                            faults.mpc = Some(MpcError::BudgetExhausted);
                        }
                        (out.acceleration, Some(out.diagnostics))
                    }
                    Err(fault) => {
                        faults.mpc = Some(fault.error);
                        (fault.safe_acceleration, None)
                    }
                };
            (acceleration, diagnostics, reference.yaw, reference.yaw_rate)
        };
        self.last_acceleration = acceleration;
        // The thrust effectiveness k̂ (kestrel_mpc::estimator module docs): 1 unless the
        // estimator reads d̂_z as a mass error.
        let gravity = self.flatness.settings().gravity;
        let effectiveness = match disturbance {
            Some(d) if self.estimator.settings().thrust_scaling => {
                thrust_effectiveness(gravity, d.z)
            }
            _ => T::one(),
        };
        let command = match disturbance {
            // a_T = (a_c + g e₃ − d̂_xy) / k̂, as the acceleration eq. (11) adds g e₃ to.
            Some(d) if effectiveness != T::one() => {
                let mut command = (acceleration - d) / effectiveness;
                command.z = (acceleration.z + gravity) / effectiveness - gravity;
                command
            }
            Some(d) => acceleration - d,
            None => acceleration,
        };
        let thrust_attitude = match self.flatness.map(&command, yaw, yaw_rate) {
            Ok(r) => r,
            Err(fault) => {
                faults.flatness = Some(fault.error);
                fault.safe_reference
            }
        };
        // What the vehicle is asked to do: k̂ times the thrust vector horizontally; the
        // vertical part keeps the hover bias in d̂_z.
        self.applied = thrust_attitude.achieved_acceleration;
        self.applied.x *= effectiveness;
        self.applied.y *= effectiveness;
        self.decision = OuterDiagnostics {
            acceleration,
            reference: thrust_attitude,
            mpc: diagnostics,
            disturbance: disturbance.unwrap_or_else(Vector3::zeros),
        };
        self.faults = faults;
    }
}

/// When the inputs of an inner tick were taken, for [`InnerLoop::tick_timed`]; all in
/// seconds, on the firmware's clock.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InnerTiming<T> {
    /// Time since the previous inner tick, measured: the adaptation's `dt`.
    pub dt: T,
    /// Age of the measurement: now minus the time it was sampled.
    pub measurement_age: T,
    /// Age of the setpoint: now minus the time of the outer tick that produced it.
    pub setpoint_age: T,
}

/// The inner loop: the attitude controller of eq. (14)–(21) (ASMC or the SMC baseline),
/// every inner period, tracking the latest [`Setpoint`]. Built as part of a
/// [`FlightController`](crate::FlightController) and handed out by
/// [`FlightController::split_mut`](crate::FlightController::split_mut).
#[derive(Clone, Debug)]
pub struct InnerLoop<T: RealField + Copy> {
    pub(crate) attitude: AttitudeController<T>,
    pub(crate) period: T,
    /// The outer period `T_s`, s: the scale of the setpoint's age limit.
    pub(crate) outer_period: T,
    pub(crate) input_bounds: InputBounds<T>,
    /// The controller-side rotor allocation: the mixer and the rotor range, N.
    pub(crate) rotors: Option<(Mixer<T>, T, T)>,
    /// The latency and motor-lag prediction of the measured attitude and rate.
    pub(crate) predictor: Option<Predictor<T>>,
}

/// The inner loop's compensation of [`Delays`](crate::Delays) and its
/// [`TorqueObserver`](crate::TorqueObserver): the torque the rotors produce, modelled as
/// the command through the motor lag; the measurement moved forward over the latency with
/// it; and the torque disturbance that the measured rate shows beyond that torque.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Predictor<T: RealField + Copy> {
    latency: T,
    /// `1 − e^{−dt/τ_m}` per inner tick (1 without a lag).
    blend: T,
    inertia: Vector3<T>,
    inverse_inertia: Vector3<T>,
    /// The torque the rotors are producing now (model), N m.
    torque: Vector3<T>,
    /// Observer bandwidth `L`, 1/s (0: no observer), and the bound of its estimate.
    observer_bandwidth: T,
    observer_limit: T,
    /// The observer's body rate `ω̂`, rad/s, valid when `observing` is 1.
    rate_estimate: Vector3<T>,
    /// 1 once the observer has taken its first measurement, else 0. A `u8`, not a `bool` or
    /// an `Option`: their niche would make `Option<Predictor>::None` a non-zero bit
    /// pattern, and the firmware's controller `static` would move from `.bss` to `.data`.
    observing: u8,
    /// The observer's disturbance `d̂ = J⁻¹ d`, rad/s².
    disturbance: Vector3<T>,
}

impl<T: RealField + Copy> Predictor<T> {
    /// The predictor for `delays` and `observer` at inner period `dt` and inertia `inertia`
    /// (all validated).
    pub(crate) fn new(
        delays: &crate::Delays<T>,
        observer: &crate::TorqueObserver<T>,
        dt: T,
        inertia: &Vector3<T>,
    ) -> Self {
        let blend = if delays.motor_time_constant > T::zero() {
            T::one() - (-dt / delays.motor_time_constant).exp()
        } else {
            T::one()
        };
        Self {
            latency: delays.latency,
            blend,
            inertia: *inertia,
            inverse_inertia: inertia.map(|j| T::one() / j),
            torque: Vector3::zeros(),
            observer_bandwidth: observer.bandwidth,
            observer_limit: observer.limit,
            rate_estimate: Vector3::zeros(),
            observing: 0,
            disturbance: Vector3::zeros(),
        }
    }

    /// One observer step with the measured body rate over `dt` (see
    /// [`TorqueObserver`](crate::TorqueObserver)); returns the torque correction `−J d̂`,
    /// N m (zero without an observer, and for a non-finite rate or `dt`, which leave the
    /// observer as it was).
    fn observe(&mut self, rate: &Vector3<T>, dt: T) -> Vector3<T> {
        let l = self.observer_bandwidth;
        if l == T::zero() || !(rate.iter().all(|x| x.is_finite()) && dt.is_finite()) {
            return Vector3::zeros();
        }
        let estimate = if self.observing == 1 {
            self.rate_estimate
        } else {
            *rate
        };
        let (j, w) = (&self.inertia, rate);
        let two: T = nalgebra::convert(2.0);
        let (gain_rate, gain_disturbance) = (two * l, l * l * dt);
        let limit = self.observer_limit;
        // One axis, on scalars: the vector form costs several times as many instructions
        // on the Cortex-M4F at the firmware's size optimization. `gyro` is the axis'
        // component of ω × J ω (diagonal J).
        let axis = |torque: T, gyro: T, inverse_inertia: T, rate: T, estimate: T, d: T| {
            let model = (torque - gyro) * inverse_inertia;
            let error = rate - estimate;
            let next = estimate + (model + d + error * gain_rate) * dt;
            let d = (d + error * gain_disturbance).clamp(-limit, limit);
            (next, d)
        };
        let (t, inv, e, d) = (
            &self.torque,
            &self.inverse_inertia,
            &estimate,
            &self.disturbance,
        );
        let (nx, dx) = axis(t.x, (j.z - j.y) * w.y * w.z, inv.x, w.x, e.x, d.x);
        let (ny, dy) = axis(t.y, (j.x - j.z) * w.z * w.x, inv.y, w.y, e.y, d.y);
        let (nz, dz) = axis(t.z, (j.y - j.x) * w.x * w.y, inv.z, w.z, e.z, d.z);
        let (next, disturbance) = (Vector3::new(nx, ny, nz), Vector3::new(dx, dy, dz));
        let finite = next.iter().chain(disturbance.iter()).all(|x| x.is_finite());
        if finite {
            self.rate_estimate = next;
            self.observing = 1;
            self.disturbance = disturbance;
        }
        -self.disturbance.component_mul(j)
    }

    /// The measured attitude and rate moved forward over the latency:
    /// `ω + J⁻¹ τ̂ L`, and `η + T(η) ω̄ L` with the mean rate `ω̄` over the interval
    /// (eq. 3). Unchanged when the measurement or the prediction is not usable (the
    /// attitude law then reports the measurement as it is).
    fn predict(&self, measured: &State<T>) -> State<T> {
        let l = self.latency;
        if l == T::zero() {
            return *measured;
        }
        let (w, t, inv) = (&measured.body_rate, &self.torque, &self.inverse_inertia);
        // Per axis on scalars, as in `observe`.
        let rate = Vector3::new(
            w.x + t.x * inv.x * l,
            w.y + t.y * inv.y * l,
            w.z + t.z * inv.z * l,
        );
        let half = nalgebra::convert::<f64, T>(0.5);
        let mean = Vector3::new(
            (w.x + rate.x) * half,
            (w.y + rate.y) * half,
            (w.z + rate.z) * half,
        );
        let Ok(map) = kestrel_core::euler_rate_map_fast(&measured.attitude) else {
            return *measured;
        };
        // `map * mean`, column by column as nalgebra's product sums it.
        let m = |r: usize, c: usize| map.get((r, c)).copied().unwrap_or_else(T::zero);
        let product = |r: usize| m(r, 0) * mean.x + m(r, 1) * mean.y + m(r, 2) * mean.z;
        let a = &measured.attitude;
        let attitude = Vector3::new(
            a.x + product(0) * l,
            a.y + product(1) * l,
            a.z + product(2) * l,
        );
        let finite = |v: &Vector3<T>| v.iter().all(|x| x.is_finite());
        if !(finite(&rate) && finite(&attitude)) {
            return *measured;
        }
        State {
            body_rate: rate,
            attitude,
            ..*measured
        }
    }

    /// One inner tick of the motor model with the torque just commanded.
    fn advance(&mut self, command: &Vector3<T>) {
        if command.iter().all(|x| x.is_finite()) {
            self.torque += (command - self.torque) * self.blend;
        }
    }
}

impl<T: RealField + Copy> InnerLoop<T> {
    /// The placeholder loop, every number `zero`: its attitude controller answers
    /// [`kestrel_asmc::AsmcError::NotConfigured`] with zero torque (see
    /// [`FlightController::zeroed_with`](crate::FlightController::zeroed_with)).
    pub(crate) const fn zeroed_with(zero: T) -> Self {
        Self {
            attitude: AttitudeController::zeroed_with(zero),
            period: zero,
            outer_period: zero,
            input_bounds: InputBounds::zeroed_with(zero),
            rotors: None,
            predictor: None,
        }
    }

    /// One inner tick, every [`InnerLoop::period`]: the torque that tracks `setpoint`
    /// (normally the latest [`OuterLoop::setpoint`]) from the measured attitude and body
    /// rate; the thrust is the setpoint's. Reads only `measured.attitude` and
    /// `measured.body_rate`. A non-finite attitude or rate gives the fallback torque
    /// ([`Faults::attitude`]); a finite one beyond [`InputBounds`] gives zero torque with
    /// adaptation frozen ([`Faults::input`]).
    pub fn tick(&mut self, measured: &State<T>, setpoint: &Setpoint<T>) -> InnerOutput<T> {
        let rejected = self.input_bounds.check_rotational(measured);
        self.run(measured, setpoint, rejected)
    }

    /// [`InnerLoop::tick`] for firmware that timestamps its inputs: the measured time
    /// since the previous tick is the adaptation's `dt`, and a stale measurement or
    /// setpoint is detected. The bounds, in order of precedence:
    /// - `measurement_age` above two inner periods (or negative, or not finite): zero
    ///   torque, adaptation frozen, [`InputFault::StaleMeasurement`];
    /// - `setpoint_age` above two outer periods (or not finite, or negative): a level
    ///   attitude at the setpoint's yaw, no rates, hover thrust,
    ///   [`InputFault::StaleSetpoint`];
    /// - `dt` outside `[½, 2]` inner periods (or not finite): the normal torque with the
    ///   adaptation frozen, [`InputFault::TimeStep`] (and the attitude law's
    ///   [`kestrel_asmc::AsmcError::InvalidTimeStep`]).
    ///
    /// A measurement beyond [`InputBounds`] is reported before a stale setpoint or time
    /// step ([`Faults::input`] holds one fault).
    pub fn tick_timed(
        &mut self,
        measured: &State<T>,
        setpoint: &Setpoint<T>,
        timing: &InnerTiming<T>,
    ) -> InnerOutput<T> {
        let two: T = nalgebra::convert(2.0);
        let half: T = nalgebra::convert(0.5);
        let within = |v: T, lo: T, hi: T| v.is_finite() && v >= lo && v <= hi;
        if !within(timing.measurement_age, T::zero(), two * self.period) {
            return self.run(measured, setpoint, Some(InputFault::StaleMeasurement));
        }
        let rejected = self.input_bounds.check_rotational(measured);
        if rejected.is_some() {
            return self.run(measured, setpoint, rejected);
        }
        if !within(timing.setpoint_age, T::zero(), two * self.outer_period) {
            let level = Setpoint {
                hover_relative_thrust: T::zero(),
                total_thrust: setpoint.total_thrust - setpoint.hover_relative_thrust,
                roll: T::zero(),
                pitch: T::zero(),
                roll_rate: T::zero(),
                pitch_rate: T::zero(),
                yaw_rate: T::zero(),
                achieved_acceleration: Vector3::zeros(),
                ..*setpoint
            };
            let mut out = self.run(measured, &level, None);
            out.faults.input = Some(InputFault::StaleSetpoint);
            return out;
        }
        if !within(timing.dt, half * self.period, two * self.period) {
            // A zero dt: the attitude law applies its normal torque with the adaptation
            // frozen (and reports `InvalidTimeStep`).
            let nominal = self.period;
            self.period = T::zero();
            let mut out = self.run(measured, setpoint, None);
            self.period = nominal;
            out.faults.input = Some(InputFault::TimeStep);
            return out;
        }
        let nominal = self.period;
        self.period = timing.dt;
        let out = self.run(measured, setpoint, None);
        self.period = nominal;
        out
    }

    /// The inner period, s: the `dt` of the adaptation law.
    pub fn period(&self) -> T {
        self.period
    }

    /// The attitude controller (for its settings and adaptive estimates).
    pub fn attitude_controller(&self) -> &AttitudeController<T> {
        &self.attitude
    }

    /// Forgets the adaptive estimates, the motor model's torque and the torque observer's
    /// estimate (back to none).
    pub fn reset(&mut self) {
        self.attitude.reset();
        if let Some(p) = &mut self.predictor {
            p.torque = Vector3::zeros();
            p.observing = 0;
            p.disturbance = Vector3::zeros();
        }
    }

    /// The inner tick with the rotational plausibility check already made.
    pub(crate) fn run(
        &mut self,
        measured: &State<T>,
        setpoint: &Setpoint<T>,
        rejected: Option<InputFault>,
    ) -> InnerOutput<T> {
        let r = setpoint;
        let attitude_reference = kestrel_asmc::AttitudeReference::new(
            Vector3::new(r.roll, r.pitch, r.yaw),
            Vector3::new(r.roll_rate, r.pitch_rate, r.yaw_rate),
        );
        let inner = if rejected.is_some() {
            self.attitude.reject()
        } else {
            let seen = match &self.predictor {
                Some(p) => p.predict(measured),
                None => *measured,
            };
            self.attitude.step(
                seen.attitude,
                seen.body_rate,
                &attitude_reference,
                self.period,
            )
        };
        // The torque-disturbance observer's correction, added to the attitude law's torque
        // (not while the measurement is rejected: the law then answers zero torque).
        let correction = match (&mut self.predictor, rejected) {
            (Some(p), None) => p.observe(&measured.body_rate, self.period),
            _ => Vector3::zeros(),
        };
        let requested = GeneralizedInput {
            thrust: r.hover_relative_thrust,
            torque: inner.torque + correction,
        };
        let (command, rotors) = match &self.rotors {
            Some((mixer, min, max)) => {
                let allocation = mixer.allocate(&requested, *min, *max);
                // An axis whose torque the rotors could not make does not adapt next tick.
                let l = allocation.limits;
                self.attitude
                    .hold_adaptation([l.roll_pitch, l.roll_pitch, l.yaw]);
                (allocation.achieved, Some(allocation))
            }
            None => (requested, None),
        };
        if let Some(p) = &mut self.predictor {
            p.advance(&command.torque);
        }
        InnerOutput {
            command,
            rotors,
            attitude: inner.diagnostics,
            faults: Faults {
                input: rejected,
                attitude: inner.fault,
                ..Faults::default()
            },
        }
    }
}

#[cfg(test)]
#[cfg_attr(coverage_nightly, coverage(off))]
mod tests;
