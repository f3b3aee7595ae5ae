//! Controller settings: gains of eq. (16)–(19), the adaptation of eq. (20)–(21) and the
//! safeguards beyond the paper.
//!
//! Units: angles in rad, rates in rad/s, the sliding variable s in rad/s, the switching gain
//! K_a of eq. (19) in rad/s² (it is multiplied by J in eq. (18)), torques in N·m. Index
//! 0, 1, 2 of every `Vector3` is roll (φ), pitch (θ), yaw (ψ).

use nalgebra::{RealField, Vector3};

use crate::error::{AsmcError, Setting};

fn v3<T: RealField + Copy>(x: f64, y: f64, z: f64) -> Vector3<T> {
    Vector3::new(
        nalgebra::convert(x),
        nalgebra::convert(y),
        nalgebra::convert(z),
    )
}

fn all<T: RealField + Copy>(v: &Vector3<T>, pred: impl Fn(T) -> bool) -> bool {
    v.iter().all(|&x| x.is_finite() && pred(x))
}

/// Adaptive estimates â₀, â₁, â₂ of eq. (20), one per axis each.
///
/// The same shape serves as the controller state ([`AttitudeController::estimates`](
/// crate::AttitudeController::estimates)), the initial values and the projection bound.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
pub struct AdaptiveEstimates<T: RealField + Copy> {
    /// â₀ (rad/s²): the constant part of the uncertainty bound γ̂.
    pub a0: Vector3<T>,
    /// â₁ (1/s²): the part of γ̂ proportional to |e_η| (rad).
    pub a1: Vector3<T>,
    /// â₂ (1/s): the part of γ̂ proportional to |e_ω| (rad/s).
    pub a2: Vector3<T>,
}

impl<T: RealField + Copy> AdaptiveEstimates<T> {
    /// All estimates zero (the start of the paper's adaptation).
    pub fn zeros() -> Self {
        Self {
            a0: Vector3::zeros(),
            a1: Vector3::zeros(),
            a2: Vector3::zeros(),
        }
    }

    /// The same value `a0`, `a1`, `a2` on every axis.
    pub fn uniform(a0: T, a1: T, a2: T) -> Self {
        Self {
            a0: Vector3::repeat(a0),
            a1: Vector3::repeat(a1),
            a2: Vector3::repeat(a2),
        }
    }

    /// The uncertainty estimate of eq. (20), γ̂_i = â₀,i + â₁,i |e_η,i| + â₂,i |e_ω,i| (rad/s²).
    pub fn gamma(&self, attitude_error: &Vector3<T>, body_rate_error: &Vector3<T>) -> Vector3<T> {
        Vector3::from_fn(|i, _| {
            self.a0[i]
                + self.a1[i] * attitude_error[i].abs()
                + self.a2[i] * body_rate_error[i].abs()
        })
    }

    fn is_valid(&self, pred: impl Fn(T) -> bool + Copy) -> bool {
        all(&self.a0, pred) && all(&self.a1, pred) && all(&self.a2, pred)
    }
}

impl<T: RealField + Copy> Default for AdaptiveEstimates<T> {
    fn default() -> Self {
        Self::zeros()
    }
}

