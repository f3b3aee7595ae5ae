//! Unit tests of the scenario module: parsing, defaults, validation and conversion to the
//! cascade settings.

use super::validate::whole_ratio;
use super::*;
use kestrel::kestrel_asmc::Safeguard;
use kestrel::kestrel_mpc::EstimatorSettings;
use kestrel::{Delays, RotorAllocation, TorqueObserver};

fn expect_invalid(text: &str, field: &str) {
    match Scenario::from_toml_str(text) {
        Err(ScenarioError::Invalid { field: f, reason }) => {
            assert_eq!(f, field, "reason: {reason}");
            let msg = ScenarioError::Invalid { field: f, reason }.to_string();
            assert!(msg.contains(field), "{msg}");
        }
        other => panic!("expected Invalid({field}), got {other:?}"),
    }
}

#[test]
fn paper_file_equals_defaults() {
    let paper = Scenario::paper().unwrap();
    assert_eq!(paper, Scenario::default());
    assert_eq!(paper.plant_steps(), 75_000);
    assert_eq!(paper.rates.plant_steps_per_inner(), 1);
    assert_eq!(paper.rates.inner_ticks_per_outer(), 20);
    assert_eq!(paper.rates.plant_steps_per_log(), 10);
    assert_eq!(paper.metric_window(), (0.0, 75.0));
}

#[test]
fn shipped_scenarios_are_valid() {
    let tuned = Scenario::from_toml_str(include_str!("../../../../scenarios/tuned.toml")).unwrap();
    assert_eq!(tuned.name, "tuned");
    assert_eq!(tuned.disturbances, Scenario::default().disturbances);
    assert_eq!(tuned.reference, Scenario::default().reference);
}

#[test]
fn paper_regime_keeps_every_value_the_paper_states() {
    let text = include_str!("../../../../scenarios/paper-regime.toml");
    let regime = Scenario::from_toml_str(text).unwrap();
    let paper = Scenario::default();
    assert_eq!(regime.name, "paper-regime");
    assert_eq!(regime.vehicle, paper.vehicle);
    assert_eq!(regime.plant, paper.plant);
    assert_eq!(regime.rates, paper.rates);
    assert_eq!(regime.reference, paper.reference);
    assert_eq!(regime.disturbances, paper.disturbances);
    let (ours, theirs) = (&regime.asmc.adaptation, &paper.asmc.adaptation);
    assert_eq!(ours.safeguard, theirs.safeguard);
    assert_eq!(ours.upper_bound, None);
    assert_eq!(regime.asmc.torque_limit, None);
    assert!(!regime.actuator.enabled && !regime.sensor_noise.enabled);
    // K_2 is not refitted: the same for both controllers as in the paper preset.
    assert_eq!(regime.asmc.k2, paper.asmc.k2);
    assert_eq!(regime.smc, paper.smc);
    // The paper's rho, scaled by one common factor (its units are not stated).
    let scale = ours.rho0[0] / theirs.rho0[0];
    for (ours, theirs) in [
        (ours.rho0, theirs.rho0),
        (ours.rho1, theirs.rho1),
        (ours.rho2, theirs.rho2),
    ] {
        for i in 0..3 {
            assert!((ours[i] - scale * theirs[i]).abs() < 1e-9 * ours[i]);
        }
    }
    // Lambda and K_1 scaled together by one factor.
    let stiffness = regime.asmc.lambda[0] / paper.asmc.lambda[0];
    for i in 0..3 {
        assert!((regime.asmc.lambda[i] - stiffness * paper.asmc.lambda[i]).abs() < 1e-12);
        assert!((regime.asmc.k1[i] - stiffness * paper.asmc.k1[i]).abs() < 1e-12);
    }
}

#[test]
fn empty_file_is_the_paper_scenario() {
    assert_eq!(Scenario::from_toml_str("").unwrap(), Scenario::default());
}

#[test]
fn round_trips_through_toml() {
    let s = Scenario::default();
    let text = s.to_toml_string().unwrap();
    assert_eq!(Scenario::from_toml_str(&text).unwrap(), s);
}

#[test]
fn explicit_empty_disturbances_mean_none() {
    let s = Scenario::from_toml_str("disturbances = []").unwrap();
    assert!(s.disturbances.is_empty());
}

