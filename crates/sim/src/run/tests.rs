//! Tests of the run: the closed loop with simple laws, streaming, the cascade's settings and
//! the cascade in the loop.

use super::*;
use crate::engine::ControlInput;

/// A plain cascaded PD law, only to exercise the loop in tests (the simulator's real
/// control law is the flight controller).
pub(crate) fn pd_law(scenario: &Scenario) -> impl FnMut(&ControlInput<'_>) -> ControlOutput {
    let v = scenario.vehicle;
    move |input: &ControlInput<'_>| {
        let s = input.measured;
        let r = input.preview[0];
        let mut a = [0.0; 3];
        for i in 0..3 {
            a[i] = 4.0 * (r.position[i] - s.position[i]) + 4.0 * (r.velocity[i] - s.velocity[i]);
        }
        let thrust = v.mass * (v.gravity + a[2]) - v.mass * v.gravity;
        let pitch_ref = (a[0] / v.gravity).clamp(-0.3, 0.3);
        let roll_ref = (-a[1] / v.gravity).clamp(-0.3, 0.3);
        let att_ref = [roll_ref, pitch_ref, 0.0];
        let mut torque = [0.0; 3];
        for i in 0..3 {
            torque[i] =
                v.inertia[i] * (1000.0 * (att_ref[i] - s.attitude[i]) - 60.0 * s.body_rate[i]);
        }
        ControlOutput {
            gf: [thrust, torque[0], torque[1], torque[2]],
            acceleration_cmd: a,
            attitude_ref: att_ref,
            qp_status: "test",
            solver: "pd",
            ..ControlOutput::default()
        }
    }
}

fn quick_scenario() -> Scenario {
    let mut s = Scenario::default();
    s.duration = 40.0;
    s.reference.start_time = 5.0;
    s.reference.duration = 30.0;
    s.disturbances = vec![];
    s
}

/// A yaw reference beyond the yaw plausibility bound (50° > 0.5 rad) is rejected by the
/// cascade on every tick: the fault reaches every logged sample and the summary.
#[test]
fn input_plausibility_faults_reach_the_log_and_the_summary() {
    let mut s = quick_scenario();
    s.duration = 0.5;
    s.reference.yaw_deg = 50.0;
    s.input_bounds.yaw = 0.5;
    let r = run(&s, ControllerKind::Asmc).unwrap();
    assert_eq!(r.summary.fault_ticks, r.summary.inner_ticks);
    assert!(r.samples.iter().all(|x| x.control.fault == "input"));
    // Within the bound the same scenario has no fault.
    s.input_bounds.yaw = 1.0e4;
    let r = run(&s, ControllerKind::Asmc).unwrap();
    assert_eq!(r.summary.fault_ticks, 0);
    assert!(r.samples.iter().all(|x| x.control.fault == "none"));
}

#[test]
fn streaming_keeps_a_bounded_even_subset_and_the_same_results() {
    let mut s = quick_scenario();
    s.duration = 2.0;
    s.reference.start_time = 0.5;
    s.reference.duration = 1.0;
    let full = run(&s, ControllerKind::Asmc).unwrap();
    let mut rows = Vec::new();
    let streamed = run_streaming(
        &s,
        ControllerKind::Asmc,
        &mut |x: &Sample| {
            rows.push(x.time);
            Ok(())
        },
        64,
    )
    .unwrap();
    assert_eq!(rows.len(), 201);
    assert_eq!(full.samples.len(), 201);
    assert_eq!(streamed.metrics, full.metrics);
    assert_eq!(streamed.summary, full.summary);
    // 201 samples into 64 slots: every 4th, from the first.
    assert_eq!(streamed.samples.len(), 51);
    for (i, x) in streamed.samples.iter().enumerate() {
        assert_eq!(*x, full.samples[4 * i]);
    }
    // A failing sink stops the run with an error.
    let err = run_streaming(
        &s,
        ControllerKind::Asmc,
        &mut |_: &Sample| Err(std::io::Error::other("disk full")),
        0,
    )
    .unwrap_err();
    assert!(
        matches!(err, SimError::Output(ref m) if m.contains("disk full")),
        "{err}"
    );
}

