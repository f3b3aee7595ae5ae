//! Exact values of the outer loop's small formulas, each against an independent
//! computation: the thrust effectiveness `k̂ = g / (g − d̂_z)`, the flatness defaults of a
//! vehicle, the thrust-range step of eq. (11) at its limit, and the estimator's
//! steady-state Kalman gain against the a-priori Riccati recursion; the condensed
//! matrices' entries outside their range, and which saturation steps count as applied.

use kestrel_core::Vehicle;
use kestrel_mpc::{
    Condensing, DisturbanceEstimator, EstimatorSettings, FlatnessSettings, MpcSettings, Saturation,
    saturated_thrust_acceleration, thrust_effectiveness,
};
use nalgebra::{Matrix2, Matrix2x3, Matrix3, Matrix3x2, Vector3};

#[test]
fn thrust_effectiveness_is_g_over_the_lift_clamped() {
    let g = 9.81;
    assert_eq!(thrust_effectiveness(g, 0.0), 1.0);
    assert_eq!(thrust_effectiveness(g, 1.0), g / (g - 1.0));
    assert_eq!(thrust_effectiveness(g, -2.0), g / (g + 2.0));
    // A vehicle twice as light as modelled or more: clamped at 1/2.
    assert_eq!(thrust_effectiveness(g, -g), 0.5);
    assert_eq!(thrust_effectiveness(g, -3.0 * g), 0.5);
    assert_eq!(thrust_effectiveness(g, f64::NEG_INFINITY), 0.5);
    // Lift at or below g/2 (including none at all): as heavy as allowed, 2.
    assert_eq!(thrust_effectiveness(g, g / 2.0), 2.0);
    assert_eq!(thrust_effectiveness(g, 5.0), 2.0);
    assert_eq!(thrust_effectiveness(g, 2.0 * g), 2.0);
    assert_eq!(thrust_effectiveness(g, f64::INFINITY), 2.0);
    assert_eq!(thrust_effectiveness(g, f64::NAN), 1.0);
    assert_eq!(thrust_effectiveness(9.81_f32, 1.0), 9.81_f32 / 8.81);
}

#[test]
fn flatness_defaults_scale_with_the_vehicle() {
    // Not the defaults' vehicle, so that every field must come from this one.
    let vehicle = Vehicle::<f64> {
        mass: 2.5,
        gravity: 9.0,
        ..Vehicle::qdrone2()
    };
    let (m, g) = (vehicle.mass, vehicle.gravity);
    let s = FlatnessSettings::from_vehicle(&vehicle);
    let defaults = FlatnessSettings::<f64>::default();
    assert!(defaults.mass != m && defaults.gravity != g);
    assert_eq!((s.mass, s.gravity), (m, g));
    assert_eq!(s.min_thrust, 0.1 * m * g);
    assert_eq!(s.max_thrust, 2.0 * m * g);
    assert_eq!(s.min_vertical_acceleration, 0.2 * g);
    assert_eq!(s.max_tilt, defaults.max_tilt);
    assert_eq!(s.sample_time, defaults.sample_time);
    s.validate().unwrap();
}

/// Step 3 of the saturation: a thrust exactly at the limit is flown as asked and not
/// reported saturated; beyond it, the vector is scaled back to the limit.
#[test]
fn thrust_exactly_at_its_limit_is_not_saturated() {
    // Values exact in binary: |a_T| = g + a_z = 8 + 8 = 16 = max_thrust / mass.
    let s = FlatnessSettings {
        mass: 1.0,
        gravity: 8.0,
        min_thrust: 1.0,
        max_thrust: 16.0,
        min_vertical_acceleration: 1.0,
        ..FlatnessSettings::<f64>::default()
    };
    let (at, saturation) = saturated_thrust_acceleration(&s, &Vector3::new(0.0, 0.0, 8.0));
    assert_eq!(at, Vector3::new(0.0, 0.0, 16.0));
    assert!(!saturation.max_thrust && !saturation.min_thrust);
    let (beyond, saturation) = saturated_thrust_acceleration(&s, &Vector3::new(0.0, 0.0, 8.5));
    assert_eq!(beyond, Vector3::new(0.0, 0.0, 16.0));
    assert!(saturation.max_thrust);
    // At the lower limit too: |a_T| = 1 = min_thrust / mass.
    let (low, saturation) = saturated_thrust_acceleration(&s, &Vector3::new(0.0, 0.0, -7.0));
    assert_eq!(low, Vector3::new(0.0, 0.0, 1.0));
    assert!(!saturation.min_thrust && !saturation.max_thrust);
    // That is also exactly the vertical floor (1 m/s²): not raised, not reported.
    assert!(!saturation.vertical_floor);
    let (floored, saturation) = saturated_thrust_acceleration(&s, &Vector3::new(0.0, 0.0, -7.5));
    assert_eq!(floored, Vector3::new(0.0, 0.0, 1.0));
    assert!(saturation.vertical_floor);
}

