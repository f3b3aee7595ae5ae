//! The per-instance timing harness.
//!
//! Every instance is solved several times by each path and the **minimum** is its time
//! (the least disturbed run on a shared machine); the statistics over a class are then
//! taken over those per-instance minima. [`run_paths`] repeats back to back; the report
//! instead runs every path once per round over several rounds and keeps the per-instance
//! minimum with [`merge_min`], so that all paths see the same mix of machine load.
//!
//! Setup (building solvers, cloning the warm state, copying answers, computing errors) is
//! outside the timed region, which holds only the call under test. Each path starts each
//! class with one untimed solve of the class' first instance (a warm-up), so that the
//! first timed instance does not carry the cost of loading the path's code and data into
//! the caches after the previous path.
//!
//! Warm paths run class e in order, as the MPC does: each instance starts from the solver
//! state the previous instance left (cloned afresh for every repeat, so every repeat sees
//! the same start) with the previous answer's working set, unchanged: the MPC's default
//! warm start ([`kestrel_mpc::WarmStart::PreviousWorkingSet`]).

use std::hint::black_box;
use std::time::Instant;

use kestrel_mpc::{Flatness, FlatnessSettings, PaperMpc, TranslationalState};
use kestrel_qp::{
    ActiveSetSettings, ActiveSetSolver, AdmmSettings, AdmmSolver, Bounds, FallbackSettings,
    FallbackSolver, QpSolver, Selection, Solution, SolverKind, Status, WorkingSet,
};
use nalgebra::{RealField, Vector3};

use crate::corpus::{Class, Corpus, HORIZON, Instance, NV, Weighting};
use crate::error::BenchError;
use crate::oracle::{ClarabelQp, reference_settings, timing_settings};
use crate::split::SplitQp;

/// What is timed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Path {
    /// The unconstrained floor: forming `f` (`Condensing::linear_term`) and one product
    /// with the precomputed dense `−H⁻¹` (60 × 60).
    Floor,
    /// Dense 60-variable dual active set, cold.
    ActiveSetCold,
    /// Dense active set warm started from the previous working set (class e).
    ActiveSetWarm,
    /// Dense ADMM, cold.
    Admm,
    /// Dense composed solver (active set, ADMM on a cap), cold.
    Composed,
    /// Dense composed solver warm started from the previous working set (class e).
    ComposedWarm,
    /// Structured path (three 20-variable composed solvers), cold.
    StructuredCold,
    /// Structured path warm started per axis, as `kestrel_mpc::PaperMpc` runs it (class e):
    /// the MPC's own [`kestrel_mpc::AxisQp`]s behind [`SplitQp`].
    StructuredWarm,
    /// Forming the QP (`Mpc::condensed_qp`: `f` and bounds) plus the structured warm
    /// solve: the best path's whole QP tick, comparable with the floor (class e).
    StructuredWarmTick,
    /// clarabel 0.11, kept solver with `update_q` / `update_b`, default tolerances.
    Clarabel,
}

impl Path {
    /// Every path, in table order.
    pub const ALL: [Self; 10] = [
        Self::Floor,
        Self::ActiveSetCold,
        Self::ActiveSetWarm,
        Self::Admm,
        Self::Composed,
        Self::ComposedWarm,
        Self::StructuredCold,
        Self::StructuredWarm,
        Self::StructuredWarmTick,
        Self::Clarabel,
    ];

    /// Short name used in tables and benchmark ids.
    pub fn id(self) -> &'static str {
        match self {
            Self::Floor => "floor",
            Self::ActiveSetCold => "as-cold",
            Self::ActiveSetWarm => "as-warm",
            Self::Admm => "admm",
            Self::Composed => "composed",
            Self::ComposedWarm => "composed-warm",
            Self::StructuredCold => "structured-cold",
            Self::StructuredWarm => "structured-warm",
            Self::StructuredWarmTick => "structured-warm+qp",
            Self::Clarabel => "clarabel",
        }
    }

    /// Whether the path needs the ordered sequence of class e.
    pub fn is_warm(self) -> bool {
        matches!(
            self,
            Self::ActiveSetWarm
                | Self::ComposedWarm
                | Self::StructuredWarm
                | Self::StructuredWarmTick
        )
    }

    /// Whether the path runs on `class`.
    pub fn runs_on(self, class: Class) -> bool {
        !self.is_warm() || class == Class::ClosedLoop
    }

    /// Whether the path solves the constrained QP (the floor does not).
    pub fn is_solver(self) -> bool {
        self != Self::Floor
    }

    /// Whether the path is Kestrel's active set (alone, composed or structured), which must
    /// meet the 1e-9 accuracy goal.
    pub fn is_exact(self) -> bool {
        !matches!(self, Self::Floor | Self::Admm | Self::Clarabel)
    }
}

