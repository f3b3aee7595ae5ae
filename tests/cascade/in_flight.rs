//! Changes made to a running cascade: the acceleration box and the jerk limit, the warm
//! start, a bumpless takeover's last acceleration, and the resets, on the whole controller
//! and on its split loops. Each change either takes effect on the next tick or is rejected
//! with its error and leaves the controller as it was; a reset gives the outputs of a
//! freshly built controller.

use crate::common::with_large_stack;
use kestrel::kestrel_mpc::{MpcError, MpcSettingsError, WarmStart};
use kestrel::{
    CascadeError, CascadeSettings, ControllerKind, InnerTiming, PAPER_HORIZON,
    PaperFlightController, Reference, State, TickOutput,
};
use nalgebra::Vector3;

type Ref = Reference<f64, PAPER_HORIZON>;

fn hover() -> State<f64> {
    State::hover_at(Vector3::new(0.0, 0.0, 1.0))
}

/// A state off the reference, moving and tilted: the MPC and the attitude law have work.
fn displaced() -> State<f64> {
    let mut s = hover();
    s.position = Vector3::new(0.4, -0.3, 0.8);
    s.velocity = Vector3::new(0.2, 0.1, -0.1);
    s.attitude = Vector3::new(0.05, -0.04, 0.1);
    s.body_rate = Vector3::new(0.2, -0.1, 0.05);
    s
}

fn goal() -> Ref {
    Reference::hold(Vector3::new(1.0, 0.5, 1.5), 0.0)
}

/// `ticks` inner ticks on the same measured state.
fn run(
    c: &mut PaperFlightController<f64>,
    state: &State<f64>,
    ticks: usize,
) -> Vec<TickOutput<f64>> {
    (0..ticks).map(|_| c.step(state, &goal())).collect()
}

#[test]
fn a_new_acceleration_box_bounds_the_next_outer_tick() {
    with_large_stack(|| {
        let settings = CascadeSettings::<f64>::paper(ControllerKind::Asmc);
        let mut c = Box::new(PaperFlightController::new(&settings).unwrap());
        let far = {
            let mut s = displaced();
            s.position = Vector3::new(-3.0, 3.0, 0.0);
            s
        };
        let before = run(&mut c, &far, 20);
        let a = before[0].outer.acceleration;
        assert!(a.x > 0.5 && a.y < -0.5, "the MPC pushes hard: {a:?}");
        c.set_acceleration_limits([-0.3, -0.2, -0.5], [0.3, 0.2, 0.5])
            .unwrap();
        let after = run(&mut c, &far, 20);
        assert!(after.iter().all(|o| o.faults.is_empty()));
        let a = after[0].outer.acceleration;
        assert!(
            a.x <= 0.3 + 1e-9 && a.y >= -0.2 - 1e-9 && a.z.abs() <= 0.5 + 1e-9,
            "{a:?}"
        );
        assert_eq!(c.mpc().settings().acceleration_max, [0.3, 0.2, 0.5]);
    });
}

#[test]
fn a_box_without_hover_or_not_finite_is_rejected_and_nothing_changes() {
    with_large_stack(|| {
        let settings = CascadeSettings::<f64>::paper(ControllerKind::Smc);
        let mut c = Box::new(PaperFlightController::new(&settings).unwrap());
        let box_of = |c: &PaperFlightController<f64>| {
            let s = c.mpc().settings();
            (s.acceleration_min, s.acceleration_max)
        };
        let original = box_of(&c);
        // Valid for the MPC (min <= max) but without 0 on the z axis: hover is not in it.
        assert_eq!(
            c.set_acceleration_limits([-1.0, -1.0, 0.5], [1.0, 1.0, 2.0]),
            Err(CascadeError::InconsistentLimits)
        );
        assert_eq!(box_of(&c), original);
        assert_eq!(
            c.set_acceleration_limits([-1.0, f64::NAN, -1.0], [1.0, 1.0, 1.0]),
            Err(CascadeError::Mpc(
                MpcSettingsError::InvalidAccelerationLimits
            ))
        );
        assert_eq!(
            c.set_acceleration_limits([1.0, -1.0, -1.0], [-1.0, 1.0, 1.0]),
            Err(CascadeError::Mpc(
                MpcSettingsError::InvalidAccelerationLimits
            ))
        );
        assert_eq!(box_of(&c), original);
        // The controller flies on as before: the same outputs as an untouched one.
        let mut fresh = Box::new(PaperFlightController::new(&settings).unwrap());
        assert_eq!(
            run(&mut c, &displaced(), 40),
            run(&mut fresh, &displaced(), 40)
        );
    });
}

#[test]
fn a_new_jerk_limit_takes_effect_and_a_bad_one_is_rejected() {
    with_large_stack(|| {
        let settings = CascadeSettings::<f64>::paper(ControllerKind::Asmc);
        let mut c = Box::new(PaperFlightController::new(&settings).unwrap());
        for bad in [[0.0, 1.0, 1.0], [1.0, -2.0, 1.0], [1.0, 1.0, f64::INFINITY]] {
            assert_eq!(
                c.set_jerk_limits(bad),
                Err(CascadeError::Mpc(MpcSettingsError::InvalidRateLimit)),
                "{bad:?}"
            );
        }
        assert_eq!(c.mpc().settings().jerk_max, settings.mpc.jerk_max);
        // From hover toward a far goal, the first step of the acceleration is bounded by
        // jerk_max · T_s per outer tick.
        let jerk = 2.0;
        c.set_jerk_limits([jerk; 3]).unwrap();
        assert_eq!(c.mpc().settings().jerk_max, [jerk; 3]);
        let mut far = hover();
        far.position = Vector3::new(-3.0, 3.0, 0.0);
        let out = run(&mut c, &far, 1);
        let a = out[0].outer.acceleration;
        let step = jerk * settings.mpc.sample_time;
        assert!(
            a.iter().all(|x| x.abs() <= step + 1e-9),
            "{a:?} beyond {step}"
        );
        assert!(
            a.iter().any(|x| x.abs() > 0.9 * step),
            "{a:?}: the limit is active"
        );
    });
}