#[test]
fn unknown_field_is_named() {
    let err = Scenario::from_toml_str("[rates]\ninner_hz = 500.0\n").unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, ScenarioError::Parse(_)));
    assert!(msg.contains("inner_hz"), "{msg}");
}

#[test]
fn wrong_type_is_named() {
    let err = Scenario::from_toml_str("[vehicle]\nmass = \"heavy\"\n").unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("mass"), "{msg}");
}

#[test]
fn bad_channel_is_named() {
    let text = "[[disturbances]]\nchannel = \"lift\"\nonset = 1.0\nduration = 1.0\n\
                amplitude = 1.0\n";
    let msg = Scenario::from_toml_str(text).unwrap_err().to_string();
    assert!(msg.contains("lift"), "{msg}");
}

#[test]
fn negative_duration_rejected() {
    expect_invalid("duration = -1.0", "duration");
}

#[test]
fn duration_not_multiple_of_step_rejected() {
    expect_invalid("duration = 75.0005", "duration");
}

#[test]
fn inner_rate_not_multiple_of_plant_step_rejected() {
    expect_invalid("[rates]\ninner_rate = 300.0\n", "rates.inner_rate");
}

#[test]
fn outer_period_not_multiple_of_inner_rejected() {
    expect_invalid(
        "[rates]\ninner_rate = 500.0\nouter_period = 0.005\n",
        "rates.outer_period",
    );
}

#[test]
fn log_period_not_multiple_rejected() {
    expect_invalid("[rates]\nlog_period = 0.0015\n", "rates.log_period");
}

#[test]
fn non_positive_inertia_rejected() {
    expect_invalid(
        "[vehicle]\ninertia = [0.01, 0.0, 0.02]\n",
        "vehicle.inertia",
    );
}

#[test]
fn bad_pulse_rejected_with_index() {
    let text = "[[disturbances]]\nchannel = \"roll\"\nonset = 1.0\nduration = 1.0\n\
                amplitude = 1.0\n[[disturbances]]\nchannel = \"yaw\"\nonset = 2.0\n\
                duration = 0.0\namplitude = 1.0\n";
    expect_invalid(text, "disturbances[1].duration");
}

#[test]
fn too_few_control_points_rejected() {
    expect_invalid(
        "[reference]\ncontrol_points = [[0.0, 0.0, 0.0]]\n",
        "reference.control_points",
    );
}

#[test]
fn metric_window_beyond_run_rejected() {
    expect_invalid("[metrics]\nstart = 10.0\nend = 80.0\n", "metrics.end");
    expect_invalid("[metrics]\nstart = 10.0\nend = 5.0\n", "metrics.end");
}

#[test]
fn tilt_limit_range_checked() {
    expect_invalid("[flatness]\nmax_tilt = 1.6\n", "flatness.max_tilt");
}

#[test]
fn acceleration_limits_ordered() {
    expect_invalid(
        "[mpc]\nacceleration_min = [-1.0, 2.0, -1.0]\nacceleration_max = [1.0, 1.0, 1.0]\n",
        "mpc.acceleration_max",
    );
}

#[test]
fn safeguard_variants_parse_and_validate() {
    let s = Scenario::from_toml_str(
        "[asmc.adaptation]\nsafeguard = { leakage = { sigma = [0.2, 0.2, 0.2] } }\n",
    )
    .unwrap();
    assert_eq!(
        s.asmc.adaptation.safeguard,
        Safeguard::Leakage {
            sigma: Vector3::repeat(0.2)
        }
    );
    let s = Scenario::from_toml_str("[asmc.adaptation]\nsafeguard = \"plain\"\n").unwrap();
    assert_eq!(s.asmc.adaptation.safeguard, Safeguard::Plain);
    expect_invalid(
        "[asmc.adaptation]\nsafeguard = { dead_zone = { width = [0.1, 0.5, 0.1] } }\n",
        "asmc.adaptation.safeguard.dead_zone.width",
    );
    let msg = Scenario::from_toml_str("[asmc.adaptation]\nsafeguard = \"magic\"\n")
        .unwrap_err()
        .to_string();
    assert!(msg.contains("magic"), "{msg}");
}

