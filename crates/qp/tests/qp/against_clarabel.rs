//! Property tests of the three solvers against clarabel on random strictly convex QPs.

use crate::common::{Class, RandomQp, objective, random_qp};
use kestrel_oracle::{Answer, Verdict, dual_gap, kkt, seeded};
use kestrel_qp::{
    ActiveSetSettings, ActiveSetSolver, AdmmSettings, AdmmSolver, Bounds, FallbackSettings,
    FallbackSolver, QpSolver, Selection, SolverKind, Status,
};
use nalgebra::{SMatrix, SVector};

/// ADMM accuracy checked here. Its default residual tolerances are 1e-6 absolute and
/// relative; the objective at the projected point is then typically within 1e-4.
const ADMM_OBJECTIVE_TOL: f64 = 1e-3;
const ADMM_FEASIBILITY_TOL: f64 = 1e-4;
/// The active set's KKT residuals recomputed from `x` and its duals, relative to the
/// problem's scale (`kestrel_oracle::Kkt::within`); measured at most 2.3e-14 (60 variables,
/// rate-limited class) over the default seed's cases.
const KKT_TOL: f64 = 1e-12;
/// clarabel's own point and duals through the same check (measured at most 8.9e-14).
const CLARABEL_KKT_TOL: f64 = 1e-10;
/// The active set's duals against clarabel's, relative to the largest dual (measured at
/// most 2.0e-11 elementwise on the classes with unique duals, 8.6e-12 as forces on all).
const DUAL_TOL: f64 = 1e-8;
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

const CLASSES: [Class; 5] = [
    Class::Dense,
    Class::Degenerate,
    Class::RateLimited,
    Class::Infeasible,
    Class::Blocks,
];

fn rel_err(value: f64, reference: f64) -> f64 {
    (value - reference).abs() / reference.abs().max(1.0)
}

/// Largest violation of the bounds at `x` (f64).
fn violation<const N: usize, const M: usize>(qp: &RandomQp<N, M>, x: &SVector<f64, N>) -> f64 {
    let ax = qp.a * x;
    let mut v = 0.0f64;
    for i in 0..N {
        v = v
            .max(qp.bounds.lower[i] - x[i])
            .max(x[i] - qp.bounds.upper[i]);
    }
    for j in 0..M {
        v = v
            .max(qp.bounds.row_lower[j] - ax[j])
            .max(ax[j] - qp.bounds.row_upper[j]);
    }
    v
}

/// clarabel's answer (strict tolerances).
fn clarabel<const N: usize, const M: usize>(qp: &RandomQp<N, M>) -> Answer<N, M> {
    kestrel_oracle::solve(&qp.h, &qp.a, &qp.f, &qp.bounds).expect("clarabel accepts the data")
}

fn to_f32<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> SMatrix<f32, R, C> {
    m.map(|v| v as f32)
}

fn check<const N: usize, const M: usize>(seed: u64, class: Class) -> Result<(), TestCaseError> {
    let qp = random_qp::<N, M>(seed, class);
    let reference = clarabel(&qp);
    prop_assume!(
        reference.verdict != Verdict::Other,
        "clarabel: {:?}",
        reference.status
    );
    if class == Class::Infeasible {
        prop_assert_eq!(reference.verdict, Verdict::Infeasible);
    }
    // One solver per function: the 60 × 60 solvers are large, keep them in separate frames.
    let x = check_active_set(&qp, &reference, class)?;
    check_admm(&qp, &reference)?;
    check_active_set_f32(&qp, &reference)?;
    check_composed(&qp, &reference, &x)?;
    Ok(())
}

