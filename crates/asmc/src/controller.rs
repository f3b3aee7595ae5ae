//! The attitude controller: one call per inner-loop tick.

use nalgebra::{RealField, Vector3};

use crate::error::AsmcError;
use crate::law::{
    desired_body_rate, distance_to_singularity, gyroscopic_torque, integrate_estimates, sat,
    wrap_angle,
};
use crate::settings::{AdaptiveEstimates, AsmcSettings};

/// The attitude command u_c of eq. (6): η_d and η̇_d.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttitudeReference<T: RealField + Copy> {
    /// Desired Euler attitude η_d = [φ_d θ_d ψ_d] (rad, Z–Y–X convention of eq. (2)).
    pub attitude: Vector3<T>,
    /// Desired Euler-angle rates η̇_d = [φ̇_d θ̇_d ψ̇_d] (rad/s), converted by eq. (14).
    pub euler_rate: Vector3<T>,
}

impl<T: RealField + Copy> AttitudeReference<T> {
    /// A reference from η_d (rad) and η̇_d (rad/s).
    pub fn new(attitude: Vector3<T>, euler_rate: Vector3<T>) -> Self {
        Self {
            attitude,
            euler_rate,
        }
    }

    /// Hold the attitude η_d (rad) with zero Euler rates.
    pub fn hold(attitude: Vector3<T>) -> Self {
        Self::new(attitude, Vector3::zeros())
    }

    /// From u_c = [φ_d θ_d ψ_d φ̇_d θ̇_d ψ̇_d] of eq. (6).
    pub fn from_command(u_c: [T; 6]) -> Self {
        let [a, b, c, d, e, f] = u_c;
        Self::new(Vector3::new(a, b, c), Vector3::new(d, e, f))
    }
}

/// What one tick computed, for logging and for Fig. 4-style plots.
///
/// On a non-finite input (see [`AttitudeOutput::fault`]) the error and surface fields are zero
/// and `effective_gain` is K₂ + â₀ (the part of eq. (19) that needs no error).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AsmcDiagnostics<T: RealField + Copy> {
    /// e_η of eq. (15), each component wrapped to [−π, π] (rad).
    pub attitude_error: Vector3<T>,
    /// e_ω of eq. (15) (rad/s).
    pub body_rate_error: Vector3<T>,
    /// ω_d of eq. (14) (rad/s).
    pub desired_body_rate: Vector3<T>,
    /// Sliding variable s of eq. (16) (rad/s).
    pub sliding_surface: Vector3<T>,
    /// K_eff,i = K₂,i + γ̂_i of eq. (19)–(20) used this tick (rad/s²).
    pub effective_gain: Vector3<T>,
    /// Gyroscopic term C(ω) of eq. (17) (N·m).
    pub gyroscopic_torque: Vector3<T>,
    /// Torque of eq. (18) before the optional torque limit (N·m).
    pub torque_unlimited: Vector3<T>,
    /// The measured or desired pitch is within the singularity margin of ±π/2.
    pub near_singularity: bool,
}

/// The result of one tick: always a defined, finite torque.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttitudeOutput<T: RealField + Copy> {
    /// Body torque τ to apply (N·m): eq. (18) after the optional torque limit, or the safe
    /// fallback described in [`AsmcError`] when `fault` reports bad input.
    pub torque: Vector3<T>,
    /// Per-tick diagnostics.
    pub diagnostics: AsmcDiagnostics<T>,
    /// The most severe problem of this tick, `None` when all is well. In decreasing order of
    /// precedence: [`AsmcError::NonFiniteBodyRate`], [`AsmcError::NonFiniteAttitude`],
    /// [`AsmcError::NonFiniteReference`], [`AsmcError::NonFiniteTorque`],
    /// [`AsmcError::InvalidTimeStep`], [`AsmcError::NearSingularity`] (the last is also in
    /// [`AsmcDiagnostics::near_singularity`]).
    pub fault: Option<AsmcError>,
}

/// Adaptive sliding-mode attitude controller, eq. (14)–(21); with
/// [`Adaptation::enabled`](crate::Adaptation::enabled) `false` it is the fixed-gain SMC
/// baseline (same code path, estimates frozen).
#[derive(Clone, Copy, Debug)]
pub struct AttitudeController<T: RealField + Copy> {
    settings: AsmcSettings<T>,
    inertia: Vector3<T>,
    inv_boundary_layer: Vector3<T>,
    estimates: AdaptiveEstimates<T>,
    /// Axes whose adaptation the next step holds (see [`Self::hold_adaptation`]).
    held: [bool; 3],
    /// `false` only for [`Self::zeroed_with`]: every step then answers
    /// [`AsmcError::NotConfigured`] with zero torque.
    configured: bool,
}

