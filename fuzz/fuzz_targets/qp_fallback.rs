//! The composed solver of kestrel-qp (active set, ADMM when it cannot finish) on arbitrary
//! data: no panic, both iteration caps hold, `Optimal` ⇒ small KKT residuals, and when the
//! active set and ADMM (run on their own) both claim `Optimal` they agree on the objective
//! (the problems are strictly convex, so the optimum is unique).
#![no_main]

use kestrel_fuzz::{Bytes, Method, QpCase, check_solution};
use kestrel_qp::{
    ActiveSetSettings, ActiveSetSolver, AdmmSolver, FallbackSettings, FallbackSolver, QpSolver,
    SolverKind, Status,
};
use libfuzzer_sys::fuzz_target;

fn run<const N: usize, const M: usize>(bytes: &mut Bytes<'_>) {
    let case = QpCase::<N, M>::decode(bytes);
    let mut settings = FallbackSettings::default();
    // A small active-set cap makes the fallback path common.
    settings.active_set = ActiveSetSettings {
        max_iterations: 1 + usize::from(bytes.u8() % 16),
        ..ActiveSetSettings::default()
    };
    settings.admm.max_iterations = 1000;
    let Ok(mut solver) = FallbackSolver::new(&case.h, &case.a, settings) else {
        return;
    };
    let f = case.f;
    let sol = match solver.solve(&f, &case.bounds, case.warm.as_ref()) {
        Ok(sol) => *sol,
        Err(e) => {
            assert!(
                !case.data_finite(&f),
                "Err({e:?}) on finite data\n{case:#?}"
            );
            return;
        }
    };
    let (primary_status, primary_iterations) = solver.primary_outcome();
    assert!(primary_iterations <= settings.active_set.max_iterations);
    let (method, cap, tol) = match sol.certificate.solver {
        SolverKind::Admm => {
            assert!(
                matches!(
                    primary_status,
                    Status::MaxIterations | Status::NumericalError
                ),
                "ADMM answered after the active set ended with {primary_status:?}"
            );
            (Method::Admm, settings.admm.max_iterations, 1e-4)
        }
        _ => (Method::ActiveSet, settings.active_set.max_iterations, 1e-7),
    };
    check_solution(&case, &f, &sol, method, cap, tol);

    // Cross-check the two methods when both claim the optimum.
    let (Ok(mut active), Ok(mut admm)) = (
        ActiveSetSolver::new(&case.h, &case.a, ActiveSetSettings::default()),
        AdmmSolver::new(&case.h, &case.a, settings.admm),
    ) else {
        return;
    };
    let (Ok(a), Ok(b)) = (
        active.solve(&f, &case.bounds, None),
        admm.solve(&f, &case.bounds, None),
    ) else {
        return;
    };
    // A gross disagreement (1 %) means one of them is wrong; ADMM's own tolerance (1e-6
    // relative on residuals, not on x) allows objective differences of order 1e-3 here.
    // ADMM may also stop slightly outside the feasible set, which can lower its objective
    // below the optimum by up to ‖y*‖₁ times its violation (y*: the exact multipliers).
    if a.is_optimal() && b.is_optimal() {
        let (ja, jb) = (a.certificate.objective, b.certificate.objective);
        let scale = 1.0 + ja.abs().max(jb.abs());
        let multipliers = a.row_duals.abs().sum() + a.bound_duals.abs().sum();
        let slack = multipliers * b.certificate.residuals.primal;
        assert!(
            (ja - jb).abs() <= 1e-2 * scale + slack,
            "active set and ADMM disagree: objective {ja} vs {jb}\nx_as = {:?}\nx_admm = {:?}\n{case:#?}",
            a.x.as_slice(),
            b.x.as_slice()
        );
    }
}

fuzz_target!(|data: &[u8]| {
    let mut bytes = Bytes::new(data);
    if bytes.u8() & 1 == 0 {
        run::<6, 4>(&mut bytes);
    } else {
        run::<3, 7>(&mut bytes);
    }
});
