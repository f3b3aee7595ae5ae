//! Sine and cosine without libm, for what runs on every inner tick: the reference attitude
//! of eq. (14) and the latency prediction's Euler-rate map of eq. (3)
//! ([`crate::euler_rate_map_fast`]).
//!
//! On a Cortex-M4F, libm's `sinf`/`cosf` evaluate in software double precision and cost
//! several hundred instructions each. This kernel reduces the angle to r ∈ [−π/4, π/4] (Cody–Waite, three-part
//! π/2) and evaluates the Taylor polynomials of sin r and cos r in Horner form: a handful of
//! multiply–adds and no library call when |x| ≤ π/4, one `floor` per reduction otherwise.
//!
//! The polynomial degree follows the scalar: for `f32` (machine epsilon ≈ 1.2e-7) sin to r⁹
//! and cos to r¹⁰ (truncation error < 2e-9); for `f64` sin to r¹⁵ and cos to r¹⁶ (truncation
//! error < 5e-17). The tests compare both against the standard library over |x| ≤ 20 rad.

use nalgebra::RealField;

/// Returns `(sin x, cos x)`.
///
/// Accurate to a few units in the last place of `T` for |x| up to about 10³ rad (`f64`) or
/// 10² rad (`f32`); beyond that the reduction loses precision gradually, as any single-constant
/// reduction does. A non-finite `x` yields non-finite results (no panic, no loop).
#[inline]
pub fn sin_cos<T: RealField + Copy>(x: T) -> (T, T) {
    let quarter_pi = T::frac_pi_4();
    if x.abs() <= quarter_pi {
        return (sin_kernel(x), cos_kernel(x));
    }
    // k = round(x / (π/2)); r = x − k·π/2 with π/2 = P1 + P2 + P3, where P1 and P2 have so few
    // significant bits that k·P1 and k·P2 are exact for |k| < 2¹⁰ even in f32 (Cody–Waite).
    let p1: T = nalgebra::convert(1.570_312_5_f64);
    let p2: T = nalgebra::convert(4.837_512_969_970_703e-4_f64);
    let p3: T = nalgebra::convert(7.549_789_954_891_882e-8_f64);
    let half = nalgebra::convert::<f64, T>(0.5);
    let k = (x * T::frac_2_pi() + half).floor();
    let r = ((x - k * p1) - k * p2) - k * p3;
    let (s, c) = (sin_kernel(r), cos_kernel(r));
    // Quadrant q = k mod 4 ∈ {0, 1, 2, 3}.
    let four = nalgebra::convert::<f64, T>(4.0);
    let q = k - four * (k * nalgebra::convert::<f64, T>(0.25)).floor();
    if q < half {
        (s, c)
    } else if q < half + T::one() {
        (c, -s)
    } else if q < half + T::one() + T::one() {
        (-s, -c)
    } else {
        (-c, s)
    }
}

/// `true` when `T` has at most single precision (selects the short polynomials; the branch
/// is resolved at compile time after monomorphisation).
#[inline]
fn single_precision<T: RealField + Copy>() -> bool {
    T::default_epsilon() > nalgebra::convert(1e-10_f64)
}

/// sin r for |r| ≤ π/4 (Taylor polynomial, Horner form in r²).
#[inline]
fn sin_kernel<T: RealField + Copy>(r: T) -> T {
    let z = r * r;
    let c = |v: f64| -> T { nalgebra::convert(v) };
    // 1/3!, 1/5!, ... , 1/15!
    let poly = if single_precision::<T>() {
        c(-1.0 / 6.0) + z * (c(1.0 / 120.0) + z * (c(-1.0 / 5040.0) + z * c(1.0 / 362_880.0)))
    } else {
        c(-1.0 / 6.0)
            + z * (c(1.0 / 120.0)
                + z * (c(-1.0 / 5040.0)
                    + z * (c(1.0 / 362_880.0)
                        + z * (c(-1.0 / 39_916_800.0)
                            + z * (c(1.0 / 6_227_020_800.0) + z * c(-1.0 / 1_307_674_368_000.0))))))
    };
    r + r * z * poly
}

/// cos r for |r| ≤ π/4 (Taylor polynomial, Horner form in r²).
#[inline]
fn cos_kernel<T: RealField + Copy>(r: T) -> T {
    let z = r * r;
    let c = |v: f64| -> T { nalgebra::convert(v) };
    // 1/2!, 1/4!, ... , 1/16!
    let poly = if single_precision::<T>() {
        c(1.0 / 24.0) + z * (c(-1.0 / 720.0) + z * (c(1.0 / 40_320.0) + z * c(-1.0 / 3_628_800.0)))
    } else {
        c(1.0 / 24.0)
            + z * (c(-1.0 / 720.0)
                + z * (c(1.0 / 40_320.0)
                    + z * (c(-1.0 / 3_628_800.0)
                        + z * (c(1.0 / 479_001_600.0)
                            + z * (c(-1.0 / 87_178_291_200.0)
                                + z * c(1.0 / 20_922_789_888_000.0))))))
    };
    let half: T = nalgebra::convert(0.5);
    T::one() - half * z + z * z * poly
}

#[cfg(test)]
mod tests {
    use super::sin_cos;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        #[test]
        fn matches_std_f64(x in -20.0_f64..20.0) {
            let (s, c) = sin_cos(x);
            prop_assert!((s - x.sin()).abs() <= 4e-16, "sin({x}) = {s}, std {}", x.sin());
            prop_assert!((c - x.cos()).abs() <= 4e-16, "cos({x}) = {c}, std {}", x.cos());
        }

        #[test]
        fn matches_std_f32(x in -20.0_f32..20.0) {
            let (s, c) = sin_cos(x);
            // Reference in f64 of the same f32 input.
            let (rs, rc) = (f64::from(x).sin(), f64::from(x).cos());
            prop_assert!((f64::from(s) - rs).abs() <= 4.0e-7, "sin({x}) = {s}, ref {rs}");
            prop_assert!((f64::from(c) - rc).abs() <= 4.0e-7, "cos({x}) = {c}, ref {rc}");
        }
    }

    #[test]
    fn quadrant_boundaries_and_exact_points() {
        for k in -8..=8 {
            let x = f64::from(k) * core::f64::consts::FRAC_PI_4;
            let (s, c) = sin_cos(x);
            assert!((s - x.sin()).abs() <= 4e-16, "sin at {k}·π/4");
            assert!((c - x.cos()).abs() <= 4e-16, "cos at {k}·π/4");
        }
        assert_eq!(sin_cos(0.0_f64), (0.0, 1.0));
        assert_eq!(sin_cos(0.0_f32), (0.0, 1.0));
    }

    #[test]
    fn non_finite_input_gives_non_finite_output() {
        let (s, c) = sin_cos(f64::NAN);
        assert!(s.is_nan() && c.is_nan());
        let (s, c) = sin_cos(f32::INFINITY);
        assert!(!s.is_finite() && !c.is_finite());
    }
}