/// One timed instance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Instance index within its class.
    pub index: usize,
    /// Minimum over the repeats, ns.
    pub time_ns: f64,
    /// Iterations of the answering method (clarabel: interior-point iterations).
    pub iterations: usize,
    /// `½ xᵀHx + fᵀx` at the returned point (NaN for the floor).
    pub objective: f64,
    /// Largest bound or rate-row violation at the returned point (NaN for the floor).
    pub violation: f64,
    /// Status of the answer (`optimal`, `max-iterations`, ...).
    pub status: &'static str,
    /// The active set hit its iteration cap (or failed) on this instance.
    pub active_set_capped: bool,
    /// ADMM answered (composed paths).
    pub fallback_answered: bool,
}

/// All samples of one path on one class.
#[derive(Debug, Clone, PartialEq)]
pub struct PathRun {
    /// The path.
    pub path: Path,
    /// The class.
    pub class: Class,
    /// One sample per instance, in order.
    pub samples: Vec<Sample>,
}

/// The accuracy reference of one instance: clarabel with tight tolerances (not timed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceAnswer {
    /// Objective at clarabel's point, recomputed as `½ xᵀHx + fᵀx`.
    pub objective: f64,
    /// clarabel reported `Solved` or `AlmostSolved`.
    pub solved: bool,
    /// Bound violation of clarabel's point.
    pub violation: f64,
}

/// Every path on every class of one corpus.
#[derive(Debug, Clone, PartialEq)]
pub struct CorpusResults {
    /// The weighting of the corpus.
    pub weighting: Weighting,
    /// The reference answers, aligned with `Corpus::instances`.
    pub reference: Vec<ReferenceAnswer>,
    /// One run per (path, class).
    pub runs: Vec<PathRun>,
}

/// Times `run` `repeats` times, returning the minimum in ns and the last result.
fn timed<R>(repeats: usize, mut run: impl FnMut() -> R) -> (f64, R) {
    let t0 = Instant::now();
    let mut result = black_box(run());
    let mut best = t0.elapsed().as_nanos() as f64;
    for _ in 1..repeats {
        let t0 = Instant::now();
        result = black_box(run());
        best = best.min(t0.elapsed().as_nanos() as f64);
    }
    (best, result)
}

/// Times `run` on a fresh clone of `start` `repeats` times; returns the minimum in ns, the
/// state after the last repeat and its result.
fn timed_from<S: Clone, R>(
    repeats: usize,
    start: &S,
    mut run: impl FnMut(&mut S) -> R,
) -> (f64, S, R) {
    let mut state = start.clone();
    let t0 = Instant::now();
    let mut result = black_box(run(&mut state));
    let mut best = t0.elapsed().as_nanos() as f64;
    for _ in 1..repeats {
        state = start.clone();
        let t0 = Instant::now();
        result = black_box(run(&mut state));
        best = best.min(t0.elapsed().as_nanos() as f64);
    }
    (best, state, result)
}

fn status_name(status: Status) -> &'static str {
    match status {
        Status::Optimal => "optimal",
        Status::MaxIterations => "max-iterations",
        Status::PrimalInfeasible => "infeasible",
        Status::NumericalError => "numerical-error",
        _ => "other",
    }
}

/// The warm start the MPC passes next by default: the working set of a usable answer.
fn next_warm_start(solution: &Solution<f64, NV, NV>) -> Option<WorkingSet<NV, NV>> {
    let usable = solution.x.iter().all(|v| v.is_finite())
        && !matches!(
            solution.certificate.status,
            Status::NumericalError | Status::PrimalInfeasible
        );
    usable.then_some(solution.certificate.working_set)
}

fn bounds_of(qp: &kestrel_mpc::CondensedQp<f64, NV>) -> Bounds<f64, NV, NV> {
    let b = qp.bounds;
    Bounds::new(b.lower, b.upper, b.row_lower, b.row_upper)
}

struct Runner<'a> {
    corpus: &'a Corpus,
    repeats: usize,
}

