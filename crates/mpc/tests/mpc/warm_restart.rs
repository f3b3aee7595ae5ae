//! The active set's restart from a wrong warm working set, on the MPC's own problems: the
//! dense 60-variable condensed QP ([`Mpc::condensed_qp`](kestrel_mpc::Mpc::condensed_qp))
//! and the 20-variable problem of one axis. A warm set taken from the same tick with the
//! linear term flipped costs no more than a cold start; warm starts from the previous
//! tick's set along a closed-loop flight cost no more than before the restart existed.
//!
//! The iteration counts are printed: `cargo test -p kestrel-mpc --release --test
//! mpc warm_restart -- --nocapture`.

use crate::common::with_large_stack;
use kestrel_mpc::condense::Axis;
use kestrel_mpc::{MpcSettings, PaperMpc, ReferencePreview, TranslationalState};
use kestrel_qp::{ActiveSetSettings, ActiveSetSolver, Bounds, QpSolver, Selection, WorkingSet};
use nalgebra::{SMatrix, SVector, Vector3};

const N: usize = 20;
const NV: usize = 60;

/// SplitMix64, uniform in `[-r, r)` per component.
struct Rng(u64);

impl Rng {
    fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    fn v3(&mut self, r: f64) -> Vector3<f64> {
        Vector3::from_fn(|_, _| r * (2.0 * self.unit() - 1.0))
    }
}

fn settings(selection: Selection) -> ActiveSetSettings<f64> {
    ActiveSetSettings {
        selection,
        ..ActiveSetSettings::default()
    }
}

/// Iterations `(cold, warm with the wrong set's factors held, warm loaded)` for the
/// problem `(f, bounds)` and the wrong set of `(−f, bounds)`.
fn flipped<const K: usize>(
    h: &SMatrix<f64, K, K>,
    a: &SMatrix<f64, K, K>,
    selection: Selection,
    f: &SVector<f64, K>,
    bounds: &Bounds<f64, K, K>,
) -> [usize; 3] {
    let mut solver = Box::new(ActiveSetSolver::new(h, a, settings(selection)).unwrap());
    let wrong = solver
        .solve(&-f, bounds, None)
        .unwrap()
        .certificate
        .working_set;
    let held = *solver.solve(f, bounds, Some(&wrong)).unwrap();
    let cold = *solver.solve(f, bounds, None).unwrap();
    let mut fresh = Box::new(ActiveSetSolver::new(h, a, settings(selection)).unwrap());
    let loaded = *fresh.solve(f, bounds, Some(&wrong)).unwrap();
    for s in [&held, &cold, &loaded] {
        assert!(s.is_optimal());
        assert!((s.x - cold.x).amax() < 1e-8);
    }
    [cold, held, loaded].map(|s| s.certificate.iterations)
}

/// The MPC of the paper with position weight `weight`, its dense matrices and the x
/// axis's matrices.
struct Problems {
    mpc: PaperMpc<f64>,
    h: SMatrix<f64, NV, NV>,
    a: SMatrix<f64, NV, NV>,
    hx: SMatrix<f64, N, N>,
    ax: SMatrix<f64, N, N>,
}

impl Problems {
    fn new(weight: f64) -> Self {
        let mpc = PaperMpc::<f64>::new(MpcSettings {
            position_weight: [weight; 3],
            ..MpcSettings::default()
        })
        .unwrap();
        let (h, a) = (mpc.hessian::<NV>(), mpc.rate_matrix::<NV>());
        let hx = mpc.condensing().axis_hessian(Axis::X);
        let ax = mpc.condensing().axis_rate_matrix();
        Self { mpc, h, a, hx, ax }
    }

    /// The dense QP and the x axis's QP of one tick.
    #[allow(clippy::type_complexity)]
    fn tick(
        &self,
        state: &TranslationalState<f64>,
        last: &Vector3<f64>,
        preview: &ReferencePreview<f64, N>,
    ) -> (
        (SVector<f64, NV>, Bounds<f64, NV, NV>),
        (SVector<f64, N>, Bounds<f64, N, N>),
    ) {
        let qp = self.mpc.condensed_qp::<NV>(state, last, preview).unwrap();
        let b = qp.bounds;
        let dense = (
            qp.linear,
            Bounds::new(b.lower, b.upper, b.row_lower, b.row_upper),
        );
        let condensing = self.mpc.condensing();
        let s = self.mpc.settings();
        let (fx, _) = condensing.axis_linear_term(Axis::X, state, preview, last);
        let b = condensing.axis_bounds(
            s.acceleration_min[0],
            s.acceleration_max[0],
            s.increment_limit()[0],
            last[0],
        );
        let axis = (fx, Bounds::new(b.lower, b.upper, b.row_lower, b.row_upper));
        (dense, axis)
    }
}

