//! The dual active-set solver of kestrel-qp on arbitrary problem data, bounds and warm
//! starts: no panic, the iteration cap holds, `Err` only for non-finite data, and an
//! `Optimal` answer has small KKT residuals. Two sizes: more variables than rows, and
//! more rows than variables (degenerate working sets).
#![no_main]

use kestrel_fuzz::{Bytes, Method, QpCase, check_solution};
use kestrel_qp::{ActiveSetSettings, ActiveSetSolver, QpSolver};
use libfuzzer_sys::fuzz_target;

fn run<const N: usize, const M: usize>(bytes: &mut Bytes<'_>) {
    let case = QpCase::<N, M>::decode(bytes);
    let settings = ActiveSetSettings::default();
    let Ok(mut solver) = ActiveSetSolver::new(&case.h, &case.a, settings) else {
        return;
    };
    for f in [case.f, case.f2] {
        match solver.solve(&f, &case.bounds, case.warm.as_ref()) {
            Ok(sol) => {
                check_solution(
                    &case,
                    &f,
                    sol,
                    Method::ActiveSet,
                    settings.max_iterations,
                    1e-7,
                );
            }
            Err(e) => assert!(
                !case.data_finite(&f),
                "Err({e:?}) on finite data\n{case:#?}"
            ),
        }
    }
    // Warm start from the last answer, as the MPC does every tick.
    let warm = solver.solution().certificate.working_set;
    if let Ok(sol) = solver.solve(&case.f, &case.bounds, Some(&warm)) {
        check_solution(
            &case,
            &case.f,
            sol,
            Method::ActiveSet,
            settings.max_iterations,
            1e-7,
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