impl Runner<'_> {
    fn sample(
        &self,
        instance: &Instance,
        time_ns: f64,
        solution: &Solution<f64, NV, NV>,
        active_set: (Status, usize),
    ) -> Sample {
        let cert = &solution.certificate;
        Sample {
            index: instance.index,
            time_ns,
            iterations: cert.iterations,
            objective: self.corpus.objective(instance, &solution.x),
            violation: self.corpus.violation(instance, &solution.x),
            status: status_name(cert.status),
            active_set_capped: active_set.0 != Status::Optimal
                && active_set.0 != Status::PrimalInfeasible,
            fallback_answered: cert.solver == SolverKind::Admm,
        }
    }

    /// A cold path: the same solver, no warm start, every instance of `class`.
    fn cold<S: QpSolver<f64, NV, NV>>(
        &self,
        class: Class,
        solver: &mut S,
        primary: impl Fn(&S, &Solution<f64, NV, NV>) -> (Status, usize),
    ) -> Result<Vec<Sample>, BenchError> {
        let mut samples = Vec::new();
        if let Some(first) = self.corpus.class(class).first() {
            // Untimed warm-up: code and solver data into the caches.
            let _ = black_box(solver.solve(&first.linear, &first.bounds, None));
        }
        for instance in self.corpus.class(class) {
            let (f, b) = (&instance.linear, &instance.bounds);
            let (time, result) = timed(self.repeats, || {
                solver.solve(black_box(f), black_box(b), None).copied()
            });
            let solution = result?;
            let outcome = primary(solver, &solution);
            samples.push(self.sample(instance, time, &solution, outcome));
        }
        Ok(samples)
    }

    /// A warm path over class e in order.
    fn warm<S: QpSolver<f64, NV, NV> + Clone>(
        &self,
        solver: &S,
        with_qp: bool,
        primary: impl Fn(&S, &Solution<f64, NV, NV>) -> (Status, usize),
    ) -> Result<Vec<Sample>, BenchError> {
        let mpc: &PaperMpc<f64> = &self.corpus.mpc;
        let mut state = solver.clone();
        let mut warm: Option<WorkingSet<NV, NV>> = None;
        let mut samples = Vec::new();
        if let Some(first) = self.corpus.class(Class::ClosedLoop).first() {
            // Untimed warm-up on a throwaway copy: code and data into the caches.
            let mut scratch = solver.clone();
            let _ = black_box(scratch.solve(&first.linear, &first.bounds, None));
            if with_qp {
                let _ = black_box(mpc.condensed_qp::<NV>(
                    &first.state,
                    &first.last_acceleration,
                    &first.preview,
                ));
            }
        }
        for instance in self.corpus.class(Class::ClosedLoop) {
            let (time, after, result) = timed_from(self.repeats, &state, |s| {
                if with_qp {
                    let qp = mpc
                        .condensed_qp::<NV>(
                            black_box(&instance.state),
                            black_box(&instance.last_acceleration),
                            black_box(&instance.preview),
                        )
                        .map_err(BenchError::Mpc)?;
                    let bounds = bounds_of(&qp);
                    s.solve(&qp.linear, &bounds, warm.as_ref())
                        .copied()
                        .map_err(BenchError::Qp)
                } else {
                    s.solve(
                        black_box(&instance.linear),
                        black_box(&instance.bounds),
                        warm.as_ref(),
                    )
                    .copied()
                    .map_err(BenchError::Qp)
                }
            });
            let solution = result?;
            let outcome = primary(&after, &solution);
            samples.push(self.sample(instance, time, &solution, outcome));
            warm = next_warm_start(&solution);
            state = after;
        }
        Ok(samples)
    }

    fn floor(&self, class: Class) -> Result<Vec<Sample>, BenchError> {
        let neg_inverse = -self
            .corpus
            .hessian
            .try_inverse()
            .ok_or(BenchError::MpcSettings(
                kestrel_mpc::MpcSettingsError::HessianNotPositiveDefinite,
            ))?;
        let condensing = self.corpus.mpc.condensing();
        let mut samples = Vec::new();
        if let Some(first) = self.corpus.class(class).first() {
            let (f, _) = condensing.linear_term::<NV>(
                &first.state,
                &first.preview,
                &first.last_acceleration,
            );
            let _ = black_box(neg_inverse * f);
        }
        for instance in self.corpus.class(class) {
            let (time, _u) = timed(self.repeats, || {
                let (f, _constant) = condensing.linear_term::<NV>(
                    black_box(&instance.state),
                    black_box(&instance.preview),
                    black_box(&instance.last_acceleration),
                );
                neg_inverse * f
            });
            samples.push(Sample {
                index: instance.index,
                time_ns: time,
                iterations: 0,
                objective: f64::NAN,
                violation: f64::NAN,
                status: "unconstrained",
                active_set_capped: false,
                fallback_answered: false,
            });
        }
        Ok(samples)
    }

    fn clarabel(&self, class: Class) -> Result<Vec<Sample>, BenchError> {
        let mut solver = ClarabelQp::<NV, NV>::new(
            &self.corpus.hessian,
            &self.corpus.rate_matrix,
            timing_settings(),
        )?;
        let mut samples = Vec::new();
        if let Some(first) = self.corpus.class(class).first() {
            let _ = black_box(solver.solve(&first.linear, &first.bounds));
        }
        for instance in self.corpus.class(class) {
            let (f, b) = (&instance.linear, &instance.bounds);
            let (time, result) = timed(self.repeats, || solver.solve(black_box(f), black_box(b)));
            let answer = result?;
            samples.push(Sample {
                index: instance.index,
                time_ns: time,
                iterations: answer.iterations as usize,
                objective: self.corpus.objective(instance, &answer.x),
                violation: self.corpus.violation(instance, &answer.x),
                status: if answer.is_solved() {
                    "optimal"
                } else {
                    "other"
                },
                active_set_capped: false,
                fallback_answered: false,
            });
        }
        Ok(samples)
    }
}