#[inline(never)]
fn check_active_set<const N: usize, const M: usize>(
    qp: &RandomQp<N, M>,
    reference: &Answer<N, M>,
    class: Class,
) -> Result<SVector<f64, N>, TestCaseError> {
    // Every selection rule reaches the same verdict and optimum; the default's answer is
    // returned.
    for selection in [
        Selection::LargestViolation,
        Selection::LargestDistance,
        Selection::LargestDualGain,
    ] {
        let settings = ActiveSetSettings {
            selection,
            ..ActiveSetSettings::default()
        };
        let mut active = ActiveSetSolver::new(&qp.h, &qp.a, settings).expect("valid QP");
        let sol = active.solve(&qp.f, &qp.bounds, None).expect("finite data");
        check_against_reference(qp, reference, sol, class)?;
    }
    let mut active =
        ActiveSetSolver::new(&qp.h, &qp.a, ActiveSetSettings::default()).expect("valid QP");
    let sol = active.solve(&qp.f, &qp.bounds, None).expect("finite data");
    Ok(sol.x)
}

/// The active set's answer against clarabel's: same verdict; when solved, the objective,
/// the violation and the KKT residuals, both the certificate's and those recomputed here
/// from `x` and the duals, within the f64 tolerances, and the duals against clarabel's:
/// elementwise where they are unique (every class but the degenerate one, whose repeated
/// rows and equalities admit many), and as the force `z + Aᵀ y` on every class.
fn check_against_reference<const N: usize, const M: usize>(
    qp: &RandomQp<N, M>,
    reference: &Answer<N, M>,
    sol: &kestrel_qp::Solution<f64, N, M>,
    class: Class,
) -> Result<(), TestCaseError> {
    let cert = sol.certificate;
    match reference.verdict {
        Verdict::Solved => {
            prop_assert_eq!(cert.status, Status::Optimal, "{:?}", cert);
            let err = rel_err(cert.objective, reference.objective);
            prop_assert!(
                err <= 1e-8,
                "objective {} vs {} ({err:e})",
                cert.objective,
                reference.objective
            );
            prop_assert!(cert.residuals.stationarity <= 1e-8, "{:?}", cert.residuals);
            prop_assert!(cert.residuals.primal <= 1e-9, "{:?}", cert.residuals);
            prop_assert!(violation(qp, &sol.x) <= 1e-9);
            prop_assert!(
                cert.residuals.complementarity <= 1e-8,
                "{:?}",
                cert.residuals
            );
            let own = objective(&qp.h, &qp.f, sol.x.as_slice());
            prop_assert!(rel_err(own, cert.objective) <= 1e-12);
            let ours = kkt(
                &qp.h,
                &qp.a,
                &qp.f,
                &qp.bounds,
                &sol.x,
                &sol.bound_duals,
                &sol.row_duals,
            );
            prop_assert!(ours.within(KKT_TOL), "recomputed {ours:?}");
            let theirs = kkt(
                &qp.h,
                &qp.a,
                &qp.f,
                &qp.bounds,
                &reference.x,
                &reference.bound_duals,
                &reference.row_duals,
            );
            prop_assert!(theirs.within(CLARABEL_KKT_TOL), "clarabel {theirs:?}");
            let gap = dual_gap(
                &qp.a,
                (&sol.bound_duals, &sol.row_duals),
                (&reference.bound_duals, &reference.row_duals),
            );
            prop_assert!(gap.force <= DUAL_TOL, "{class:?}: {gap:?}");
            if class != Class::Degenerate {
                prop_assert!(gap.elementwise <= DUAL_TOL, "{class:?}: {gap:?}");
            }
        }
        Verdict::Infeasible => {
            prop_assert_eq!(cert.status, Status::PrimalInfeasible, "{:?}", cert);
        }
        Verdict::Other => unreachable!(),
    }
    Ok(())
}

