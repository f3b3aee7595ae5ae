//! Receding-horizon MPC against independent references: the unconstrained closed form,
//! clarabel on the same condensed QP, and eq. (10) evaluated by simulation.

#[path = "lifecycle.rs"]
mod lifecycle;

use crate::common::{eq10_cost, input_at, simulate, unconstrained_optimum, with_large_stack};
use kestrel_mpc::{
    CondensedQp, FallbackSettings, Mpc, MpcError, MpcSettings, MpcSettingsError, PaperMpc,
    ReferencePreview, SolverKind, Status, TranslationalState, WarmStart, Weight,
    default_qp_settings,
};
use kestrel_oracle::{reference_settings, seeded};
use nalgebra::{SMatrix, SVector, Vector3};
use proptest::prelude::*;

/// The planned inputs of the last tick as one vector in the dense ordering.
fn planned(mpc: &PaperMpc<f64>) -> SVector<f64, NV> {
    kestrel_mpc::dense::full_vector(mpc.planned_inputs())
}

fn planned32(mpc: &PaperMpc<f32>) -> SVector<f32, NV> {
    kestrel_mpc::dense::full_vector(mpc.planned_inputs())
}

const N: usize = 20;
const NV: usize = 60;

/// 24 cases per property (each builds a 60-variable MPC and, for the clarabel check, runs
/// an interior-point solve), seeded; failures persisted in `receding.proptest-regressions`.
fn config() -> ProptestConfig {
    seeded::config(24)
}

fn vec3(v: [f64; 3]) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

/// A reference moving at constant velocity from `start`.
fn ramp(start: Vector3<f64>, velocity: Vector3<f64>, ts: f64) -> ReferencePreview<f64, N> {
    ReferencePreview::from_fn(|i| (start + velocity * (ts * (i + 1) as f64), velocity))
}

/// Solves the same condensed QP with clarabel (`kestrel_oracle`, tight tolerances).
fn clarabel_solve(
    h: &SMatrix<f64, NV, NV>,
    a: &SMatrix<f64, NV, NV>,
    qp: &CondensedQp<f64, NV>,
) -> (SVector<f64, NV>, f64) {
    let b = &qp.bounds;
    let bounds = kestrel_qp::Bounds::new(b.lower, b.upper, b.row_lower, b.row_upper);
    let answer = kestrel_oracle::solve_with(h, a, &qp.linear, &bounds, reference_settings())
        .expect("clarabel accepts the data");
    assert!(answer.is_solved(), "clarabel: {:?}", answer.status);
    (answer.x, answer.objective)
}

/// Every input of `u` respects the box and every increment (including the first one,
/// against the clamped last acceleration) respects the rate limit.
fn assert_respects_bounds(
    s: &MpcSettings<f64>,
    last: &Vector3<f64>,
    u: &SVector<f64, NV>,
    tol: f64,
) {
    let delta = s.increment_limit();
    for k in 0..N {
        let uk = input_at::<N, NV>(u, k);
        let previous = if k == 0 {
            last.sup(&vec3(s.acceleration_min))
                .inf(&vec3(s.acceleration_max))
        } else {
            input_at::<N, NV>(u, k - 1)
        };
        for axis in 0..3 {
            assert!(
                uk[axis] >= s.acceleration_min[axis] - tol,
                "k {k} axis {axis}: {}",
                uk[axis]
            );
            assert!(
                uk[axis] <= s.acceleration_max[axis] + tol,
                "k {k} axis {axis}: {}",
                uk[axis]
            );
            assert!(
                (uk[axis] - previous[axis]).abs() <= delta[axis] + tol,
                "rate k {k} axis {axis}"
            );
        }
    }
}

