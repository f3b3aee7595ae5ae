//! Faults in closed loop against the QDrone2 plant (`kestrel_plant::Quadrotor`): large and
//! jumping references, a frozen reference, a NaN burst in flight, attitudes near the Euler
//! singularity. The cascade must stay finite, report the fault and recover.

use crate::common::*;
use kestrel::kestrel_asmc::AsmcError;
use kestrel::{ControllerKind, PaperFlightController, ReferencePreview, State, TickOutput};
use kestrel_plant::Quadrotor;
use nalgebra::Vector3;

/// A closed loop at 1 kHz: controller and plant step together (the true state is measured).
struct Loop {
    plant: Quadrotor<f64>,
    state: State<f64>,
    controller: PaperFlightController<f64>,
    dt: f64,
    time: f64,
}

impl Loop {
    fn new(kind: ControllerKind, state: State<f64>) -> Self {
        let controller = controller::<f64>(kind);
        let dt = controller.inner_period();
        Self {
            plant: Quadrotor::qdrone2(),
            state,
            controller,
            dt,
            time: 0.0,
        }
    }

    /// One tick with the given measurement and reference; returns the controller output.
    fn tick_with(&mut self, measured: &State<f64>, reference: &Ref64) -> TickOutput<f64> {
        let out = self.controller.step(measured, reference);
        assert_finite(&out, &format!("t = {:.3}", self.time));
        self.plant
            .step(&mut self.state, &out.command, self.dt)
            .unwrap_or_else(|e| {
                panic!("plant at t = {:.3}: {e}; state {:?}", self.time, self.state)
            });
        self.time += self.dt;
        out
    }

    fn tick(&mut self, reference: &Ref64) -> TickOutput<f64> {
        let measured = self.state;
        self.tick_with(&measured, reference)
    }

    fn tilt(&self) -> f64 {
        let (roll, pitch) = (self.state.attitude.x, self.state.attitude.y);
        (roll.cos() * pitch.cos()).clamp(-1.0, 1.0).acos()
    }
}

/// A straight line at constant velocity, previewed at the outer samples.
fn line_reference(t: f64, start: Vector3<f64>, velocity: Vector3<f64>) -> Ref64 {
    let ts = 0.02;
    Ref64 {
        preview: ReferencePreview::from_fn(|i| {
            let tau = t + ts * (i as f64 + 1.0);
            (start + velocity * tau, velocity)
        }),
        yaw: 0.0,
        yaw_rate: 0.0,
    }
}

#[test]
fn ten_metre_reference_step_is_flown_within_limits() {
    with_large_stack(|| {
        for kind in [ControllerKind::Asmc, ControllerKind::Smc] {
            let mut lp = Loop::new(kind, State::hover_at(hover_point()));
            let target = Vector3::new(10.0, 0.0, 1.0);
            let reference = Ref64::hold(target, 0.0);
            let mut max_tilt: f64 = 0.0;
            let mut max_altitude_error: f64 = 0.0;
            let steps = (8.0 / lp.dt) as usize;
            for _ in 0..steps {
                let out = lp.tick(&reference);
                assert!(
                    out.faults.is_empty(),
                    "{kind:?} t = {:.3}: {:?}",
                    lp.time,
                    out.faults
                );
                max_tilt = max_tilt.max(lp.tilt());
                max_altitude_error = max_altitude_error.max((lp.state.position.z - 1.0).abs());
            }
            let error = (lp.state.position - target).norm();
            // The flatness tilt limit is 35°; the attitude loop may overshoot it a little.
            assert!(
                max_tilt.to_degrees() < 40.0,
                "{kind:?}: tilt {:.1}°",
                max_tilt.to_degrees()
            );
            assert!(
                max_altitude_error < 0.3,
                "{kind:?}: altitude error {max_altitude_error}"
            );
            assert!(
                error < 0.05,
                "{kind:?}: 8 s after a 10 m step the error is {error} m"
            );
            assert!(lp.state.velocity.norm() < 0.05, "{kind:?}: still moving");
        }
    });
}

