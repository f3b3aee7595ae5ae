//! The offset-free outer loop against the QDrone2 plant: a constant horizontal force and a
//! wrong controller mass leave no steady position error with the estimator, and do without.

use crate::common::*;
use kestrel::kestrel_mpc::{EstimatorSettings, thrust_effectiveness};
use kestrel::{
    CascadeSettings, ControllerKind, PaperFlightController, RotorAllocation, State, Vehicle,
};
use kestrel_plant::{Disturbance, Quadrotor};
use nalgebra::Vector3;

/// What a hover flight under a constant force showed.
struct Hover {
    /// Largest position error after the force came on, m.
    peak: f64,
    /// Largest position error over the last `tail` seconds, m.
    steady: f64,
}

/// The paper's MPC–ASMC believing the mass is `mass_scale` times `plant`'s, with the
/// estimator (faster than its default) when `estimator`.
fn settings(
    plant: &Quadrotor<f64>,
    mass_scale: f64,
    estimator: bool,
    thrust_scaling: bool,
) -> CascadeSettings<f64> {
    let mut settings = CascadeSettings::<f64>::paper(ControllerKind::Asmc);
    settings.vehicle = Vehicle {
        mass: plant.vehicle().mass * mass_scale,
        ..settings.vehicle
    };
    settings.flatness.mass = settings.vehicle.mass;
    settings.estimator = EstimatorSettings {
        enabled: estimator,
        disturbance_rate_std: 0.5,
        thrust_scaling,
        ..EstimatorSettings::default()
    };
    settings
}

/// Hovers at [`HOVER`] for `duration` s; the plant feels `force` (N, inertial frame) from
/// `onset` on. The controller believes the mass is `mass_scale` times the real one.
fn hover(estimator: bool, mass_scale: f64, force: Vector3<f64>, onset: f64) -> Hover {
    let duration = onset + 10.0;
    let tail = 5.0;
    let plant = Quadrotor::qdrone2();
    let mut settings = settings(&plant, mass_scale, estimator, false);
    settings.rotors = RotorAllocation {
        enabled: true,
        ..RotorAllocation::default()
    };
    let mut controller = PaperFlightController::new(&settings).unwrap();
    let dt = controller.inner_period();
    let mut state = State::hover_at(hover_point());
    let reference = Ref64::hold(hover_point(), 0.0);
    let (mut peak, mut steady) = (0.0_f64, 0.0_f64);
    let ticks = (duration / dt).round() as usize;
    // The thrust is relative to the controller's hover; the plant's differs by the mass
    // error, so the physical thrust is re-referenced as the simulator does.
    let hover_offset = (settings.vehicle.mass - plant.vehicle().mass) * settings.vehicle.gravity;
    for k in 0..ticks {
        let t = k as f64 * dt;
        let out = controller.step(&state, &reference);
        assert_finite(&out, &format!("t = {t:.3}"));
        let mut applied = out.command;
        applied.thrust += hover_offset;
        let d = Disturbance {
            force: if t >= onset { force } else { Vector3::zeros() },
            torque: Vector3::zeros(),
        };
        plant.step_with(&mut state, &applied, &d, dt).unwrap();
        let error = (state.position - hover_point::<f64>()).norm();
        if t >= onset {
            peak = peak.max(error);
        }
        if t >= duration - tail {
            steady = steady.max(error);
        }
    }
    Hover { peak, steady }
}

#[test]
fn a_constant_horizontal_force_leaves_no_steady_error_with_the_estimator() {
    with_large_stack(|| {
        let wind = Vector3::new(4.0, 0.0, 0.0);
        let with = hover(true, 1.0, wind, 2.0);
        let without = hover(false, 1.0, wind, 2.0);
        assert!(with.steady <= 1e-3, "steady error {} m", with.steady);
        assert!(with.peak <= 0.10, "peak error {} m", with.peak);
        // Without the estimator the MPC's proportional action leaves an offset.
        assert!(
            without.steady > 10.0 * with.steady.max(1e-4),
            "{}",
            without.steady
        );
    });
}

#[test]
fn a_thirty_percent_mass_error_leaves_no_steady_error_with_the_estimator() {
    with_large_stack(|| {
        for scale in [0.7, 1.3] {
            let with = hover(true, scale, Vector3::zeros(), 0.0);
            let without = hover(false, scale, Vector3::zeros(), 0.0);
            assert!(with.steady <= 1e-3, "mass ×{scale}: {} m", with.steady);
            assert!(
                without.steady > 1e-2,
                "mass ×{scale} without: {} m",
                without.steady
            );
        }
    });
}

