//! The MPC on inputs it cannot use as posed: a last command far outside the box, a
//! non-finite last command, a box shrunk away from the last command.

use crate::common::with_large_stack;
use kestrel_mpc::{
    MpcError, MpcSettings, MpcSettingsError, PaperMpc, ReferencePreview, Status, TranslationalState,
};
use nalgebra::Vector3;

fn hover_point() -> Vector3<f64> {
    Vector3::new(0.0, 0.0, 1.0)
}

#[test]
fn mpc_last_command_far_outside_the_box_gives_a_command_in_the_box() {
    with_large_stack(|| {
        let mut mpc = PaperMpc::<f64>::new(MpcSettings::default()).unwrap();
        let state = TranslationalState::new(hover_point(), Vector3::zeros());
        let preview = ReferencePreview::hold(hover_point());
        for last in [
            Vector3::new(1e6, -1e6, 1e3),
            Vector3::new(-50.0, 50.0, -9.0),
        ] {
            let out = mpc.step(&state, &last, &preview).unwrap();
            let a = out.acceleration;
            assert!(a.iter().all(|x| x.is_finite()));
            // The box wins: the first increment is measured from the clamped last command.
            let clamped = last.map(|x| x.clamp(-4.0, 4.0));
            for i in 0..3 {
                assert!(a[i].abs() <= 4.0 + 1e-9, "{last}: a_c = {a}");
                assert!((a[i] - clamped[i]).abs() <= 0.8 + 1e-9, "{last}: a_c = {a}");
            }
            assert_eq!(out.diagnostics.status, Status::Optimal, "{last}");
        }
        // So far outside that the Δu cost of eq. (10) overflows: a fault with the safe
        // (hover) command, or a command in the box; the next good tick solves normally.
        let absurd = Vector3::new(1e300, -1e300, 0.0);
        match mpc.step(&state, &absurd, &preview) {
            Ok(out) => assert!(out.acceleration.amax() <= 4.0 + 1e-9),
            Err(fault) => assert_eq!(fault.safe_acceleration, Vector3::zeros()),
        }
        let out = mpc.step(&state, &Vector3::zeros(), &preview).unwrap();
        assert!(out.acceleration.norm() < 1e-9);
    });
}

#[test]
fn mpc_non_finite_last_command_is_a_fault() {
    with_large_stack(|| {
        let mut mpc = PaperMpc::<f64>::new(MpcSettings::default()).unwrap();
        let state = TranslationalState::new(hover_point(), Vector3::zeros());
        let preview = ReferencePreview::hold(hover_point());
        let fault = mpc
            .step(&state, &Vector3::new(f64::NAN, 0.0, 0.0), &preview)
            .unwrap_err();
        assert_eq!(fault.error, MpcError::NonFiniteLastAcceleration);
        assert_eq!(fault.safe_acceleration, Vector3::zeros());
        let out = mpc.step(&state, &Vector3::zeros(), &preview).unwrap();
        assert!(out.acceleration.norm() < 1e-9);
    });
}

#[test]
fn mpc_box_shrunk_away_from_the_last_command_stays_feasible() {
    with_large_stack(|| {
        // Limits changed at run time so that the last command lies far outside the new box.
        let mut mpc = PaperMpc::<f64>::new(MpcSettings::default()).unwrap();
        let state = TranslationalState::new(Vector3::zeros(), Vector3::zeros());
        let preview = ReferencePreview::hold(Vector3::new(10.0, -10.0, 5.0));
        let mut last = Vector3::zeros();
        for _ in 0..10 {
            last = mpc.step(&state, &last, &preview).unwrap().acceleration;
        }
        assert!(last.x > 1.0 && last.y < -1.0, "{last}");
        mpc.set_acceleration_limits([-0.5, 0.2, -0.1], [-0.2, 0.5, 0.1])
            .unwrap();
        let out = mpc.step(&state, &last, &preview).unwrap();
        let a = out.acceleration;
        assert!(a.x >= -0.5 - 1e-9 && a.x <= -0.2 + 1e-9, "{a}");
        assert!(a.y >= 0.2 - 1e-9 && a.y <= 0.5 + 1e-9, "{a}");
        assert!(a.z.abs() <= 0.1 + 1e-9, "{a}");
        // Degenerate box min == max pins the command.
        mpc.set_acceleration_limits([1.0; 3], [1.0; 3]).unwrap();
        let a = mpc.step(&state, &a, &preview).unwrap().acceleration;
        assert!((a - Vector3::repeat(1.0)).amax() < 1e-9, "{a}");
        // Inverted limits are refused and the old ones kept.
        assert_eq!(
            mpc.set_acceleration_limits([1.0, 0.0, 0.0], [0.0, 1.0, 1.0]),
            Err(MpcSettingsError::InvalidAccelerationLimits)
        );
        assert_eq!(mpc.settings().acceleration_min, [1.0; 3]);
    });
}
