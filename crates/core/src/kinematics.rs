//! Attitude kinematics: eq. (2) and eq. (3).

use nalgebra::{Matrix3, RealField, Vector3};

use crate::{PlantError, lit};

/// Smallest `cos θ` accepted by [`euler_rate_map`] and [`check_attitude`].
///
/// The pitch of the Z-Y-X Euler angles must stay in the open interval (−90°, 90°)
/// (modulo 360°) with this margin: `cos θ >= 1e-3`, i.e. `|θ| <= 89.943°`, where
/// `|tan θ| <= 1000`. Closer to gimbal lock, or beyond it, eq. (3) is rejected with
/// [`PlantError::EulerSingularity`]. Testing the sign of `cos θ`, not only its size,
/// also catches an integration stage that jumps across 90° in one step.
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
/// when `cos θ < EULER_SINGULARITY_COS` (pitch at or beyond ±90°, minus the margin).
pub fn check_attitude<T: RealField + Copy>(attitude: &Vector3<T>) -> Result<(), PlantError> {
    if !attitude.iter().all(|a| a.is_finite()) {
        return Err(PlantError::NonFiniteState);
    }
    if attitude.y.cos() < lit(EULER_SINGULARITY_COS) {
        return Err(PlantError::EulerSingularity);
    }
    Ok(())
}

/// `T(η)` of eq. (3) from the sines and cosines of roll (`sf`, `cf`) and pitch (`st`, `ct`).
fn rate_map_from<T: RealField + Copy>(sf: T, cf: T, st: T, ct: T) -> Matrix3<T> {
    let tt = st / ct;
    Matrix3::new(
        T::one(),
        sf * tt,
        cf * tt,
        T::zero(),
        cf,
        -sf,
        T::zero(),
        sf / ct,
        cf / ct,
    )
}

/// Euler-rate map `T(η)` of eq. (3): `η̇ = T(η) ω`.
///
/// # Errors
/// As [`check_attitude`]: non-finite angles or `cos θ < EULER_SINGULARITY_COS`.
pub fn euler_rate_map<T: RealField + Copy>(
    attitude: &Vector3<T>,
) -> Result<Matrix3<T>, PlantError> {
    check_attitude(attitude)?;
    let (sf, cf) = attitude.x.sin_cos();
    let (st, ct) = attitude.y.sin_cos();
    Ok(rate_map_from(sf, cf, st, ct))
}

/// [`euler_rate_map`] with the polynomial sine and cosine of [`crate::trig`] instead of the
/// math library's: no libm call (on a Cortex-M4F libm's `sinf`/`cosf` run in software double
/// precision), for code on every inner tick. Agrees with [`euler_rate_map`] to a few units
/// in the last place of `T`.
///
/// # Errors
/// As [`euler_rate_map`]: non-finite angles or `cos θ < EULER_SINGULARITY_COS`.
pub fn euler_rate_map_fast<T: RealField + Copy>(
    attitude: &Vector3<T>,
) -> Result<Matrix3<T>, PlantError> {
    if !attitude.iter().all(|a| a.is_finite()) {
        return Err(PlantError::NonFiniteState);
    }
    let (sf, cf) = crate::trig::sin_cos(attitude.x);
    let (st, ct) = crate::trig::sin_cos(attitude.y);
    if ct < lit(EULER_SINGULARITY_COS) {
        return Err(PlantError::EulerSingularity);
    }
    Ok(rate_map_from(sf, cf, st, ct))
}

