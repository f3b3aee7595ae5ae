//! The Markdown report: per-class statistics of every path, ratios to clarabel and to the
//! floor, the benchmark goals checked against the numbers, and the machine it ran on.

use std::fmt::Write as _;

use crate::corpus::{Class, Corpus, Weighting};
use crate::harness::{CorpusResults, Path, PathRun, SelectionCount, TickRun, objective_error};

/// The line after which a report file keeps its hand-written notes across runs.
pub const NOTES_MARKER: &str =
    "<!-- Hand-written notes below this line are kept by `cargo xtask bench-report`. -->";

/// Statistics over the per-instance minima of one path on one class.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stats {
    /// Instances.
    pub count: usize,
    /// Median time, ns.
    pub median_ns: f64,
    /// Largest time, ns.
    pub worst_ns: f64,
    /// Median iterations.
    pub median_iterations: usize,
    /// Largest iteration count.
    pub max_iterations: usize,
    /// Largest objective error against the reference (NaN when not applicable).
    pub max_objective_error: f64,
    /// Largest bound violation (NaN when not applicable).
    pub max_violation: f64,
    /// Instances where the active set hit its cap or failed.
    pub capped: usize,
    /// Instances ADMM answered.
    pub fallback_answers: usize,
}

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    match values.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => values[n / 2],
        n => 0.5 * (values[n / 2 - 1] + values[n / 2]),
    }
}

/// Statistics of `run`, with objective errors against `results.reference`.
pub fn stats(corpus: &Corpus, results: &CorpusResults, run: &PathRun) -> Stats {
    let offset = corpus
        .instances
        .iter()
        .position(|i| i.class == run.class)
        .unwrap_or(0);
    let mut times: Vec<f64> = run.samples.iter().map(|s| s.time_ns).collect();
    let mut iterations: Vec<usize> = run.samples.iter().map(|s| s.iterations).collect();
    iterations.sort_unstable();
    let mut max_error = f64::NAN;
    let mut max_violation = f64::NAN;
    if run.path.is_solver() {
        max_error = 0.0;
        max_violation = 0.0;
        for s in &run.samples {
            if let Some(reference) = results.reference.get(offset + s.index)
                && reference.solved
            {
                max_error = max_error.max(objective_error(s.objective, reference.objective));
            }
            max_violation = max_violation.max(s.violation);
        }
    }
    Stats {
        count: run.samples.len(),
        worst_ns: times.iter().copied().fold(0.0, f64::max),
        median_ns: median(&mut times),
        median_iterations: iterations.get(iterations.len() / 2).copied().unwrap_or(0),
        max_iterations: iterations.last().copied().unwrap_or(0),
        max_objective_error: max_error,
        max_violation,
        capped: run.samples.iter().filter(|s| s.active_set_capped).count(),
        fallback_answers: run.samples.iter().filter(|s| s.fallback_answered).count(),
    }
}

/// The machine a report ran on.
#[derive(Debug, Clone, PartialEq)]
pub struct Machine {
    /// CPU model (`/proc/cpuinfo`).
    pub cpu: String,
    /// Logical cores available to the process.
    pub cores: usize,
    /// `rustc --version`.
    pub rustc: String,
    /// `/proc/loadavg` before the run.
    pub load_before: String,
    /// `/proc/loadavg` after the run.
    pub load_after: String,
    /// UTC date of the run, `YYYY-MM-DD HH:MM`.
    pub date: String,
    /// Wall time of the whole run, s.
    pub wall_seconds: f64,
}

/// `/proc/loadavg` (first three fields), or `unknown`.
pub fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".into())
}

/// The CPU model name from `/proc/cpuinfo`, or `unknown`.
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|text| {
            text.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}

/// `rustc --version` (the compiler `$RUSTC` names, else `rustc`), or `unknown`.
pub fn rustc_version() -> String {
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    std::process::Command::new(rustc)
        .arg("--version")
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".into())
}

