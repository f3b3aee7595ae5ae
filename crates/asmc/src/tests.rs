//! Controller tests: bad input, limits and safeguards, adaptation properties and the
//! Lyapunov argument of eq. (23)–(28).

use nalgebra::{RealField, Vector3};
use proptest::prelude::*;

use crate::law::{adaptation_rate, gyroscopic_torque};
use crate::{
    Adaptation, AdaptiveEstimates, AsmcError, AsmcSettings, AttitudeController, AttitudeReference,
    Safeguard,
};

fn qdrone2<T: RealField + Copy>() -> Vector3<T> {
    v3([0.0177209, 0.0169101, 0.029448])
}

fn v3<T: RealField + Copy>(v: [f64; 3]) -> Vector3<T> {
    Vector3::new(
        nalgebra::convert(v[0]),
        nalgebra::convert(v[1]),
        nalgebra::convert(v[2]),
    )
}

fn to_f64<T: RealField + Copy>(x: T) -> f64 {
    nalgebra::convert_unchecked::<T, f64>(x)
}

fn bits<T: RealField + Copy>(v: &Vector3<T>) -> [u64; 3] {
    [0, 1, 2].map(|i| to_f64(v[i]).to_bits())
}

fn estimates_bits<T: RealField + Copy>(e: &AdaptiveEstimates<T>) -> [[u64; 3]; 3] {
    [bits(&e.a0), bits(&e.a1), bits(&e.a2)]
}

fn controller<T: RealField + Copy>(settings: AsmcSettings<T>) -> AttitudeController<T> {
    AttitudeController::new(settings, qdrone2()).unwrap()
}

// ---------------------------------------------------------------- construction

#[test]
fn rejects_bad_inertia_and_settings() {
    for j in [[0.0, 1.0, 1.0], [1.0, -1.0, 1.0], [1.0, 1.0, f64::NAN]] {
        let r = AttitudeController::new(AsmcSettings::<f64>::default(), v3(j));
        assert_eq!(r.err(), Some(AsmcError::InvalidInertia));
    }
    let mut s = AsmcSettings::<f64>::default();
    s.boundary_layer.y = -1.0;
    let r = AttitudeController::new(s, qdrone2());
    assert_eq!(
        r.err(),
        Some(AsmcError::InvalidSetting(crate::Setting::BoundaryLayer))
    );
}

// ---------------------------------------------------------------- the law itself

/// eq. (14)–(19) recomputed by hand for one tick (f64).
#[test]
fn one_tick_matches_eq18_by_hand() {
    let s = AsmcSettings::<f64>::default();
    let mut c = controller(s);
    let eta = Vector3::new(0.1, -0.2, 0.3);
    let omega = Vector3::new(0.5, -0.4, 0.2);
    let r = AttitudeReference::new(Vector3::new(0.05, 0.1, -0.1), Vector3::new(0.2, 0.1, -0.3));
    let out = c.step(eta, omega, &r, 1e-3);
    assert_eq!(out.fault, None);

    let (pd, td) = (r.attitude.x, r.attitude.y);
    let (dp, dt_, dy) = (r.euler_rate.x, r.euler_rate.y, r.euler_rate.z);
    let wd = Vector3::new(
        dp - dy * td.sin(),
        dt_ * pd.cos() + dy * pd.sin() * td.cos(),
        -dt_ * pd.sin() + dy * pd.cos() * td.cos(),
    );
    let e_eta = eta - r.attitude;
    let e_w = omega - wd;
    let surf = e_w + s.lambda.component_mul(&e_eta);
    let j = qdrone2::<f64>();
    let c_w = omega.cross(&j.component_mul(&omega));
    let sat = Vector3::from_fn(|i, _| (surf[i] / s.boundary_layer[i]).clamp(-1.0, 1.0));
    // Initial estimates are zero, so K_a = K₂.
    let tau = c_w
        + j.component_mul(
            &(-s.lambda.component_mul(&e_w) - s.k1.component_mul(&surf) - s.k2.component_mul(&sat)),
        );
    assert!((out.diagnostics.desired_body_rate - wd).norm() < 1e-14);
    assert!((out.diagnostics.sliding_surface - surf).norm() < 1e-13);
    assert!(
        (out.torque - tau).norm() < 1e-13,
        "{} vs {}",
        out.torque,
        tau
    );
    assert_eq!(out.diagnostics.effective_gain, s.k2);
    assert_eq!(out.torque, out.diagnostics.torque_unlimited);

    // The estimates moved by one explicit-Euler step of eq. (21).
    let a = c.estimates();
    let rho = &s.adaptation;
    for i in 0..3 {
        let expect0 = 1e-3 * rho.rho0[i] * surf[i].abs();
        let expect1 = 1e-3 * rho.rho1[i] * surf[i].abs() * e_eta[i].abs();
        let expect2 = 1e-3 * rho.rho2[i] * surf[i].abs() * e_w[i].abs();
        assert!((a.a0[i] - expect0).abs() < 1e-18);
        assert!((a.a1[i] - expect1).abs() < 1e-18);
        assert!((a.a2[i] - expect2).abs() < 1e-18);
    }
    // The next tick uses them: K_eff = K₂ + γ̂ of eq. (19)–(20).
    let out2 = c.step(eta, omega, &r, 1e-3);
    let gamma = a.gamma(&e_eta, &e_w);
    assert!((out2.diagnostics.effective_gain - (s.k2 + gamma)).norm() < 1e-15);
}