#[inline(never)]
fn check_admm<const N: usize, const M: usize>(
    qp: &RandomQp<N, M>,
    reference: &Answer<N, M>,
) -> Result<(), TestCaseError> {
    // ADMM, within its own tolerance; its x always satisfies the simple bounds exactly.
    let mut admm = AdmmSolver::new(&qp.h, &qp.a, AdmmSettings::default()).expect("valid QP");
    let asol = admm.solve(&qp.f, &qp.bounds, None).expect("finite data");
    let cert = asol.certificate;
    for i in 0..N {
        prop_assert!(asol.x[i] >= qp.bounds.lower[i].min(qp.bounds.upper[i]));
        prop_assert!(asol.x[i] <= qp.bounds.upper[i].max(qp.bounds.lower[i]));
    }
    match reference.verdict {
        Verdict::Solved => {
            // A fixed ρ can stall on degenerate problems (repeated rows, weakly active
            // constraints); a capped answer is allowed here, its rate is checked in
            // `admm_converges_on_nearly_all_random_problems`.
            let ours = kkt(
                &qp.h,
                &qp.a,
                &qp.f,
                &qp.bounds,
                &asol.x,
                &asol.bound_duals,
                &asol.row_duals,
            );
            // Optimal or not, the certificate reports the residuals of the point returned.
            let honest = |reported: f64, recomputed: f64, scale: f64| {
                (reported - recomputed).abs() <= 1e-9 * scale
            };
            prop_assert!(
                honest(cert.residuals.primal, ours.primal, ours.primal_scale)
                    && honest(
                        cert.residuals.stationarity,
                        ours.stationarity,
                        ours.dual_scale
                    )
                    && honest(
                        cert.residuals.complementarity,
                        ours.complementarity,
                        ours.dual_scale * ours.primal_scale
                    ),
                "certificate {:?} vs recomputed {ours:?}",
                cert.residuals
            );
            if cert.status == Status::Optimal {
                let err = rel_err(cert.objective, reference.objective);
                prop_assert!(err <= ADMM_OBJECTIVE_TOL, "ADMM objective error {err:e}");
                prop_assert!(violation(qp, &asol.x) <= ADMM_FEASIBILITY_TOL, "{:?}", cert);
                // The acceptance test of `Status::Optimal` for ADMM, recomputed.
                let settings = AdmmSettings::<f64>::default();
                let tau = 100.0 * (settings.eps_abs + settings.eps_rel);
                prop_assert!(ours.within(tau), "recomputed {ours:?}");
            } else {
                // At the cap: the last iterate, reported as such, with a finite objective
                // that is the objective of the returned point.
                prop_assert_eq!(cert.status, Status::MaxIterations, "{:?}", cert);
                let own = objective(&qp.h, &qp.f, asol.x.as_slice());
                prop_assert!(own.is_finite() && rel_err(own, cert.objective) <= 1e-12);
                prop_assert!(ours.primal.is_finite() && ours.stationarity.is_finite());
            }
        }
        Verdict::Infeasible => {
            prop_assert_eq!(cert.status, Status::PrimalInfeasible, "{:?}", cert);
        }
        Verdict::Other => unreachable!(),
    }
    Ok(())
}

#[inline(never)]
fn check_active_set_f32<const N: usize, const M: usize>(
    qp: &RandomQp<N, M>,
    reference: &Answer<N, M>,
) -> Result<(), TestCaseError> {
    let bounds32 = Bounds::<f32, N, M>::new(
        to_f32(&qp.bounds.lower),
        to_f32(&qp.bounds.upper),
        to_f32(&qp.bounds.row_lower),
        to_f32(&qp.bounds.row_upper),
    );
    let mut active32 =
        ActiveSetSolver::new(&to_f32(&qp.h), &to_f32(&qp.a), ActiveSetSettings::default())
            .expect("valid QP in f32");
    let sol32 = active32
        .solve(&to_f32(&qp.f), &bounds32, None)
        .expect("finite data");
    match reference.verdict {
        Verdict::Solved => {
            prop_assert_eq!(
                sol32.certificate.status,
                Status::Optimal,
                "{:?}",
                sol32.certificate
            );
            let x64: Vec<f64> = sol32.x.iter().map(|v| f64::from(*v)).collect();
            let err = rel_err(objective(&qp.h, &qp.f, &x64), reference.objective);
            // Measured at most 2.3e-6 (objective) and 1.3e-5 (residuals recomputed in f64
            // from the f32 point and duals) over the default seed's cases; 1.4e-5 on the
            // objective of the case in `against_clarabel.proptest-regressions`.
            prop_assert!(err <= 1e-4, "f32 objective error {err:e}");
            let ours = kkt(
                &qp.h,
                &qp.a,
                &qp.f,
                &qp.bounds,
                &sol32.x.map(f64::from),
                &sol32.bound_duals.map(f64::from),
                &sol32.row_duals.map(f64::from),
            );
            prop_assert!(ours.within(1e-4), "f32, recomputed {ours:?}");
        }
        Verdict::Infeasible => {
            prop_assert_eq!(sol32.certificate.status, Status::PrimalInfeasible);
        }
        Verdict::Other => unreachable!(),
    }
    Ok(())
}