/// Small errors: no constraint is active, and the MPC command is the closed-form
/// unconstrained finite-horizon optimum.
#[test]
fn inactive_constraints_give_the_closed_form() {
    with_large_stack(|| {
        proptest!(config(), |(p in prop::array::uniform3(-0.01..0.01_f64),
            v in prop::array::uniform3(-0.02..0.02_f64),
            last in prop::array::uniform3(-0.05..0.05_f64),
            ref_v in prop::array::uniform3(-0.02..0.02_f64))| {
            let settings = MpcSettings::<f64>::default();
            let mut mpc = PaperMpc::<f64>::new(settings).unwrap();
            let state = TranslationalState::new(vec3(p), vec3(v));
            let last = vec3(last);
            let preview = ramp(Vector3::zeros(), vec3(ref_v), settings.sample_time);
            let expected = unconstrained_optimum::<N, NV>(&settings, &state, &preview, &last);

            // Precondition: the closed form is strictly inside every bound.
            let margin = -1e-3;
            assert_respects_bounds(&settings, &last, &expected, margin);

            let out = mpc.step(&state, &last, &preview).unwrap();
            prop_assert_eq!(out.diagnostics.status, Status::Optimal);
            prop_assert_eq!(out.diagnostics.solver, SolverKind::ActiveSet);
            prop_assert_eq!(out.diagnostics.active_constraints, 0);
            let first = input_at::<N, NV>(&expected, 0);
            prop_assert!((out.acceleration - first).amax() < 1e-9, "{} vs {}", out.acceleration, first);
            prop_assert!((planned(&mpc) - expected).amax() < 1e-9);
            // The crate's own closed form agrees too.
            let qp = mpc.condensed_qp::<NV>(&state, &last, &preview).unwrap();
            let own = mpc.condensing().unconstrained_solution(&qp.linear);
            prop_assert!((own - expected).amax() < 1e-9);
        });
    });
}

/// Large errors: many constraints active. The condensed QP solution matches clarabel,
/// respects every bound, and its objective plus the constant is eq. (10) simulated.
#[test]
fn active_constraints_match_clarabel_and_respect_bounds() {
    with_large_stack(|| {
        proptest!(config(), |(p in prop::array::uniform3(-4.0..4.0_f64),
            v in prop::array::uniform3(-3.0..3.0_f64),
            last in prop::array::uniform3(-6.0..6.0_f64),
            ref_p in prop::array::uniform3(-1.0..1.0_f64),
            ref_v in prop::array::uniform3(-2.0..2.0_f64),
            stiff in any::<bool>())| {
            let mut settings = MpcSettings::<f64>::default();
            if stiff {
                settings.position_weight = [100.0; 3];
            }
            let mut mpc = PaperMpc::<f64>::new(settings).unwrap();
            let state = TranslationalState::new(vec3(p), vec3(v));
            let last = vec3(last);
            let preview = ramp(vec3(ref_p), vec3(ref_v), settings.sample_time);

            let out = mpc.step(&state, &last, &preview).unwrap();
            prop_assert_eq!(out.diagnostics.status, Status::Optimal);
            prop_assert!(out.diagnostics.active_constraints >= 3, "{}", out.diagnostics.active_constraints);
            let u = planned(&mpc);
            assert_respects_bounds(&settings, &last, &u, 1e-9);

            let qp = mpc.condensed_qp::<NV>(&state, &last, &preview).unwrap();
            let (u_ref, obj_ref) = clarabel_solve(&mpc.hessian::<NV>(), &mpc.rate_matrix::<NV>(), &qp);
            let objective = out.diagnostics.cost - qp.constant;
            prop_assert!((objective - obj_ref).abs() <= 1e-8 * (1.0 + obj_ref.abs()), "{objective} vs {obj_ref}");
            // The optimum is unique (H ≻ 0) but clarabel's point is only as close to it as
            // its objective: for the optimum u and a feasible u_ref of a convex QP,
            // ½ ‖u_ref − u‖²_H ≤ J(u_ref) − J(u). (A plain 1e-5 bound on |u − u_ref| failed
            // on rare cases where clarabel's point is 1e-5 off along a flat direction.)
            let h = mpc.hessian::<NV>();
            let du = u_ref - u;
            let j = |x: &SVector<f64, NV>| 0.5 * x.dot(&(h * x)) + qp.linear.dot(x);
            let slack = 1e-9 * (1.0 + j(&u).abs());
            prop_assert!(0.5 * du.dot(&(h * du)) <= j(&u_ref) - j(&u) + slack,
                "½‖Δu‖²_H = {:e}, J(u_ref) − J(u) = {:e}", 0.5 * du.dot(&(h * du)), j(&u_ref) - j(&u));
            // The applied command is the first input and lies in the u_0 feasible set.
            prop_assert!((out.acceleration - input_at::<N, NV>(&u, 0)).amax() < 1e-9);

            // Condensing: objective + constant equals eq. (10) by simulation.
            let simulated = eq10_cost::<N, NV>(&settings, &state, &preview, &last, &u);
            prop_assert!((out.diagnostics.cost - simulated).abs() <= 1e-9 * (1.0 + simulated.abs()),
                "{} vs {}", out.diagnostics.cost, simulated);
        });
    });
}

