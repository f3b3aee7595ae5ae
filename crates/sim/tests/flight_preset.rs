//! Closed-loop regression of the flight preset (`scenarios/flight.toml`) on vehicles it was
//! not tuned for: motor lag and latency at the top of the sweep's ranges (40 ms, 20 ms,
//! both beyond what the controller predicts), a plant 30 % off in mass or inertia, twice
//! the sensor noise, and Table II pulses at 1.5×. Each case is one a previous tuning lost;
//! both controllers must keep control, with bounded error and tilt.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;

use kestrel_sim::run::{self, ControllerKind};
use kestrel_sim::scenario::Scenario;

/// A vehicle the preset does not know.
struct Case {
    name: &'static str,
    mass_scale: f64,
    inertia_scale: f64,
    noise: f64,
    pulse_scale: f64,
}

fn flight() -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/flight.toml");
    Scenario::load(&path).unwrap()
}

fn scenario(case: &Case) -> Scenario {
    let mut s = flight();
    // Through the three Table II pulses (25, 30 and 40 s, 1.5 s each).
    s.duration = 43.0;
    s.plant.mass_scale = case.mass_scale;
    s.plant.inertia_scale = [case.inertia_scale, case.inertia_scale, 1.0];
    let n = &mut s.sensor_noise;
    n.position_std *= case.noise;
    n.velocity_std *= case.noise;
    n.attitude_std_deg *= case.noise;
    n.rate_std_deg *= case.noise;
    n.latency = 0.02;
    s.actuator.motor_time_constant = 0.04;
    for d in &mut s.disturbances {
        d.amplitude *= case.pulse_scale;
    }
    s
}

#[test]
fn the_flight_preset_keeps_control_of_vehicles_it_was_not_tuned_for() {
    let preset = flight();
    assert!(preset.estimator.enabled && preset.estimator.thrust_scaling);
    assert!(preset.actuator.enabled && preset.sensor_noise.enabled);
    let cases = [
        Case {
            name: "30 % lighter, twice the noise",
            mass_scale: 0.7,
            inertia_scale: 1.0,
            noise: 2.0,
            pulse_scale: 1.0,
        },
        Case {
            name: "30 % more roll-pitch inertia",
            mass_scale: 1.0,
            inertia_scale: 1.3,
            noise: 1.0,
            pulse_scale: 1.0,
        },
        Case {
            name: "30 % heavier, 30 % less inertia, twice the noise, pulses 1.5x",
            mass_scale: 1.3,
            inertia_scale: 0.7,
            noise: 2.0,
            pulse_scale: 1.5,
        },
    ];
    // Six flights of 43 s each, side by side (each runs on its own thread).
    let results: Vec<_> = std::thread::scope(|scope| {
        let handles: Vec<_> = cases
            .iter()
            .flat_map(|case| {
                [ControllerKind::Smc, ControllerKind::Asmc].map(|controller| {
                    let s = scenario(case);
                    (
                        case.name,
                        controller,
                        scope.spawn(move || run::run(&s, controller)),
                    )
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|(name, controller, h)| (name, controller, h.join().unwrap().unwrap()))
            .collect()
    });
    for (name, controller, r) in &results {
        let what = format!("{name} ({controller:?}): {}", r.summary.verdict);
        assert!(r.summary.in_control, "{what}");
        assert!(
            r.summary.max_position_error < 0.25,
            "{what}: max error {} m",
            r.summary.max_position_error
        );
        assert!(
            r.summary.max_tilt_deg < 15.0,
            "{what}: max tilt {}°",
            r.summary.max_tilt_deg
        );
    }
}

/// The wind cases fly the flight preset's vehicle and controller: every section but the
/// scenario's own (name, duration, reference, pulses, wind, metrics, noise switch) must
/// match `scenarios/flight.toml`, so a retuned preset cannot leave them behind.
#[test]
fn the_wind_scenarios_fly_the_flight_preset() {
    let preset = flight();
    for file in ["wind.toml", "wind-no-noise.toml"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../scenarios")
            .join(file);
        let s = Scenario::load(&path).unwrap();
        assert_eq!(s.vehicle, preset.vehicle, "{file}: [vehicle]");
        assert_eq!(s.plant, preset.plant, "{file}: [plant]");
        assert_eq!(s.rates, preset.rates, "{file}: [rates]");
        assert_eq!(s.mpc, preset.mpc, "{file}: [mpc]");
        assert_eq!(s.flatness, preset.flatness, "{file}: [flatness]");
        assert_eq!(s.asmc, preset.asmc, "{file}: [asmc]");
        assert_eq!(s.smc, preset.smc, "{file}: [smc]");
        assert_eq!(s.qp, preset.qp, "{file}: [qp]");
        assert_eq!(
            s.input_bounds, preset.input_bounds,
            "{file}: [input_bounds]"
        );
        assert_eq!(s.estimator, preset.estimator, "{file}: [estimator]");
        assert_eq!(s.rotors, preset.rotors, "{file}: [rotors]");
        assert_eq!(s.delays, preset.delays, "{file}: [delays]");
        assert_eq!(
            s.torque_observer, preset.torque_observer,
            "{file}: [torque_observer]"
        );
        assert_eq!(s.actuator, preset.actuator, "{file}: [actuator]");
        let (mut noise, mut expected) = (s.sensor_noise, preset.sensor_noise);
        noise.enabled = true;
        expected.enabled = true;
        assert_eq!(
            noise, expected,
            "{file}: [sensor_noise] apart from `enabled`"
        );
    }
}

/// `kestrel::CascadeSettings::flight`, what firmware builds the flight preset from without
/// a settings file, is exactly what `scenarios/flight.toml` gives the simulator, for both
/// inner loops: in f64, and in f32 up to the last bit of the derived flatness limits.
#[test]
fn the_no_std_flight_settings_are_the_flight_scenario() {
    let preset = flight();
    for controller in [ControllerKind::Smc, ControllerKind::Asmc] {
        assert_eq!(
            run::cascade_settings::<f64>(&preset, controller).unwrap(),
            kestrel::CascadeSettings::<f64>::flight(controller),
            "{controller:?} f64"
        );
        // In f32 the flatness limits derived from the vehicle (e.g. 0.2 g) are computed in
        // f32 by the preset and rounded from f64 by the scenario: equal to 1 ulp.
        let scenario32 = run::cascade_settings::<f32>(&preset, controller).unwrap();
        let mut preset32 = kestrel::CascadeSettings::<f32>::flight(controller);
        let (a, b) = (scenario32.flatness, preset32.flatness);
        for (x, y) in [
            (a.min_vertical_acceleration, b.min_vertical_acceleration),
            (a.min_thrust, b.min_thrust),
            (a.max_thrust, b.max_thrust),
            (a.max_tilt, b.max_tilt),
        ] {
            assert!(
                (x - y).abs() <= f32::EPSILON * x.abs(),
                "{controller:?} f32: {x} vs {y}"
            );
        }
        preset32.flatness = scenario32.flatness;
        assert_eq!(scenario32, preset32, "{controller:?} f32");
    }
    // The input bounds a firmware image keeps are the scenario's.
    assert_eq!(
        preset.input_bounds,
        kestrel::InputBounds::<f64>::default(),
        "[input_bounds]"
    );
}
