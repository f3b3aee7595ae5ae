//! Criterion benchmarks of the MPC QP solvers and the control ticks.
//!
//! - `qp-soft/PATH/CLASS`, `qp-stiff/PATH/CLASS`: one QP solve per iteration, cycling
//!   through the instances of the class of the seeded corpus (`kestrel_bench`); class e is
//!   taken in order, so the warm paths see the sequence the MPC sees. PATH is `floor`
//!   (forming `f` and one product with the precomputed `−H⁻¹`), `as-cold`, `as-warm`,
//!   `admm`, `composed`, `composed-warm`, `structured-cold`, `structured-warm` and
//!   `clarabel` (kept solver, `update_q` / `update_b`).
//! - `tick/outer-f64`, `tick/outer-f32` (MPC step + flatness map, warm, over the
//!   closed-loop sequence) and `tick/inner-f64`, `tick/inner-f32` (ASMC step).
//!
//! Criterion reports means; the per-instance median and **worst** case come from
//! `cargo xtask bench-report` (docs/benchmarks.md). Setup (choosing the next instance,
//! building solvers and corpora) is outside the timed region.
//!
//! `cargo bench --bench timing -- qp-soft/as-cold` runs a subset.

// Benchmark setup aborts the run on a failure: unwrap is the intended behaviour here.
#![allow(clippy::unwrap_used)]

use std::hint::black_box;
use std::time::Duration;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use kestrel_bench::corpus::{Class, Corpus, CorpusConfig, HORIZON, Instance, NV, Weighting};
use kestrel_bench::oracle::{ClarabelQp, timing_settings};
use kestrel_bench::split::SplitQp;
use kestrel_mpc::{Flatness, FlatnessSettings, PaperMpc, ReferencePreview, TranslationalState};
use kestrel_qp::{
    ActiveSetSettings, ActiveSetSolver, AdmmSettings, AdmmSolver, FallbackSettings, FallbackSolver,
    QpSolver, Solution, WorkingSet,
};
use nalgebra::{RealField, Vector3};

/// Cycles through `len` instances: the setup of `iter_batched`.
struct Cycle {
    next: usize,
    len: usize,
}

impl Cycle {
    fn new(len: usize) -> Self {
        Self { next: 0, len }
    }

    fn step(&mut self) -> usize {
        let i = self.next;
        self.next = (self.next + 1) % self.len.max(1);
        i
    }
}

fn corpora() -> Vec<Corpus> {
    Weighting::ALL
        .iter()
        .map(|w| Corpus::generate(*w, &CorpusConfig::default()).unwrap())
        .collect()
}

fn next_warm(solution: &Solution<f64, NV, NV>) -> Option<WorkingSet<NV, NV>> {
    solution.is_optimal().then(|| {
        kestrel_mpc::dense::shifted_working_set::<HORIZON, NV>(&solution.certificate.working_set)
    })
}

fn cold<S: QpSolver<f64, NV, NV>>(
    c: &mut Criterion,
    id: String,
    instances: &[Instance],
    solver: &mut S,
) {
    let mut cycle = Cycle::new(instances.len());
    c.bench_function(&id, |b| {
        b.iter_batched(
            || &instances[cycle.step()],
            |i| {
                solver
                    .solve(black_box(&i.linear), black_box(&i.bounds), None)
                    .map(|s| s.x[0])
            },
            BatchSize::SmallInput,
        )
    });
}

fn warm<S: QpSolver<f64, NV, NV>>(
    c: &mut Criterion,
    id: String,
    instances: &[Instance],
    solver: &mut S,
) {
    let mut cycle = Cycle::new(instances.len());
    let mut warm_start: Option<WorkingSet<NV, NV>> = None;
    c.bench_function(&id, |b| {
        b.iter_batched(
            || &instances[cycle.step()],
            |i| {
                let solution = solver
                    .solve(
                        black_box(&i.linear),
                        black_box(&i.bounds),
                        warm_start.as_ref(),
                    )
                    .copied();
                if let Ok(s) = &solution {
                    warm_start = next_warm(s);
                }
                solution.map(|s| s.x[0])
            },
            BatchSize::SmallInput,
        )
    });
}