#[test]
fn reference_jumping_back_and_forth_every_outer_tick_stays_in_control() {
    with_large_stack(|| {
        // A broken generator alternating between x = +5 m and x = -5 m on every outer tick.
        // Each tick's QP saturates the acceleration-rate limit towards the current target,
        // so a_c alternates between +δ and 0 (δ = 0.8 m/s²) and the mean pulls towards the
        // first target: the vehicle drifts, but stays within the references' span, upright,
        // with no faults and a command within its limits.
        let mut lp = Loop::new(ControllerKind::Asmc, State::hover_at(hover_point()));
        let a = Ref64::hold(Vector3::new(5.0, 0.0, 1.0), 0.0);
        let b = Ref64::hold(Vector3::new(-5.0, 0.0, 1.0), 0.0);
        let mut max_x: f64 = 0.0;
        for k in 0..(8.0 / lp.dt) as usize {
            let reference = if (k / TICKS_PER_OUTER).is_multiple_of(2) {
                &a
            } else {
                &b
            };
            let out = lp.tick(reference);
            assert!(out.faults.is_empty());
            assert!(out.outer.acceleration.amax() <= 4.0 + 1e-9);
            assert!(lp.tilt().to_degrees() < 40.0);
            max_x = max_x.max(lp.state.position.x.abs());
        }
        assert!(max_x < 5.5, "left the references' span: |x| = {max_x}");
        assert!(
            (lp.state.position.z - 1.0).abs() < 0.2,
            "{}",
            lp.state.position
        );
    });
}

#[test]
fn frozen_reference_is_held_then_tracking_resumes() {
    with_large_stack(|| {
        let start = Vector3::new(0.0, 0.0, 1.0);
        let velocity = Vector3::new(0.5, 0.25, 0.0);
        let mut lp = Loop::new(ControllerKind::Asmc, State::hover_at(start));
        // 2 s of tracking a line at constant velocity.
        let mut reference = line_reference(0.0, start, velocity);
        for _ in 0..(2.0 / lp.dt) as usize {
            if lp.controller.outer_due() {
                reference = line_reference(lp.time, start, velocity);
            }
            assert!(lp.tick(&reference).faults.is_empty());
        }
        // The generator freezes: the same preview (a moving one) is repeated for 3 s. The
        // cascade has no way to know; it must stay in control and settle near the last
        // previewed points, not run away.
        let frozen = reference;
        for _ in 0..(3.0 / lp.dt) as usize {
            let out = lp.tick(&frozen);
            assert!(out.faults.is_empty());
            assert!(lp.tilt().to_degrees() < 40.0);
        }
        let last = frozen.preview.position[kestrel::PAPER_HORIZON - 1];
        let first = frozen.preview.position[0];
        let lateral = lp.state.position - first;
        assert!(
            lateral.norm() < (last - first).norm() + 0.1,
            "drifted to {} while the frozen preview spans {} .. {}",
            lp.state.position,
            first,
            last
        );
        assert!(lp.state.velocity.norm() < 0.2, "v = {}", lp.state.velocity);
        // The generator resumes: after 3 s of catching up the error is small again.
        for _ in 0..(4.0 / lp.dt) as usize {
            if lp.controller.outer_due() {
                reference = line_reference(lp.time, start, velocity);
            }
            assert!(lp.tick(&reference).faults.is_empty());
        }
        let target = start + velocity * lp.time;
        let error = (lp.state.position - target).norm();
        assert!(error < 0.05, "tracking error {error} m after resuming");
    });
}