/// The steady-state gain by the a-priori form of the Riccati recursion,
/// `P⁻ ← A (P⁻ − P⁻Cᵀ(CP⁻Cᵀ + R)⁻¹CP⁻) Aᵀ + Q`, `K = P⁻Cᵀ(CP⁻Cᵀ + R)⁻¹`, iterated until it
/// stops changing: the same fixed point as the estimator's a-posteriori recursion, by a
/// different sequence of operations.
fn a_priori_gain(s: &EstimatorSettings<f64>, dt: f64) -> Matrix3x2<f64> {
    let a = Matrix3::new(1.0, dt, 0.5 * dt * dt, 0.0, 1.0, dt, 0.0, 0.0, 1.0);
    let sa2 = s.acceleration_std.powi(2);
    let mut q = Matrix3::zeros();
    let g = [0.5 * dt * dt, dt];
    for i in 0..2 {
        for j in 0..2 {
            q[(i, j)] = g[i] * g[j] * sa2;
        }
    }
    q[(2, 2)] = s.disturbance_rate_std.powi(2) * dt;
    let r = Matrix2::new(s.position_std.powi(2), 0.0, 0.0, s.velocity_std.powi(2));
    let c = Matrix2x3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
    let mut p = q + Matrix3::identity();
    let mut gain = Matrix3x2::zeros();
    for _ in 0..200_000 {
        let s_inv = (c * p * c.transpose() + r).try_inverse().unwrap();
        let k = p * c.transpose() * s_inv;
        let next = a * (p - k * c * p) * a.transpose() + q;
        let change = (next - p).amax() / p.amax();
        p = (next + next.transpose()) * 0.5;
        gain = k;
        if change < 1e-15 {
            break;
        }
    }
    gain
}

#[test]
fn the_estimator_gain_is_the_steady_state_kalman_gain() {
    let defaults = EstimatorSettings::<f64> {
        enabled: true,
        ..EstimatorSettings::default()
    };
    let flight = EstimatorSettings {
        disturbance_rate_std: 0.1,
        ..defaults
    };
    for (settings, dt) in [(defaults, 0.02), (flight, 0.02), (defaults, 0.01)] {
        let estimator = DisturbanceEstimator::new(&settings, dt).unwrap();
        let got = estimator.gain();
        let expected = a_priori_gain(&settings, dt);
        for (g, e) in got.iter().zip(expected.iter()) {
            assert!(
                (g - e).abs() <= 1e-9 * e.abs().max(1e-6),
                "gain {got} against the Riccati fixed point {expected}"
            );
        }
    }
}