#[test]
fn yaw_error_is_wrapped() {
    let mut c = controller(AsmcSettings::<f64>::default());
    let r = AttitudeReference::hold(Vector3::new(0.0, 0.0, 3.1));
    let out = c.step(Vector3::new(0.0, 0.0, -3.1), Vector3::zeros(), &r, 1e-3);
    let e = out.diagnostics.attitude_error.z;
    assert!(
        (e - (2.0 * core::f64::consts::PI - 6.2)).abs() < 1e-12,
        "{e}"
    );
}

// ---------------------------------------------------------------- bad input

fn bad_input_case<T: RealField + Copy>() {
    let nan = T::zero() / T::zero();
    let inf = T::one() / T::zero();
    let eta: Vector3<T> = v3([0.1, -0.1, 0.2]);
    let omega: Vector3<T> = v3([1.0, -2.0, 0.5]);
    let r = AttitudeReference::hold(v3([0.0, 0.05, 0.0]));
    let dt: T = nalgebra::convert(1e-3);
    let mut c = controller(AsmcSettings::<T>::default());
    // Build up some non-zero estimates first.
    for _ in 0..10 {
        c.step(eta, omega, &r, dt);
    }
    let before = c.estimates();
    let gyro = gyroscopic_torque(&qdrone2(), &omega);
    assert!(gyro.norm() > T::zero());

    // Non-finite attitude: τ = C(ω), frozen.
    let out = c.step(Vector3::new(eta.x, nan, eta.z), omega, &r, dt);
    assert_eq!(out.fault, Some(AsmcError::NonFiniteAttitude));
    assert_eq!(bits(&out.torque), bits(&gyro));
    assert_eq!(estimates_bits(&c.estimates()), estimates_bits(&before));
    assert_eq!(out.diagnostics.sliding_surface, Vector3::zeros());

    // Non-finite reference (attitude or rate): τ = C(ω), frozen.
    let bad_ref = AttitudeReference::new(r.attitude, Vector3::new(T::zero(), inf, T::zero()));
    let out = c.step(eta, omega, &bad_ref, dt);
    assert_eq!(out.fault, Some(AsmcError::NonFiniteReference));
    assert_eq!(bits(&out.torque), bits(&gyro));
    let bad_ref = AttitudeReference::hold(Vector3::new(nan, T::zero(), T::zero()));
    let out = c.step(eta, omega, &bad_ref, dt);
    assert_eq!(out.fault, Some(AsmcError::NonFiniteReference));
    assert_eq!(estimates_bits(&c.estimates()), estimates_bits(&before));

    // Non-finite body rate: zero torque, frozen; it takes precedence over the others.
    let out = c.step(
        Vector3::new(nan, T::zero(), T::zero()),
        Vector3::new(T::zero(), T::zero(), -inf),
        &bad_ref,
        dt,
    );
    assert_eq!(out.fault, Some(AsmcError::NonFiniteBodyRate));
    assert_eq!(out.torque, Vector3::zeros());
    assert_eq!(estimates_bits(&c.estimates()), estimates_bits(&before));

    // Invalid dt: the normal torque (it does not depend on dt), adaptation frozen.
    let mut reference_ctrl = c;
    let normal = reference_ctrl.step(eta, omega, &r, dt);
    for bad_dt in [T::zero(), -dt, nan, inf] {
        let out = c.step(eta, omega, &r, bad_dt);
        assert_eq!(out.fault, Some(AsmcError::InvalidTimeStep));
        assert_eq!(bits(&out.torque), bits(&normal.torque));
        assert_eq!(estimates_bits(&c.estimates()), estimates_bits(&before));
    }

    // Absurd but finite body rate: the torque overflows; zero torque, frozen.
    let huge: Vector3<T> = Vector3::repeat(T::max_value().unwrap_or(inf));
    let out = c.step(eta, huge, &r, dt);
    assert_eq!(out.fault, Some(AsmcError::NonFiniteTorque));
    assert!(out.torque.iter().all(|x| x.is_finite()));
    assert_eq!(estimates_bits(&c.estimates()), estimates_bits(&before));

    // And the controller recovers on the next good tick.
    let out = c.step(eta, omega, &r, dt);
    assert_eq!(out.fault, None);
    assert_eq!(bits(&out.torque), bits(&normal.torque));
}