/// The x positions of a 1 m step in x, taken after 4 s of hover (the estimator has
/// settled), every inner tick for 4 s. The controller believes the mass is `mass_scale`
/// times the real one.
fn horizontal_step(thrust_scaling: bool, mass_scale: f64) -> Vec<f64> {
    let plant = Quadrotor::qdrone2();
    let settings = settings(&plant, mass_scale, true, thrust_scaling);
    let mut controller = PaperFlightController::new(&settings).unwrap();
    let dt = controller.inner_period();
    let mut state = State::hover_at(hover_point());
    let hover_offset = (settings.vehicle.mass - plant.vehicle().mass) * settings.vehicle.gravity;
    let (settle, duration) = (4.0, 8.0);
    let mut xs = Vec::new();
    for k in 0..(duration / dt).round() as usize {
        let t = k as f64 * dt;
        let target = if t < settle {
            hover_point()
        } else {
            hover_point() + Vector3::new(1.0, 0.0, 0.0)
        };
        let out = controller.step(&state, &Ref64::hold(target, 0.0));
        assert_finite(&out, &format!("t = {t:.3}"));
        let mut applied = out.command;
        applied.thrust += hover_offset;
        plant
            .step_with(&mut state, &applied, &Disturbance::default(), dt)
            .unwrap();
        if t >= settle {
            xs.push(state.position.x - hover_point::<f64>().x);
        }
    }
    xs
}

/// Largest pointwise distance between two runs, m.
fn largest_gap(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
}

#[test]
fn thrust_scaling_gives_a_light_vehicle_the_nominal_horizontal_response() {
    with_large_stack(|| {
        let nominal = horizontal_step(true, 1.0);
        // No mass error: d̂_z stays near zero (a few mm/s² while the step tilts the
        // thrust), and so does the change.
        let unscaled = largest_gap(&horizontal_step(false, 1.0), &nominal);
        assert!(unscaled < 5e-3, "no mass error: {unscaled} m");
        // The controller believes 1/0.7 times the mass: the vehicle is 30 % lighter.
        let scaled = largest_gap(&horizontal_step(true, 1.0 / 0.7), &nominal);
        let additive = largest_gap(&horizontal_step(false, 1.0 / 0.7), &nominal);
        eprintln!(
            "light vehicle, gap to the nominal step: scaled {scaled:.4} m, additive {additive:.4} m, nominal unscaled {unscaled:.2e} m"
        );
        assert!(
            scaled < 0.25 * additive,
            "scaled {scaled} m, additive {additive} m"
        );
        assert!(scaled < 1e-3, "scaled {scaled} m from the nominal step");
    });
}

#[test]
fn the_applied_acceleration_is_the_achieved_one_scaled_by_the_effectiveness() {
    with_large_stack(|| {
        let plant = Quadrotor::qdrone2();
        // The controller believes 1/0.7 times the mass, so d̂_z reads a mass error.
        let settings = settings(&plant, 1.0 / 0.7, true, true);
        let mut controller = PaperFlightController::new(&settings).unwrap();
        let dt = controller.inner_period();
        let hover_offset =
            (settings.vehicle.mass - plant.vehicle().mass) * settings.vehicle.gravity;
        let mut state = State::hover_at(hover_point());
        let target = hover_point() + Vector3::new(1.0, -0.5, 0.3);
        let mut checked = 0;
        for k in 0..(4.0 / dt).round() as usize {
            let out = controller.step(&state, &Ref64::hold(target, 0.0));
            assert_finite(&out, &format!("tick {k}"));
            let mut applied = out.command;
            applied.thrust += hover_offset;
            plant
                .step_with(&mut state, &applied, &Disturbance::default(), dt)
                .unwrap();
            let (outer, _) = controller.split_mut();
            let d = outer.estimator().unwrap().disturbance();
            let k_hat = thrust_effectiveness(settings.vehicle.gravity, d.z);
            let achieved = outer.setpoint().achieved_acceleration;
            if (k_hat - 1.0).abs() < 0.1 || achieved.xy().amax() < 0.05 {
                continue;
            }
            // k̂ times the thrust vector horizontally; the vertical part unscaled.
            let got = outer.applied_acceleration();
            let expected = Vector3::new(achieved.x * k_hat, achieved.y * k_hat, achieved.z);
            assert!(
                (got - expected).amax() <= 1e-12,
                "tick {k}: {got} vs {expected} (k̂ {k_hat})"
            );
            checked += 1;
        }
        assert!(
            checked > 100,
            "{checked} ticks with k̂ away from 1 and a tilt"
        );
    });
}