fn qp_benches(c: &mut Criterion) {
    for corpus in corpora() {
        let w = corpus.weighting.id();
        let (h, a) = (&corpus.hessian, &corpus.rate_matrix);
        let mut active_set = ActiveSetSolver::new(h, a, ActiveSetSettings::default()).unwrap();
        let mut admm = AdmmSolver::new(h, a, AdmmSettings::default()).unwrap();
        let mut composed = FallbackSolver::new(h, a, FallbackSettings::default()).unwrap();
        let mut structured =
            SplitQp::new(corpus.mpc.condensing(), FallbackSettings::default()).unwrap();
        let mut clarabel = ClarabelQp::<NV, NV>::new(h, a, timing_settings()).unwrap();
        let neg_inverse = -h.try_inverse().unwrap();
        let condensing = corpus.mpc.condensing();
        for class in Class::ALL {
            let instances = corpus.class(class);
            let k = class.id();
            let mut cycle = Cycle::new(instances.len());
            c.bench_function(&format!("qp-{w}/floor/{k}"), |b| {
                b.iter_batched(
                    || &instances[cycle.step()],
                    |i| {
                        let (f, _) = condensing.linear_term::<NV>(
                            black_box(&i.state),
                            black_box(&i.preview),
                            black_box(&i.last_acceleration),
                        );
                        neg_inverse * f
                    },
                    BatchSize::SmallInput,
                )
            });
            cold(c, format!("qp-{w}/as-cold/{k}"), instances, &mut active_set);
            cold(c, format!("qp-{w}/admm/{k}"), instances, &mut admm);
            cold(c, format!("qp-{w}/composed/{k}"), instances, &mut composed);
            cold(
                c,
                format!("qp-{w}/structured-cold/{k}"),
                instances,
                &mut structured,
            );
            if class == Class::ClosedLoop {
                warm(c, format!("qp-{w}/as-warm/{k}"), instances, &mut active_set);
                warm(
                    c,
                    format!("qp-{w}/composed-warm/{k}"),
                    instances,
                    &mut composed,
                );
                warm(
                    c,
                    format!("qp-{w}/structured-warm/{k}"),
                    instances,
                    &mut structured,
                );
            }
            let mut cycle = Cycle::new(instances.len());
            c.bench_function(&format!("qp-{w}/clarabel/{k}"), |b| {
                b.iter_batched(
                    || &instances[cycle.step()],
                    |i| {
                        clarabel
                            .solve(black_box(&i.linear), black_box(&i.bounds))
                            .map(|s| s.x[0])
                    },
                    BatchSize::SmallInput,
                )
            });
        }
    }
}

/// The closed-loop inputs of the outer and inner ticks, in `T`.
struct TickInputs<T: RealField + Copy> {
    translational: TranslationalState<T>,
    last: Vector3<T>,
    preview: ReferencePreview<T, HORIZON>,
    attitude: Vector3<T>,
    body_rate: Vector3<T>,
    attitude_reference: kestrel_asmc::AttitudeReference<T>,
}

fn tick_inputs<T: RealField + Copy>(corpus: &Corpus) -> Vec<TickInputs<T>> {
    let c = |v: &Vector3<f64>| -> Vector3<T> { v.map(|x| nalgebra::convert::<f64, T>(x)) };
    corpus
        .closed_loop
        .ticks
        .iter()
        .map(|t| TickInputs {
            translational: TranslationalState::new(c(&t.state.position), c(&t.state.velocity)),
            last: c(&t.last_acceleration),
            preview: ReferencePreview::from_fn(|i| {
                (c(&t.preview.position[i]), c(&t.preview.velocity[i]))
            }),
            attitude: c(&t.state.attitude),
            body_rate: c(&t.state.body_rate),
            attitude_reference: kestrel_asmc::AttitudeReference::new(
                c(&t.attitude_reference.attitude),
                c(&t.attitude_reference.euler_rate),
            ),
        })
        .collect()
}

fn tick_benches_for<T: RealField + Copy>(c: &mut Criterion, corpus: &Corpus, scalar: &str) {
    let settings = kestrel::CascadeSettings::<T>::paper(kestrel::ControllerKind::Asmc);
    let mut mpc = Box::new(PaperMpc::<T>::new(corpus.weighting.mpc_settings::<T>()).unwrap());
    let mut flatness = Flatness::new(FlatnessSettings {
        mass: settings.vehicle.mass,
        gravity: settings.vehicle.gravity,
        sample_time: settings.mpc.sample_time,
        ..settings.flatness
    })
    .unwrap();
    let mut attitude =
        kestrel_asmc::AttitudeController::new(settings.attitude, settings.vehicle.inertia).unwrap();
    let dt = settings.inner_period();
    let inputs = tick_inputs::<T>(corpus);
    let zero = T::zero();
    let mut cycle = Cycle::new(inputs.len());
    c.bench_function(&format!("tick/outer-{scalar}"), |b| {
        b.iter_batched(
            || &inputs[cycle.step()],
            |i| {
                let acceleration = match mpc.step(&i.translational, &i.last, &i.preview) {
                    Ok(out) => out.acceleration,
                    Err(fault) => fault.safe_acceleration,
                };
                flatness.map(&acceleration, zero, zero).map(|r| r.roll)
            },
            BatchSize::SmallInput,
        )
    });
    let mut cycle = Cycle::new(inputs.len());
    c.bench_function(&format!("tick/inner-{scalar}"), |b| {
        b.iter_batched(
            || &inputs[cycle.step()],
            |i| {
                attitude
                    .step(i.attitude, i.body_rate, &i.attitude_reference, dt)
                    .torque
            },
            BatchSize::SmallInput,
        )
    });
}

fn tick_benches(c: &mut Criterion) {
    let mut config = CorpusConfig::small(7);
    config.closed_loop_duration = None;
    let corpus = Corpus::generate(Weighting::Soft, &config).unwrap();
    tick_benches_for::<f64>(c, &corpus, "f64");
    tick_benches_for::<f32>(c, &corpus, "f32");
}

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .sample_size(20)
}

criterion_group! {
    name = benches;
    config = config();
    targets = tick_benches, qp_benches
}
criterion_main!(benches);