/// Each flatness condition broken alone is rejected with its error.
#[test]
fn each_flatness_condition_broken_alone() {
    use kestrel_mpc::FlatnessError as E;
    let good = FlatnessSettings::<f64>::from_vehicle(&Vehicle::qdrone2());
    good.validate().unwrap();
    let m = |f: &dyn Fn(&mut FlatnessSettings<f64>)| {
        let mut s = good;
        f(&mut s);
        s
    };
    let cases: [(FlatnessSettings<f64>, E); 17] = [
        (m(&|s| s.mass = f64::NAN), E::InvalidMass),
        (m(&|s| s.mass = 0.0), E::InvalidMass),
        (m(&|s| s.gravity = f64::INFINITY), E::InvalidGravity),
        (m(&|s| s.gravity = -9.81), E::InvalidGravity),
        (m(&|s| s.max_tilt = 0.0), E::InvalidTiltLimit),
        (
            m(&|s| s.max_tilt = core::f64::consts::FRAC_PI_2),
            E::InvalidTiltLimit,
        ),
        (
            m(&|s| s.min_vertical_acceleration = 0.0),
            E::InvalidVerticalFloor,
        ),
        (m(&|s| s.min_thrust = f64::NAN), E::InvalidThrustLimits),
        (m(&|s| s.max_thrust = f64::INFINITY), E::InvalidThrustLimits),
        (m(&|s| s.min_thrust = -0.1), E::InvalidThrustLimits),
        (m(&|s| s.min_thrust = s.max_thrust), E::InvalidThrustLimits),
        (
            m(&|s| {
                s.min_thrust = 0.0;
                s.max_thrust = s.mass * s.min_vertical_acceleration;
            }),
            E::InvalidThrustLimits,
        ),
        (m(&|s| s.sample_time = 0.0), E::InvalidSampleTime),
        (m(&|s| s.sample_time = f64::NAN), E::InvalidSampleTime),
        (
            m(&|s| s.rate_filter_time_constant = -0.01),
            E::InvalidFilterTimeConstant,
        ),
        (
            m(&|s| s.rate_filter_time_constant = f64::INFINITY),
            E::InvalidFilterTimeConstant,
        ),
        (
            m(&|s| s.rate_filter_time_constant = f64::NAN),
            E::InvalidFilterTimeConstant,
        ),
    ];
    for (settings, error) in cases {
        assert_eq!(settings.validate(), Err(error), "{settings:?}");
    }
    // A zero filter time constant (no filter) and the tilt just below π/2 are accepted.
    assert_eq!(m(&|s| s.rate_filter_time_constant = 0.0).validate(), Ok(()));
    assert_eq!(m(&|s| s.max_tilt = 1.5).validate(), Ok(()));
}

/// Each MPC settings condition broken alone is rejected with its error.
#[test]
fn each_mpc_condition_broken_alone() {
    use kestrel_mpc::{MpcSettings, MpcSettingsError as E, Weight};
    let good = MpcSettings::<f64>::default();
    good.validate().unwrap();
    let m = |f: &dyn Fn(&mut MpcSettings<f64>)| {
        let mut s = good;
        f(&mut s);
        s
    };
    let cases = [
        (m(&|s| s.sample_time = 0.0), E::InvalidSampleTime),
        (m(&|s| s.sample_time = f64::INFINITY), E::InvalidSampleTime),
        (
            m(&|s| s.position_weight[1] = -1.0),
            E::InvalidWeight(Weight::Position),
        ),
        (
            m(&|s| s.velocity_weight[2] = f64::NAN),
            E::InvalidWeight(Weight::Velocity),
        ),
        (
            m(&|s| s.acceleration_weight[0] = f64::INFINITY),
            E::InvalidWeight(Weight::Acceleration),
        ),
        (
            m(&|s| s.acceleration_increment_weight[0] = -1e-9),
            E::InvalidWeight(Weight::AccelerationIncrement),
        ),
        (
            m(&|s| s.acceleration_min[1] = f64::NAN),
            E::InvalidAccelerationLimits,
        ),
        (
            m(&|s| s.acceleration_max[2] = f64::INFINITY),
            E::InvalidAccelerationLimits,
        ),
        (
            m(&|s| {
                s.acceleration_min[0] = 1.0;
                s.acceleration_max[0] = 0.5;
            }),
            E::InvalidAccelerationLimits,
        ),
        (m(&|s| s.jerk_max[1] = 0.0), E::InvalidRateLimit),
        (m(&|s| s.jerk_max[2] = f64::NAN), E::InvalidRateLimit),
        (
            m(&|s| s.iteration_budget = Some(0)),
            E::InvalidIterationBudget,
        ),
    ];
    for (settings, error) in cases {
        assert_eq!(settings.validate(), Err(error), "{settings:?}");
    }
    // Zero weights and a one-iteration budget are valid settings (positive definiteness
    // is checked at construction); so is a box of one point.
    assert_eq!(m(&|s| s.velocity_weight = [0.0; 3]).validate(), Ok(()));
    assert_eq!(m(&|s| s.iteration_budget = Some(1)).validate(), Ok(()));
    let point = m(&|s| {
        s.acceleration_min = [0.0; 3];
        s.acceleration_max = [0.0; 3];
    });
    assert_eq!(point.validate(), Ok(()));
    assert_eq!(
        good.increment_limit(),
        Vector3::from(good.jerk_max) * good.sample_time
    );
}