#[test]
fn every_warm_start_policy_gives_the_same_commands() {
    with_large_stack(|| {
        let settings = CascadeSettings::<f64>::paper(ControllerKind::Asmc);
        let mut reference = Box::new(PaperFlightController::new(&settings).unwrap());
        let expected = run(&mut reference, &displaced(), 200);
        for policy in [
            WarmStart::Cold,
            WarmStart::ShiftedWorkingSet,
            WarmStart::PreviousWorkingSet,
        ] {
            let mut c = Box::new(PaperFlightController::new(&settings).unwrap());
            c.set_warm_start(policy);
            assert_eq!(c.split_mut().0.mpc().warm_start(), policy);
            let got = run(&mut c, &displaced(), 200);
            // The policy reached the MPC: a cold start never passes a working set, the
            // others do once constraints were active.
            let warm = got
                .iter()
                .filter_map(|o| o.outer.mpc)
                .filter(|d| d.warm_started)
                .count();
            assert_eq!(warm == 0, policy == WarmStart::Cold, "{policy:?}: {warm}");
            for (g, e) in got.iter().zip(&expected) {
                let d = (g.command.to_vector() - e.command.to_vector()).amax();
                assert!(d < 1e-9, "{policy:?}: commands differ by {d}");
            }
        }
    });
}

#[test]
fn reset_gives_the_outputs_of_a_fresh_controller() {
    for kind in [ControllerKind::Asmc, ControllerKind::Smc] {
        with_large_stack(move || {
            for settings in [
                CascadeSettings::<f64>::paper(kind),
                CascadeSettings::flight(kind),
            ] {
                let mut c = Box::new(PaperFlightController::new(&settings).unwrap());
                // Part of an outer period, so the phase is not zero when reset.
                run(&mut c, &displaced(), 250 + 7);
                assert!(!c.outer_due());
                if kind == ControllerKind::Asmc {
                    let e = c.attitude_controller().estimates();
                    assert!(e.a0.amax() > 0.0, "{kind:?}: the adaptation has moved");
                }
                c.reset();
                assert!(c.outer_due());
                let mut fresh = Box::new(PaperFlightController::new(&settings).unwrap());
                assert_eq!(
                    c.attitude_controller().estimates(),
                    fresh.attitude_controller().estimates()
                );
                assert_eq!(
                    run(&mut c, &displaced(), 60),
                    run(&mut fresh, &displaced(), 60)
                );
            }
        });
    }
}

#[test]
fn split_loops_reset_and_take_over_bumplessly() {
    with_large_stack(|| {
        let settings = CascadeSettings::<f64>::flight(ControllerKind::Asmc);
        let mut c = Box::new(PaperFlightController::new(&settings).unwrap());
        let mut fresh = Box::new(PaperFlightController::new(&settings).unwrap());
        let timing = InnerTiming {
            dt: c.inner_period(),
            measurement_age: 0.0,
            setpoint_age: 0.0,
        };
        {
            let (outer, inner) = c.split_mut();
            assert!(outer.estimator().is_some(), "the flight preset estimates");
            for _ in 0..10 {
                let out = outer.tick(&displaced(), &goal());
                for _ in 0..20 {
                    inner.tick_timed(&displaced(), &out.decision.reference, &timing);
                }
            }
            assert!(outer.estimator().unwrap().disturbance().amax() > 0.0);
            outer.reset();
            inner.reset();
            assert_eq!(outer.estimator().unwrap().disturbance(), Vector3::zeros());
            assert_eq!(outer.last_acceleration(), Vector3::zeros());
        }
        let (outer, inner) = c.split_mut();
        let (fresh_outer, fresh_inner) = fresh.split_mut();
        for _ in 0..5 {
            let a = outer.tick(&displaced(), &goal());
            let b = fresh_outer.tick(&displaced(), &goal());
            assert_eq!(a, b);
            for _ in 0..20 {
                let x = inner.tick_timed(&displaced(), &a.decision.reference, &timing);
                let y = fresh_inner.tick_timed(&displaced(), &b.decision.reference, &timing);
                assert_eq!(x, y);
            }
        }

        // Takeover: the acceleration another controller was commanding becomes the
        // `u_{m,k−1}` of the next tick's rate row.
        assert_eq!(
            outer.set_last_acceleration(Vector3::new(0.0, f64::NAN, 0.0)),
            Err(MpcError::NonFiniteLastAcceleration)
        );
        let handed = Vector3::new(1.5, -1.0, 0.5);
        outer.set_last_acceleration(handed).unwrap();
        assert_eq!(outer.last_acceleration(), handed);
        let out = outer.tick(&hover(), &Reference::hold(hover().position, 0.0));
        let step = settings.mpc.jerk_max[0] * settings.mpc.sample_time;
        let a = out.decision.acceleration;
        for axis in 0..3 {
            assert!(
                (a[axis] - handed[axis]).abs() <= step + 1e-9,
                "axis {axis}: {} jumped from {}",
                a[axis],
                handed[axis]
            );
        }
    });
}

#[test]
fn the_paper_preset_has_no_estimator() {
    let settings = CascadeSettings::<f64>::paper(ControllerKind::Smc);
    let c = PaperFlightController::new(&settings).unwrap();
    assert!(c.outer_loop().estimator().is_none());
    assert_eq!(c.inner_loop().period(), c.inner_period());
}