/// `[zero; 3]` as a vector, in a `const` context.
const fn zeros3<T: Copy>(zero: T) -> Vector3<T> {
    Vector3::from_array_storage(nalgebra::ArrayStorage([[zero; 3]; 1]))
}

fn finite<T: RealField + Copy>(v: &Vector3<T>) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl<T: RealField + Copy> AttitudeController<T> {
    /// A controller for a vehicle of diagonal inertia J = diag(`inertia`) (kg·m²), e.g.
    /// `Vehicle::qdrone2().inertia`. Validates the settings and the inertia.
    pub fn new(settings: AsmcSettings<T>, inertia: Vector3<T>) -> Result<Self, AsmcError> {
        settings.validate()?;
        if !(finite(&inertia) && inertia.iter().all(|&j| j > T::zero())) {
            return Err(AsmcError::InvalidInertia);
        }
        Ok(Self {
            settings,
            inertia,
            inv_boundary_layer: settings.boundary_layer.map(|phi| T::one() / phi),
            estimates: settings.adaptation.initial,
            held: [false; 3],
            configured: true,
        })
    }

    /// A controller that holds no settings, every number `zero`: the value of a `static`
    /// before a configured controller is written over it, built in a `const` initializer
    /// (all zero bytes). Every [`step`](Self::step) answers zero torque with
    /// [`AsmcError::NotConfigured`].
    pub const fn zeroed_with(zero: T) -> Self {
        let z = zeros3(zero);
        let estimates = AdaptiveEstimates {
            a0: z,
            a1: z,
            a2: z,
        };
        Self {
            settings: AsmcSettings {
                lambda: z,
                k1: z,
                k2: z,
                boundary_layer: z,
                adaptation: crate::Adaptation {
                    enabled: false,
                    rho0: z,
                    rho1: z,
                    rho2: z,
                    initial: estimates,
                    upper_bound: None,
                    safeguard: crate::Safeguard::Plain,
                    freeze_when_limited: false,
                },
                torque_limit: None,
                singularity_margin: zero,
            },
            inertia: z,
            inv_boundary_layer: z,
            estimates,
            held: [false; 3],
            configured: false,
        }
    }

    /// Whether the controller holds settings (`false` only for [`Self::zeroed_with`]).
    pub fn is_configured(&self) -> bool {
        self.configured
    }

    /// The settings in use.
    pub fn settings(&self) -> &AsmcSettings<T> {
        &self.settings
    }

    /// The diagonal inertia in use (kg·m²).
    pub fn inertia(&self) -> &Vector3<T> {
        &self.inertia
    }

    /// The current adaptive estimates â₀, â₁, â₂ of eq. (20).
    pub fn estimates(&self) -> AdaptiveEstimates<T> {
        self.estimates
    }

    /// The output for a tick whose input the caller has rejected (for example a finite but
    /// implausible measurement): zero torque, adaptation frozen, fault
    /// [`AsmcError::RejectedInput`]. Nothing is evaluated, so nothing can overflow.
    pub fn reject(&self) -> AttitudeOutput<T> {
        self.fallback(Vector3::zeros(), AsmcError::RejectedInput)
    }

    /// Restores the estimates to [`Adaptation::initial`](crate::Adaptation::initial).
    pub fn reset(&mut self) {
        self.estimates = self.settings.adaptation.initial;
        self.held = [false; 3];
    }

    /// The next [`step`](Self::step) does not adapt the axes set in `axes`, as if their
    /// torque had been clipped: for a caller that finds after the step that the torque could
    /// not be delivered (the rotors saturated). Like the torque limit, it only acts with
    /// [`Adaptation::freeze_when_limited`](crate::Adaptation::freeze_when_limited).
    pub fn hold_adaptation(&mut self, axes: [bool; 3]) {
        self.held = axes;
    }

    /// One inner-loop tick: the torque of eq. (18) for the measured Euler attitude η (rad),
    /// body rate ω (rad/s) and reference u_c, then one explicit-Euler step of length `dt` (s)
    /// of the adaptation, eq. (21). The torque uses the estimates from before the update.
    ///
    /// Never panics and always returns a finite torque; see [`AttitudeOutput::fault`].
    pub fn step(
        &mut self,
        attitude: Vector3<T>,
        body_rate: Vector3<T>,
        reference: &AttitudeReference<T>,
        dt: T,
    ) -> AttitudeOutput<T> {
        if !self.configured {
            return self.fallback(Vector3::zeros(), AsmcError::NotConfigured);
        }
        let rate_ok = finite(&body_rate);
        let attitude_ok = finite(&attitude);
        let reference_ok = finite(&reference.attitude) && finite(&reference.euler_rate);
        if !(rate_ok && attitude_ok && reference_ok) {
            let fault = if !rate_ok {
                AsmcError::NonFiniteBodyRate
            } else if !attitude_ok {
                AsmcError::NonFiniteAttitude
            } else {
                AsmcError::NonFiniteReference
            };
            // Zero correction around the gyroscopic term; zero torque without a valid ω.
            // ω × Jω of a finite but huge ω can overflow: then no torque at all.
            let gyro = if rate_ok {
                gyroscopic_torque(&self.inertia, &body_rate)
            } else {
                Vector3::zeros()
            };
            let gyro = if finite(&gyro) {
                gyro
            } else {
                Vector3::zeros()
            };
            return self.fallback(gyro, fault);
        }

        let s = &self.settings;
        // eq. (14), (15), (16).
        let desired_rate = desired_body_rate(&reference.attitude, &reference.euler_rate);
        let attitude_error = (attitude - reference.attitude).map(wrap_angle);
        let body_rate_error = body_rate - desired_rate;
        let surface = body_rate_error + s.lambda.component_mul(&attitude_error);
        // eq. (19)–(20).
        let gamma = self.estimates.gamma(&attitude_error, &body_rate_error);
        let effective_gain = s.k2 + gamma;
        // eq. (17)–(18): τ = C(ω) + J[−Λ e_ω − K₁ s − K_a sat_φ(s)].
        let gyro = gyroscopic_torque(&self.inertia, &body_rate);
        let switching = Vector3::from_fn(|i, _| {
            effective_gain[i] * sat(surface[i], self.inv_boundary_layer[i])
        });
        let correction =
            -s.lambda.component_mul(&body_rate_error) - s.k1.component_mul(&surface) - switching;
        let torque_unlimited = gyro + self.inertia.component_mul(&correction);
        if !finite(&torque_unlimited) {
            // Finite but absurd inputs overflowed; nothing sensible to apply.
            let gyro = if finite(&gyro) {
                gyro
            } else {
                Vector3::zeros()
            };
            return self.fallback(gyro, AsmcError::NonFiniteTorque);
        }
        let (torque, limited) = self.limit(torque_unlimited);

        let near_singularity = distance_to_singularity(attitude.y) < s.singularity_margin
            || distance_to_singularity(reference.attitude.y) < s.singularity_margin;
        let dt_ok = dt.is_finite() && dt > T::zero();
        let a = &s.adaptation;
        if a.enabled && dt_ok {
            let ([l0, l1, l2], [h0, h1, h2]) = (limited, self.held);
            let adapt = [l0 || h0, l1 || h1, l2 || h2].map(|held| !(a.freeze_when_limited && held));
            self.estimates = integrate_estimates(
                a,
                &self.estimates,
                &surface,
                &attitude_error,
                &body_rate_error,
                adapt,
                dt,
            );
        }

        self.held = [false; 3];
        let fault = if !dt_ok {
            Some(AsmcError::InvalidTimeStep)
        } else if near_singularity {
            Some(AsmcError::NearSingularity)
        } else {
            None
        };
        AttitudeOutput {
            torque,
            diagnostics: AsmcDiagnostics {
                attitude_error,
                body_rate_error,
                desired_body_rate: desired_rate,
                sliding_surface: surface,
                effective_gain,
                gyroscopic_torque: gyro,
                torque_unlimited,
                near_singularity,
            },
            fault,
        }
    }

    /// Applies the optional symmetric torque limit; reports which axes were clipped.
    fn limit(&self, torque: Vector3<T>) -> (Vector3<T>, [bool; 3]) {
        let Some(limit) = &self.settings.torque_limit else {
            return (torque, [false; 3]);
        };
        let mut out = torque;
        let mut clipped = [false; 3];
        for i in 0..3 {
            if out[i] > limit[i] {
                out[i] = limit[i];
                clipped[i] = true;
            } else if out[i] < -limit[i] {
                out[i] = -limit[i];
                clipped[i] = true;
            }
        }
        (out, clipped)
    }

    /// The defined output on bad input: `torque` (after the limit), no adaptation.
    fn fallback(&self, torque: Vector3<T>, fault: AsmcError) -> AttitudeOutput<T> {
        let (limited, _) = self.limit(torque);
        AttitudeOutput {
            torque: limited,
            diagnostics: AsmcDiagnostics {
                attitude_error: Vector3::zeros(),
                body_rate_error: Vector3::zeros(),
                desired_body_rate: Vector3::zeros(),
                sliding_surface: Vector3::zeros(),
                effective_gain: self.settings.k2 + self.estimates.a0,
                gyroscopic_torque: torque,
                torque_unlimited: torque,
                near_singularity: false,
            },
            fault: Some(fault),
        }
    }
}