#[test]
fn controller_errors_name_the_field() {
    expect_invalid(
        "[asmc]\nboundary_layer = [0.25, 0.0, 0.3]\n",
        "asmc.boundary_layer",
    );
    expect_invalid(
        "[asmc.adaptation.initial]\na1 = [0.0, -1.0, 0.0]\n",
        "asmc.adaptation.initial",
    );
    expect_invalid(
        "[asmc]\nsingularity_margin = 2.0\n",
        "asmc.singularity_margin",
    );
    expect_invalid(
        "[asmc.adaptation]\nenabled = false\n",
        "asmc.adaptation.enabled",
    );
    expect_invalid(
        "[smc]\nswitching_gain = [1.0, -1.0, 1.0]\n",
        "smc.switching_gain",
    );
    expect_invalid(
        "[mpc]\nvelocity_weight = [1.0, -1.0, 1.0]\n",
        "mpc.velocity_weight",
    );
    expect_invalid("[mpc]\njerk_max = [40.0, 0.0, 40.0]\n", "mpc.jerk_max");
    expect_invalid("[vehicle]\ngravity = 0.0\n", "vehicle.gravity");
    expect_invalid("[flatness]\nmin_thrust = 40.0\n", "flatness.max_thrust");
    expect_invalid("[input_bounds]\nangle = 0.0\n", "input_bounds.angle");
    expect_invalid(
        "[qp.active_set]\nmax_iterations = 0\n",
        "qp.active_set.max_iterations",
    );
    expect_invalid("[qp.admm]\nalpha = 2.5\n", "qp.admm.alpha");
    expect_invalid("[qp.admm]\nalpha = \"big\"\n", "qp");
    expect_invalid("[qp]\nsolver = 1\n", "qp");
}

#[test]
fn fields_fixed_by_another_section_must_agree() {
    expect_invalid("[mpc]\nsample_time = 0.01\n", "mpc.sample_time");
    expect_invalid("[flatness]\nmass = 2.0\n", "flatness.mass");
    expect_invalid("[flatness]\ngravity = 9.8\n", "flatness.gravity");
    expect_invalid("[flatness]\nsample_time = 0.01\n", "flatness.sample_time");
    // The value of the section that fixes it, or the type's default, is accepted.
    let s = Scenario::from_toml_str(
        "[rates]\nouter_period = 0.01\n[mpc]\nsample_time = 0.01\n[vehicle]\nmass = 2.0\n",
    )
    .unwrap();
    let c = s.cascade_settings::<f64>(ControllerKind::Asmc).unwrap();
    assert_eq!(c.mpc.sample_time, 0.01);
    assert_eq!(c.flatness.sample_time, 0.01);
    assert_eq!(c.flatness.mass, 2.0);
    assert_eq!(c.inner_ticks_per_outer, 10);
}

#[test]
fn qp_overrides_keep_the_other_defaults_in_the_cascade_scalar() {
    let s = Scenario::from_toml_str("[qp.active_set]\nmax_iterations = 50\n").unwrap();
    let mut want64 = default_qp_settings::<f64>();
    want64.active_set.max_iterations = 50;
    assert_eq!(s.qp_settings::<f64>().unwrap(), want64);
    let mut want32 = default_qp_settings::<f32>();
    want32.active_set.max_iterations = 50;
    assert_eq!(s.qp_settings::<f32>().unwrap(), want32);
    // No `[qp]`: exactly the MPC's defaults.
    let paper = Scenario::default();
    assert_eq!(paper.qp_settings::<f64>().unwrap(), default_qp_settings());
    assert_eq!(paper.qp_settings::<f32>().unwrap(), default_qp_settings());
}