/// What keeps the adaptive estimates from drifting; the plain law of eq. (21) only grows.
///
/// Under sensor noise |s| never reaches zero, so with [`Safeguard::Plain`] the estimates
/// grow without bound over a long flight. Use [`Safeguard::Leakage`] or
/// [`Safeguard::DeadZone`] (optionally with [`Adaptation::upper_bound`]) in flight.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(rename_all = "snake_case", deny_unknown_fields)
)]
pub enum Safeguard<T: RealField + Copy> {
    /// The paper's law, eq. (21), unmodified: dâ_j,i/dt = ρ_j,i |s_i| b_j,i with the
    /// regressors b = (1, |e_η,i|, |e_ω,i|). Kept to reproduce the paper.
    Plain,
    /// σ-modification: dâ_j,i/dt = ρ_j,i |s_i| b_j,i − σ_i â_j,i. The estimates stay below
    /// ρ_j,i · max(|s_i| b_j,i) / σ_i (or their initial value, if larger).
    Leakage {
        /// Leakage rate σ per axis (1/s), > 0. Suggested: 0.1–1 /s.
        sigma: Vector3<T>,
    },
    /// Dead-zone: adaptation of axis i stops while |s_i| ≤ width_i; outside it the plain law
    /// applies. Choose the width above the noise level of s and within the boundary layer.
    DeadZone {
        /// Dead-zone half-width per axis (rad/s), 0 < width_i ≤ φ_i.
        width: Vector3<T>,
    },
    /// Dead zone and σ-modification together: inside the dead zone (|s_i| ≤ width_i)
    /// only the leakage acts, dâ/dt = −σ_i â, so noise alone bleeds the estimates back to
    /// zero; outside it the law is that of [`Safeguard::Leakage`]. With
    /// [`Adaptation::upper_bound`] (projection) this is the flight combination: K_eff
    /// stays near K₂ in noisy hover and still rises within a pulse.
    DeadZoneLeakage {
        /// Dead-zone half-width per axis (rad/s), 0 < width_i ≤ φ_i. Size it above the
        /// noise level of s.
        width: Vector3<T>,
        /// Leakage rate σ per axis (1/s), > 0.
        sigma: Vector3<T>,
    },
}

/// The adaptive switching gain of eq. (19)–(21) and its safeguards.
///
/// The estimates are integrated with explicit Euler at the step's `dt` (the inner-loop
/// period): â_{k+1} = â_k + dt · dâ/dt evaluated at tick k, then projected onto
/// [0, [`upper_bound`](Self::upper_bound)]; the lower bound only matters with leakage and
/// σ·dt > 1, where it stops an estimate from overshooting below zero.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
pub struct Adaptation<T: RealField + Copy> {
    /// Adapt (ASMC) or keep the estimates at [`initial`](Self::initial) (fixed-gain SMC,
    /// the paper's baseline). Default: `true`.
    pub enabled: bool,
    /// ρ₀ per axis (1/s², gain of dâ₀/dt = ρ₀|s|), ≥ 0. Default: the paper's
    /// (0.05, 0.07, 2.15).
    pub rho0: Vector3<T>,
    /// ρ₁ per axis (1/(rad²·s²), gain of dâ₁/dt = ρ₁|s||e_η|), ≥ 0. Default: the paper's
    /// (0.70, 0.70, 1.10).
    pub rho1: Vector3<T>,
    /// ρ₂ per axis (1/rad², gain of dâ₂/dt = ρ₂|s||e_ω|), ≥ 0. Default: the paper's
    /// (0.07, 0.07, 0.50).
    pub rho2: Vector3<T>,
    /// Estimates at construction and after [`reset`](crate::AttitudeController::reset), ≥ 0.
    /// Default: zeros.
    pub initial: AdaptiveEstimates<T>,
    /// Projection: each estimate is clamped to at most this bound after every update.
    /// `None`: no bound (the paper). Default: `None`.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub upper_bound: Option<AdaptiveEstimates<T>>,
    /// Leakage, dead-zone or the plain law. Default: [`Safeguard::Plain`] (the paper).
    pub safeguard: Safeguard<T>,
    /// Stop adapting an axis while its torque is clipped by
    /// [`AsmcSettings::torque_limit`] (conditional-integration anti-windup): a clipped axis
    /// cannot apply more gain, so growing it only winds it up. No effect without a torque
    /// limit. Default: `true`.
    pub freeze_when_limited: bool,
}