/// The accuracy reference of every instance (clarabel, tight tolerances).
///
/// # Errors
/// [`BenchError::Clarabel`] when clarabel rejects the data.
pub fn reference_answers(corpus: &Corpus) -> Result<Vec<ReferenceAnswer>, BenchError> {
    let mut solver =
        ClarabelQp::<NV, NV>::new(&corpus.hessian, &corpus.rate_matrix, reference_settings())?;
    corpus
        .instances
        .iter()
        .map(|instance| {
            let answer = solver.solve(&instance.linear, &instance.bounds)?;
            Ok(ReferenceAnswer {
                objective: corpus.objective(instance, &answer.x),
                solved: answer.is_solved(),
                violation: corpus.violation(instance, &answer.x),
            })
        })
        .collect()
}

/// Runs `paths` on every class of `corpus` they apply to, `repeats` times per instance
/// (the minimum is kept), with the accuracy reference; `progress` is told what runs next.
///
/// # Errors
/// The errors of the solvers and of clarabel.
pub fn run_corpus(
    corpus: &Corpus,
    paths: &[Path],
    repeats: usize,
    mut progress: impl FnMut(&str),
) -> Result<CorpusResults, BenchError> {
    let reference = if paths.iter().any(|p| p.is_solver()) {
        progress(&format!(
            "{}: clarabel reference (tight tolerances)",
            corpus.weighting.id()
        ));
        reference_answers(corpus)?
    } else {
        Vec::new()
    };
    let runs = run_paths(corpus, paths, repeats, progress)?;
    Ok(CorpusResults {
        weighting: corpus.weighting,
        reference,
        runs,
    })
}

/// Keeps, instance by instance, the faster of two measurements of the same paths: `into`
/// takes the per-instance minimum of its time and the time in `round`. Used to spread the
/// repeats of every path over the whole run (rounds), so that all paths see the same mix
/// of machine load.
pub fn merge_min(into: &mut Vec<PathRun>, round: Vec<PathRun>) {
    for run in round {
        match into
            .iter_mut()
            .find(|r| r.path == run.path && r.class == run.class)
        {
            Some(kept) => {
                for (k, s) in kept.samples.iter_mut().zip(&run.samples) {
                    k.time_ns = k.time_ns.min(s.time_ns);
                }
            }
            None => into.push(run),
        }
    }
}