#[test]
fn bad_input_f64() {
    bad_input_case::<f64>();
}

#[test]
fn bad_input_f32() {
    bad_input_case::<f32>();
}

#[test]
fn bad_input_respects_the_torque_limit() {
    let s = AsmcSettings::<f64> {
        torque_limit: Some(Vector3::repeat(0.01)),
        ..AsmcSettings::default()
    };
    let mut c = controller(s);
    let omega = Vector3::new(20.0, -30.0, 10.0);
    let out = c.step(
        Vector3::new(f64::NAN, 0.0, 0.0),
        omega,
        &AttitudeReference::hold(Vector3::zeros()),
        1e-3,
    );
    assert_eq!(out.fault, Some(AsmcError::NonFiniteAttitude));
    assert!(out.diagnostics.torque_unlimited.amax() > 0.01);
    assert!(out.torque.amax() <= 0.01);
}

#[test]
fn near_singularity_is_reported_and_the_output_stays_defined() {
    for (measured, desired) in [
        (1.5, 0.0),
        (-1.5, 0.0),
        (0.0, 1.45),
        (core::f64::consts::FRAC_PI_2, 0.0),
    ] {
        let mut c = controller(AsmcSettings::<f64>::default());
        let out = c.step(
            Vector3::new(0.0, measured, 0.0),
            Vector3::zeros(),
            &AttitudeReference::hold(Vector3::new(0.0, desired, 0.0)),
            1e-3,
        );
        assert_eq!(
            out.fault,
            Some(AsmcError::NearSingularity),
            "θ = {measured}, θ_d = {desired}"
        );
        assert!(out.diagnostics.near_singularity);
        assert!(out.torque.iter().all(|x| x.is_finite()));
        // A warning only: adaptation continues.
        assert!(c.estimates().a0.y > 0.0);
    }
    let mut c = controller(AsmcSettings::<f64>::default());
    let out = c.step(
        Vector3::new(0.0, 1.3, 0.0),
        Vector3::zeros(),
        &AttitudeReference::hold(Vector3::zeros()),
        1e-3,
    );
    assert_eq!(out.fault, None);
    assert!(!out.diagnostics.near_singularity);
}

// ---------------------------------------------------------------- limits and safeguards

#[test]
fn torque_limit_clips_and_freezes_the_clipped_axis() {
    let s = AsmcSettings::<f64> {
        torque_limit: Some(Vector3::new(0.05, 10.0, 10.0)),
        ..AsmcSettings::default()
    };
    let mut c = controller(s);
    let out = c.step(
        Vector3::new(0.5, 0.1, 0.0),
        Vector3::zeros(),
        &AttitudeReference::hold(Vector3::zeros()),
        1e-3,
    );
    assert!(out.diagnostics.torque_unlimited.x < -0.05);
    assert_eq!(out.torque.x, -0.05);
    assert_eq!(out.torque.y, out.diagnostics.torque_unlimited.y);
    let a = c.estimates();
    assert_eq!(a.a0.x, 0.0, "clipped roll axis must not adapt");
    assert!(a.a0.y > 0.0, "pitch axis is not clipped and adapts");

    // Without the freeze, the clipped axis adapts too.
    let mut s2 = s;
    s2.adaptation.freeze_when_limited = false;
    let mut c = controller(s2);
    c.step(
        Vector3::new(0.5, 0.1, 0.0),
        Vector3::zeros(),
        &AttitudeReference::hold(Vector3::zeros()),
        1e-3,
    );
    assert!(c.estimates().a0.x > 0.0);
}