/// Every field of every controller settings type at a value other than its default,
/// with the input bounds and the SMC baseline's gain.
fn non_default_settings() -> (CascadeSettings<f64>, InputBounds<f64>, [f64; 3]) {
    use kestrel::kestrel_asmc::{Adaptation, AdaptiveEstimates};
    use kestrel::kestrel_qp::{ActiveSetSettings, AdmmSettings, Selection};
    let vehicle = Vehicle {
        mass: 1.7,
        inertia: Vector3::new(0.02, 0.021, 0.035),
        roll_arm: 0.26,
        pitch_arm: 0.21,
        yaw_torque_ratio: 0.015,
        gravity: 9.8,
    };
    let outer_period = 0.01;
    let settings = CascadeSettings {
        vehicle,
        mpc: MpcSettings {
            sample_time: outer_period,
            position_weight: [11.0, 12.0, 13.0],
            velocity_weight: [1.1, 1.2, 1.3],
            acceleration_weight: [0.011, 0.012, 0.013],
            acceleration_increment_weight: [0.021, 0.022, 0.023],
            acceleration_min: [-3.0, -3.5, -2.5],
            acceleration_max: [3.1, 3.6, 2.6],
            jerk_max: [30.0, 31.0, 32.0],
            iteration_budget: Some(7),
        },
        flatness: FlatnessSettings {
            mass: vehicle.mass,
            gravity: vehicle.gravity,
            max_tilt: 0.5,
            min_thrust: 2.0,
            max_thrust: 30.0,
            min_vertical_acceleration: 2.5,
            sample_time: outer_period,
            rate_filter_time_constant: 0.03,
        },
        attitude: AsmcSettings {
            lambda: Vector3::new(9.0, 9.5, 4.5),
            k1: Vector3::new(21.0, 22.0, 11.0),
            k2: Vector3::new(5.5, 5.6, 3.3),
            boundary_layer: Vector3::new(0.4, 0.45, 0.35),
            adaptation: Adaptation {
                enabled: true,
                rho0: Vector3::new(0.1, 0.2, 0.3),
                rho1: Vector3::new(0.4, 0.5, 0.6),
                rho2: Vector3::new(0.7, 0.8, 0.9),
                initial: AdaptiveEstimates {
                    a0: Vector3::new(1.0, 2.0, 3.0),
                    a1: Vector3::new(4.0, 5.0, 6.0),
                    a2: Vector3::new(0.5, 0.6, 0.7),
                },
                upper_bound: Some(AdaptiveEstimates::uniform(60.0, 210.0, 25.0)),
                safeguard: Safeguard::DeadZone {
                    width: Vector3::new(0.1, 0.2, 0.3),
                },
                freeze_when_limited: false,
            },
            torque_limit: Some(Vector3::new(1.0, 1.1, 0.5)),
            singularity_margin: 0.2,
        },
        inner_ticks_per_outer: 5,
        qp: FallbackSettings {
            active_set: ActiveSetSettings {
                max_iterations: 123,
                primal_tolerance: 1e-10,
                dual_tolerance: 2e-10,
                dependence_tolerance: 3e-9,
                selection: Selection::LargestDistance,
            },
            admm: AdmmSettings {
                rho: Some(0.5),
                sigma: 2e-6,
                alpha: 1.5,
                max_iterations: 1234,
                check_interval: 7,
                eps_abs: 2e-6,
                eps_rel: 3e-6,
                eps_primal_infeasible: 4e-6,
            },
        },
        estimator: EstimatorSettings {
            enabled: true,
            position_std: 0.004,
            velocity_std: 0.02,
            acceleration_std: 0.6,
            disturbance_rate_std: 1.5,
            disturbance_limit: 4.0,
            thrust_scaling: true,
        },
        rotors: RotorAllocation {
            enabled: true,
            thrust_min: 0.5,
            thrust_max: 8.5,
        },
        delays: Delays {
            latency: 0.005,
            motor_time_constant: 0.02,
        },
        torque_observer: TorqueObserver {
            bandwidth: 12.0,
            limit: 80.0,
        },
    };
    let bounds = InputBounds {
        position: 500.0,
        velocity: 50.0,
        angle: 100.0,
        yaw: 700.0,
        rate: 20.0,
    };
    (settings, bounds, [6.0, 6.5, 3.5])
}