#[test]
fn nan_burst_in_flight_is_survived() {
    with_large_stack(|| {
        // 100 ms of NaN position and attitude measurements in hover (a sensor drop-out):
        // the cascade flies the safe command and recovers when the measurements return.
        for kind in [ControllerKind::Asmc, ControllerKind::Smc] {
            let mut lp = Loop::new(kind, State::hover_at(hover_point()));
            let reference = Ref64::hold(hover_point(), 0.0);
            for _ in 0..500 {
                lp.tick(&reference);
            }
            for _ in 0..100 {
                let mut bad = lp.state;
                bad.position.x = f64::NAN;
                bad.attitude.y = f64::NAN;
                let out = lp.tick_with(&bad, &reference);
                assert!(out.faults.mpc.is_some() || !lp.controller.outer_due());
                assert_eq!(out.faults.attitude, Some(AsmcError::NonFiniteAttitude));
            }
            let mut last_fault = 0.0;
            for _ in 0..2000 {
                let out = lp.tick(&reference);
                if !out.faults.is_empty() {
                    last_fault = lp.time;
                }
            }
            assert!(last_fault < 0.7, "{kind:?}: faults until t = {last_fault}");
            let error = (lp.state.position - hover_point()).norm();
            assert!(
                error < 0.02,
                "{kind:?}: error {error} m 2 s after the drop-out"
            );
            assert!(lp.tilt() < 0.01);
        }
    });
}

#[test]
fn attitude_near_euler_singularity_is_reported() {
    with_large_stack(|| {
        let margin = 10.0_f64.to_radians();
        for pitch in [
            core::f64::consts::FRAC_PI_2 - 0.5 * margin,
            core::f64::consts::FRAC_PI_2,
            -core::f64::consts::FRAC_PI_2,
            core::f64::consts::FRAC_PI_2 + 1e-3,
            3.0 * core::f64::consts::FRAC_PI_2,
        ] {
            for kind in [ControllerKind::Asmc, ControllerKind::Smc] {
                let mut c = controller::<f64>(kind);
                let mut state = State::hover_at(hover_point());
                state.attitude.y = pitch;
                let out = c.step(&state, &Ref64::hold(hover_point(), 0.0));
                assert_finite(&out, &format!("pitch {pitch}"));
                assert_eq!(
                    out.faults.attitude,
                    Some(AsmcError::NearSingularity),
                    "pitch {pitch}"
                );
                assert!(out.attitude.near_singularity);
                // The torque pushes the pitch back towards level (negative for θ near +π/2).
                let wrapped = (pitch + core::f64::consts::PI)
                    .rem_euclid(2.0 * core::f64::consts::PI)
                    - core::f64::consts::PI;
                assert!(
                    out.command.torque.y * wrapped < 0.0,
                    "pitch {pitch}: τ_θ = {}",
                    out.command.torque.y
                );
            }
        }
    });
}

#[test]
fn recovery_from_near_singular_attitude_in_closed_loop() {
    with_large_stack(|| {
        for kind in [ControllerKind::Asmc, ControllerKind::Smc] {
            let mut state = State::hover_at(hover_point());
            state.attitude = Vector3::new(0.2, 1.45, 0.3); // 83° pitch, 5° from the singularity
            state.body_rate = Vector3::new(0.0, 1.0, 0.0); // still pitching up
            let mut lp = Loop::new(kind, state);
            let reference = Ref64::hold(hover_point(), 0.0);
            let first = lp.tick(&reference);
            assert_eq!(first.faults.attitude, Some(AsmcError::NearSingularity));
            let mut last_fault = 0.0;
            for _ in 0..(4.0 / lp.dt) as usize {
                let out = lp.tick(&reference);
                if !out.faults.is_empty() {
                    last_fault = lp.time;
                }
            }
            assert!(
                last_fault < 0.5,
                "{kind:?}: singularity fault until t = {last_fault}"
            );
            assert!(
                lp.tilt().to_degrees() < 1.0,
                "{kind:?}: tilt {}",
                lp.tilt().to_degrees()
            );
            let error = (lp.state.position - hover_point()).norm();
            assert!(error < 0.5, "{kind:?}: 4 s later the error is {error} m");
        }
    });
}