/// 1.5 × Table II on the paper scenario: control is lost (1.33 m) between logged
/// samples 5 s apart; the verdict and the maxima see every plant step.
#[test]
fn a_coarse_log_period_does_not_hide_a_loss_of_control() {
    let mut s = Scenario::paper().unwrap();
    for d in &mut s.disturbances {
        d.amplitude *= 1.5;
    }
    s.rates.log_period = 5.0;
    let r = run(&s, ControllerKind::Smc).unwrap();
    assert_eq!(r.samples.len(), 16);
    assert!(r.metrics.position_max < 0.01, "{:?}", r.metrics);
    assert!(r.summary.completed);
    assert!(!r.summary.in_control, "{:?}", r.summary);
    assert!(r.summary.max_position_error > 1.3, "{:?}", r.summary);
    assert!(r.metrics.position_max_all_steps > 1.3, "{:?}", r.metrics);
    let at = r.summary.lost_control_at.unwrap();
    assert!((25.0..45.0).contains(&at), "{at}");
    assert!(
        r.summary.verdict.starts_with("lost control at"),
        "{}",
        r.summary.verdict
    );
}

#[test]
fn hover_without_disturbance_stays_put() {
    let mut s = quick_scenario();
    s.duration = 2.0;
    s.reference.start_time = 10.0;
    let r = simulate(&s, ControllerKind::Asmc, |_| ControlOutput::default()).unwrap();
    assert!(r.summary.completed);
    assert_eq!(r.samples.len(), 201);
    assert_eq!(r.summary.inner_ticks, 2001);
    let last = r.samples.last().unwrap();
    assert_eq!(last.time, 2.0);
    assert_eq!(last.position, [0.0; 3]);
    assert_eq!(r.metrics.position_max, 0.0);
}

#[test]
fn disturbance_reaches_plant_input() {
    // Open loop (GF_ctrl = 0) under a thrust pulse: dGF is logged and applied as is,
    // and the vehicle climbs by the doubly integrated pulse.
    let mut s = quick_scenario();
    s.duration = 3.0;
    s.reference.start_time = 10.0;
    s.disturbances = vec![crate::scenario::DisturbancePulse {
        channel: crate::scenario::Channel::Thrust,
        onset: 1.0,
        duration: 1.0,
        amplitude: 1.504,
    }];
    let r = simulate(&s, ControllerKind::Smc, |_| ControlOutput::default()).unwrap();
    let mid = r
        .samples
        .iter()
        .find(|x| (x.time - 1.5).abs() < 1e-9)
        .unwrap();
    assert!((mid.disturbance[0] - 1.504).abs() < 1e-12);
    assert_eq!(mid.applied, mid.disturbance);
    // ∫∫ sin(π τ) dτ over the pulse and then 1 s of coasting: z(3) = 2/π · 1 + 1/π.
    let z_end = r.samples.last().unwrap().position[2];
    let expected = 2.0 / std::f64::consts::PI + 1.0 / std::f64::consts::PI;
    assert!((z_end - expected).abs() < 1e-3, "{z_end} vs {expected}");
}

#[test]
fn mass_mismatch_keeps_the_physical_thrust() {
    // The controller thinks m = 1.504 kg and commands hover (U_z = 0, U_T = m g); the
    // plant is 20 % heavier, so it sinks at g (1/1.2 − 1).
    let mut s = quick_scenario();
    s.duration = 1.0;
    s.plant.mass_scale = 1.2;
    let r = simulate(&s, ControllerKind::Asmc, |_| ControlOutput::default()).unwrap();
    let z = r.samples.last().unwrap().position[2];
    let expected = 0.5 * 9.81 * (1.0 / 1.2 - 1.0);
    assert!((z - expected).abs() < 1e-6, "{z} vs {expected}");
    assert_eq!(r.samples[10].applied, [0.0; 4]);
}

#[test]
fn actuator_limits_saturate_and_are_reported() {
    // Rotor limit just above the hover share (m g / 4 = 3.69 N): the cascade's climb and
    // the Table II thrust pulse push rotors into the limit.
    let mut s = quick_scenario();
    s.duration = 8.0;
    s.reference.start_time = 1.0;
    s.reference.duration = 5.0;
    s.disturbances = crate::scenario::DisturbancePulse::table2();
    s.disturbances.truncate(1);
    s.disturbances[0].onset = 2.0;
    s.actuator.enabled = true;
    s.actuator.rotor_thrust_max = 3.9;
    let r = run(&s, ControllerKind::Asmc).unwrap();
    assert!(r.summary.completed);
    assert!(r.summary.saturated_steps > 0);
    let saturated = r.samples.iter().find(|x| x.rotor_saturation != 0).unwrap();
    let total_max = 4.0 * 3.9 - s.vehicle.mass * s.vehicle.gravity;
    assert!(saturated.applied[0] - saturated.disturbance[0] <= total_max + 1e-9);
}

