//! Settings, construction and memory: every invalid setting rejected, the footprint held
//! to its budget, `reinit` against `new`, the unconfigured MPC.

use super::*;

#[test]
fn rejects_each_invalid_setting() {
    with_large_stack(|| {
        let ok = MpcSettings::<f64>::default();
        let cases = [
            (
                MpcSettings {
                    sample_time: 0.0,
                    ..ok
                },
                MpcSettingsError::InvalidSampleTime,
            ),
            (
                MpcSettings {
                    sample_time: f64::NAN,
                    ..ok
                },
                MpcSettingsError::InvalidSampleTime,
            ),
            (
                MpcSettings {
                    position_weight: [-1.0, 1.0, 1.0],
                    ..ok
                },
                MpcSettingsError::InvalidWeight(Weight::Position),
            ),
            (
                MpcSettings {
                    velocity_weight: [1.0, f64::INFINITY, 1.0],
                    ..ok
                },
                MpcSettingsError::InvalidWeight(Weight::Velocity),
            ),
            (
                MpcSettings {
                    acceleration_weight: [0.0, 0.0, -0.1],
                    ..ok
                },
                MpcSettingsError::InvalidWeight(Weight::Acceleration),
            ),
            (
                MpcSettings {
                    acceleration_increment_weight: [f64::NAN, 0.0, 0.0],
                    ..ok
                },
                MpcSettingsError::InvalidWeight(Weight::AccelerationIncrement),
            ),
            (
                MpcSettings {
                    acceleration_min: [5.0, -4.0, -4.0],
                    ..ok
                },
                MpcSettingsError::InvalidAccelerationLimits,
            ),
            (
                MpcSettings {
                    acceleration_max: [4.0, f64::NAN, 4.0],
                    ..ok
                },
                MpcSettingsError::InvalidAccelerationLimits,
            ),
            (
                MpcSettings {
                    jerk_max: [40.0, 0.0, 40.0],
                    ..ok
                },
                MpcSettingsError::InvalidRateLimit,
            ),
            (
                MpcSettings {
                    position_weight: [10.0, 0.0, 10.0],
                    velocity_weight: [1.0, 0.0, 1.0],
                    acceleration_weight: [0.01, 0.0, 0.01],
                    acceleration_increment_weight: [0.01, 0.0, 0.01],
                    ..ok
                },
                MpcSettingsError::HessianNotPositiveDefinite,
            ),
        ];
        for (settings, error) in cases {
            assert_eq!(PaperMpc::<f64>::new(settings).unwrap_err(), error);
        }
        let mut mpc = PaperMpc::<f64>::new(ok).unwrap();
        assert_eq!(
            mpc.set_jerk_limits([1.0, -1.0, 1.0]),
            Err(MpcSettingsError::InvalidRateLimit)
        );
    });
}

/// The controller is a plain value of fixed size; keep it within a budget (printed with
/// `cargo test -p kestrel-mpc --test mpc memory -- --nocapture`).
#[test]
fn memory_footprint_stays_within_budget() {
    let (f64_size, f32_size) = (
        core::mem::size_of::<PaperMpc<f64>>(),
        core::mem::size_of::<PaperMpc<f32>>(),
    );
    eprintln!(
        "size_of PaperMpc<f64> = {f64_size} B, PaperMpc<f32> = {f32_size} B, of which Condensing<f64, 20> = {} B",
        core::mem::size_of::<kestrel_mpc::Condensing<f64, 20>>()
    );
    // Three 20-variable axis QPs and the condensed blocks; each block is held once.
    assert!(f64_size < 112 * 1024 && f32_size < 56 * 1024);
}

