//! The inner loop's torque-disturbance observer (`kestrel::TorqueObserver`) against the
//! QDrone2 plant: a constant roll–pitch torque leaves an attitude and position error with
//! the attitude law alone, and almost none with the observer; the observer's estimate
//! converges to the torque; and f32 follows f64.

use crate::common::*;
use kestrel::{
    CascadeSettings, ControllerKind, PaperFlightController, Reference, State, TorqueObserver,
};
use kestrel_plant::{Disturbance, Quadrotor};
use nalgebra::{RealField, Vector3};

/// The constant torque from t = 1 s: 0.4 N m roll, −0.3 N m pitch, about half the Table II
/// roll pulse and a quarter of the pitch pulse, but for good.
fn torque() -> Vector3<f64> {
    Vector3::new(0.4, -0.3, 0.0)
}

/// What a hover flight under [`torque`] showed over its last 3 s.
struct Hover {
    /// Largest roll–pitch error (attitude against the reference), rad.
    attitude: f64,
    /// Largest position error, m.
    position: f64,
    /// The last commanded roll and pitch torque, N m.
    torque: [f64; 2],
}

/// The paper's MPC–ASMC with the observer at `bandwidth` (0: off), hovering for 6 s in `T`
/// against the f64 plant.
fn hover<T: RealField + Copy>(bandwidth: f64) -> Hover {
    let mut settings = CascadeSettings::<T>::paper(ControllerKind::Asmc);
    settings.torque_observer = TorqueObserver {
        bandwidth: nalgebra::convert(bandwidth),
        ..TorqueObserver::default()
    };
    let mut controller = PaperFlightController::<T>::new(&settings).unwrap();
    let plant = Quadrotor::qdrone2();
    let dt = 0.001;
    let to_t = |v: &Vector3<f64>| v.map(|x| nalgebra::convert::<f64, T>(x));
    let reference =
        Reference::<T, { kestrel::PAPER_HORIZON }>::hold(to_t(&hover_point::<f64>()), T::zero());
    let mut state = State::hover_at(hover_point::<f64>());
    let (mut attitude, mut position, mut last) = (0.0_f64, 0.0_f64, [0.0; 2]);
    for k in 0..6000 {
        let t = k as f64 * dt;
        let measured = State {
            position: to_t(&state.position),
            velocity: to_t(&state.velocity),
            attitude: to_t(&state.attitude),
            body_rate: to_t(&state.body_rate),
        };
        let out = controller.step(&measured, &reference);
        assert_finite(&out, &format!("t = {t:.3}"));
        let command: [f64; 4] = out
            .command
            .to_array()
            .map(|x| nalgebra::try_convert(x).unwrap());
        let applied = kestrel::GeneralizedInput::from_array(command);
        let d = Disturbance {
            force: Vector3::zeros(),
            torque: if t >= 1.0 { torque() } else { Vector3::zeros() },
        };
        plant.step_with(&mut state, &applied, &d, dt).unwrap();
        if t >= 3.0 {
            let reference_attitude: [f64; 2] =
                [out.outer.reference.roll, out.outer.reference.pitch]
                    .map(|x| nalgebra::try_convert(x).unwrap());
            attitude = attitude
                .max((state.attitude.x - reference_attitude[0]).abs())
                .max((state.attitude.y - reference_attitude[1]).abs());
            position = position.max((state.position - hover_point::<f64>()).norm());
            last = [command[1], command[2]];
        }
    }
    Hover {
        attitude,
        position,
        torque: last,
    }
}

#[test]
fn the_observer_removes_the_error_a_constant_torque_leaves() {
    let without = hover::<f64>(0.0);
    let with = hover::<f64>(10.0);
    // The attitude law alone holds the torque with a standing sliding variable: degrees of
    // attitude error and a drift the MPC has to fight.
    assert!(without.attitude > 0.02, "without: {} rad", without.attitude);
    assert!(
        with.attitude < 0.1 * without.attitude,
        "with: {} rad",
        with.attitude
    );
    assert!(
        with.position < 0.5 * without.position,
        "position {} m with, {} m without",
        with.position,
        without.position
    );
    // The command carries the torque's opposite (the rotors cancel it).
    for (c, d) in with.torque.iter().zip([torque().x, torque().y]) {
        assert!((c + d).abs() < 0.02, "commanded {c} N m against {d} N m");
    }
}

#[test]
fn the_observer_in_f32_follows_f64() {
    let (a, b) = (hover::<f64>(10.0), hover::<f32>(10.0));
    assert!(
        (a.attitude - b.attitude).abs() < 1e-3,
        "{} {}",
        a.attitude,
        b.attitude
    );
    assert!(
        (a.position - b.position).abs() < 1e-3,
        "{} {}",
        a.position,
        b.position
    );
    for (x, y) in a.torque.iter().zip(&b.torque) {
        assert!((x - y).abs() < 1e-3, "{x} {y}");
    }
}

#[test]
fn an_observer_faster_than_the_inner_loop_is_rejected() {
    let mut settings = CascadeSettings::<f64>::paper(ControllerKind::Asmc);
    // 1 kHz inner loop: 500 1/s is the largest bandwidth.
    settings.torque_observer.bandwidth = 500.0;
    assert!(PaperFlightController::new(&settings).is_ok());
    settings.torque_observer.bandwidth = 501.0;
    assert_eq!(
        PaperFlightController::new(&settings).err(),
        Some(kestrel::CascadeError::InvalidTorqueObserver)
    );
    settings.torque_observer.bandwidth = 10.0;
    settings.torque_observer.limit = f64::NAN;
    assert_eq!(
        PaperFlightController::new(&settings).err(),
        Some(kestrel::CascadeError::InvalidTorqueObserver)
    );
}