#[test]
fn projection_bounds_every_estimate() {
    let bound = AdaptiveEstimates::uniform(0.3, 0.2, 0.1);
    let s = AsmcSettings::<f64> {
        adaptation: Adaptation {
            rho0: Vector3::repeat(50.0),
            rho1: Vector3::repeat(50.0),
            rho2: Vector3::repeat(50.0),
            upper_bound: Some(bound),
            ..Adaptation::paper()
        },
        ..AsmcSettings::default()
    };
    let mut c = controller(s);
    let r = AttitudeReference::hold(Vector3::zeros());
    for _ in 0..2000 {
        c.step(
            Vector3::new(0.3, -0.3, 0.3),
            Vector3::new(2.0, 1.0, -1.0),
            &r,
            1e-3,
        );
    }
    let a = c.estimates();
    assert_eq!(a.a0, bound.a0);
    assert_eq!(a.a1, bound.a1);
    assert_eq!(a.a2, bound.a2);
}

#[test]
fn dead_zone_stops_adaptation_inside_the_width_only() {
    let s = AsmcSettings::<f64> {
        adaptation: Adaptation {
            safeguard: Safeguard::DeadZone {
                width: Vector3::repeat(0.1),
            },
            ..Adaptation::paper()
        },
        ..AsmcSettings::default()
    };
    let mut c = controller(s);
    let r = AttitudeReference::hold(Vector3::zeros());
    // s = ω here (zero attitude error): 0.09 inside, 0.11 outside.
    let out = c.step(Vector3::zeros(), Vector3::new(0.09, -0.09, 0.11), &r, 1e-3);
    assert_eq!(
        out.diagnostics.sliding_surface,
        Vector3::new(0.09, -0.09, 0.11)
    );
    let a = c.estimates();
    assert_eq!([a.a0.x, a.a0.y], [0.0, 0.0]);
    assert!(a.a0.z > 0.0 && a.a2.z > 0.0);
}

#[test]
fn reset_restores_the_initial_estimates() {
    let initial = AdaptiveEstimates::uniform(0.5, 0.25, 0.125);
    let s = AsmcSettings::<f32> {
        adaptation: Adaptation {
            initial,
            ..Adaptation::paper()
        },
        ..AsmcSettings::default()
    };
    let mut c = controller(s);
    assert_eq!(c.estimates(), initial);
    c.step(
        Vector3::new(0.2, 0.0, 0.0),
        Vector3::zeros(),
        &AttitudeReference::hold(Vector3::zeros()),
        1e-3,
    );
    assert_ne!(c.estimates(), initial);
    c.reset();
    assert_eq!(c.estimates(), initial);
}

// ---------------------------------------------------------------- adaptation properties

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

// ---------------------------------------------------------------- Lyapunov, eq. (23)–(28)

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

/// A non-finite attitude with a finite body rate whose gyroscopic term ω × Jω overflows:
/// the fallback must not pass the overflow on (it gives zero torque instead).
#[test]
fn non_finite_attitude_with_overflowing_gyroscopic_term_gives_zero_torque() {
    let mut c = controller(AsmcSettings::<f64>::default());
    let omega = Vector3::repeat(1e200);
    let gyro: Vector3<f64> = gyroscopic_torque(&qdrone2(), &omega);
    assert!(!gyro.iter().all(|x| x.is_finite()));
    let r = AttitudeReference::hold(Vector3::zeros());
    let out = c.step(Vector3::new(f64::NAN, 0.0, 0.0), omega, &r, 1e-3);
    assert_eq!(out.fault, Some(AsmcError::NonFiniteAttitude));
    assert_eq!(out.torque, Vector3::zeros());
}

/// A caller-rejected tick: zero torque, the estimates untouched.
#[test]
fn rejected_input_gives_zero_torque_and_freezes_adaptation() {
    let mut c = controller(AsmcSettings::<f64>::default());
    let r = AttitudeReference::hold(Vector3::new(0.2, 0.0, 0.0));
    for _ in 0..10 {
        c.step(Vector3::zeros(), Vector3::zeros(), &r, 1e-3);
    }
    let before = c.estimates();
    let out = c.reject();
    assert_eq!(out.fault, Some(AsmcError::RejectedInput));
    assert_eq!(out.torque, Vector3::zeros());
    assert_eq!(estimates_bits(&c.estimates()), estimates_bits(&before));
}
