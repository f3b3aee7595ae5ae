//! The pieces of the control law as pure functions: eq. (14), (15), (17), the saturation of
//! eq. (18) and the adaptation rates of eq. (21) with the safeguards.

use nalgebra::{RealField, Vector3};

use crate::settings::{Adaptation, AdaptiveEstimates, Safeguard};
use kestrel_core::trig::sin_cos;

/// Desired body rate ω_d = [p_d q_d r_d] from the Euler-rate reference, eq. (14):
///
/// p_d = φ̇_d − ψ̇_d sin θ_d,
/// q_d = θ̇_d cos φ_d + ψ̇_d sin φ_d cos θ_d,
/// r_d = −θ̇_d sin φ_d + ψ̇_d cos φ_d cos θ_d.
///
/// `attitude` is η_d = [φ_d θ_d ψ_d] (rad; ψ_d is not used), `euler_rate` is η̇_d (rad/s).
/// The sines and cosines come from a polynomial kernel, not libm (no library trig call).
pub fn desired_body_rate<T: RealField + Copy>(
    attitude: &Vector3<T>,
    euler_rate: &Vector3<T>,
) -> Vector3<T> {
    let (s_phi, c_phi) = sin_cos(attitude.x);
    let (s_theta, c_theta) = sin_cos(attitude.y);
    let (dphi, dtheta, dpsi) = (euler_rate.x, euler_rate.y, euler_rate.z);
    Vector3::new(
        dphi - dpsi * s_theta,
        dtheta * c_phi + dpsi * s_phi * c_theta,
        -dtheta * s_phi + dpsi * c_phi * c_theta,
    )
}

/// Gyroscopic term of eq. (17), C(ω) = ω × Jω, for the diagonal inertia J = diag(`inertia`)
/// (kg·m²) and body rate ω (rad/s); N·m.
pub fn gyroscopic_torque<T: RealField + Copy>(
    inertia: &Vector3<T>,
    body_rate: &Vector3<T>,
) -> Vector3<T> {
    body_rate.cross(&inertia.component_mul(body_rate))
}

/// Wraps an angle (rad) to [−π, π]. Angles already in range are returned unchanged and cost
/// one comparison; only out-of-range values take one `floor`.
#[inline]
pub(crate) fn wrap_angle<T: RealField + Copy>(x: T) -> T {
    if x.abs() <= T::pi() {
        x
    } else {
        let half: T = nalgebra::convert(0.5);
        x - T::two_pi() * (x / T::two_pi() + half).floor()
    }
}

/// Distance (rad) of a pitch angle from the nearest Euler singularity ±π/2.
#[inline]
pub(crate) fn distance_to_singularity<T: RealField + Copy>(pitch: T) -> T {
    (wrap_angle(pitch).abs() - T::frac_pi_2()).abs()
}

/// Component of sat_φ in eq. (18): clamp(s / φ, −1, 1), with `inv_width` = 1/φ.
#[inline]
pub(crate) fn sat<T: RealField + Copy>(s: T, inv_width: T) -> T {
    let x = s * inv_width;
    if x > T::one() {
        T::one()
    } else if x < -T::one() {
        -T::one()
    } else {
        x
    }
}

/// Time derivative of the estimates, eq. (21) with the selected safeguard:
/// dâ_j,i/dt = ρ_j,i |s_i| b_j,i (− σ_i â_j,i with leakage), b = (1, |e_η,i|, |e_ω,i|);
/// zero on an axis inside the dead-zone. Projection and the torque-limit freeze are applied
/// by the integrator, not here.
pub(crate) fn adaptation_rate<T: RealField + Copy>(
    adaptation: &Adaptation<T>,
    estimates: &AdaptiveEstimates<T>,
    sliding_surface: &Vector3<T>,
    attitude_error: &Vector3<T>,
    body_rate_error: &Vector3<T>,
) -> AdaptiveEstimates<T> {
    let mut rate = AdaptiveEstimates::zeros();
    for i in 0..3 {
        let s_abs = sliding_surface[i].abs();
        let (width, sigma) = match &adaptation.safeguard {
            Safeguard::Plain => (None, None),
            Safeguard::Leakage { sigma } => (None, Some(sigma[i])),
            Safeguard::DeadZone { width } => (Some(width[i]), None),
            Safeguard::DeadZoneLeakage { width, sigma } => (Some(width[i]), Some(sigma[i])),
        };
        let inside = width.is_some_and(|w| s_abs <= w);
        if inside && sigma.is_none() {
            continue;
        }
        if !inside {
            rate.a0[i] = adaptation.rho0[i] * s_abs;
            rate.a1[i] = adaptation.rho1[i] * s_abs * attitude_error[i].abs();
            rate.a2[i] = adaptation.rho2[i] * s_abs * body_rate_error[i].abs();
        }
        if let Some(sigma) = sigma {
            rate.a0[i] -= sigma * estimates.a0[i];
            rate.a1[i] -= sigma * estimates.a1[i];
            rate.a2[i] -= sigma * estimates.a2[i];
        }
    }
    rate
}