/// Commands and costs of a few ticks on a step reference, as bit patterns.
fn tick_bits(mpc: &mut PaperMpc<f64>) -> Vec<u64> {
    let preview = ReferencePreview::hold(Vector3::new(2.0, -1.0, 0.5));
    let mut state = TranslationalState::new(Vector3::zeros(), Vector3::zeros());
    let mut last = Vector3::zeros();
    let mut bits = Vec::new();
    for _ in 0..5 {
        let out = mpc.step(&state, &last, &preview).unwrap();
        bits.extend(out.acceleration.iter().map(|v| v.to_bits()));
        bits.push(out.diagnostics.cost.to_bits());
        bits.push(out.diagnostics.iterations as u64);
        last = out.acceleration;
        state = TranslationalState::new(
            state.position + state.velocity * 0.02,
            state.velocity + last * 0.02,
        );
    }
    bits
}

#[test]
fn reinit_rebuilds_exactly_what_new_builds() {
    with_large_stack(|| {
        let settings = MpcSettings {
            position_weight: [20.0, 5.0, 10.0],
            jerk_max: [20.0, 40.0, 30.0],
            ..MpcSettings::default()
        };
        let expected = tick_bits(&mut PaperMpc::<f64>::new(settings).unwrap());

        let mut from_placeholder = PaperMpc::<f64>::unconfigured(settings);
        from_placeholder
            .reinit(settings, default_qp_settings())
            .unwrap();
        assert_eq!(tick_bits(&mut from_placeholder), expected);

        // From an MPC built and run with other settings and another warm-start policy.
        let mut reused = PaperMpc::<f64>::new(MpcSettings::default()).unwrap();
        reused.set_warm_start(WarmStart::Cold);
        tick_bits(&mut reused);
        reused.reinit(settings, default_qp_settings()).unwrap();
        // The warm-start policy is a run-time choice, not a setting: the rebuild keeps it.
        assert_eq!(reused.warm_start(), WarmStart::Cold);
        reused.set_warm_start(WarmStart::default());
        assert_eq!(
            reused.hessian::<NV>(),
            PaperMpc::<f64>::new(settings).unwrap().hessian::<NV>()
        );
        assert_eq!(tick_bits(&mut reused), expected);
    });
}

#[test]
fn unconfigured_mpc_faults_with_the_safe_acceleration() {
    with_large_stack(|| {
        let settings = MpcSettings {
            acceleration_min: [0.5, -4.0, -4.0],
            ..MpcSettings::default()
        };
        let mut mpc = PaperMpc::<f64>::unconfigured(settings);
        let state = TranslationalState::new(Vector3::zeros(), Vector3::zeros());
        let fault = mpc
            .step(
                &state,
                &Vector3::zeros(),
                &ReferencePreview::hold(Vector3::zeros()),
            )
            .unwrap_err();
        assert_eq!(fault.error, MpcError::SolverFailure);
        assert_eq!(fault.safe_acceleration, Vector3::new(0.5, 0.0, 0.0));
    });
}

#[test]
fn reinit_with_rejected_settings_keeps_the_previous_problem() {
    with_large_stack(|| {
        let mut mpc = PaperMpc::<f64>::new(MpcSettings::default()).unwrap();
        let expected = tick_bits(&mut PaperMpc::<f64>::new(MpcSettings::default()).unwrap());
        let invalid = MpcSettings {
            sample_time: -1.0,
            ..MpcSettings::default()
        };
        assert_eq!(
            mpc.reinit(invalid, FallbackSettings::default())
                .unwrap_err(),
            MpcSettingsError::InvalidSampleTime
        );
        let mut singular = MpcSettings::default();
        singular.position_weight[1] = 0.0;
        singular.velocity_weight[1] = 0.0;
        singular.acceleration_weight[1] = 0.0;
        singular.acceleration_increment_weight[1] = 0.0;
        assert_eq!(
            mpc.reinit(singular, FallbackSettings::default())
                .unwrap_err(),
            MpcSettingsError::HessianNotPositiveDefinite
        );
        assert_eq!(*mpc.settings(), MpcSettings::default());
        assert_eq!(tick_bits(&mut mpc), expected);
    });
}
