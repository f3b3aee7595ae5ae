//! The Lyapunov argument of eq. (23)–(28) on the ideal sliding dynamics.

use super::*;

/// A case of the ideal sliding dynamics: gains, true uncertainty coefficients a* of
/// eq. (22), initial s, e_η and estimates, and the disturbance shape θ_k ∈ [−1, 1]³.
#[derive(Clone, Debug)]
struct SlidingCase {
    k1: [f64; 3],
    k2: [f64; 3],
    lambda: [f64; 3],
    rho_scale: f64,
    a_star: [[f64; 3]; 3],
    a_initial: [[f64; 3]; 3],
    s0: [f64; 3],
    e0: [f64; 3],
    disturbance: Vec<[f64; 3]>,
    h: f64,
}

type RateFn<T> = fn(
    &Adaptation<T>,
    &AdaptiveEstimates<T>,
    &Vector3<T>,
    &Vector3<T>,
    &Vector3<T>,
) -> AdaptiveEstimates<T>;

/// Integrates the ideal sliding dynamics of eq. (23) with sgn in place of sat_φ,
/// ṡ = −K₁ s − K_a sgn(s) + Δ̄, K_a = K₂ + γ̂ (eq. (19)–(20)), the reduced dynamics
/// ė_η = s − Λ e_η (so e_ω = s − Λ e_η, eq. (16)), and the adaptation law `law` (the crate's
/// eq. (21), plain), by explicit Euler with step h. The disturbance satisfies
/// |Δ̄_i| ≤ γ*_i of eq. (22).
///
/// Along the exact flow V of eq. (24) is non-increasing, eq. (28). One explicit step adds at
/// most the second-order term h²/2 (|ṡ|² + Σ ρ_j,i (|s_i| b_j,i)²): the first-order part is
/// h (−sᵀK₁s − Σ K₂,i|s_i| + Σ (γ*_i − γ̂_i)|s_i| − Σ ã_j,i |s_i| b_j,i) ≤ 0, eq. (26)–(28).
/// The check is V_{k+1} ≤ V_k + that term + rounding, at every step.
fn lyapunov_run<T: RealField + Copy>(
    case: &SlidingCase,
    law: RateFn<T>,
) -> Result<(), TestCaseError> {
    let paper = Adaptation::<f64>::paper();
    let adaptation = Adaptation::<T> {
        rho0: v3((paper.rho0 * case.rho_scale).into()),
        rho1: v3((paper.rho1 * case.rho_scale).into()),
        rho2: v3((paper.rho2 * case.rho_scale).into()),
        ..Adaptation::paper()
    };
    let rho = [adaptation.rho0, adaptation.rho1, adaptation.rho2].map(|v| v.map(to_f64));
    let (k1, k2, lambda) = (v3::<T>(case.k1), v3::<T>(case.k2), v3::<T>(case.lambda));
    let a_star: [Vector3<T>; 3] = case.a_star.map(v3);
    let true_bound = AdaptiveEstimates {
        a0: a_star[0],
        a1: a_star[1],
        a2: a_star[2],
    };
    let h_t: T = nalgebra::convert(case.h);
    let h = to_f64(h_t);
    let mut s: Vector3<T> = v3(case.s0);
    let mut e_eta: Vector3<T> = v3(case.e0);
    let mut est = AdaptiveEstimates::<T> {
        a0: v3(case.a_initial[0]),
        a1: v3(case.a_initial[1]),
        a2: v3(case.a_initial[2]),
    };

    let lyapunov = |s: &Vector3<T>, est: &AdaptiveEstimates<T>| -> f64 {
        let mut v = 0.5 * s.map(to_f64).norm_squared();
        for (j, a_hat) in [est.a0, est.a1, est.a2].iter().enumerate() {
            for i in 0..3 {
                let tilde = to_f64(a_star[j][i]) - to_f64(a_hat[i]);
                v += 0.5 * tilde * tilde / rho[j][i];
            }
        }
        v
    };
    let sgn = |x: T| {
        if x > T::zero() {
            T::one()
        } else if x < T::zero() {
            -T::one()
        } else {
            T::zero()
        }
    };
    let rel_tol = if to_f64(T::default_epsilon()) > 1e-10 {
        2e-5
    } else {
        1e-12
    };
    let mut v = lyapunov(&s, &est);
    for theta in &case.disturbance {
        let e_omega = s - lambda.component_mul(&e_eta);
        let gamma_hat = est.gamma(&e_eta, &e_omega);
        let gamma_star = true_bound.gamma(&e_eta, &e_omega);
        // |Δ̄_i| = |θ_i| γ*_i ≤ γ*_i.
        let delta = Vector3::from_fn(|i, _| gamma_star[i] * nalgebra::convert(theta[i]));
        let s_dot =
            Vector3::from_fn(|i, _| -k1[i] * s[i] - (k2[i] + gamma_hat[i]) * sgn(s[i]) + delta[i]);
        let rate = law(&adaptation, &est, &s, &e_eta, &e_omega);
        // Second-order term of this step.
        let mut second = s_dot.map(to_f64).norm_squared();
        for i in 0..3 {
            let sa = to_f64(s[i]).abs();
            let b = [1.0, to_f64(e_eta[i]).abs(), to_f64(e_omega[i]).abs()];
            for j in 0..3 {
                second += rho[j][i] * (sa * b[j]).powi(2);
            }
        }
        let allowance = 0.5 * h * h * second;

        s += s_dot * h_t;
        e_eta += e_omega * h_t;
        est.a0 += rate.a0 * h_t;
        est.a1 += rate.a1 * h_t;
        est.a2 += rate.a2 * h_t;

        let v_next = lyapunov(&s, &est);
        prop_assert!(
            v_next <= v + allowance + rel_tol * v.max(1e-3),
            "V rose from {} to {} (allowed {})",
            v,
            v_next,
            allowance
        );
        v = v_next;
    }
    Ok(())
}