/// The estimator's edges: it starts from its first finite measurement, predicts through
/// a non-finite one, treats a non-finite applied acceleration as none, holds `d̂` within
/// its limit, and rejects each bad setting by name.
#[test]
fn estimator_edges() {
    use kestrel_mpc::{EstimatorError, EstimatorField};
    let settings = EstimatorSettings::<f64> {
        enabled: true,
        disturbance_limit: 0.5,
        ..EstimatorSettings::default()
    };
    let dt = 0.02;
    let mut e = DisturbanceEstimator::new(&settings, dt).unwrap();
    let nan = Vector3::repeat(f64::NAN);
    let zero = Vector3::zeros();
    // Not started by a non-finite measurement.
    assert!(!e.update(&nan, &zero, &zero));
    assert_eq!(e.filtered().position, zero);
    let start = Vector3::new(1.0, 2.0, 3.0);
    assert!(e.update(&start, &Vector3::new(0.5, 0.0, 0.0), &zero));
    assert_eq!(e.filtered().position, start);
    assert_eq!(e.disturbance(), zero);
    // A measurement lost: prediction only (x advances by v dt).
    assert!(!e.update(&nan, &nan, &zero));
    assert!((e.filtered().position.x - (1.0 + 0.5 * dt)).abs() < 1e-15);
    // A non-finite applied acceleration predicts as zero: the same as zero applied.
    let mut a = e;
    let mut b = e;
    a.update(&start, &zero, &nan);
    b.update(&start, &zero, &zero);
    assert_eq!(a.filtered(), b.filtered());
    assert_eq!(a.disturbance(), b.disturbance());
    // A large steady force: d̂ saturates at the limit and stays finite.
    let mut p = start;
    let mut v = zero;
    for _ in 0..2000 {
        v.z -= 5.0 * dt;
        p += v * dt;
        e.update(&p, &v, &zero);
    }
    assert_eq!(e.disturbance().z, -0.5);
    // The latency prediction uses applied + d̂.
    let ahead = e.predicted(&Vector3::new(1.0, 0.0, 0.0), 0.01);
    let now = e.filtered();
    let expect_vx = now.velocity.x + (1.0 + e.disturbance().x) * 0.01;
    assert!((ahead.velocity.x - expect_vx).abs() < 1e-12);
    e.reset();
    assert_eq!((e.disturbance(), e.filtered().position), (zero, zero));

    for (field, broken) in [
        (
            EstimatorField::PositionStd,
            EstimatorSettings {
                position_std: 0.0,
                ..settings
            },
        ),
        (
            EstimatorField::VelocityStd,
            EstimatorSettings {
                velocity_std: f64::NAN,
                ..settings
            },
        ),
        (
            EstimatorField::AccelerationStd,
            EstimatorSettings {
                acceleration_std: -1.0,
                ..settings
            },
        ),
        (
            EstimatorField::DisturbanceRateStd,
            EstimatorSettings {
                disturbance_rate_std: f64::INFINITY,
                ..settings
            },
        ),
        (
            EstimatorField::DisturbanceLimit,
            EstimatorSettings {
                disturbance_limit: 0.0,
                ..settings
            },
        ),
    ] {
        assert_eq!(
            DisturbanceEstimator::new(&broken, dt).err(),
            Some(EstimatorError::InvalidSetting(field))
        );
    }
    assert_eq!(
        DisturbanceEstimator::new(&settings, 0.0).err(),
        Some(EstimatorError::InvalidSampleTime)
    );
    assert_eq!(
        DisturbanceEstimator::new(&settings, f64::NAN).err(),
        Some(EstimatorError::InvalidSampleTime)
    );
}

