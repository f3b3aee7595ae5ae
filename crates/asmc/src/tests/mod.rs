//! Controller tests: construction, the law itself, bad input, limits and safeguards. The
//! adaptation properties are in `adaptation`, the Lyapunov argument of eq. (23)–(28) in
//! `lyapunov`.

use nalgebra::{RealField, Vector3};
use proptest::prelude::*;

use crate::law::{adaptation_rate, gyroscopic_torque};
use crate::{
    Adaptation, AdaptiveEstimates, AsmcError, AsmcSettings, AttitudeController, AttitudeReference,
    Safeguard,
};

mod adaptation;
mod lyapunov;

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

// ---------------------------------------------------------------- bad input, continued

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
