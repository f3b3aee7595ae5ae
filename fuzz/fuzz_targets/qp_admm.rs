//! The ADMM solver of kestrel-qp on arbitrary problem data and bounds: no panic, the
//! iteration cap holds, `Err` only for non-finite data, the returned point always within
//! the simple bounds (when they are consistent), and `Optimal` ⇒ small KKT residuals.
#![no_main]

use kestrel_fuzz::{Bytes, Method, QpCase, check_solution};
use kestrel_qp::{AdmmSettings, AdmmSolver, QpSolver};
use libfuzzer_sys::fuzz_target;

fn run<const N: usize, const M: usize>(bytes: &mut Bytes<'_>) {
    let case = QpCase::<N, M>::decode(bytes);
    let mut settings = AdmmSettings::default();
    // Fewer iterations than the default keep the executions fast; the cap is what is tested.
    settings.max_iterations = 1000;
    let Ok(mut solver) = AdmmSolver::new(&case.h, &case.a, settings) else {
        return;
    };
    for (f, warm) in [(case.f, false), (case.f2, true)] {
        let warm_start = case.warm.filter(|_| warm);
        match solver.solve(&f, &case.bounds, warm_start.as_ref()) {
            // ADMM's tolerances are relative 1e-6 (OSQP's tests); its certificate is of the
            // projected point.
            Ok(sol) => check_solution(&case, &f, sol, Method::Admm, settings.max_iterations, 1e-4),
            Err(e) => assert!(
                !case.data_finite(&f),
                "Err({e:?}) on finite data\n{case:#?}"
            ),
        }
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