/// A value through TOML text and back.
fn round_trip<T: Serialize + DeserializeOwned + PartialEq + fmt::Debug>(value: &T) {
    let text = toml::to_string(value).unwrap();
    let back: T = toml::from_str(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(&back, value, "{text}");
}

#[test]
fn settings_types_round_trip_through_toml() {
    use kestrel::kestrel_asmc::{Adaptation, AdaptiveEstimates};
    use kestrel::kestrel_qp::{ActiveSetSettings, AdmmSettings, Selection};
    let (full, bounds, _) = non_default_settings();
    for c in [
        full,
        CascadeSettings::paper(kestrel::ControllerKind::Asmc),
        CascadeSettings::paper(kestrel::ControllerKind::Smc),
    ] {
        round_trip(&c);
        round_trip(&c.vehicle);
        round_trip(&c.mpc);
        round_trip(&c.flatness);
        round_trip(&c.attitude);
        round_trip(&c.attitude.adaptation);
        round_trip(&c.attitude.adaptation.initial);
        round_trip(&c.qp);
        round_trip(&c.qp.active_set);
        round_trip(&c.qp.admm);
        round_trip(&c.estimator);
        round_trip(&c.rotors);
        round_trip(&c.delays);
        round_trip(&c.torque_observer);
    }
    round_trip(&CascadeSettings::<f32>::paper(
        kestrel::ControllerKind::Asmc,
    ));
    round_trip(&bounds);
    round_trip(&InputBounds::<f32>::default());
    round_trip(&ActuatorSettings::<f64>::default());
    round_trip(&ActuatorSettings {
        enabled: true,
        rotor_thrust_min: 0.5,
        rotor_thrust_max: 8.0,
        motor_time_constant: 0.02,
    });
    for safeguard in [
        Safeguard::Plain,
        Safeguard::Leakage {
            sigma: Vector3::new(0.1, 0.2, 0.3),
        },
        Safeguard::DeadZone {
            width: Vector3::new(0.01, 0.02, 0.03),
        },
    ] {
        round_trip(&Adaptation {
            safeguard,
            upper_bound: None,
            ..Adaptation::<f64>::flight()
        });
    }
    round_trip(&AdaptiveEstimates::<f32>::uniform(1.0, 2.0, 3.0));
    for selection in [
        Selection::LargestViolation,
        Selection::LargestDistance,
        Selection::LargestDualGain,
    ] {
        round_trip(&ActiveSetSettings::<f64> {
            selection,
            ..ActiveSetSettings::default()
        });
    }
    round_trip(&AdmmSettings::<f32>::default());
    // Absent fields take the type's default; unknown fields are rejected.
    let a: AsmcSettings<f64> = toml::from_str("k1 = [1.0, 2.0, 3.0]").unwrap();
    assert_eq!(
        a,
        AsmcSettings {
            k1: Vector3::new(1.0, 2.0, 3.0),
            ..AsmcSettings::default()
        }
    );
    assert!(toml::from_str::<MpcSettings<f64>>("horizon = 20").is_err());
}

#[test]
fn a_scenario_can_set_every_controller_setting() {
    let (full, bounds, smc_gain) = non_default_settings();
    // Each controller section serialized from the non-default settings (the fields
    // another section fixes agree with `vehicle` and `rates`).
    let mut file = toml::Table::new();
    let mut section = |name: &str, value: toml::Value| {
        file.insert(name.to_owned(), value);
    };
    let v = |x: &dyn erased::ToValue| x.to_value();
    section("vehicle", v(&full.vehicle));
    section("mpc", v(&full.mpc));
    section("flatness", v(&full.flatness));
    section("asmc", v(&full.attitude));
    section("qp", v(&full.qp));
    section("input_bounds", v(&bounds));
    section("estimator", v(&full.estimator));
    section("rotors", v(&full.rotors));
    section("delays", v(&full.delays));
    section("torque_observer", v(&full.torque_observer));
    section(
        "smc",
        v(&SmcConfig {
            switching_gain: smc_gain,
        }),
    );
    section(
        "rates",
        v(&RatesConfig {
            outer_period: 0.01,
            inner_rate: 500.0,
            ..RatesConfig::default()
        }),
    );
    let text = toml::to_string(&file).unwrap();
    let s = Scenario::from_toml_str(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    let asmc = s.cascade_settings::<f64>(ControllerKind::Asmc).unwrap();
    assert_eq!(asmc, full, "{text}");
    assert_eq!(s.input_bounds, bounds);
    let smc = s.cascade_settings::<f64>(ControllerKind::Smc).unwrap();
    assert_eq!(smc.attitude.k2, Vector3::from(smc_gain));
    assert!(!smc.attitude.adaptation.enabled);
    assert_eq!(
        smc.attitude.adaptation.initial,
        full.attitude.adaptation.initial
    );
    // No field of the settings is at its default, so none can have been dropped.
    let paper = CascadeSettings::<f64>::paper(kestrel::ControllerKind::Asmc);
    let v = |c: &CascadeSettings<f64>| toml::Value::try_from(c).unwrap();
    assert_no_equal_leaf("", &v(&full), &v(&paper));
    assert_no_equal_leaf(
        "input_bounds",
        &toml::Value::try_from(bounds).unwrap(),
        &toml::Value::try_from(InputBounds::<f64>::default()).unwrap(),
    );
}

/// Object-safe conversion to a TOML value, for the test above.
mod erased {
    pub(super) trait ToValue {
        fn to_value(&self) -> toml::Value;
    }
    impl<T: serde::Serialize> ToValue for T {
        fn to_value(&self) -> toml::Value {
            toml::Value::try_from(self).unwrap()
        }
    }
}

/// Fails when a leaf value of `a` equals the one of `b` at the same path (entries of
/// arrays compared as a whole).
fn assert_no_equal_leaf(path: &str, a: &toml::Value, b: &toml::Value) {
    match (a, b) {
        (toml::Value::Table(a), toml::Value::Table(b)) => {
            for (k, va) in a {
                if let Some(vb) = b.get(k) {
                    assert_no_equal_leaf(&format!("{path}.{k}"), va, vb);
                }
            }
        }
        // The MPC–ASMC inner loop adapts by definition (the baseline is `smc`).
        _ if path == ".attitude.adaptation.enabled" => {}
        _ => assert_ne!(a, b, "{path} is at its default"),
    }
}

#[test]
fn actuator_limits_ordered() {
    expect_invalid(
        "[actuator]\nrotor_thrust_min = 5.0\nrotor_thrust_max = 4.0\n",
        "actuator.rotor_thrust_max",
    );
}

#[test]
fn name_must_be_a_folder_name() {
    expect_invalid("name = \"../x\"", "name");
}

#[test]
fn whole_ratio_checks() {
    assert_eq!(whole_ratio(0.02, 0.001), Some(20));
    assert_eq!(whole_ratio(1.0 / 1000.0, 0.001), Some(1));
    assert_eq!(whole_ratio(0.0015, 0.001), None);
    assert_eq!(whole_ratio(0.0005, 0.001), None);
    assert_eq!(whole_ratio(-1.0, 0.001), None);
}

const WIND: &str = "[[wind]]\nforce = [4.0, 0.0, 0.0]\nonset = 10.0\n";

#[test]
fn wind_parses_and_round_trips_through_toml() {
    let text = "[[wind]]\nforce = [4.0, -1.0, 0.5]\nonset = 10.0\nramp = 2.0\nend = 30.0\n\
                [[wind]]\nforce = [0.0, 1.0, 0.0]\nonset = 5.0\n";
    let s = Scenario::from_toml_str(text).unwrap();
    assert_eq!(
        s.wind,
        [
            ConstantForce {
                force: [4.0, -1.0, 0.5],
                onset: 10.0,
                ramp: 2.0,
                end: Some(30.0),
            },
            ConstantForce {
                force: [0.0, 1.0, 0.0],
                onset: 5.0,
                ramp: 0.0,
                end: None,
            },
        ]
    );
    let back = Scenario::from_toml_str(&s.to_toml_string().unwrap()).unwrap();
    assert_eq!(back, s);
    // No wind: nothing written, so the scenario files of runs without it are unchanged.
    assert!(
        !Scenario::default()
            .to_toml_string()
            .unwrap()
            .contains("wind")
    );
}

#[test]
fn wind_rises_holds_and_falls_as_stated() {
    let w = ConstantForce {
        force: [4.0, 0.0, -2.0],
        onset: 10.0,
        ramp: 2.0,
        end: Some(20.0),
    };
    let share: Vec<f64> = [9.99, 10.0, 11.0, 12.0, 15.0, 20.0, 21.0, 22.0, 30.0]
        .iter()
        .map(|&t| w.share(t))
        .collect();
    assert_eq!(share, [0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 0.5, 0.0, 0.0]);
    assert_eq!(w.at(11.0), [2.0, 0.0, -1.0]);
    let step = ConstantForce {
        ramp: 0.0,
        end: None,
        ..w
    };
    assert_eq!((step.share(9.999), step.share(10.0)), (0.0, 1.0));
    assert_eq!(step.share(1e6), 1.0);
}

#[test]
fn bad_wind_is_named_with_its_index() {
    let second = |body: &str| format!("{WIND}[[wind]]\n{body}\n");
    expect_invalid(
        &second("force = [nan, 0.0, 0.0]\nonset = 1.0"),
        "wind[1].force[0]",
    );
    expect_invalid(
        &second("force = [0.0, inf, 0.0]\nonset = 1.0"),
        "wind[1].force[1]",
    );
    expect_invalid(
        &second("force = [80.0, 80.0, 0.0]\nonset = 1.0"),
        "wind[1].force",
    );
    expect_invalid(
        &second("force = [1.0, 0.0, 0.0]\nonset = -1.0"),
        "wind[1].onset",
    );
    expect_invalid(
        &second("force = [1.0, 0.0, 0.0]\nonset = 1.0\nramp = -0.5"),
        "wind[1].ramp",
    );
    expect_invalid(
        &second("force = [1.0, 0.0, 0.0]\nonset = 1.0\nramp = 2.0\nend = 2.5"),
        "wind[1].end",
    );
    let many: String = (0..=MAX_WIND).map(|_| WIND).collect();
    expect_invalid(&many, "wind");
    // A missing force or onset is a parse error naming the field.
    let msg = Scenario::from_toml_str("[[wind]]\nonset = 1.0\n")
        .unwrap_err()
        .to_string();
    assert!(msg.contains("force"), "{msg}");
    // The bound is on the magnitude: 99 N along one axis is accepted.
    Scenario::from_toml_str("[[wind]]\nforce = [0.0, 99.0, 0.0]\nonset = 0.0\n").unwrap();
}

#[test]
fn wind_scenario_is_the_flight_preset_in_hover_with_a_constant_force() {
    let flight =
        Scenario::from_toml_str(include_str!("../../../../scenarios/flight.toml")).unwrap();
    let wind = Scenario::from_toml_str(include_str!("../../../../scenarios/wind.toml")).unwrap();
    assert_eq!(wind.name, "wind");
    // The same vehicle, controller, plant and sensing as the flight preset.
    assert_eq!(wind.vehicle, flight.vehicle);
    assert_eq!(wind.mpc, flight.mpc);
    assert_eq!(wind.asmc, flight.asmc);
    assert_eq!(wind.smc, flight.smc);
    assert_eq!(wind.estimator, flight.estimator);
    assert_eq!(wind.delays, flight.delays);
    assert_eq!(wind.torque_observer, flight.torque_observer);
    assert_eq!(wind.rotors, flight.rotors);
    assert_eq!(wind.actuator, flight.actuator);
    assert_eq!(wind.sensor_noise, flight.sensor_noise);
    assert_eq!(wind.plant, flight.plant);
    assert_eq!(wind.rates, flight.rates);
    // Hover (the trajectory starts when the run ends), no pulses, 4 N along x from 10 s.
    assert!(wind.reference.start_time >= wind.duration);
    assert!(wind.disturbances.is_empty());
    assert_eq!(
        wind.wind,
        [ConstantForce {
            force: [4.0, 0.0, 0.0],
            onset: 10.0,
            ramp: 0.0,
            end: None,
        }]
    );
    // The variant without noise differs in the name, description and noise switch only.
    let quiet =
        Scenario::from_toml_str(include_str!("../../../../scenarios/wind-no-noise.toml")).unwrap();
    assert!(!quiet.sensor_noise.enabled);
    let same = Scenario {
        name: wind.name.clone(),
        description: wind.description.clone(),
        sensor_noise: wind.sensor_noise,
        ..quiet
    };
    assert_eq!(same, wind);
}