#[inline(never)]
fn check_composed<const N: usize, const M: usize>(
    qp: &RandomQp<N, M>,
    reference: &Answer<N, M>,
    active_x: &SVector<f64, N>,
) -> Result<(), TestCaseError> {
    // The composed solver answers with the active set on all of these, bit for bit.
    let mut composed =
        FallbackSolver::new(&qp.h, &qp.a, FallbackSettings::default()).expect("valid QP");
    let csol = composed
        .solve(&qp.f, &qp.bounds, None)
        .expect("finite data");
    prop_assert_eq!(csol.certificate.solver, SolverKind::ActiveSet);
    let expected = match reference.verdict {
        Verdict::Solved => Status::Optimal,
        _ => Status::PrimalInfeasible,
    };
    prop_assert_eq!(csol.certificate.status, expected);
    prop_assert_eq!(&csol.x, active_x);
    Ok(())
}

fn class_strategy() -> impl Strategy<Value = Class> {
    prop::sample::select(CLASSES.to_vec())
}

proptest! {
    #![proptest_config(seeded::config(64))]

    #[test]
    fn n5_box_only(seed in any::<u64>(), class in prop::sample::select(vec![Class::Dense, Class::Degenerate, Class::Infeasible])) {
        check::<5, 0>(seed, class)?;
    }

    #[test]
    fn n5_rows(seed in any::<u64>(), class in class_strategy()) {
        check::<5, 5>(seed, class)?;
    }

    #[test]
    fn n20_box_only(seed in any::<u64>(), class in prop::sample::select(vec![Class::Dense, Class::Degenerate, Class::Infeasible])) {
        check::<20, 0>(seed, class)?;
    }

    #[test]
    fn n20_rows(seed in any::<u64>(), class in class_strategy()) {
        check::<20, 20>(seed, class)?;
    }
}

proptest! {
    #![proptest_config(seeded::config(32))]

    #[test]
    fn n60_rows(seed in any::<u64>(), class in class_strategy()) {
        check::<60, 60>(seed, class)?;
    }
}

/// ADMM answers `Optimal` on nearly all random problems of every class within its default
/// iteration cap (measured: about 99 %; asserted: at least 90 %).
#[test]
fn admm_converges_on_nearly_all_random_problems() {
    fn rate<const N: usize, const M: usize>(class: Class, cases: u64) -> f64 {
        let mut solved = 0;
        for seed in 0..cases {
            let qp = random_qp::<N, M>(seed.wrapping_mul(0x9E37_79B9) + 17, class);
            let mut admm =
                Box::new(AdmmSolver::new(&qp.h, &qp.a, AdmmSettings::default()).unwrap());
            if admm
                .solve(&qp.f, &qp.bounds, None)
                .unwrap()
                .certificate
                .status
                == Status::Optimal
            {
                solved += 1;
            }
        }
        f64::from(solved) / cases as f64
    }
    let rates = [
        rate::<20, 20>(Class::Dense, 40),
        rate::<20, 20>(Class::Degenerate, 40),
        rate::<20, 20>(Class::RateLimited, 40),
        rate::<60, 60>(Class::Dense, 10),
        rate::<60, 60>(Class::Degenerate, 10),
        rate::<60, 60>(Class::RateLimited, 10),
        rate::<60, 60>(Class::Blocks, 10),
    ];
    println!("ADMM solved fractions: {rates:?}");
    for r in rates {
        assert!(r >= 0.9, "{rates:?}");
    }
}

