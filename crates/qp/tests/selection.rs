#![allow(clippy::expect_used, clippy::unwrap_used, clippy::panic)]
//! The dual-gain rule against the largest-violation rule on problems whose working set
//! fills (dense rows: a third of the problems end with as many active constraints as
//! variables) or meets constraints that depend on the active ones (rate rows `x_i − x_{i−1}`
//! with both bounds active): the default rule stays within 1.2 times the iterations of
//! the largest-violation rule in total, and under the default cap on every problem.
//!
//! The iteration counts are printed: `cargo test -p kestrel-qp --release --test selection
//! -- --nocapture`.

mod common;

use common::{Class, random_qp};
use kestrel_qp::{ActiveSetSettings, ActiveSetSolver, QpSolver, Selection};

/// Totals over 30 seeded problems: iterations under the largest-violation and the default
/// rule, and the number of problems whose optimal working set is full.
fn totals<const M: usize>(class: Class) -> (usize, usize, usize) {
    let cap = ActiveSetSettings::<f64>::default().max_iterations;
    let (mut violation, mut default, mut full) = (0, 0, 0);
    for seed in 0..30 {
        let qp = random_qp::<60, M>(seed, class);
        let mut counts = [0; 2];
        for (count, selection) in counts
            .iter_mut()
            .zip([Selection::LargestViolation, Selection::default()])
        {
            let settings = ActiveSetSettings {
                selection,
                ..ActiveSetSettings::default()
            };
            let mut solver = Box::new(ActiveSetSolver::new(&qp.h, &qp.a, settings).unwrap());
            let sol = solver.solve(&qp.f, &qp.bounds, None).unwrap();
            assert!(
                sol.is_optimal(),
                "{class:?} x {M}, seed {seed}, {selection:?}: {:?} after {}",
                sol.certificate.status,
                sol.certificate.iterations
            );
            if selection == Selection::default() {
                assert!(sol.certificate.iterations < cap, "seed {seed}");
            }
            if sol.certificate.working_set.len() == 60 {
                full += 1;
            }
            *count = sol.certificate.iterations;
        }
        violation += counts[0];
        default += counts[1];
    }
    (violation, default, full / 2)
}

#[test]
fn the_dual_gain_rule_stays_near_the_violation_rule_on_full_working_sets() {
    std::thread::Builder::new()
        .stack_size(64 << 20)
        .spawn(|| {
            for (name, (violation, default, full)) in [
                ("dense 60 x 60", totals::<60>(Class::Dense)),
                ("dense 60 x 90", totals::<90>(Class::Dense)),
                ("rate-limited 60 x 60", totals::<60>(Class::RateLimited)),
            ] {
                println!(
                    "{name}: largest violation {violation}, dual gain {default} iterations \
                     ({full} of 30 with a full working set)"
                );
                assert!(
                    5 * default <= 6 * violation,
                    "{name}: {default} against {violation}"
                );
            }
        })
        .unwrap()
        .join()
        .unwrap();
}