/// The hover reference is thrust `m g` at the given yaw, level, at rest.
#[test]
fn the_hover_reference_is_m_g_level() {
    use kestrel_mpc::Flatness;
    let vehicle = Vehicle::<f64>::qdrone2();
    let flatness = Flatness::new(FlatnessSettings::from_vehicle(&vehicle)).unwrap();
    let hover = flatness.hover(0.3);
    assert_eq!(hover.total_thrust, vehicle.mass * vehicle.gravity);
    assert_eq!(hover.hover_relative_thrust, 0.0);
    assert_eq!((hover.roll, hover.pitch, hover.yaw), (0.0, 0.0, 0.3));
    assert_eq!(
        (hover.roll_rate, hover.pitch_rate, hover.yaw_rate),
        (0.0, 0.0, 0.0)
    );
    assert_eq!(hover.achieved_acceleration, Vector3::zeros());
}

/// One estimator update is the Kalman correction with its own gain:
/// `[p v d] ← predicted + K [p_m − p⁻, v_m − v⁻]` per axis, the prediction that of the
/// double integrator driven by `applied + d̂`.
#[test]
fn an_estimator_update_is_the_kalman_correction() {
    let settings = EstimatorSettings::<f64> {
        enabled: true,
        ..EstimatorSettings::default()
    };
    let dt = 0.02;
    let mut e = DisturbanceEstimator::new(&settings, dt).unwrap();
    let (p0, v0) = (Vector3::new(1.0, -2.0, 0.5), Vector3::new(0.3, 0.1, -0.2));
    assert!(e.update(&p0, &v0, &Vector3::zeros()));
    let k = *e.gain();
    let applied = Vector3::new(0.4, -0.6, 1.0);
    let (pm, vm) = (
        Vector3::new(1.01, -1.99, 0.49),
        Vector3::new(0.35, 0.05, -0.1),
    );
    assert!(e.update(&pm, &vm, &applied));
    for axis in 0..3 {
        let a = applied[axis];
        let p_pred = p0[axis] + v0[axis] * dt + 0.5 * a * dt * dt;
        let v_pred = v0[axis] + a * dt;
        let (ep, ev) = (pm[axis] - p_pred, vm[axis] - v_pred);
        let p = p_pred + k[(0, 0)] * ep + k[(0, 1)] * ev;
        let v = v_pred + k[(1, 0)] * ep + k[(1, 1)] * ev;
        let d = k[(2, 0)] * ep + k[(2, 1)] * ev;
        assert!(
            (e.filtered().position[axis] - p).abs() < 1e-14,
            "axis {axis}"
        );
        assert!(
            (e.filtered().velocity[axis] - v).abs() < 1e-14,
            "axis {axis}"
        );
        assert!((e.disturbance()[axis] - d).abs() < 1e-14, "axis {axis}");
    }
}

#[test]
fn condensed_entries_outside_the_matrices_are_zero() {
    const NV: usize = 60;
    let condensing = Condensing::<f64, 20>::new(&MpcSettings::default()).unwrap();
    let (h, a) = (condensing.hessian::<NV>(), condensing.rate_matrix::<NV>());
    // Inside: the matrices themselves (a diagonal entry of each, and a −1 of A).
    assert_eq!(condensing.hessian_entry::<NV>(0, 0), h[(0, 0)]);
    assert!(h[(0, 0)] > 0.0);
    assert_eq!(condensing.rate_matrix_entry::<NV>(21, 20), -1.0);
    assert_eq!(a[(21, 20)], -1.0);
    // Outside, past either index: zero, not a panic.
    for (i, j) in [
        (NV, 0),
        (0, NV),
        (NV, NV),
        (NV + 7, 3),
        (usize::MAX, usize::MAX),
    ] {
        assert_eq!(condensing.hessian_entry::<NV>(i, j), 0.0, "H ({i}, {j})");
        assert_eq!(
            condensing.rate_matrix_entry::<NV>(i, j),
            0.0,
            "A ({i}, {j})"
        );
    }
}

#[test]
fn any_saturation_step_counts_as_applied() {
    assert!(!Saturation::default().any());
    let steps = [
        Saturation {
            vertical_floor: true,
            ..Saturation::default()
        },
        Saturation {
            tilt: true,
            ..Saturation::default()
        },
        Saturation {
            max_thrust: true,
            ..Saturation::default()
        },
        Saturation {
            min_thrust: true,
            ..Saturation::default()
        },
    ];
    for step in steps {
        assert!(step.any(), "{step:?}");
    }
}