/// f32 with active constraints: the command respects every bound and its sequence is
/// near-optimal for the f64 problem.
#[test]
fn f32_active_constraints_respect_bounds_and_are_near_optimal() {
    with_large_stack(|| {
        proptest!(seeded::config(12), |(p in prop::array::uniform3(-4.0..4.0_f64),
            v in prop::array::uniform3(-3.0..3.0_f64),
            last in prop::array::uniform3(-6.0..6.0_f64))| {
            let s64 = MpcSettings::<f64>::default();
            let mut m64 = PaperMpc::<f64>::new(s64).unwrap();
            let mut m32 = PaperMpc::<f32>::new(MpcSettings::default()).unwrap();
            let state = TranslationalState::new(vec3(p), vec3(v));
            let last = vec3(last);
            let preview = ReferencePreview::hold(Vector3::zeros());
            let o64 = m64.step(&state, &last, &preview).unwrap();
            let o32 = m32.step(
                &TranslationalState::new(state.position.cast(), state.velocity.cast()),
                &last.cast(),
                &ReferencePreview::hold(Vector3::zeros()),
            ).unwrap();
            prop_assert_eq!(o32.diagnostics.status, Status::Optimal);
            let u32_as_64: SVector<f64, NV> = planned32(&m32).cast();
            assert_respects_bounds(&s64, &last, &u32_as_64, 1e-5);
            let cost32 = eq10_cost::<N, NV>(&s64, &state, &preview, &last, &u32_as_64);
            let cost64 = o64.diagnostics.cost;
            // Within 1e-5 of the bounds the f32 sequence may even be marginally cheaper.
            prop_assert!((cost32 - cost64).abs() <= 1e-4 * cost64,
                "f32 sequence cost {cost32} vs f64 optimum {cost64}");
            prop_assert!((o32.acceleration.cast::<f64>() - o64.acceleration).amax() < 1e-2);
        });
    });
}

#[test]
fn condensed_cost_equals_simulated_eq10_at_the_solution_on_a_hard_step() {
    with_large_stack(|| {
        let settings = MpcSettings::<f64> {
            position_weight: [100.0; 3],
            ..Default::default()
        };
        let mut mpc = PaperMpc::<f64>::new(settings).unwrap();
        let state =
            TranslationalState::new(Vector3::new(-3.0, 2.0, -1.0), Vector3::new(1.0, 0.0, -0.5));
        let last = Vector3::new(0.5, -0.2, 0.0);
        let preview = ReferencePreview::hold(Vector3::zeros());
        let out = mpc.step(&state, &last, &preview).unwrap();
        assert!(
            out.diagnostics.active_constraints >= 30,
            "{}",
            out.diagnostics.active_constraints
        );
        let simulated = eq10_cost::<N, NV>(&settings, &state, &preview, &last, &planned(&mpc));
        assert!((out.diagnostics.cost - simulated).abs() <= 1e-9 * simulated.abs());
        // And the prediction of the crate equals the step-by-step simulation.
        let prediction = mpc.condensing().predict(&state, &planned(&mpc));
        let (p, v) = simulate::<N, NV>(settings.sample_time, &state, &planned(&mpc));
        for k in 0..N {
            assert!((prediction.position[k] - p[k]).amax() < 1e-12);
            assert!((prediction.velocity[k] - v[k]).amax() < 1e-12);
        }
    });
}