/// The same random problems with the cost scaled by `10^cost` and, separately, the whole
/// problem (bounds and cost) scaled by `10^size`, plus a pair of nearly parallel equality
/// rows at an angle `10^-angle` (met at a known point), in f64 and f32: no rule calls a
/// problem infeasible that clarabel solves (f64; in f32 when the f32 data is feasible by
/// construction), and an `Optimal` answer meets the bounds relative to their size.
#[inline(never)]
fn check_extreme<const N: usize, const M: usize>(
    seed: u64,
    class: Class,
    cost: i32,
    size: i32,
) -> Result<(), TestCaseError> {
    let mut qp = random_qp::<N, M>(seed, class);
    let s = 10f64.powi(size);
    qp.f *= s * 10f64.powi(cost);
    let b = &mut qp.bounds;
    (b.lower, b.upper) = (b.lower * s, b.upper * s);
    (b.row_lower, b.row_upper) = (b.row_lower * s, b.row_upper * s);
    let bound_scale = s * 2.5;
    if class != Class::Infeasible && class != Class::Degenerate {
        // Feasible by construction (an interior point, scaled): never infeasible.
        for selection in [
            Selection::LargestViolation,
            Selection::LargestDistance,
            Selection::LargestDualGain,
        ] {
            let settings = ActiveSetSettings {
                selection,
                ..ActiveSetSettings::default()
            };
            let mut active = ActiveSetSolver::new(&qp.h, &qp.a, settings).expect("valid QP");
            let sol = active.solve(&qp.f, &qp.bounds, None).expect("finite data");
            let status = sol.certificate.status;
            prop_assert_ne!(status, Status::PrimalInfeasible, "{:?}", selection);
            if status == Status::Optimal {
                let v = violation(&qp, &sol.x);
                prop_assert!(v <= 1e-9 * bound_scale, "{selection:?}: violation {v:e}");
            }
            let b32 = Bounds::<f32, N, M>::new(
                to_f32(&qp.bounds.lower),
                to_f32(&qp.bounds.upper),
                to_f32(&qp.bounds.row_lower),
                to_f32(&qp.bounds.row_upper),
            );
            let settings32 = ActiveSetSettings {
                selection,
                ..ActiveSetSettings::default()
            };
            let mut active32 =
                ActiveSetSolver::new(&to_f32(&qp.h), &to_f32(&qp.a), settings32).expect("f32");
            let sol32 = active32.solve(&to_f32(&qp.f), &b32, None).expect("finite");
            if sol32.certificate.status == Status::Optimal {
                let x = sol32.x.map(f64::from);
                let v = violation(&qp, &x);
                // The f32 rounding of the bounds themselves, plus the f32 test.
                prop_assert!(
                    v <= 1e-3 * bound_scale,
                    "f32 {selection:?}: violation {v:e}"
                );
            }
        }
    }
    if cost == 0 {
        // Moderate cost: clarabel's verdict and objective are the reference.
        let reference = clarabel(&qp);
        prop_assume!(
            reference.verdict != Verdict::Other,
            "clarabel: {:?}",
            reference.status
        );
        let mut active =
            ActiveSetSolver::new(&qp.h, &qp.a, ActiveSetSettings::default()).expect("valid QP");
        let sol = active.solve(&qp.f, &qp.bounds, None).expect("finite data");
        match reference.verdict {
            Verdict::Solved => {
                prop_assert_ne!(sol.certificate.status, Status::PrimalInfeasible);
                if sol.certificate.status == Status::Optimal {
                    let own = objective(&qp.h, &qp.f, sol.x.as_slice());
                    // A feasible point no worse than clarabel's, relative to the data's
                    // scale, with clarabel's own absolute gap tolerance (1e-13) allowed
                    // for at tiny scales. (At large scales clarabel's answer is the less
                    // accurate one: it is allowed to be worse than this solver's.)
                    let v = violation(&qp, &sol.x);
                    prop_assert!(v <= 1e-9 * bound_scale, "violation {v:e}");
                    let allowed = 1e-6 * (reference.objective.abs() + s * s) + 1e-12;
                    prop_assert!(
                        own <= reference.objective + allowed,
                        "objective {own} vs {}",
                        reference.objective
                    );
                }
            }
            Verdict::Infeasible => {
                // clarabel decides infeasibility with absolute tolerances, which at scales
                // far from 1 can call a feasible problem infeasible. An `Optimal` answer is
                // then a claim of feasibility: its point must meet every bound, computed
                // here from `x`, which proves clarabel wrong.
                if sol.certificate.status == Status::Optimal {
                    let v = violation(&qp, &sol.x);
                    prop_assert!(
                        size != 0 && v <= 1e-9 * bound_scale,
                        "clarabel: infeasible; this solver: optimal with violation {v:e} at scale 1e{size}"
                    );
                }
            }
            Verdict::Other => {}
        }
    }
    Ok(())
}