#[test]
fn a_flipped_warm_set_costs_no_more_than_a_cold_start() {
    with_large_stack(|| {
        for selection in [Selection::LargestViolation, Selection::LargestDualGain] {
            let (mut dense, mut axis) = ([0; 3], [0; 3]);
            let mut rng = Rng(1);
            for weight in [10.0, 100.0] {
                let p = Problems::new(weight);
                let preview = ReferencePreview::hold(Vector3::zeros());
                for _ in 0..20 {
                    let state = TranslationalState::new(rng.v3(5.0), rng.v3(3.0));
                    let last = rng.v3(5.0);
                    let ((f, b), (fx, bx)) = p.tick(&state, &last, &preview);
                    let d = flipped(&p.h, &p.a, selection, &f, &b);
                    let x = flipped(&p.hx, &p.ax, selection, &fx, &bx);
                    for k in 0..3 {
                        dense[k] += d[k];
                        axis[k] += x[k];
                    }
                }
            }
            for (name, [cold, held, loaded], size) in [("dense", dense, NV), ("axis", axis, N)] {
                println!(
                    "{selection:?}, {name} ({size} variables), 40 ticks: cold {cold}, warm from \
                     the flipped tick's set {held} (factors held), {loaded} (loaded)"
                );
                assert!(held <= cold + cold / 20, "held {held}, cold {cold}");
                assert!(loaded <= cold + 40 * size, "loaded {loaded}, cold {cold}");
            }
        }
    });
}

/// Total iterations of closed-loop flights (a reference step half way), each tick warm
/// started from the previous tick's set, dense and per axis.
fn flights(selection: Selection) -> (usize, usize) {
    let (mut dense, mut axis) = (0, 0);
    let mut rng = Rng(2);
    for weight in [10.0, 100.0] {
        let p = Problems::new(weight);
        let ts = p.mpc.settings().sample_time;
        for _ in 0..4 {
            let mut state = TranslationalState::new(rng.v3(4.0), rng.v3(1.0));
            let mut last = Vector3::zeros();
            let mut solver =
                Box::new(ActiveSetSolver::new(&p.h, &p.a, settings(selection)).unwrap());
            let mut axis_solver = ActiveSetSolver::new(&p.hx, &p.ax, settings(selection)).unwrap();
            let mut ws: Option<WorkingSet<NV, NV>> = None;
            let mut axis_ws: Option<WorkingSet<N, N>> = None;
            for tick in 0..60 {
                let target = if tick < 30 {
                    Vector3::zeros()
                } else {
                    Vector3::new(3.0, -3.0, 2.0)
                };
                let preview = ReferencePreview::hold(target);
                let ((f, b), (fx, bx)) = p.tick(&state, &last, &preview);
                let warm = *solver.solve(&f, &b, ws.as_ref()).unwrap();
                let warm_axis = *axis_solver.solve(&fx, &bx, axis_ws.as_ref()).unwrap();
                assert!(warm.is_optimal() && warm_axis.is_optimal());
                dense += warm.certificate.iterations;
                axis += warm_axis.certificate.iterations;
                ws = Some(warm.certificate.working_set);
                axis_ws = Some(warm_axis.certificate.working_set);
                for k in 0..3 {
                    let u = warm.x[k * N];
                    state.position[k] += ts * state.velocity[k] + 0.5 * ts * ts * u;
                    state.velocity[k] += ts * u;
                    last[k] = u;
                }
            }
        }
    }
    (dense, axis)
}

#[test]
fn warm_starts_from_the_previous_tick_keep_their_cost() {
    with_large_stack(|| {
        // The totals before the active set restarted from wrong warm sets.
        for (selection, was_dense, was_axis) in [
            (Selection::LargestViolation, 3038, 833),
            (Selection::LargestDualGain, 2968, 799),
        ] {
            let (dense, axis) = flights(selection);
            println!("{selection:?}, 8 flights of 60 ticks, warm: dense {dense}, axis {axis}");
            assert!(dense <= was_dense, "dense {dense} > {was_dense}");
            assert!(axis <= was_axis, "axis {axis} > {was_axis}");
        }
    });
}