impl<T: RealField + Copy> Adaptation<T> {
    /// The paper's adaptation: gains of Section III-B, plain law of eq. (21), no bound.
    pub fn paper() -> Self {
        Self {
            enabled: true,
            rho0: v3(0.05, 0.07, 2.15),
            rho1: v3(0.70, 0.70, 1.10),
            rho2: v3(0.07, 0.07, 0.50),
            initial: AdaptiveEstimates::zeros(),
            upper_bound: None,
            safeguard: Safeguard::Plain,
            freeze_when_limited: true,
        }
    }

    /// The paper's gains with the flight safeguards: leakage σ = 0.2 /s on every axis and a
    /// projection bound of â₀ ≤ 50 rad/s², â₁ ≤ 200 1/s², â₂ ≤ 20 1/s.
    pub fn flight() -> Self {
        Self {
            upper_bound: Some(AdaptiveEstimates::uniform(
                nalgebra::convert(50.0),
                nalgebra::convert(200.0),
                nalgebra::convert(20.0),
            )),
            safeguard: Safeguard::Leakage {
                sigma: v3(0.2, 0.2, 0.2),
            },
            ..Self::paper()
        }
    }

    /// Fixed gain: adaptation disabled, everything else as [`Adaptation::paper`].
    pub fn disabled() -> Self {
        Self {
            enabled: false,
            ..Self::paper()
        }
    }
}

impl<T: RealField + Copy> Default for Adaptation<T> {
    /// [`Adaptation::paper`].
    fn default() -> Self {
        Self::paper()
    }
}

/// Settings of the attitude controller, eq. (14)–(21).
///
/// The paper gives no values of Λ, K₁, K₂ or φ; the defaults are chosen for the QDrone2
/// (Table I) and explained in `docs/tuning.md`. They are meant to be overridden.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
pub struct AsmcSettings<T: RealField + Copy> {
    /// Λ = diag(λ_φ, λ_θ, λ_ψ) of eq. (16) (1/s), > 0: the rate at which the attitude error
    /// decays on the sliding surface, eq. (30). Default: (8, 8, 4).
    pub lambda: Vector3<T>,
    /// K₁ of eq. (18) (1/s), > 0: linear reaching gain. Default: (20, 20, 10).
    pub k1: Vector3<T>,
    /// K₂ of eq. (19) (rad/s²), ≥ 0: nominal switching gain; with adaptation disabled it is
    /// the fixed switching gain of the SMC baseline. Default: (5, 5, 3).
    pub k2: Vector3<T>,
    /// Boundary-layer width φ of sat_φ in eq. (18) (rad/s), > 0: sat_φ(s) = clamp(s/φ, −1, 1).
    /// Ultimate bound |e_η,i| ≤ φ_i/λ_i, eq. (31). Default: (0.25, 0.25, 0.3).
    pub boundary_layer: Vector3<T>,
    /// Adaptation of eq. (20)–(21) and its safeguards. Default: [`Adaptation::paper`].
    pub adaptation: Adaptation<T>,
    /// Optional symmetric torque limit per axis (N·m), > 0, applied after eq. (18).
    /// Default: `None` (the paper applies none).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub torque_limit: Option<Vector3<T>>,
    /// Report [`AsmcError::NearSingularity`] when the measured or desired pitch is within
    /// this distance of ±π/2 (rad), in [0, π/2). Default: 0.1745 (10°).
    pub singularity_margin: T,
}

impl<T: RealField + Copy> AsmcSettings<T> {
    /// The adaptive controller (MPC–ASMC inner loop) with the default gains and the paper's
    /// adaptation. Same as `default()`.
    pub fn asmc() -> Self {
        Self::default()
    }

    /// The fixed-gain SMC baseline: the same surface, boundary layer, K₁ and code path,
    /// adaptation disabled, so the switching gain is K₂ (plus [`Adaptation::initial`]).
    pub fn smc() -> Self {
        Self {
            adaptation: Adaptation::disabled(),
            ..Self::default()
        }
    }