#[test]
fn zero_order_hold_between_inner_ticks() {
    let mut s = quick_scenario();
    s.duration = 0.1;
    s.rates.inner_rate = 100.0;
    s.rates.outer_period = 0.02;
    s.rates.log_period = 0.001;
    let mut calls = 0u32;
    let r = simulate(&s, ControllerKind::Asmc, |_| {
        calls += 1;
        ControlOutput {
            gf: [f64::from(calls), 0.0, 0.0, 0.0],
            ..ControlOutput::default()
        }
    })
    .unwrap();
    assert_eq!(calls, 11);
    for x in &r.samples {
        let tick = (x.time * 100.0 + 1e-9).floor() + 1.0;
        assert_eq!(x.control.gf[0], tick, "t = {}", x.time);
    }
}

#[test]
fn switching_activity_is_counted_per_inner_tick() {
    // Roll torque alternating ±0.01 N m and s_φ alternating sign every inner tick, s_θ
    // constant: |Δτ_φ| = 0.02 N m and one sign change per tick, 1000 ticks per second.
    let mut s = quick_scenario();
    s.duration = 1.0;
    let mut tick = 0u32;
    let r = simulate(&s, ControllerKind::Asmc, |_| {
        tick += 1;
        let sign = if tick.is_multiple_of(2) { 1.0 } else { -1.0 };
        ControlOutput {
            gf: [0.0, 0.01 * sign, 0.0, 0.0],
            sliding_surface: [sign, 0.5, 0.0],
            ..ControlOutput::default()
        }
    })
    .unwrap();
    assert_eq!(r.summary.inner_ticks, 1001);
    assert!((r.summary.torque_variation_rate - 20.0).abs() < 1e-9);
    assert!((r.summary.surface_sign_changes_rate - 1000.0).abs() < 1e-9);
}

#[test]
fn preview_refreshes_on_outer_ticks_only() {
    let s = quick_scenario();
    let mut seen = Vec::new();
    let mut s2 = s.clone();
    s2.duration = 6.0;
    simulate(&s2, ControllerKind::Asmc, |input| {
        seen.push(input.preview[0].position[0]);
        ControlOutput::default()
    })
    .unwrap();
    // Within an outer period (20 inner ticks) the preview is the same.
    let traj = s.reference.trajectory().unwrap();
    for (i, x) in seen.iter().enumerate() {
        let outer_start = (i / 20) as f64 * 0.02;
        let expected = traj.sample(outer_start + 0.02).position[0];
        assert!((x - expected).abs() < 1e-12, "tick {i}");
    }
}

#[test]
fn tracks_with_a_simple_law_and_is_deterministic() {
    let mut s = quick_scenario();
    s.duration = 15.0;
    s.reference.start_time = 2.0;
    s.reference.duration = 10.0;
    s.disturbances = crate::scenario::DisturbancePulse::table2();
    for (pulse, onset) in s.disturbances.iter_mut().zip([3.0, 6.0, 9.0]) {
        pulse.onset = onset;
    }
    s.sensor_noise.enabled = true;
    let a = simulate(&s, ControllerKind::Asmc, pd_law(&s)).unwrap();
    let b = simulate(&s, ControllerKind::Asmc, pd_law(&s)).unwrap();
    assert_eq!(a, b);
    assert!(
        a.summary.completed && a.summary.in_control,
        "{:?}",
        a.summary
    );
    assert!(a.metrics.position_rmse < 0.2, "{:?}", a.metrics);
    assert_eq!(a.metrics.samples, 1501);
    let mut s3 = s.clone();
    s3.seed = 2;
    let c = simulate(&s3, ControllerKind::Asmc, pd_law(&s3)).unwrap();
    assert_ne!(a.metrics, c.metrics);
}

#[test]
fn divergence_ends_the_run_without_error() {
    let mut s = quick_scenario();
    s.duration = 10.0;
    // A huge roll torque spins the vehicle into the Euler singularity or overflow.
    let r = simulate(&s, ControllerKind::Asmc, |_| ControlOutput {
        gf: [0.0, 0.0, 50.0, 0.0],
        ..ControlOutput::default()
    })
    .unwrap();
    assert!(!r.summary.completed);
    assert!(!r.summary.in_control);
    assert!(r.summary.failure.is_some());
    assert!(r.summary.end_time < 10.0);
}