/// Runs `paths` on every class of `corpus` they apply to, `repeats` times per instance in
/// a row (the minimum is kept), without the accuracy reference.
///
/// # Errors
/// The errors of the solvers.
pub fn run_paths(
    corpus: &Corpus,
    paths: &[Path],
    repeats: usize,
    mut progress: impl FnMut(&str),
) -> Result<Vec<PathRun>, BenchError> {
    let runner = Runner {
        corpus,
        repeats: repeats.max(1),
    };
    let h = &corpus.hessian;
    let a = &corpus.rate_matrix;
    let condensing = corpus.mpc.condensing();
    let mut active_set = ActiveSetSolver::new(h, a, ActiveSetSettings::default())?;
    let mut admm = AdmmSolver::new(h, a, AdmmSettings::default())?;
    let mut composed = FallbackSolver::new(h, a, FallbackSettings::default())?;
    let mut structured = SplitQp::new(condensing, kestrel_mpc::default_qp_settings())?;
    let own = |_: &ActiveSetSolver<f64, NV, NV>, s: &Solution<f64, NV, NV>| {
        (s.certificate.status, s.certificate.iterations)
    };
    let not_active_set =
        |_: &AdmmSolver<f64, NV, NV>, _: &Solution<f64, NV, NV>| (Status::Optimal, 0);
    let primary = |c: &FallbackSolver<f64, NV, NV>, _: &Solution<f64, NV, NV>| c.primary_outcome();
    // Per axis: the answer of this solve (an axis answered by the unconstrained check did
    // not call its solver); ADMM answering means the axis' active set stopped early.
    let split_primary = |c: &SplitQp, _: &Solution<f64, NV, NV>| {
        let mut worst = (Status::Optimal, 0);
        for axis in kestrel_mpc::Axis::ALL {
            let cert = &c.axis(axis).solution().certificate;
            if cert.solver == SolverKind::Admm {
                worst.0 = Status::MaxIterations;
            } else if cert.status != Status::Optimal && worst.0 == Status::Optimal {
                worst.0 = cert.status;
            }
            worst.1 += cert.iterations;
        }
        worst
    };

    let mut runs = Vec::new();
    for &path in paths {
        for class in Class::ALL {
            if !path.runs_on(class) || corpus.class(class).is_empty() {
                continue;
            }
            progress(&format!(
                "{}: {} on class {}",
                corpus.weighting.id(),
                path.id(),
                class.id()
            ));
            let samples = match path {
                Path::Floor => runner.floor(class)?,
                Path::ActiveSetCold => runner.cold(class, &mut active_set, own)?,
                Path::ActiveSetWarm => runner.warm(&active_set, false, own)?,
                Path::Admm => runner.cold(class, &mut admm, not_active_set)?,
                Path::Composed => runner.cold(class, &mut composed, primary)?,
                Path::ComposedWarm => runner.warm(&composed, false, primary)?,
                Path::StructuredCold => runner.cold(class, &mut structured, split_primary)?,
                Path::StructuredWarm => runner.warm(&structured, false, split_primary)?,
                Path::StructuredWarmTick => runner.warm(&structured, true, split_primary)?,
                Path::Clarabel => runner.clarabel(class)?,
            };
            runs.push(PathRun {
                path,
                class,
                samples,
            });
        }
    }
    Ok(runs)
}

/// Iterations of the dense cold active set on one class under one selection rule.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SelectionCount {
    /// The rule.
    pub selection: Selection,
    /// The class.
    pub class: Class,
    /// Iterations summed over the class.
    pub total: usize,
    /// Median over the instances.
    pub median: usize,
    /// Largest over the instances.
    pub max: usize,
}

/// The selection rules of [`kestrel_qp::Selection`], in the order the report lists them.
pub const SELECTIONS: [Selection; 3] = [
    Selection::LargestDistance,
    Selection::LargestViolation,
    Selection::LargestDualGain,
];

/// Iteration counts (untimed) of the dense 60-variable active set, cold, under every
/// selection rule, on classes b, c and d: how much of its work each rule saves.
///
/// # Errors
/// A solver error (none is expected on the corpus).
pub fn selection_iterations(corpus: &Corpus) -> Result<Vec<SelectionCount>, BenchError> {
    let mut counts = Vec::new();
    for selection in SELECTIONS {
        let settings = ActiveSetSettings {
            selection,
            ..ActiveSetSettings::default()
        };
        let mut solver = ActiveSetSolver::new(&corpus.hessian, &corpus.rate_matrix, settings)?;
        for class in [Class::Step, Class::Hard, Class::Random] {
            let mut iterations = Vec::new();
            for instance in corpus.class(class) {
                let sol = solver.solve(&instance.linear, &instance.bounds, None)?;
                iterations.push(sol.certificate.iterations);
            }
            iterations.sort_unstable();
            counts.push(SelectionCount {
                selection,
                class,
                total: iterations.iter().sum(),
                median: iterations.get(iterations.len() / 2).copied().unwrap_or(0),
                max: iterations.last().copied().unwrap_or(0),
            });
        }
    }
    Ok(counts)
}

/// Per-tick times of one control tick over the closed-loop sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct TickRun {
    /// What was timed (`outer f64`, ...).
    pub label: String,
    /// Minimum over the repeats for each tick, ns.
    pub times_ns: Vec<f64>,
}