    /// A dead-zone width is positive and within the boundary layer on every axis.
    fn dead_zone_fits(&self, width: &Vector3<T>) -> bool {
        all(width, |x| x > T::zero())
            && width
                .iter()
                .zip(self.boundary_layer.iter())
                .all(|(w, p)| w <= p)
    }

    /// Checks every field; the first offending one is named in the error.
    pub fn validate(&self) -> Result<(), AsmcError> {
        let zero = T::zero();
        let bad = |s| Err(AsmcError::InvalidSetting(s));
        if !all(&self.lambda, |x| x > zero) {
            return bad(Setting::Lambda);
        }
        if !all(&self.k1, |x| x > zero) {
            return bad(Setting::K1);
        }
        if !all(&self.k2, |x| x >= zero) {
            return bad(Setting::K2);
        }
        // 1/φ is precomputed: it must be finite too (rules out subnormal widths).
        if !all(&self.boundary_layer, |x| {
            x > zero && (T::one() / x).is_finite()
        }) {
            return bad(Setting::BoundaryLayer);
        }
        let a = &self.adaptation;
        if !all(&a.rho0, |x| x >= zero) {
            return bad(Setting::Rho0);
        }
        if !all(&a.rho1, |x| x >= zero) {
            return bad(Setting::Rho1);
        }
        if !all(&a.rho2, |x| x >= zero) {
            return bad(Setting::Rho2);
        }
        if let Some(ub) = &a.upper_bound
            && !ub.is_valid(|x| x > zero)
        {
            return bad(Setting::UpperBound);
        }
        if !a.initial.is_valid(|x| x >= zero) {
            return bad(Setting::InitialEstimates);
        }
        if let Some(ub) = &a.upper_bound {
            let within =
                |v: &Vector3<T>, b: &Vector3<T>| v.iter().zip(b.iter()).all(|(x, y)| x <= y);
            if !(within(&a.initial.a0, &ub.a0)
                && within(&a.initial.a1, &ub.a1)
                && within(&a.initial.a2, &ub.a2))
            {
                return bad(Setting::InitialEstimates);
            }
        }
        match &a.safeguard {
            Safeguard::Plain => {}
            Safeguard::Leakage { sigma } => {
                if !all(sigma, |x| x > zero) {
                    return bad(Setting::Leakage);
                }
            }
            Safeguard::DeadZone { width } => {
                if !self.dead_zone_fits(width) {
                    return bad(Setting::DeadZone);
                }
            }
            Safeguard::DeadZoneLeakage { width, sigma } => {
                if !self.dead_zone_fits(width) {
                    return bad(Setting::DeadZone);
                }
                if !all(sigma, |x| x > zero) {
                    return bad(Setting::Leakage);
                }
            }
        }
        if let Some(limit) = &self.torque_limit
            && !all(limit, |x| x > zero)
        {
            return bad(Setting::TorqueLimit);
        }
        let m = self.singularity_margin;
        if !(m.is_finite() && m >= zero && m < T::frac_pi_2()) {
            return bad(Setting::SingularityMargin);
        }
        Ok(())
    }
}

impl<T: RealField + Copy> Default for AsmcSettings<T> {
    fn default() -> Self {
        Self {
            lambda: v3(8.0, 8.0, 4.0),
            k1: v3(20.0, 20.0, 10.0),
            k2: v3(5.0, 5.0, 3.0),
            boundary_layer: v3(0.25, 0.25, 0.3),
            adaptation: Adaptation::paper(),
            torque_limit: None,
            singularity_margin: nalgebra::convert(0.174_532_925_199_432_95),
        }
    }
}

#[cfg(test)]
#[cfg_attr(coverage_nightly, coverage(off))]
mod tests {
    use super::*;

    fn rejects(f: impl Fn(&mut AsmcSettings<f64>), which: Setting) {
        let mut s = AsmcSettings::<f64>::default();
        f(&mut s);
        assert_eq!(s.validate(), Err(AsmcError::InvalidSetting(which)));
    }

