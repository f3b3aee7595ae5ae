//! Adaptation properties: the plain law never decreases and grows only off the surface; under
//! noise it drifts and the leakage safeguard keeps the estimates bounded.

use super::*;

/// One tick of random input; zeroes axes where `on_surface[i]` so that s_i = 0 exactly.
fn tick_input(
    eta: [f64; 3],
    omega: [f64; 3],
    reference: [f64; 3],
    on_surface: [bool; 3],
) -> (Vector3<f64>, Vector3<f64>, AttitudeReference<f64>) {
    let mut eta = Vector3::from(eta);
    let mut omega = Vector3::from(omega);
    let reference = Vector3::from(reference);
    for i in 0..3 {
        if on_surface[i] {
            // e_η,i = 0 and, with zero reference rates, ω_d = 0 so e_ω,i = ω_i = 0.
            eta[i] = reference[i];
            omega[i] = 0.0;
        }
    }
    (eta, omega, AttitudeReference::hold(reference))
}

/// Attitude, body rate, reference attitude, axes forced onto s = 0.
type Tick = ([f64; 3], [f64; 3], [f64; 3], [bool; 3]);
/// Attitude and body-rate noise of one tick.
type Noise = ([f64; 3], [f64; 3]);

fn plain_law_monotone<T: RealField + Copy>(ticks: &[Tick], dt: f64) -> Result<(), TestCaseError> {
    let mut c = controller(AsmcSettings::<T>::default());
    let dt: T = nalgebra::convert(dt);
    for &(eta, omega, reference, on) in ticks {
        let (eta, omega, r) = tick_input(eta, omega, reference, on);
        let before = c.estimates();
        let out = c.step(
            eta.map(nalgebra::convert),
            omega.map(nalgebra::convert),
            &AttitudeReference::new(r.attitude.map(nalgebra::convert), Vector3::zeros()),
            dt,
        );
        prop_assert_eq!(out.fault, None);
        let after = c.estimates();
        for i in 0..3 {
            let s_i = out.diagnostics.sliding_surface[i];
            for (b, a) in [
                (before.a0[i], after.a0[i]),
                (before.a1[i], after.a1[i]),
                (before.a2[i], after.a2[i]),
            ] {
                // Never decreases.
                prop_assert!(a >= b, "axis {}: {} -> {}", i, to_f64(b), to_f64(a));
                // Grows only while |s| > 0.
                if s_i == T::zero() {
                    prop_assert!(a == b, "axis {} grew with s = 0", i);
                }
            }
            // While |s| > 0 the constant term â₀ does grow (when the increment is
            // representable at the current magnitude).
            let inc = to_f64(dt) * to_f64(c.settings().adaptation.rho0[i]) * to_f64(s_i).abs();
            if inc > 8.0 * to_f64(T::default_epsilon()) * to_f64(before.a0[i]).max(1e-30) {
                prop_assert!(
                    after.a0[i] > before.a0[i],
                    "axis {}: no growth with s = {}",
                    i,
                    to_f64(s_i)
                );
            }
        }
    }
    Ok(())
}