/// The current UTC date and time, `YYYY-MM-DD HH:MM`.
pub fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let days = (secs / 86_400) as i64;
    let (h, m) = ((secs % 86_400) / 3600, (secs % 3600) / 60);
    // Civil date from days since 1970-01-01 (proleptic Gregorian).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02} {h:02}:{m:02}")
}

fn us(ns: f64) -> String {
    let v = ns / 1000.0;
    if v >= 100.0 {
        format!("{v:.0}")
    } else if v >= 10.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

fn sci(v: f64) -> String {
    if v.is_nan() {
        "—".into()
    } else if v == 0.0 {
        "0".into()
    } else {
        format!("{v:.1e}")
    }
}

fn ratio(v: f64) -> String {
    if !v.is_finite() {
        "—".into()
    } else if v >= 10.0 {
        format!("{v:.0}×")
    } else {
        format!("{v:.2}×")
    }
}

/// Everything one report needs.
#[derive(Debug)]
pub struct ReportInput<'a> {
    /// The corpora, one per weighting.
    pub corpora: &'a [Corpus],
    /// Their results, aligned with `corpora`.
    pub results: &'a [CorpusResults],
    /// Control-tick timings (on the soft corpus' closed loop).
    pub ticks: &'a [TickRun],
    /// The machine.
    pub machine: Machine,
    /// Rounds (timed repeats per instance and path).
    pub repeats: usize,
    /// The command that produced the report.
    pub command: String,
    /// Floor medians (class e, soft) of the first and the last round, ns.
    pub floor_drift: Option<(f64, f64)>,
    /// Iterations of the dense cold active set per selection rule, aligned with `corpora`
    /// (empty: the section is left out).
    pub selection: &'a [Vec<SelectionCount>],
}

struct Lookup<'a> {
    corpus: &'a Corpus,
    results: &'a CorpusResults,
}

impl Lookup<'_> {
    fn run(&self, path: Path, class: Class) -> Option<&PathRun> {
        self.results
            .runs
            .iter()
            .find(|r| r.path == path && r.class == class)
    }

    fn stats(&self, path: Path, class: Class) -> Option<Stats> {
        self.run(path, class)
            .map(|r| stats(self.corpus, self.results, r))
    }

    /// Worst time of `path` over several classes, ns.
    fn worst_over(&self, path: Path, classes: &[Class]) -> Option<f64> {
        let mut worst: Option<f64> = None;
        for c in classes {
            let s = self.stats(path, *c)?;
            worst = Some(worst.map_or(s.worst_ns, |w| w.max(s.worst_ns)));
        }
        worst
    }
}

fn verdict(ok: bool) -> &'static str {
    if ok { "**met**" } else { "**not met**" }
}