    #[test]
    fn defaults_are_valid() {
        assert_eq!(AsmcSettings::<f64>::default().validate(), Ok(()));
        assert_eq!(AsmcSettings::<f32>::default().validate(), Ok(()));
        assert_eq!(AsmcSettings::<f64>::smc().validate(), Ok(()));
        let s = AsmcSettings::<f32> {
            adaptation: Adaptation::flight(),
            ..AsmcSettings::default()
        };
        assert_eq!(s.validate(), Ok(()));
    }

    #[test]
    fn paper_rho_defaults() {
        let a = Adaptation::<f64>::default();
        // ρ_φ = (0.05, 0.70, 0.07), ρ_θ = (0.07, 0.70, 0.07), ρ_ψ = (2.15, 1.10, 0.50).
        assert_eq!([a.rho0.x, a.rho1.x, a.rho2.x], [0.05, 0.70, 0.07]);
        assert_eq!([a.rho0.y, a.rho1.y, a.rho2.y], [0.07, 0.70, 0.07]);
        assert_eq!([a.rho0.z, a.rho1.z, a.rho2.z], [2.15, 1.10, 0.50]);
        assert_eq!(a.safeguard, Safeguard::Plain);
        assert!(a.upper_bound.is_none() && a.enabled);
    }

    #[test]
    fn rejects_each_bad_field() {
        rejects(|s| s.lambda.x = 0.0, Setting::Lambda);
        rejects(|s| s.lambda.z = f64::NAN, Setting::Lambda);
        rejects(|s| s.k1.y = -1.0, Setting::K1);
        rejects(|s| s.k1.x = f64::INFINITY, Setting::K1);
        rejects(|s| s.k2.z = -0.1, Setting::K2);
        rejects(|s| s.boundary_layer.x = 0.0, Setting::BoundaryLayer);
        rejects(|s| s.boundary_layer.y = 1e-320, Setting::BoundaryLayer);
        rejects(|s| s.adaptation.rho0.x = -1.0, Setting::Rho0);
        rejects(|s| s.adaptation.rho1.y = f64::NAN, Setting::Rho1);
        rejects(|s| s.adaptation.rho2.z = -1e-9, Setting::Rho2);
        rejects(
            |s| s.adaptation.initial.a1.x = -1.0,
            Setting::InitialEstimates,
        );
        rejects(
            |s| {
                s.adaptation.upper_bound = Some(AdaptiveEstimates::uniform(1.0, 1.0, 1.0));
                s.adaptation.initial.a0.y = 2.0;
            },
            Setting::InitialEstimates,
        );
        rejects(
            |s| s.adaptation.upper_bound = Some(AdaptiveEstimates::uniform(1.0, 0.0, 1.0)),
            Setting::UpperBound,
        );
        rejects(
            |s| {
                s.adaptation.safeguard = Safeguard::Leakage {
                    sigma: Vector3::new(0.1, 0.0, 0.1),
                }
            },
            Setting::Leakage,
        );
        rejects(
            |s| {
                s.adaptation.safeguard = Safeguard::DeadZone {
                    width: Vector3::new(0.1, 0.1, 0.0),
                }
            },
            Setting::DeadZone,
        );
        rejects(
            |s| {
                s.adaptation.safeguard = Safeguard::DeadZone {
                    width: Vector3::new(0.3, 0.1, 0.1),
                }
            },
            Setting::DeadZone,
        );
        rejects(
            |s| s.torque_limit = Some(Vector3::new(1.0, -1.0, 1.0)),
            Setting::TorqueLimit,
        );
        rejects(|s| s.singularity_margin = -0.1, Setting::SingularityMargin);
        rejects(|s| s.singularity_margin = 1.6, Setting::SingularityMargin);
    }

    #[test]
    fn error_messages_name_the_field() {
        let e = AsmcError::InvalidSetting(Setting::BoundaryLayer);
        let text = std::format!("{e}");
        assert!(text.contains("boundary_layer"), "{text}");
    }
}
