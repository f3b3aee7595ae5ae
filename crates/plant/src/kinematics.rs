//! Attitude kinematics: eq. (2) and eq. (3).

use nalgebra::{Matrix3, RealField, Vector3};

use crate::{PlantError, lit};

/// Smallest `|cos θ|` accepted by [`euler_rate_map`] and [`check_attitude`].
///
/// Below it the Z-Y-X Euler angles are too close to gimbal lock (`|θ| → 90°`) and
/// eq. (3) is rejected with [`PlantError::EulerSingularity`]. `1e-3` corresponds to
/// `|θ| > 89.943°`, where `|tan θ| > 1000`.
pub const EULER_SINGULARITY_COS: f64 = 1.0e-3;

/// Body-to-inertial rotation `R(η)` of eq. (2), Z-Y-X Euler convention, `η = [φ θ ψ]ᵀ`.
///
/// Defined for every attitude (no singularity); non-finite angles give non-finite entries.
pub fn rotation<T: RealField + Copy>(attitude: &Vector3<T>) -> Matrix3<T> {
    let (sf, cf) = attitude.x.sin_cos();
    let (st, ct) = attitude.y.sin_cos();
    let (sp, cp) = attitude.z.sin_cos();
    Matrix3::new(
        cp * ct,
        cp * st * sf - sp * cf,
        cp * st * cf + sp * sf,
        sp * ct,
        sp * st * sf + cp * cf,
        sp * st * cf - cp * sf,
        -st,
        ct * sf,
        ct * cf,
    )
}

/// Third column of `R(η)`, the inertial direction of the body z (thrust) axis,
/// `R(η) e₃` in eq. (4).
pub fn thrust_direction<T: RealField + Copy>(attitude: &Vector3<T>) -> Vector3<T> {
    let (sf, cf) = attitude.x.sin_cos();
    let (st, ct) = attitude.y.sin_cos();
    let (sp, cp) = attitude.z.sin_cos();
    Vector3::new(cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf)
}

/// Checks that `attitude` is finite and away from the Euler singularity.
///
/// # Errors
/// [`PlantError::NonFiniteState`] for NaN/∞ angles, [`PlantError::EulerSingularity`]
/// when `|cos θ| < EULER_SINGULARITY_COS`.
pub fn check_attitude<T: RealField + Copy>(attitude: &Vector3<T>) -> Result<(), PlantError> {
    if !attitude.iter().all(|a| a.is_finite()) {
        return Err(PlantError::NonFiniteState);
    }
    if attitude.y.cos().abs() < lit(EULER_SINGULARITY_COS) {
        return Err(PlantError::EulerSingularity);
    }
    Ok(())
}

/// Euler-rate map `T(η)` of eq. (3): `η̇ = T(η) ω`.
///
/// # Errors
/// As [`check_attitude`]: non-finite angles or `|cos θ| < EULER_SINGULARITY_COS`.
pub fn euler_rate_map<T: RealField + Copy>(
    attitude: &Vector3<T>,
) -> Result<Matrix3<T>, PlantError> {
    check_attitude(attitude)?;
    let (sf, cf) = attitude.x.sin_cos();
    let (st, ct) = attitude.y.sin_cos();
    let tt = st / ct;
    Ok(Matrix3::new(
        T::one(),
        sf * tt,
        cf * tt,
        T::zero(),
        cf,
        -sf,
        T::zero(),
        sf / ct,
        cf / ct,
    ))
}
