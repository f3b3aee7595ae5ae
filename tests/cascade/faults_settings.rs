//! Bad settings: QP iteration caps that bound a tick's solve, and cascade settings that
//! contradict each other, rejected when the cascade is built.
//!
//! The cascade's bad-input cases are in `tests/cascade/faults.rs` and
//! `tests/cascade/faults_bounds.rs`.

use kestrel::kestrel_asmc::{AsmcError, Setting};
use kestrel::kestrel_mpc::{FlatnessError, MpcSettingsError, Weight};
use kestrel::kestrel_qp::Status;
use kestrel::{CascadeError, CascadeSettings, ControllerKind, PaperFlightController, State};
use nalgebra::Vector3;

use crate::common::faults::*;
use crate::common::*;

#[test]
fn qp_iteration_caps_of_the_cascade_settings_bound_the_solve() {
    with_large_stack(|| {
        // A 2 m step needs 26 active-set iterations on the x axis; cap them at 3 per axis
        // and the ADMM fallback at 20: the tick stops at the caps and applies a command in
        // the box (the fallback's answer, reported), instead of iterating on.
        let mut settings = paper(ControllerKind::Asmc);
        settings.qp.active_set.max_iterations = 3;
        settings.qp.admm.max_iterations = 20;
        let mut c = PaperFlightController::<f64>::new(&settings).unwrap();
        let hover = hover_point::<f64>();
        let out = c.step(
            &State::hover_at(hover),
            &Ref64::hold(hover + Vector3::new(2.0, 0.0, 0.0), 0.0),
        );
        let mpc = out
            .outer
            .mpc
            .expect("the capped solve is an answer, not a fault");
        assert_eq!(mpc.active_set_outcome.0, Status::MaxIterations);
        assert!(mpc.active_set_outcome.1 <= 3 * 3, "{mpc:?}");
        assert_eq!(mpc.solver, kestrel::kestrel_qp::SolverKind::Admm);
        assert!(mpc.iterations <= 3 * 20, "{mpc:?}");
        assert!(out.outer.acceleration.x > 0.0 && out.outer.acceleration.amax() <= 4.0 + 1e-9);
        assert!(out.faults.is_empty(), "{:?}", out.faults);

        // A cap of zero is rejected when the cascade is built.
        let mut zero = paper(ControllerKind::Asmc);
        zero.qp.active_set.max_iterations = 0;
        assert!(matches!(
            PaperFlightController::<f64>::new(&zero),
            Err(CascadeError::Mpc(MpcSettingsError::Solver(_)))
        ));
    });
}

#[test]
fn contradictory_cascade_settings_are_rejected_at_construction() {
    with_large_stack(|| {
        let base = CascadeSettings::<f64>::paper(ControllerKind::Asmc);
        let build = |edit: &dyn Fn(&mut CascadeSettings<f64>)| {
            let mut s = base;
            edit(&mut s);
            PaperFlightController::<f64>::new(&s).err()
        };
        assert_eq!(
            build(&|s| s.inner_ticks_per_outer = 0),
            Some(CascadeError::ZeroInnerTicks)
        );
        assert_eq!(
            build(&|s| s.mpc.acceleration_min = [5.0, -4.0, -4.0]),
            Some(CascadeError::Mpc(
                MpcSettingsError::InvalidAccelerationLimits
            ))
        );
        assert_eq!(
            build(&|s| s.mpc.acceleration_max[2] = f64::NAN),
            Some(CascadeError::Mpc(
                MpcSettingsError::InvalidAccelerationLimits
            ))
        );
        assert_eq!(
            build(&|s| s.mpc.jerk_max = [0.0; 3]),
            Some(CascadeError::Mpc(MpcSettingsError::InvalidRateLimit))
        );
        assert_eq!(
            build(&|s| s.mpc.sample_time = -0.02),
            Some(CascadeError::Mpc(MpcSettingsError::InvalidSampleTime))
        );
        assert_eq!(
            build(&|s| s.mpc.position_weight[1] = -1.0),
            Some(CascadeError::Mpc(MpcSettingsError::InvalidWeight(
                Weight::Position
            )))
        );
        assert_eq!(
            build(&|s| {
                s.mpc.position_weight[0] = 0.0;
                s.mpc.velocity_weight[0] = 0.0;
                s.mpc.acceleration_weight[0] = 0.0;
                s.mpc.acceleration_increment_weight[0] = 0.0;
            }),
            Some(CascadeError::Mpc(
                MpcSettingsError::HessianNotPositiveDefinite
            ))
        );
        assert_eq!(
            build(&|s| {
                s.flatness.min_thrust = 20.0;
                s.flatness.max_thrust = 10.0;
            }),
            Some(CascadeError::Flatness(FlatnessError::InvalidThrustLimits))
        );
        assert_eq!(
            build(&|s| s.flatness.max_tilt = 2.0),
            Some(CascadeError::Flatness(FlatnessError::InvalidTiltLimit))
        );
        assert_eq!(
            build(&|s| s.vehicle.mass = -1.0),
            Some(CascadeError::Flatness(FlatnessError::InvalidMass))
        );
        assert_eq!(
            build(&|s| s.vehicle.inertia.y = 0.0),
            Some(CascadeError::Attitude(AsmcError::InvalidInertia))
        );
        assert_eq!(
            build(&|s| s.attitude.boundary_layer.x = 0.0),
            Some(CascadeError::Attitude(AsmcError::InvalidSetting(
                Setting::BoundaryLayer
            )))
        );
        assert_eq!(
            build(&|s| s.attitude.singularity_margin = 2.0),
            Some(CascadeError::Attitude(AsmcError::InvalidSetting(
                Setting::SingularityMargin
            )))
        );
        // Each error names its stage.
        let text = build(&|s| s.inner_ticks_per_outer = 0).unwrap().to_string();
        assert!(text.contains("inner_ticks_per_outer"), "{text}");
    });
}

#[test]
fn mpc_box_that_the_thrust_range_cannot_fly_is_rejected() {
    with_large_stack(|| {
        // A vertical acceleration box entirely above what the thrust range can produce
        // (a_z ≥ 12 m/s² needs U_T ≥ m (g + 12) = 32.8 N > U_max = 2 m g = 29.5 N): every
        // command the MPC may give is then saturated by the flatness mapping, and the MPC's
        // rate limits and predictions are fiction. The two stages' settings contradict.
        let mut s = CascadeSettings::<f64>::paper(ControllerKind::Asmc);
        s.mpc.acceleration_min = [-4.0, -4.0, 12.0];
        s.mpc.acceleration_max = [4.0, 4.0, 14.0];
        assert!(
            PaperFlightController::<f64>::new(&s).is_err(),
            "an MPC box beyond the thrust range is accepted"
        );
    });
}