#[test]
fn last_acceleration_outside_the_box_stays_solvable_and_the_box_wins() {
    with_large_stack(|| {
        let settings = MpcSettings::<f64>::default();
        let delta = settings.increment_limit();
        let mut mpc = PaperMpc::<f64>::new(settings).unwrap();
        let state = TranslationalState::new(Vector3::new(1.0, -1.0, 0.0), Vector3::zeros());
        let preview = ReferencePreview::hold(Vector3::zeros());
        // Far outside the ±4 m/s² box on x and y; inside on z.
        let last = Vector3::new(9.0, -7.5, 1.0);
        let out = mpc.step(&state, &last, &preview).unwrap();
        assert_eq!(out.diagnostics.status, Status::Optimal);
        let a = out.acceleration;
        // Box wins: within the box, and within δ of the clamped last command.
        assert!(a.x <= 4.0 + 1e-12 && a.x >= 4.0 - delta.x - 1e-12, "{a}");
        assert!(a.y >= -4.0 - 1e-12 && a.y <= -4.0 + delta.y + 1e-12, "{a}");
        assert!((a.z - 1.0).abs() <= delta.z + 1e-12);
        assert_respects_bounds(&settings, &last, &planned(&mpc), 1e-9);
        let qp = mpc.condensed_qp::<NV>(&state, &last, &preview).unwrap();
        assert_eq!(qp.bounds.row_upper[0], 4.0 + delta.x);
        assert_eq!(qp.bounds.row_lower[N], -4.0 - delta.y);

        // The box shrinks below the current command at run time (e.g. a degraded mode).
        mpc.set_acceleration_limits([-1.0, -1.0, -2.0], [1.0, 1.0, 2.0])
            .unwrap();
        let last = out.acceleration;
        let out = mpc.step(&state, &last, &preview).unwrap();
        assert_eq!(out.diagnostics.status, Status::Optimal);
        assert!(out.acceleration.x <= 1.0 + 1e-12 && out.acceleration.y >= -1.0 - 1e-12);
        assert_respects_bounds(mpc.settings(), &last, &planned(&mpc), 1e-9);

        assert_eq!(
            mpc.set_acceleration_limits([1.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
            Err(MpcSettingsError::InvalidAccelerationLimits)
        );
    });
}

#[test]
fn non_finite_inputs_give_a_typed_fault_and_hover() {
    with_large_stack(|| {
        let mut mpc = PaperMpc::<f64>::new(MpcSettings::default()).unwrap();
        let good = TranslationalState::new(Vector3::new(1.0, 0.0, 0.0), Vector3::zeros());
        let preview = ReferencePreview::hold(Vector3::zeros());
        let zero = Vector3::zeros();
        mpc.step(&good, &zero, &preview).unwrap();

        let bad_state = TranslationalState::new(Vector3::new(f64::NAN, 0.0, 0.0), Vector3::zeros());
        let fault = mpc.step(&bad_state, &zero, &preview).unwrap_err();
        assert_eq!(fault.error, MpcError::NonFiniteState);
        assert_eq!(fault.safe_acceleration, Vector3::zeros());

        let fault = mpc
            .step(&good, &Vector3::new(0.0, f64::INFINITY, 0.0), &preview)
            .unwrap_err();
        assert_eq!(fault.error, MpcError::NonFiniteLastAcceleration);

        let mut bad_preview = preview;
        bad_preview.velocity[N - 1].z = f64::NAN;
        let fault = mpc.step(&good, &zero, &bad_preview).unwrap_err();
        assert_eq!(fault.error, MpcError::NonFiniteReference);

        // Finite but absurd inputs overflow the QP data: a fault, not a panic.
        let huge =
            TranslationalState::new(Vector3::new(1e300, 0.0, 0.0), Vector3::new(1e300, 0.0, 0.0));
        let fault = mpc.step(&huge, &zero, &preview).unwrap_err();
        assert_eq!(fault.error, MpcError::InputOverflow);
        assert_eq!(fault.safe_acceleration, Vector3::zeros());

        // After a fault the next tick is a cold start and works.
        let out = mpc.step(&good, &zero, &preview).unwrap();
        assert!(!out.diagnostics.warm_started);

        // Hover projected into a box that excludes zero.
        mpc.set_acceleration_limits([0.5, -4.0, -4.0], [4.0, -1.0, 4.0])
            .unwrap();
        let fault = mpc.step(&bad_state, &zero, &preview).unwrap_err();
        assert_eq!(fault.safe_acceleration, Vector3::new(0.5, -1.0, 0.0));
    });
}

/// Closed loop on the prediction model with the three warm-start policies: the commands
/// agree with a cold start, respect the limits, a 2 m step with velocity error converges,
/// and the default policy saves iterations. Prints the iteration table quoted in the docs:
/// `cargo test -p kestrel-mpc --test mpc warm_start_policies -- --nocapture`.
#[test]
fn warm_start_policies_agree_and_the_default_saves_iterations() {
    with_large_stack(|| {
        type Reference = Box<dyn Fn(f64) -> (Vector3<f64>, Vector3<f64>)>;
        let circle: Reference = Box::new(|t: f64| {
            let w = 2.0;
            (
                Vector3::new((w * t).cos(), (w * t).sin(), 0.3 * (w * t).sin()),
                Vector3::new(
                    -w * (w * t).sin(),
                    w * (w * t).cos(),
                    0.3 * w * (w * t).cos(),
                ),
            )
        });
        let hold: Reference = Box::new(|_| (Vector3::zeros(), Vector3::zeros()));
        let cases = [
            (
                "2 m step with velocity error",
                [-2.0, 1.0, -0.5],
                [0.0, 1.0, 0.0],
                hold,
                200,
            ),
            (
                "1 m circle at 2 rad/s, from rest at its centre",
                [0.0; 3],
                [0.0; 3],
                circle,
                150,
            ),
        ];
        let policies = [
            WarmStart::PreviousWorkingSet,
            WarmStart::ShiftedWorkingSet,
            WarmStart::Cold,
        ];
        let settings = MpcSettings::<f64>::default();
        let delta = settings.increment_limit();
        let (a, b) = crate::common::discrete_model(settings.sample_time);
        eprintln!(
            "| scenario | ticks | previous set (default): total / worst | shifted set | cold |"
        );
        eprintln!("|---|---|---|---|---|");
        for (name, p0, v0, reference, ticks) in cases {
            let mut mpcs = policies.map(|policy| {
                let mut mpc = PaperMpc::<f64>::new(settings).unwrap();
                mpc.set_warm_start(policy);
                mpc
            });
            let mut x = crate::common::stack(&TranslationalState::new(vec3(p0), vec3(v0)));
            let mut last = Vector3::zeros();
            let mut total = [0usize; 3];
            let mut worst = [0usize; 3];
            for k in 0..ticks {
                let t = k as f64 * settings.sample_time;
                let preview = ReferencePreview::from_fn(|i| {
                    reference(t + settings.sample_time * (i + 1) as f64)
                });
                let state = TranslationalState::new(
                    Vector3::new(x[0], x[2], x[4]),
                    Vector3::new(x[1], x[3], x[5]),
                );
                let outs: Vec<_> = mpcs
                    .iter_mut()
                    .map(|m| m.step(&state, &last, &preview).unwrap())
                    .collect();
                for (n, out) in outs.iter().enumerate() {
                    assert_eq!(out.diagnostics.status, Status::Optimal);
                    assert_eq!(out.diagnostics.warm_started, k > 0 && n < 2);
                    assert!(
                        (out.acceleration - outs[2].acceleration).amax() < 1e-8,
                        "{name}, tick {k}"
                    );
                    total[n] += out.diagnostics.iterations;
                    worst[n] = worst[n].max(out.diagnostics.iterations);
                }
                let command = outs[0].acceleration;
                for axis in 0..3 {
                    assert!(command[axis].abs() <= 4.0 + 1e-12);
                    assert!((command[axis] - last[axis]).abs() <= delta[axis] + 1e-9);
                }
                last = command;
                x = a * x + b * last;
            }
            eprintln!(
                "| {name} | {ticks} | {} / {} | {} / {} | {} / {} |",
                total[0], worst[0], total[1], worst[1], total[2], worst[2]
            );
            if name.contains("step") {
                assert!(x.amax() < 1e-2, "final state {x}");
            }
            assert!(
                total[0] < total[2],
                "{name}: warm {} vs cold {}",
                total[0],
                total[2]
            );
        }
    });
}

/// An active set capped at 2 iterations cannot finish a hard step: ADMM answers, the
/// diagnostics say so, and the command still respects the box and the first rate row.
#[test]
fn fallback_answer_is_reported_and_bounded() {
    with_large_stack(|| {
        let settings = MpcSettings::<f64>::default();
        let mut solver = FallbackSettings::<f64>::default();
        solver.active_set.max_iterations = 2;
        let mut mpc = PaperMpc::<f64>::with_solver_settings(settings, solver).unwrap();
        let state =
            TranslationalState::new(Vector3::new(-3.0, 2.0, -1.0), Vector3::new(1.0, 0.0, 0.0));
        let last = Vector3::new(3.9, -3.9, 0.0);
        let out = mpc
            .step(&state, &last, &ReferencePreview::hold(Vector3::zeros()))
            .unwrap();
        assert_eq!(out.diagnostics.solver, SolverKind::Admm);
        assert_eq!(out.diagnostics.active_set_outcome.0, Status::MaxIterations);
        assert!(matches!(
            out.diagnostics.status,
            Status::Optimal | Status::MaxIterations
        ));
        let delta = settings.increment_limit();
        for axis in 0..3 {
            let a = out.acceleration[axis];
            assert!(
                a.abs() <= 4.0 && (a - last[axis]).abs() <= delta[axis],
                "{a}"
            );
        }
        // Close to the true optimum (ADMM tolerance), computed without the cap.
        let mut exact = PaperMpc::<f64>::new(settings).unwrap();
        let reference = exact
            .step(&state, &last, &ReferencePreview::hold(Vector3::zeros()))
            .unwrap();
        assert_eq!(reference.diagnostics.solver, SolverKind::ActiveSet);
        assert!((out.acceleration - reference.acceleration).amax() < 1e-3);
    });
}

#[test]
fn f32_matches_f64() {
    with_large_stack(|| {
        let s64 = MpcSettings::<f64>::default();
        let s32 = MpcSettings::<f32>::default();
        let mut m64 = PaperMpc::<f64>::new(s64).unwrap();
        let mut m32 = PaperMpc::<f32>::new(s32).unwrap();
        for (p, v, last) in [
            ([0.02, -0.01, 0.03], [0.05, 0.0, -0.02], [0.1, 0.0, -0.1]),
            ([-2.0, 1.5, -1.0], [0.5, -1.0, 0.0], [1.0, -2.0, 0.5]),
            ([3.0, 3.0, 3.0], [2.0, 2.0, -2.0], [6.0, -6.0, 0.0]),
        ] {
            let st64 = TranslationalState::new(vec3(p), vec3(v));
            let st32 = TranslationalState::new(vec3(p).cast::<f32>(), vec3(v).cast::<f32>());
            let o64 = m64
                .step(
                    &st64,
                    &vec3(last),
                    &ReferencePreview::hold(Vector3::zeros()),
                )
                .unwrap();
            let o32 = m32
                .step(
                    &st32,
                    &vec3(last).cast::<f32>(),
                    &ReferencePreview::hold(Vector3::zeros()),
                )
                .unwrap();
            assert_eq!(o32.diagnostics.status, Status::Optimal);
            assert!(
                (o64.acceleration - o32.acceleration.cast::<f64>()).amax() < 1e-3,
                "{} vs {}",
                o64.acceleration,
                o32.acceleration
            );
            for axis in 0..3 {
                assert!(o32.acceleration[axis].abs() <= 4.0 + 1e-5);
            }
        }
    });
}

#[test]
fn a_short_horizon_instance_works_too() {
    with_large_stack(|| {
        let settings = MpcSettings::<f64>::default();
        let mut mpc = Mpc::<f64, 5>::new(settings).unwrap();
        let state = TranslationalState::new(Vector3::new(0.01, 0.0, -0.01), Vector3::zeros());
        let last = Vector3::zeros();
        let preview = ReferencePreview::<f64, 5>::hold(Vector3::zeros());
        let out = mpc.step(&state, &last, &preview).unwrap();
        let expected = unconstrained_optimum::<5, 15>(&settings, &state, &preview, &last);
        assert!((out.acceleration - input_at::<5, 15>(&expected, 0)).amax() < 1e-9);
    });
}

/// Step responses of the MPC on its own prediction model (perfect attitude loop), x axis
/// from rest. Prints the table quoted in `docs/tuning.md`:
/// `cargo test -p kestrel-mpc --test mpc step_responses -- --nocapture`.
#[test]
fn step_responses_on_the_model() {
    with_large_stack(|| {
        eprintln!(
            "| q_p | step [m] | overshoot [m] | 2 % settling [s] | max QP iterations | max active |"
        );
        eprintln!("|---|---|---|---|---|---|");
        for q_p in [10.0, 100.0] {
            for step in [0.5, 1.0, 3.0] {
                let settings = MpcSettings::<f64> {
                    position_weight: [q_p; 3],
                    ..Default::default()
                };
                let mut mpc = PaperMpc::<f64>::new(settings).unwrap();
                let (a, b) = crate::common::discrete_model(settings.sample_time);
                let start =
                    TranslationalState::new(Vector3::new(-step, 0.0, 0.0), Vector3::zeros());
                let mut x = crate::common::stack(&start);
                let preview = ReferencePreview::hold(Vector3::zeros());
                let mut last = Vector3::zeros();
                let (mut overshoot, mut settling) = (0.0_f64, 0.0);
                let (mut max_iterations, mut max_active) = (0, 0);
                for k in 0..400 {
                    let state = TranslationalState::new(
                        Vector3::new(x[0], x[2], x[4]),
                        Vector3::new(x[1], x[3], x[5]),
                    );
                    let out = mpc.step(&state, &last, &preview).unwrap();
                    assert_eq!(out.diagnostics.status, Status::Optimal);
                    max_iterations = max_iterations.max(out.diagnostics.iterations);
                    max_active = max_active.max(out.diagnostics.active_constraints);
                    last = out.acceleration;
                    x = a * x + b * last;
                    overshoot = overshoot.max(x[0]);
                    if x[0].abs() > 0.02 * step {
                        settling = (k + 1) as f64 * settings.sample_time;
                    }
                }
                eprintln!(
                    "| {q_p} | {step} | {overshoot:.3} | {settling:.2} | {max_iterations} | {max_active} |"
                );
                assert!(x.amax() < 1e-3, "q_p {q_p}, step {step}: final state {x}");
                if q_p == 10.0 {
                    // The default tuning does not overshoot and settles within 2.5 s.
                    assert!(
                        overshoot < 0.01 * step && settling < 2.5,
                        "{overshoot} {settling}"
                    );
                }
            }
        }
    });
}