fn outer_ticks<T: RealField + Copy>(
    corpus: &Corpus,
    repeats: usize,
) -> Result<Vec<f64>, BenchError> {
    let settings = kestrel::CascadeSettings::<T>::paper(kestrel::ControllerKind::Asmc);
    let mut mpc_settings = corpus.weighting.mpc_settings::<T>();
    mpc_settings.sample_time = settings.mpc.sample_time;
    let mpc = Box::new(PaperMpc::<T>::new(mpc_settings)?);
    let flatness = Flatness::new(FlatnessSettings {
        mass: settings.vehicle.mass,
        gravity: settings.vehicle.gravity,
        sample_time: settings.mpc.sample_time,
        ..settings.flatness
    })
    .map_err(|e| BenchError::ClosedLoop(format!("flatness: {e}")))?;
    let c = |v: &Vector3<f64>| -> Vector3<T> { v.map(|x| nalgebra::convert::<f64, T>(x)) };
    let mut state = (mpc, flatness);
    let mut times = Vec::new();
    for tick in &corpus.closed_loop.ticks {
        let measured = TranslationalState::new(c(&tick.state.position), c(&tick.state.velocity));
        let last = c(&tick.last_acceleration);
        let preview = kestrel_mpc::ReferencePreview::<T, HORIZON>::from_fn(|i| {
            (c(&tick.preview.position[i]), c(&tick.preview.velocity[i]))
        });
        let zero = T::zero();
        let (time, after, _) = timed_from(repeats, &state, |(mpc, flatness)| {
            let acceleration =
                match mpc.step(black_box(&measured), black_box(&last), black_box(&preview)) {
                    Ok(out) => out.acceleration,
                    Err(fault) => fault.safe_acceleration,
                };
            flatness.map(&acceleration, zero, zero).ok()
        });
        state = after;
        times.push(time);
    }
    Ok(times)
}

fn inner_ticks<T: RealField + Copy>(
    corpus: &Corpus,
    repeats: usize,
) -> Result<Vec<f64>, BenchError> {
    let settings = kestrel::CascadeSettings::<T>::paper(kestrel::ControllerKind::Asmc);
    let mut controller =
        kestrel_asmc::AttitudeController::new(settings.attitude, settings.vehicle.inertia)
            .map_err(|e| BenchError::ClosedLoop(format!("attitude controller: {e}")))?;
    let dt = settings.inner_period();
    let c = |v: &Vector3<f64>| -> Vector3<T> { v.map(|x| nalgebra::convert::<f64, T>(x)) };
    let mut times = Vec::new();
    for tick in &corpus.closed_loop.ticks {
        let attitude = c(&tick.state.attitude);
        let rate = c(&tick.state.body_rate);
        let reference = kestrel_asmc::AttitudeReference::new(
            c(&tick.attitude_reference.attitude),
            c(&tick.attitude_reference.euler_rate),
        );
        let (time, after, _) = timed_from(repeats, &controller, |ctrl| {
            ctrl.step(
                black_box(attitude),
                black_box(rate),
                black_box(&reference),
                dt,
            )
            .torque
        });
        controller = after;
        times.push(time);
    }
    Ok(times)
}

/// Times the outer tick (MPC step + flatness map, warm as in flight) and the inner tick
/// (ASMC step) in f64 and f32 over the closed-loop sequence of `corpus` (inner ticks at
/// the states of the outer ticks).
///
/// # Errors
/// When a controller rejects its settings.
pub fn run_ticks(corpus: &Corpus, repeats: usize) -> Result<Vec<TickRun>, BenchError> {
    let repeats = repeats.max(1);
    Ok(vec![
        TickRun {
            label: "outer tick (MPC + flatness), f64".into(),
            times_ns: outer_ticks::<f64>(corpus, repeats)?,
        },
        TickRun {
            label: "outer tick (MPC + flatness), f32".into(),
            times_ns: outer_ticks::<f32>(corpus, repeats)?,
        },
        TickRun {
            label: "inner tick (ASMC), f64".into(),
            times_ns: inner_ticks::<f64>(corpus, repeats)?,
        },
        TickRun {
            label: "inner tick (ASMC), f32".into(),
            times_ns: inner_ticks::<f32>(corpus, repeats)?,
        },
    ])
}

/// Objective error of `objective` against the reference: `|Δ| / max(1, |reference|)`.
pub fn objective_error(objective: f64, reference: f64) -> f64 {
    (objective - reference).abs() / reference.abs().max(1.0)
}