#[test]
fn paper_scenario_is_the_cascade_paper_configuration() {
    let s = Scenario::paper().unwrap();
    for kind in ControllerKind::BOTH {
        let k = match kind {
            ControllerKind::Asmc => kestrel::ControllerKind::Asmc,
            ControllerKind::Smc => kestrel::ControllerKind::Smc,
        };
        assert_eq!(
            cascade_settings::<f64>(&s, kind).unwrap(),
            CascadeSettings::<f64>::paper(k),
            "{kind}"
        );
        // In f32 the file's f64 values are rounded once; `paper()` computes the
        // thrust range and the vertical floor (0.1 m g, 2 m g, 0.2 g) in f32, which
        // may differ in the last bit.
        let mut f32_settings = cascade_settings::<f32>(&s, kind).unwrap();
        let f32_paper = CascadeSettings::<f32>::paper(k);
        let (a, b) = (&mut f32_settings.flatness, &f32_paper.flatness);
        for (x, y) in [
            (&mut a.min_thrust, b.min_thrust),
            (&mut a.max_thrust, b.max_thrust),
            (
                &mut a.min_vertical_acceleration,
                b.min_vertical_acceleration,
            ),
        ] {
            assert!((*x - y).abs() <= f32::EPSILON * y, "{kind}: {x} vs {y}");
            *x = y;
        }
        assert_eq!(f32_settings, f32_paper, "{kind}");
    }
}

#[test]
fn smc_takes_its_switching_gain_and_no_adaptation() {
    let mut s = Scenario::default();
    s.smc.switching_gain = [7.0, 8.0, 9.0];
    let smc = cascade_settings::<f64>(&s, ControllerKind::Smc).unwrap();
    assert!(!smc.attitude.adaptation.enabled);
    assert_eq!(smc.attitude.k2, Vector3::new(7.0, 8.0, 9.0));
    let asmc = cascade_settings::<f64>(&s, ControllerKind::Asmc).unwrap();
    assert!(asmc.attitude.adaptation.enabled);
    assert_eq!(asmc.attitude.k2, s.asmc.k2);
    assert_eq!(asmc.inner_ticks_per_outer, 20);
}

#[test]
fn cascade_holds_hover_and_is_deterministic() {
    let mut s = quick_scenario();
    s.duration = 1.0;
    s.reference.start_time = 10.0;
    for kind in ControllerKind::BOTH {
        let a = run(&s, kind).unwrap();
        assert!(a.summary.completed && a.summary.in_control);
        assert!(a.metrics.position_max < 1e-9, "{:?}", a.metrics);
        assert_eq!(a.summary.fault_ticks, 0);
        assert_eq!(a.samples[0].control.qp_status, "optimal");
        assert_eq!(a, run(&s, kind).unwrap());
    }
}

#[test]
fn smc_uses_the_fixed_gain_and_asmc_adapts() {
    let mut s = quick_scenario();
    s.duration = 12.0;
    s.disturbances = crate::scenario::DisturbancePulse::table2()
        .into_iter()
        .map(|mut p| {
            p.onset -= 20.0;
            p
        })
        .collect();
    s.disturbances.retain(|p| p.onset >= 0.0);
    let smc = run(&s, ControllerKind::Smc).unwrap();
    let asmc = run(&s, ControllerKind::Asmc).unwrap();
    let k_smc: Vec<f64> = smc
        .samples
        .iter()
        .map(|x| x.control.switching_gain[0])
        .collect();
    assert!(k_smc.iter().all(|&k| k == s.smc.switching_gain[0]));
    let last = asmc.samples.last().unwrap().control.switching_gain[0];
    assert!(last > s.asmc.k2[0], "K_eff grew: {last}");
    assert!(smc.summary.in_control && asmc.summary.in_control);
}

#[test]
fn f32_cascade_runs() {
    let mut s = quick_scenario();
    s.duration = 2.0;
    s.scalar = Scalar::F32;
    let r = run(&s, ControllerKind::Asmc).unwrap();
    assert_eq!(r.scalar, Scalar::F32);
    assert!(r.summary.completed && r.summary.in_control);
}