/// Z-Y-X Euler attitude `η = [φ θ ψ]ᵀ` of the body-to-inertial rotation given as a unit
/// quaternion `q = w + x i + y j + z k` (Hamilton, scalar first), in the frames of
/// [`crate::State`] (inertial z up, body z along the thrust): the inverse of [`rotation`].
/// The quaternion is normalized first; the pitch is clamped to ±90° against rounding, and
/// at the singularity itself the roll and yaw are one of their equivalent splits.
///
/// For a source in another convention, convert the quaternion first: from NED/FRD (PX4),
/// `(w, x, y, z)` of the FRD body in NED becomes `(w, x, −y, −z)` of the body in the
/// z-up frame with x north, y west.
///
/// # Errors
/// [`PlantError::NonFiniteState`] for a non-finite quaternion or one of (near) zero norm.
pub fn euler_from_quaternion<T: RealField + Copy>(q: [T; 4]) -> Result<Vector3<T>, PlantError> {
    let norm = q.iter().fold(T::zero(), |s, &c| s + c * c).sqrt();
    if !(norm.is_finite() && norm > T::default_epsilon()) {
        return Err(PlantError::NonFiniteState);
    }
    let [w, x, y, z] = q.map(|c| c / norm);
    let (one, two) = (T::one(), lit::<T>(2.0));
    let roll = (two * (w * x + y * z)).atan2(one - two * (x * x + y * y));
    let pitch = (two * (w * y - z * x)).clamp(-one, one).asin();
    let yaw = (two * (w * z + x * y)).atan2(one - two * (y * y + z * z));
    Ok(Vector3::new(roll, pitch, yaw))
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_fast_euler_rate_map_agrees_with_the_math_library_one() {
        use nalgebra::Vector3;
        for &(roll, pitch) in &[
            (0.0, 0.0),
            (0.3, -0.2),
            (-1.2, 1.4),
            (2.5, -1.55),
            (-3.1, 0.9),
        ] {
            let eta = Vector3::new(roll, pitch, 0.7_f64);
            let (fast, exact) = (
                super::euler_rate_map_fast(&eta).unwrap(),
                super::euler_rate_map(&eta).unwrap(),
            );
            // Entries reach 1/cos θ ≈ 48 at θ = 1.55: compare relative to that scale.
            let scale = exact.abs().max();
            assert!(
                (fast - exact).abs().max() <= 4.0 * f64::EPSILON * scale,
                "{eta:?}"
            );
            let eta32 = eta.map(|x| x as f32);
            let (fast, exact) = (
                super::euler_rate_map_fast(&eta32).unwrap(),
                super::euler_rate_map(&eta32).unwrap(),
            );
            let scale = exact.abs().max();
            assert!(
                (fast - exact).abs().max() <= 8.0 * f32::EPSILON * scale,
                "{eta32:?}"
            );
        }
        let singular = nalgebra::Vector3::new(0.0, core::f64::consts::FRAC_PI_2, 0.0);
        assert_eq!(
            super::euler_rate_map_fast(&singular),
            Err(crate::PlantError::EulerSingularity)
        );
        let nan = nalgebra::Vector3::new(f64::NAN, 0.0, 0.0);
        assert_eq!(
            super::euler_rate_map_fast(&nan),
            Err(crate::PlantError::NonFiniteState)
        );
    }

    #[test]
    fn the_quaternion_of_a_rotation_gives_back_its_euler_angles() {
        for &(roll, pitch, yaw) in &[
            (0.0, 0.0, 0.0),
            (0.3, -0.2, 1.0),
            (-1.2, 0.7, -2.9),
            (0.05, 1.5, 3.1),
            (2.8, -1.4, -0.4),
        ] {
            let q = nalgebra::UnitQuaternion::from_euler_angles(roll, pitch, yaw);
            let eta = euler_from_quaternion([q.w, q.i, q.j, q.k]).unwrap();
            assert!(
                (eta - Vector3::new(roll, pitch, yaw)).amax() < 1e-12,
                "{eta}"
            );
            // And the same rotation as eq. (2).
            let r = rotation(&eta);
            assert!((r - q.to_rotation_matrix().into_inner()).amax() < 1e-12);
            // Not normalized: the same attitude.
            let scaled = euler_from_quaternion([3.0 * q.w, 3.0 * q.i, 3.0 * q.j, 3.0 * q.k]);
            assert!((scaled.unwrap() - eta).amax() < 1e-12);
        }
        for bad in [
            [0.0; 4],
            [f64::NAN, 0.0, 0.0, 1.0],
            [f64::INFINITY, 0.0, 0.0, 0.0],
        ] {
            assert_eq!(euler_from_quaternion(bad), Err(PlantError::NonFiniteState));
        }
    }

    use super::*;
    use nalgebra::Rotation3;
    use proptest::prelude::*;

    fn skew(w: &Vector3<f64>) -> Matrix3<f64> {
        Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
    }

    fn angle() -> impl Strategy<Value = f64> {
        -core::f64::consts::PI..core::f64::consts::PI
    }

    /// Pitch well inside (−90°, 90°).
    fn pitch() -> impl Strategy<Value = f64> {
        -1.4f64..1.4
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn rotation_is_orthonormal_with_unit_determinant_f64(
            phi in angle(), theta in angle(), psi in angle()
        ) {
            let r = rotation(&Vector3::new(phi, theta, psi));
            prop_assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-14);
            prop_assert!((r.determinant() - 1.0).abs() < 1e-14);
        }

        #[test]
        fn rotation_is_orthonormal_with_unit_determinant_f32(
            phi in angle(), theta in angle(), psi in angle()
        ) {
            let r = rotation(&Vector3::new(phi as f32, theta as f32, psi as f32));
            prop_assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-6);
            prop_assert!((r.determinant() - 1.0).abs() < 1e-6);
        }

        #[test]
        fn rotation_is_yaw_pitch_roll_composition(
            phi in angle(), theta in angle(), psi in angle()
        ) {
            // nalgebra's from_euler_angles(roll, pitch, yaw) is Rz(ψ) Ry(θ) Rx(φ).
            let expected = Rotation3::from_euler_angles(phi, theta, psi).into_inner();
            let eta = Vector3::new(phi, theta, psi);
            prop_assert!((rotation(&eta) - expected).norm() < 1e-14);
            prop_assert!((thrust_direction(&eta) - expected.column(2)).norm() < 1e-15);
        }

        /// Eq. (3) agrees with Ṙ = R [ω]×: move η along η̇ = T(η) ω and compare the
        /// central finite difference of R with R [ω]×.
        #[test]
        fn euler_rate_map_agrees_with_rotation_kinematics(
            phi in angle(), theta in pitch(), psi in angle(),
            w in prop::array::uniform3(-2.0f64..2.0)
        ) {
            let eta = Vector3::new(phi, theta, psi);
            let omega = Vector3::from(w);
            let eta_dot = euler_rate_map(&eta).unwrap() * omega;
            let h = 1e-5;
            let r_dot = (rotation(&(eta + eta_dot * h)) - rotation(&(eta - eta_dot * h))) / (2.0 * h);
            let expected = rotation(&eta) * skew(&omega);
            // Central-difference truncation ~ h²/6 |η̇|³ plus rounding ~ ε/h.
            let error = (r_dot - expected).norm();
            prop_assert!(error < 1e-9 * (1.0 + eta_dot.norm().powi(3)), "|dR/dt - R[w]x| = {error}");
        }

        /// Eq. (3) inverts the Euler-rate-to-body-rate map of eq. (14):
        /// ω = W(η) η̇ with W = [[1, 0, −sθ], [0, cφ, sφ cθ], [0, −sφ, cφ cθ]].
        #[test]
        fn euler_rate_map_inverts_eq14(phi in angle(), theta in pitch(), psi in angle()) {
            let eta = Vector3::new(phi, theta, psi);
            let (sf, cf) = phi.sin_cos();
            let (st, ct) = theta.sin_cos();
            let w = Matrix3::new(1.0, 0.0, -st, 0.0, cf, sf * ct, 0.0, -sf, cf * ct);
            let t = euler_rate_map(&eta).unwrap();
            let scale = 1.0 + t.norm();
            prop_assert!((t * w - Matrix3::identity()).norm() < 1e-14 * scale);
            prop_assert!((w * t - Matrix3::identity()).norm() < 1e-14 * scale);
        }

        #[test]
        fn euler_rate_map_f32_matches_f64(
            phi in angle(), theta in pitch(), psi in angle()
        ) {
            let t64 = euler_rate_map(&Vector3::new(phi, theta, psi)).unwrap();
            let t32 = euler_rate_map(&Vector3::new(phi as f32, theta as f32, psi as f32)).unwrap();
            let diff = (t32.cast::<f64>() - t64).norm();
            prop_assert!(diff < 1e-4 * (1.0 + t64.norm()));
        }
    }

    #[test]
    fn euler_rate_map_is_identity_when_level() {
        let t = euler_rate_map(&Vector3::new(0.0f64, 0.0, 1.2)).unwrap();
        assert_eq!(t, Matrix3::identity());
    }

    #[test]
    fn rejects_singular_pitch() {
        let near = (90.0f64 - 0.05).to_radians(); // cos ≈ 8.7e-4 < 1e-3
        for theta in [
            core::f64::consts::FRAC_PI_2,
            -core::f64::consts::FRAC_PI_2,
            near,
            -near,
            2.0, // beyond 90°
            core::f64::consts::PI,
        ] {
            let eta = Vector3::new(0.1, theta, -0.4);
            assert_eq!(
                check_attitude(&eta),
                Err(PlantError::EulerSingularity),
                "{theta}"
            );
            assert_eq!(euler_rate_map(&eta), Err(PlantError::EulerSingularity));
        }
        let f32_lock = Vector3::new(0.0f32, core::f32::consts::FRAC_PI_2, 0.0);
        assert_eq!(euler_rate_map(&f32_lock), Err(PlantError::EulerSingularity));
    }

    #[test]
    fn accepts_pitch_just_inside_the_threshold() {
        let inside = (90.0f64 - 0.06).to_radians(); // cos ≈ 1.05e-3
        let eta = Vector3::new(0.0, inside, 0.0);
        assert_eq!(check_attitude(&eta), Ok(()));
        let t = euler_rate_map(&eta).unwrap();
        assert!(t.iter().all(|x| x.is_finite()));
        // Wrapped angles are fine: 360° − 10° is −10°.
        assert!(check_attitude(&Vector3::new(0.0, 350.0f64.to_radians(), 0.0)).is_ok());
    }

    #[test]
    fn rejects_non_finite_attitude() {
        for eta in [
            Vector3::new(f64::NAN, 0.0, 0.0),
            Vector3::new(0.0, f64::INFINITY, 0.0),
            Vector3::new(0.0, 0.0, f64::NEG_INFINITY),
        ] {
            assert_eq!(check_attitude(&eta), Err(PlantError::NonFiniteState));
            assert_eq!(euler_rate_map(&eta), Err(PlantError::NonFiniteState));
        }
    }
}