/// Renders the report (Markdown).
pub fn render(input: &ReportInput<'_>) -> String {
    let mut md = String::new();
    let m = &input.machine;
    let _ = writeln!(
        md,
        "# Benchmarks: the MPC QP solvers and the control ticks\n"
    );
    let _ = writeln!(
        md,
        "Generated by `{}` on {} UTC ({:.0} s wall). Do not edit above the notes marker: \
         the command rewrites it.\n",
        input.command, m.date, m.wall_seconds
    );
    let _ = writeln!(md, "## Machine\n");
    let _ = writeln!(md, "| | |\n|---|---|");
    let _ = writeln!(md, "| CPU | {} |", m.cpu);
    let _ = writeln!(md, "| logical cores | {} |", m.cores);
    let _ = writeln!(md, "| compiler | {} |", m.rustc);
    let _ = writeln!(md, "| build | `--release` (opt-level 3, no LTO) |");
    let _ = writeln!(
        md,
        "| load average (1/5/15 min) | before {}, after {} |",
        m.load_before, m.load_after
    );
    if let Some((start, end)) = input.floor_drift {
        let _ = writeln!(
            md,
            "| noise check | floor median on class e (soft): {} µs in the first round, {} µs in the last ({:+.0} %) |",
            us(start),
            us(end),
            100.0 * (end / start - 1.0)
        );
    }
    let _ = writeln!(md);
    let _ = writeln!(
        md,
        "The machine is shared (2 cores, other builds running), so single runs are noisy. \
         The run is made of {} rounds; in each round every path solves every instance once \
         (both weightings, all classes, class e in order), and an instance's time is the \
         **minimum over the rounds**, so the repeats of every path are spread over the whole \
         run and all paths see the same mix of machine load. The median and the worst case \
         are then taken over the instances of a class. Each path starts each class with one \
         untimed warm-up solve. The worst case is the statistic most \
         exposed to noise (an instance disturbed in every round is enough), so it is an upper \
         bound of what the solver needs.\n",
        input.repeats
    );

    // Corpus summary.
    let _ = writeln!(md, "## Corpus\n");
    let _ = writeln!(
        md,
        "The condensed QP of eq. (10) as `kestrel_mpc::PaperMpc` forms it: 60 accelerations, \
         the ±4 m/s² box and 60 acceleration-rate rows (0.8 m/s² per step). Seed {}; \
         `cargo xtask qp-corpus` writes the same corpus as JSON lines. Class e is one \
         closed-loop run of the paper scenario (75 s, Table II disturbances): the cascade \
         `kestrel::FlightController` is driven against `kestrel_plant::Quadrotor` with the \
         simulator's scenario, and the QP of each outer tick is read with \
         `Mpc::condensed_qp` from the inputs the MPC gets on that tick.\n",
        input.corpora.first().map_or(0, |c| c.config.seed)
    );
    let _ = writeln!(
        md,
        "| weighting | class | what | instances | active constraints (median / max) |\n|---|---|---|---:|---:|"
    );
    for corpus in input.corpora {
        for class in Class::ALL {
            let inst = corpus.class(class);
            let mut active: Vec<usize> = inst.iter().map(|i| i.active_constraints).collect();
            active.sort_unstable();
            let _ = writeln!(
                md,
                "| {} (q_p = {}) | {} | {} | {} | {} / {} |",
                corpus.weighting.id(),
                corpus.weighting.position_weight(),
                class.id(),
                class.describe(),
                inst.len(),
                active.get(active.len() / 2).copied().unwrap_or(0),
                active.last().copied().unwrap_or(0)
            );
        }
    }
    let _ = writeln!(md);

    // Paths.
    let _ = writeln!(md, "## Paths\n");
    let _ = writeln!(md, "| path | what is timed |\n|---|---|");
    for (path, text) in [
        (
            Path::Floor,
            "unconstrained floor: forming `f` (`Condensing::linear_term`) and one product with the precomputed dense `−H⁻¹` (60 × 60)",
        ),
        (
            Path::ActiveSetCold,
            "`kestrel_qp::ActiveSetSolver<f64, 60, 60>` with kestrel-qp's default settings (selection by largest dual gain), cold (empty working set)",
        ),
        (
            Path::ActiveSetWarm,
            "the same, warm started from the previous answer's working set (the MPC's default warm start; class e, in order)",
        ),
        (
            Path::Admm,
            "`kestrel_qp::AdmmSolver<f64, 60, 60>`, cold, default settings (tolerance 1e-6)",
        ),
        (
            Path::Composed,
            "`kestrel_qp::FallbackSolver` (active set, ADMM on a cap), cold",
        ),
        (
            Path::ComposedWarm,
            "the same, warm from the previous working set (class e)",
        ),
        (
            Path::StructuredCold,
            "the MPC's own per-axis solve (`kestrel_mpc::AxisQp`, three 20-variable `FallbackSolver`s behind the unconstrained check), with the MPC's settings (`kestrel_mpc::default_qp_settings`: selection by largest violation), cold",
        ),
        (
            Path::StructuredWarm,
            "the same, warm started per axis: what `kestrel_mpc::PaperMpc` runs each tick (class e)",
        ),
        (
            Path::StructuredWarmTick,
            "`Mpc::condensed_qp` (forming `f` and the bounds) plus the structured warm solve: a whole QP tick on the best path, the one to compare with the floor (class e)",
        ),
        (
            Path::Clarabel,
            "clarabel 0.11 `DefaultSolver` built once, `update_q` + `update_b` + `solve` per instance, default tolerances (1e-8), presolve off",
        ),
    ] {
        let _ = writeln!(md, "| `{}` | {} |", path.id(), text);
    }
    let _ = writeln!(
        md,
        "\nObjective error: `|J − J_ref| / max(1, |J_ref|)` with `J = ½ xᵀHx + fᵀx` recomputed \
         at each returned point and `J_ref` at clarabel's point with tolerances 1e-12 (a \
         separate, untimed solve). Violation: the largest box or rate-row violation of the \
         returned point. Speed-up vs clarabel: clarabel's median (worst) over the class \
         divided by the path's median (worst). Cost in floors: the path's median (worst) \
         divided by the floor's **median** on the same class.\n"
    );

    for (corpus, results) in input.corpora.iter().zip(input.results) {
        let look = Lookup { corpus, results };
        let w = corpus.weighting;
        let _ = writeln!(
            md,
            "## Results: {} weighting (q_p = {})\n",
            w.id(),
            w.position_weight()
        );
        let _ = writeln!(
            md,
            "| path | class | n | median µs | worst µs | iterations median / max | max objective error | max violation | speed-up vs clarabel (median / worst) | cost in floors (median / worst) |"
        );
        let _ = writeln!(md, "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|");
        for path in Path::ALL {
            for class in Class::ALL {
                let Some(s) = look.stats(path, class) else {
                    continue;
                };
                let clarabel = look.stats(Path::Clarabel, class);
                let floor = look.stats(Path::Floor, class);
                let speed = clarabel.map_or("—".to_string(), |c| {
                    format!(
                        "{} / {}",
                        ratio(c.median_ns / s.median_ns),
                        ratio(c.worst_ns / s.worst_ns)
                    )
                });
                let floors = floor.map_or("—".to_string(), |f| {
                    format!(
                        "{} / {}",
                        ratio(s.median_ns / f.median_ns),
                        ratio(s.worst_ns / f.median_ns)
                    )
                });
                let iterations = if path.is_solver() {
                    format!("{} / {}", s.median_iterations, s.max_iterations)
                } else {
                    "—".into()
                };
                let _ = writeln!(
                    md,
                    "| `{}` | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                    path.id(),
                    class.id(),
                    s.count,
                    us(s.median_ns),
                    us(s.worst_ns),
                    iterations,
                    sci(s.max_objective_error),
                    sci(s.max_violation),
                    speed,
                    floors
                );
            }
        }
        let _ = writeln!(md);
    }

    // Goals.
    let _ = writeln!(md, "## Goals, checked on this run\n");
    let cd = [Class::Hard, Class::Random];
    let mut all_g1 = true;
    let mut g1_lines = String::new();
    for (corpus, results) in input.corpora.iter().zip(input.results) {
        let look = Lookup { corpus, results };
        if let (Some(as_worst), Some(cl_worst)) = (
            look.worst_over(Path::ActiveSetCold, &cd),
            look.worst_over(Path::Clarabel, &cd),
        ) {
            let speedup = cl_worst / as_worst;
            all_g1 &= speedup >= 8.0;
            let _ = writeln!(
                g1_lines,
                "  - {}: active set cold worst {} µs, clarabel worst {} µs: **{:.1}×**",
                corpus.weighting.id(),
                us(as_worst),
                us(cl_worst),
                speedup
            );
        }
    }
    let _ = writeln!(
        md,
        "1. Dense 60-variable active set, cold, worst case over classes c and d, at least 8× \
         faster than clarabel's worst case on the same instances: {}\n{}",
        verdict(all_g1),
        g1_lines
    );

    let mut all_g2 = true;
    let mut g2_lines = String::new();
    for (corpus, results) in input.corpora.iter().zip(input.results) {
        let look = Lookup { corpus, results };
        let e = Class::ClosedLoop;
        if let (Some(tick), Some(solve), Some(floor)) = (
            look.stats(Path::StructuredWarmTick, e),
            look.stats(Path::StructuredWarm, e),
            look.stats(Path::Floor, e),
        ) {
            let worst = tick.worst_ns / floor.median_ns;
            let med = tick.median_ns / floor.median_ns;
            all_g2 &= worst <= 10.0 && med <= 2.0;
            let _ = writeln!(
                g2_lines,
                "  - {}: floor median {} µs; `structured-warm+qp` median {} µs (**{:.2}×** floor), worst {} µs (**{:.1}×** floor); the solve alone (`structured-warm`) median {} µs ({:.2}×), worst {} µs ({:.1}×)",
                corpus.weighting.id(),
                us(floor.median_ns),
                us(tick.median_ns),
                med,
                us(tick.worst_ns),
                worst,
                us(solve.median_ns),
                solve.median_ns / floor.median_ns,
                us(solve.worst_ns),
                solve.worst_ns / floor.median_ns
            );
        }
    }
    let _ = writeln!(
        md,
        "2. Best Kestrel path (structured and warm) on class e: worst case at most 10× the \
         unconstrained floor, median at most 2× the floor: {}\n{}",
        verdict(all_g2),
        g2_lines
    );

    // The slowest instances of the best path, to show what its worst case is made of.
    let mut slow = String::new();
    for (corpus, results) in input.corpora.iter().zip(input.results) {
        let look = Lookup { corpus, results };
        let Some(run) = look.run(Path::StructuredWarmTick, Class::ClosedLoop) else {
            continue;
        };
        let mut order: Vec<&crate::harness::Sample> = run.samples.iter().collect();
        order.sort_by(|a, b| b.time_ns.total_cmp(&a.time_ns));
        for s in order.iter().take(5) {
            let instance = corpus.class(Class::ClosedLoop).get(s.index);
            let _ = writeln!(
                slow,
                "| {} | {} | {:.2} | {} | {} | {} |",
                corpus.weighting.id(),
                s.index,
                corpus
                    .closed_loop
                    .ticks
                    .get(s.index)
                    .map_or(f64::NAN, |t| t.time),
                us(s.time_ns),
                s.iterations,
                instance.map_or(0, |i| i.active_constraints)
            );
        }
    }
    if !slow.is_empty() {
        let _ = writeln!(
            md,
            "The five slowest class e instances of `structured-warm+qp`:\n\n| weighting | tick | t (s) | µs | iterations | active constraints |\n|---|---:|---:|---:|---:|---:|\n{slow}"
        );
    }

    let mut all_g3 = true;
    let mut g3_lines = String::new();
    let mut caps = String::new();
    let mut unsolved_refs = 0usize;
    for (corpus, results) in input.corpora.iter().zip(input.results) {
        unsolved_refs += results.reference.iter().filter(|r| !r.solved).count();
        let look = Lookup { corpus, results };
        let mut worst_err: f64 = 0.0;
        let mut worst_viol: f64 = 0.0;
        for run in results.runs.iter().filter(|r| r.path.is_exact()) {
            let s = stats(corpus, results, run);
            worst_err = worst_err.max(s.max_objective_error);
            worst_viol = worst_viol.max(s.max_violation);
            for sample in run.samples.iter().filter(|x| x.active_set_capped) {
                let offset = corpus
                    .instances
                    .iter()
                    .position(|i| i.class == run.class)
                    .unwrap_or(0);
                let reference = results.reference.get(offset + sample.index);
                let _ = writeln!(
                    caps,
                    "| {} | `{}` | {} | {} | {} | {} | {} |",
                    corpus.weighting.id(),
                    run.path.id(),
                    run.class.id(),
                    sample.index,
                    if sample.fallback_answered {
                        "ADMM"
                    } else {
                        "active set"
                    },
                    sample.status,
                    reference.map_or("—".into(), |r| sci(objective_error(
                        sample.objective,
                        r.objective
                    )))
                );
            }
        }
        let _ = look;
        all_g3 &= worst_err <= 1e-9 && worst_viol <= 1e-9;
        let _ = writeln!(
            g3_lines,
            "  - {}: largest objective error {} and largest violation {} over every instance of every active-set path",
            corpus.weighting.id(),
            sci(worst_err),
            sci(worst_viol)
        );
    }
    let _ = writeln!(
        md,
        "3. Accuracy of the active-set paths (cold, warm, composed, structured): objective \
         within 1e-9 of clarabel and violation below 1e-9 on every instance: {}\n{}  - \
         reference solves clarabel did not report as solved (excluded from the errors): {}\n",
        verdict(all_g3),
        g3_lines,
        unsolved_refs
    );
    if caps.is_empty() {
        let _ = writeln!(
            md,
            "The active set reached its iteration cap (300) on no instance of any path.\n"
        );
    } else {
        let _ = writeln!(
            md,
            "Instances where the active set reached its cap, with the answer that was returned:\n"
        );
        let _ = writeln!(
            md,
            "| weighting | path | class | instance | answered by | status | objective error |\n|---|---|---|---:|---|---|---:|\n{caps}"
        );
    }

    // Selection rules.
    if input.selection.iter().any(|c| !c.is_empty()) {
        let _ = writeln!(
            md,
            "## Selection rules of the dense active set
"
        );
        let _ = writeln!(
            md,
            "Iterations (untimed) of `kestrel_qp::ActiveSetSolver<f64, 60, 60>`, cold, under \
             each `kestrel_qp::Selection` rule: the rule changes the path, not the optimum. \
             `LargestDualGain` is kestrel-qp's default; `kestrel_mpc::default_qp_settings` \
             (the MPC's per-axis QPs) uses `LargestViolation`.\n"
        );
        let _ = writeln!(
            md,
            "| weighting | rule | class | total | median | max |\n|---|---|---|---:|---:|---:|"
        );
        for (corpus, counts) in input.corpora.iter().zip(input.selection) {
            for c in counts {
                let _ = writeln!(
                    md,
                    "| {} | `{:?}` | {} | {} | {} | {} |",
                    weighting_label(corpus.weighting),
                    c.selection,
                    c.class.id(),
                    c.total,
                    c.median,
                    c.max
                );
            }
        }
        let _ = writeln!(md);
    }

    // Ticks.
    if !input.ticks.is_empty() {
        let _ = writeln!(md, "## Control ticks\n");
        let _ = writeln!(
            md,
            "Over the {} outer ticks of the class e run (soft weighting), in order, warm as in \
             flight; the inner tick is timed at the states of the outer ticks. Criterion \
             benchmarks of the same ticks: `cargo bench --bench timing -- tick`.\n",
            input
                .corpora
                .first()
                .map_or(0, |c| c.closed_loop.ticks.len())
        );
        let _ = writeln!(md, "| tick | median µs | worst µs |\n|---|---:|---:|");
        for t in input.ticks {
            let mut v = t.times_ns.clone();
            let worst = v.iter().copied().fold(0.0, f64::max);
            let _ = writeln!(
                md,
                "| {} | {} | {} |",
                t.label,
                us(median(&mut v)),
                us(worst)
            );
        }
        let _ = writeln!(md);
    }
    let _ = writeln!(md, "{NOTES_MARKER}");
    md
}

/// Joins a freshly rendered report with the notes kept from `previous` (the text after
/// [`NOTES_MARKER`]).
pub fn with_kept_notes(rendered: &str, previous: Option<&str>) -> String {
    let notes = previous
        .and_then(|p| p.split_once(NOTES_MARKER))
        .map(|(_, notes)| notes)
        .unwrap_or("\n");
    format!("{}{}", rendered.trim_end_matches('\n'), notes)
}

/// The weighting label used in headings.
pub fn weighting_label(w: Weighting) -> String {
    format!("{} (q_p = {})", w.id(), w.position_weight())
}
