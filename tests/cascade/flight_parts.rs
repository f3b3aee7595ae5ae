//! The cascade's flight parts (estimator, rotor allocation, delay prediction) in f32 and
//! f64: they build, stay within their limits, reject bad settings with a typed error, and
//! are absent from the paper configuration.

use crate::common::*;
use kestrel::kestrel_mpc::EstimatorSettings;
use kestrel::{
    CascadeError, CascadeSettings, ControllerKind, Delays, PaperFlightController, Reference,
    RotorAllocation, State,
};
use nalgebra::{RealField, Vector3};

fn flight<T: RealField + Copy>() -> CascadeSettings<T> {
    let c = |x: f64| -> T { nalgebra::convert(x) };
    let mut s = CascadeSettings::<T>::paper(ControllerKind::Asmc);
    s.estimator = EstimatorSettings {
        enabled: true,
        ..EstimatorSettings::default()
    };
    s.rotors = RotorAllocation {
        enabled: true,
        thrust_min: T::zero(),
        thrust_max: c(9.0),
    };
    s.delays = Delays {
        latency: c(0.01),
        motor_time_constant: c(0.03),
    };
    s
}

/// Hover under a roll torque request far beyond the rotors: the allocation keeps every
/// rotor in range and the cascade's command is what the rotors produce.
fn saturating_hover<T: RealField + Copy>() {
    let c = |x: f64| -> T { nalgebra::convert(x) };
    let settings = flight::<T>();
    let mut controller = PaperFlightController::<T>::new(&settings).unwrap();
    let reference = Reference::hold(hover_point::<T>(), T::zero());
    // A large roll error and roll rate ask for more roll torque than four 9 N rotors
    // can give.
    let mut state = State::hover_at(hover_point::<T>());
    state.attitude = Vector3::new(c(1.0), T::zero(), T::zero());
    state.body_rate = Vector3::new(c(15.0), T::zero(), c(3.0));
    let mut given_up = false;
    for _ in 0..200 {
        let out = controller.step(&state, &reference);
        assert!(finite(&out));
        let rotors = out.rotors.expect("allocation is on");
        for f in rotors.thrusts.iter() {
            assert!(*f >= T::zero() && *f <= c(9.0) + c(1e-4), "thrust {f:?}");
        }
        assert_eq!(out.command, rotors.achieved);
        given_up |= rotors.limits.any();
        assert!(out.outer.disturbance.iter().all(|d| d.is_finite()));
    }
    assert!(given_up, "the request should have exceeded the rotors");
}

#[test]
fn flight_parts_keep_the_rotors_in_range_in_f32_and_f64() {
    with_large_stack(|| {
        saturating_hover::<f32>();
        saturating_hover::<f64>();
    });
}

#[test]
fn the_paper_configuration_has_no_flight_parts() {
    with_large_stack(|| {
        let mut c = controller::<f64>(ControllerKind::Asmc);
        let reference = Ref64::hold(hover_point(), 0.0);
        let out = c.step(&State::hover_at(hover_point()), &reference);
        assert!(out.rotors.is_none());
        assert_eq!(out.outer.disturbance, Vector3::zeros());
        assert!(c.outer_loop().estimator().is_none());
    });
}

#[test]
fn bad_flight_settings_are_typed_errors() {
    with_large_stack(|| {
        let mut late = flight::<f64>();
        late.delays.latency = 0.05; // beyond T_s = 0.02 s
        assert_eq!(
            PaperFlightController::new(&late).unwrap_err(),
            CascadeError::InvalidDelays
        );
        let mut weak = flight::<f64>();
        weak.rotors.thrust_max = 2.0; // four rotors cannot lift the vehicle
        assert_eq!(
            PaperFlightController::new(&weak).unwrap_err(),
            CascadeError::InvalidRotorLimits
        );
        let mut noisy = flight::<f64>();
        noisy.estimator.position_std = -1.0;
        assert!(matches!(
            PaperFlightController::new(&noisy).unwrap_err(),
            CascadeError::Estimator(_)
        ));
    });
}