/// The case of `n20_tiny_and_huge_scales` where clarabel called a feasible problem at scale
/// 1e6 infeasible (found by that proptest).
#[test]
fn a_feasible_problem_that_clarabel_calls_infeasible_at_a_large_scale() {
    check_extreme::<20, 20>(7224391739953707445, Class::Degenerate, 0, 6).unwrap();
}

fn check_parallel(seed: u64, exponent: f64) -> Result<(), TestCaseError> {
    let angle = 10f64.powf(-exponent);
    let mut rng = crate::common::Rng::new(seed);
    let x0 = SVector::<f64, 4>::from_fn(|_, _| rng.range(-1.0, 1.0));
    let g = SMatrix::<f64, 4, 4>::from_fn(|_, _| rng.range(-1.0, 1.0));
    let h = g.transpose() * g + SMatrix::<f64, 4, 4>::identity();
    let f = SVector::<f64, 4>::from_fn(|_, _| rng.range(-5.0, 5.0));
    let a = SMatrix::<f64, 2, 4>::new(1.0, 0.0, 0.0, 0.0, angle.cos(), angle.sin(), 0.0, 0.0);
    let ax = a * x0;
    let bounds = Bounds::new(SVector::repeat(-10.0), SVector::repeat(10.0), ax, ax);
    for selection in [
        Selection::LargestViolation,
        Selection::LargestDistance,
        Selection::LargestDualGain,
    ] {
        let settings = ActiveSetSettings {
            selection,
            ..ActiveSetSettings::default()
        };
        let mut active = ActiveSetSolver::new(&h, &a, settings).expect("valid QP");
        let sol = active.solve(&f, &bounds, None).expect("finite data");
        prop_assert_ne!(
            sol.certificate.status,
            Status::PrimalInfeasible,
            "{:?}",
            selection
        );
    }
    Ok(())
}

proptest! {
    // clarabel gives up on some problems at extreme scales: up to 12 of the 48 cases may be
    // discarded here (measured 2 to 9 over eleven seeds; one in eight elsewhere).
    #![proptest_config(ProptestConfig { max_global_rejects: 12, ..seeded::config(48) })]

    #[test]
    fn n20_extreme_costs(seed in any::<u64>(), class in class_strategy(), cost in 0i32..=18) {
        check_extreme::<20, 20>(seed, class, cost, 0)?;
    }

    #[test]
    fn n20_full_working_sets(seed in any::<u64>(), cost in 0i32..=3) {
        // Costs that push the optimum to a vertex: N of the 2N constraints active.
        check_extreme::<20, 40>(seed, Class::Dense, cost, 0)?;
    }

    /// clarabel gives up (insufficient progress, or a dual infeasibility it should not find)
    /// on 3 of the 48 cases of the default seed, which are discarded; more than 12 fail the
    /// test.
    #[test]
    fn n20_tiny_and_huge_scales(seed in any::<u64>(), class in class_strategy(), size in -8i32..=8) {
        check_extreme::<20, 20>(seed, class, 0, size)?;
    }

    #[test]
    fn nearly_parallel_rows(seed in any::<u64>(), exponent in 4.0f64..12.0) {
        check_parallel(seed, exponent)?;
    }
}