/// One explicit-Euler step of the estimates on the axes where `adapt[i]` holds:
/// â ← â + dt · dâ/dt (the rate of [`adaptation_rate`]), then the projection onto
/// [0, upper bound]. The lower bound 0 is inactive for the plain law and the dead-zone
/// (they never decrease an estimate); with leakage it stops a step with σ·dt > 1 from
/// overshooting below zero.
pub(crate) fn integrate_estimates<T: RealField + Copy>(
    adaptation: &Adaptation<T>,
    estimates: &AdaptiveEstimates<T>,
    sliding_surface: &Vector3<T>,
    attitude_error: &Vector3<T>,
    body_rate_error: &Vector3<T>,
    adapt: [bool; 3],
    dt: T,
) -> AdaptiveEstimates<T> {
    let rate = adaptation_rate(
        adaptation,
        estimates,
        sliding_surface,
        attitude_error,
        body_rate_error,
    );
    let zero = T::zero();
    let project = |x: T, upper: Option<T>| -> T {
        let x = if x < zero { zero } else { x };
        match upper {
            Some(u) if x > u => u,
            _ => x,
        }
    };
    let mut next = *estimates;
    for (i, &on) in adapt.iter().enumerate() {
        if !on {
            continue;
        }
        let ub = adaptation.upper_bound.as_ref();
        let a0 = project(estimates.a0[i] + dt * rate.a0[i], ub.map(|b| b.a0[i]));
        let a1 = project(estimates.a1[i] + dt * rate.a1[i], ub.map(|b| b.a1[i]));
        let a2 = project(estimates.a2[i] + dt * rate.a2[i], ub.map(|b| b.a2[i]));
        // Estimates are only ever committed finite (guards an overflow from absurd inputs).
        if a0.is_finite() && a1.is_finite() && a2.is_finite() {
            next.a0[i] = a0;
            next.a1[i] = a1;
            next.a2[i] = a2;
        }
    }
    next
}

#[cfg(test)]
#[cfg_attr(coverage_nightly, coverage(off))]
mod tests {
    use super::*;

    #[test]
    fn desired_rate_inverts_the_euler_rate_map() {
        // eq. (14) is T(η_d)⁻¹ of eq. (3): mapping ω_d back with T(η_d) gives η̇_d.
        let att = Vector3::new(0.3_f64, -0.4, 1.2);
        let rate = Vector3::new(0.5_f64, -1.5, 2.0);
        let w = desired_body_rate(&att, &rate);
        let (sp, cp, tt, ct) = (att.x.sin(), att.x.cos(), att.y.tan(), att.y.cos());
        let back = Vector3::new(
            w.x + sp * tt * w.y + cp * tt * w.z,
            cp * w.y - sp * w.z,
            sp / ct * w.y + cp / ct * w.z,
        );
        assert!((back - rate).norm() < 1e-14, "{back} vs {rate}");
    }

    #[test]
    fn desired_rate_at_level_attitude_is_the_euler_rate() {
        let rate = Vector3::new(0.1_f32, 0.2, 0.3);
        assert_eq!(desired_body_rate(&Vector3::zeros(), &rate), rate);
    }

    #[test]
    fn gyroscopic_term_is_the_cross_product() {
        let j = Vector3::new(0.0177209_f64, 0.0169101, 0.029448);
        let w = Vector3::new(1.0_f64, -2.0, 3.0);
        let c = gyroscopic_torque(&j, &w);
        let expected = Vector3::new(
            (j.z - j.y) * w.y * w.z,
            (j.x - j.z) * w.z * w.x,
            (j.y - j.x) * w.x * w.y,
        );
        assert!((c - expected).norm() < 1e-15);
    }

    #[test]
    fn wrap_keeps_in_range_angles_and_wraps_others() {
        assert_eq!(wrap_angle(1.0_f64), 1.0);
        assert_eq!(wrap_angle(-core::f64::consts::PI), -core::f64::consts::PI);
        let w = wrap_angle(3.0_f64 * core::f64::consts::PI - 0.1);
        assert!((w - (core::f64::consts::PI - 0.1)).abs() < 1e-12, "{w}");
        let w = wrap_angle(-7.0_f64);
        assert!(
            (w - (-7.0 + 2.0 * core::f64::consts::PI)).abs() < 1e-12,
            "{w}"
        );
    }

    #[test]
    fn singularity_distance() {
        let d = distance_to_singularity(1.5_f64);
        assert!((d - (core::f64::consts::FRAC_PI_2 - 1.5)).abs() < 1e-15);
        let d = distance_to_singularity(-1.6_f64);
        assert!((d - (1.6 - core::f64::consts::FRAC_PI_2)).abs() < 1e-15);
        assert!((distance_to_singularity(0.0_f64) - core::f64::consts::FRAC_PI_2).abs() < 1e-15);
    }

    #[test]
    fn saturation_is_linear_inside_the_layer() {
        assert_eq!(sat(0.05_f64, 10.0), 0.5);
        assert_eq!(sat(0.5_f64, 10.0), 1.0);
        assert_eq!(sat(-0.5_f64, 10.0), -1.0);
    }
}