fn sliding_case() -> impl Strategy<Value = SlidingCase> {
    (
        (
            proptest::array::uniform3(0.5..20.0_f64),
            proptest::array::uniform3(0.0..5.0_f64),
            proptest::array::uniform3(1.0..15.0_f64),
            0.1..50.0_f64,
        ),
        proptest::array::uniform3(proptest::array::uniform3(0.0..20.0_f64)),
        proptest::array::uniform3(proptest::array::uniform3(0.0..20.0_f64)),
        proptest::array::uniform3(-3.0..3.0_f64),
        proptest::array::uniform3(-0.5..0.5_f64),
        proptest::collection::vec(proptest::array::uniform3(-1.0..1.0_f64), 1..400),
        1e-4..1e-3_f64,
    )
        .prop_map(
            |((k1, k2, lambda, rho_scale), a_star, a_initial, s0, e0, disturbance, h)| {
                SlidingCase {
                    k1,
                    k2,
                    lambda,
                    rho_scale,
                    a_star,
                    a_initial,
                    s0,
                    e0,
                    disturbance,
                    h,
                }
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// eq. (24) is non-increasing along eq. (23) with the crate's adaptation law, for any
    /// disturbance within the bound of eq. (22), in f64 and f32.
    #[test]
    fn lyapunov_eq24_non_increasing_along_eq23(case in sliding_case()) {
        lyapunov_run::<f64>(&case, adaptation_rate)?;
        lyapunov_run::<f32>(&case, adaptation_rate)?;
    }
}

/// A law with the wrong regressor: dâ₁/dt = ρ₁|s| (the factor |e_η| dropped).
fn broken_rate(
    adaptation: &Adaptation<f64>,
    estimates: &AdaptiveEstimates<f64>,
    s: &Vector3<f64>,
    e_eta: &Vector3<f64>,
    e_omega: &Vector3<f64>,
) -> AdaptiveEstimates<f64> {
    let mut r = adaptation_rate(adaptation, estimates, s, e_eta, e_omega);
    r.a1 = adaptation.rho1.component_mul(&s.abs());
    r
}

/// The allowance of `lyapunov_run` is second order only: a law that breaks the first-order
/// cancellation of eq. (26)–(28) is caught. With â₁ above the true a₁* (ã₁ < 0), the broken
/// law adds −ã₁|s|(1 − |e_η|) > 0 to V̇.
#[test]
fn lyapunov_check_detects_a_wrong_adaptation_law() {
    let case = SlidingCase {
        k1: [1.0; 3],
        k2: [0.0; 3],
        lambda: [1.0; 3],
        rho_scale: 10.0,
        a_star: [[0.0; 3]; 3],
        a_initial: [[0.0; 3], [5.0; 3], [0.0; 3]],
        s0: [1.0; 3],
        e0: [0.01; 3],
        disturbance: vec![[0.0; 3]; 50],
        h: 1e-4,
    };
    assert!(lyapunov_run::<f64>(&case, broken_rate).is_err());
    assert!(lyapunov_run::<f64>(&case, adaptation_rate).is_ok());
}