fn ticks_strategy() -> impl Strategy<Value = Vec<Tick>> {
    let angle = -0.8..0.8_f64;
    let rate = -5.0..5.0_f64;
    proptest::collection::vec(
        (
            [angle.clone(), angle.clone(), angle.clone()],
            [rate.clone(), rate.clone(), rate],
            [angle.clone(), angle.clone(), angle],
            proptest::array::uniform3(proptest::bool::weighted(0.3)),
        ),
        1..200,
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Plain law of eq. (21): γ̂'s estimates never decrease, and grow only while |s| > 0.
    #[test]
    fn plain_law_never_decreases_and_grows_only_off_the_surface(
        ticks in ticks_strategy(),
        dt in 1e-4..2e-2_f64,
    ) {
        plain_law_monotone::<f64>(&ticks, dt)?;
        plain_law_monotone::<f32>(&ticks, dt)?;
    }
}

/// Persistent noise around a held attitude: |s| never reaches zero.
fn noisy_run<T: RealField + Copy>(
    safeguard: Safeguard<T>,
    noise: &[Noise],
    mut check: impl FnMut(&AdaptiveEstimates<T>) -> Result<(), TestCaseError>,
) -> Result<AdaptiveEstimates<T>, TestCaseError> {
    let s = AsmcSettings::<T> {
        adaptation: Adaptation {
            safeguard,
            ..Adaptation::paper()
        },
        ..AsmcSettings::default()
    };
    let mut c = controller(s);
    let r = AttitudeReference::hold(Vector3::zeros());
    let dt: T = nalgebra::convert(1e-3);
    for &(eta, omega) in noise {
        c.step(v3(eta), v3(omega), &r, dt);
        check(&c.estimates())?;
    }
    Ok(c.estimates())
}

fn leakage_bounded<T: RealField + Copy>(
    noise_eta: f64,
    noise_omega: f64,
    sigma: f64,
    noise: &[Noise],
) -> Result<(), TestCaseError> {
    let paper = Adaptation::<f64>::paper();
    let lambda = AsmcSettings::<f64>::default().lambda;
    // Bound of the σ-modification: â_j,i ≤ ρ_j,i max(|s_i| b_j,i) / σ (from â₀ = 0), with
    // |s_i| ≤ A_ω + λ_i A_η, b = (1, A_η, A_ω).
    let bound = |j: usize, i: usize| {
        let s_max = noise_omega + lambda[i] * noise_eta;
        let (rho, b) = match j {
            0 => (paper.rho0[i], 1.0),
            1 => (paper.rho1[i], noise_eta),
            _ => (paper.rho2[i], noise_omega),
        };
        rho * s_max * b / sigma
    };
    let tol = 1.0 + 64.0 * to_f64(T::default_epsilon());
    noisy_run::<T>(
        Safeguard::Leakage {
            sigma: Vector3::repeat(nalgebra::convert(sigma)),
        },
        noise,
        |a| {
            for i in 0..3 {
                for (j, v) in [a.a0[i], a.a1[i], a.a2[i]].into_iter().enumerate() {
                    prop_assert!(
                        to_f64(v) <= bound(j, i) * tol,
                        "â{}[{}] = {} above the leakage bound {}",
                        j,
                        i,
                        to_f64(v),
                        bound(j, i)
                    );
                }
            }
            Ok(())
        },
    )?;
    Ok(())
}

fn noise_strategy(len: usize) -> impl Strategy<Value = (f64, f64, Vec<Noise>)> {
    (0.005..0.05_f64, 0.05..1.0_f64).prop_flat_map(move |(a_eta, a_omega)| {
        let e = -a_eta..a_eta;
        let w = -a_omega..a_omega;
        (
            Just(a_eta),
            Just(a_omega),
            proptest::collection::vec(([e.clone(), e.clone(), e], [w.clone(), w.clone(), w]), len),
        )
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// With leakage the estimates stay bounded under a persistent noisy s (4 s at 1 kHz,
    /// several leakage time constants), at every tick.
    #[test]
    fn leakage_keeps_estimates_bounded_under_noise(
        (a_eta, a_omega, noise) in noise_strategy(4000),
        sigma in 1.0..5.0_f64,
    ) {
        leakage_bounded::<f64>(a_eta, a_omega, sigma, &noise)?;
        leakage_bounded::<f32>(a_eta, a_omega, sigma, &noise)?;
    }
}

/// The same noise drives the plain law past any fixed level: it keeps growing (the reason for
/// the safeguards), while leakage settles.
#[test]
fn plain_law_drifts_under_noise_and_leakage_does_not() {
    // Deterministic pseudo-noise (a fixed LCG), ±0.02 rad and ±0.5 rad/s.
    let mut x: u64 = 0x2545_f491_4f6c_dd1d;
    let mut next = || {
        x = x
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((x >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let noise: Vec<_> = (0..20_000)
        .map(|_| {
            (
                [0.02 * next(), 0.02 * next(), 0.02 * next()],
                [0.5 * next(), 0.5 * next(), 0.5 * next()],
            )
        })
        .collect();
    let mut plain_mid = AdaptiveEstimates::zeros();
    let mut k = 0;
    let plain = noisy_run::<f64>(Safeguard::Plain, &noise, |a| {
        k += 1;
        if k == 10_000 {
            plain_mid = *a;
        }
        Ok(())
    })
    .unwrap();
    let mut leak_mid = AdaptiveEstimates::zeros();
    let mut k = 0;
    let leak = noisy_run::<f64>(
        Safeguard::Leakage {
            sigma: Vector3::repeat(2.0),
        },
        &noise,
        |a| {
            k += 1;
            if k == 10_000 {
                leak_mid = *a;
            }
            Ok(())
        },
    )
    .unwrap();
    for i in 0..3 {
        // Plain: roughly linear growth, the second 10 s add about as much as the first.
        assert!(
            plain.a0[i] > 1.8 * plain_mid.a0[i],
            "axis {i}: {} vs {}",
            plain.a0[i],
            plain_mid.a0[i]
        );
        // Leakage: settled, within 20 % of the mid-run value and far below the plain law.
        assert!((leak.a0[i] - leak_mid.a0[i]).abs() < 0.2 * leak_mid.a0[i]);
        assert!(leak.a0[i] < 0.1 * plain.a0[i]);
    }
}
