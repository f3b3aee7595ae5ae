//! The corpus meets its class definitions, is reproducible, exports faithfully, and the
//! clarabel wrapper and the harness agree with the Kestrel solvers.

use kestrel_bench::corpus::{Class, Corpus, CorpusConfig, NV, Weighting};
use kestrel_bench::harness::{Path, objective_error, run_corpus};
use kestrel_bench::oracle::{ClarabelQp, reference_settings, timing_settings};
use kestrel_bench::{export, report};
use kestrel_qp::{ActiveSetSettings, ActiveSetSolver, QpSolver};

/// Runs `f` with a large stack: the 60-variable solvers are big values on the stack of
/// unoptimized builds.
#[cfg(test)]
fn with_large_stack<F: FnOnce() + Send + 'static>(f: F) {
    let handle = std::thread::Builder::new()
        .stack_size(256 << 20)
        .spawn(f)
        .unwrap();
    if let Err(panic) = handle.join() {
        std::panic::resume_unwind(panic);
    }
}

fn small(seed: u64) -> CorpusConfig {
    CorpusConfig {
        closed_loop_duration: Some(0.5),
        ..CorpusConfig::small(seed)
    }
}

#[test]
fn classes_meet_their_definitions_and_generation_is_reproducible() {
    with_large_stack(|| {
        for weighting in Weighting::ALL {
            let corpus = Corpus::generate(weighting, &small(3)).unwrap();
            assert_eq!(corpus.class(Class::Hover).len(), 10);
            assert_eq!(corpus.class(Class::Step).len(), 10);
            assert_eq!(corpus.class(Class::Hard).len(), 10);
            assert_eq!(corpus.class(Class::Random).len(), 20);
            // 0.5 s at T_s = 0.02 s: ticks at 0, 0.02, ..., 0.5.
            assert_eq!(corpus.class(Class::ClosedLoop).len(), 26);
            assert!(
                corpus
                    .class(Class::Hover)
                    .iter()
                    .all(|i| i.active_constraints == 0)
            );
            assert!(
                corpus
                    .class(Class::Step)
                    .iter()
                    .all(|i| i.active_rate_rows > 0)
            );
            for i in corpus.class(Class::Step) {
                let step = (i.state.position - i.preview.position[0]).norm();
                assert!((step - 0.5).abs() < 1e-12, "{step}");
            }
            assert!(
                corpus
                    .class(Class::Hard)
                    .iter()
                    .all(|i| (30..=55).contains(&i.active_constraints))
            );
            // Indices run 0.. within each class, in order.
            for class in Class::ALL {
                for (k, i) in corpus.class(class).iter().enumerate() {
                    assert_eq!(i.index, k);
                    assert_eq!(i.class, class);
                }
            }
            let again = Corpus::generate(weighting, &small(3)).unwrap();
            assert_eq!(corpus.instances, again.instances);
            let other = Corpus::generate(weighting, &small(4)).unwrap();
            assert_ne!(
                corpus.class(Class::Random)[0].linear,
                other.class(Class::Random)[0].linear
            );
        }
    });
}

#[test]
fn closed_loop_instances_are_the_qps_the_cascade_solved() {
    with_large_stack(|| {
        let mut config = CorpusConfig::small(1);
        config.closed_loop_duration = Some(21.0);
        let corpus = Corpus::generate(Weighting::Soft, &config).unwrap();
        let run = &corpus.closed_loop;
        assert_eq!(run.fault_ticks, 0);
        assert_eq!(run.ticks.len(), 1051);
        // The trajectory starts at 20 s: the last second of this run moves, and stays close.
        assert!(run.max_position_error < 0.2, "{}", run.max_position_error);
        let mut solver = ActiveSetSolver::new(
            &corpus.hessian,
            &corpus.rate_matrix,
            ActiveSetSettings::default(),
        )
        .unwrap();
        let mut moving = 0;
        for (instance, tick) in corpus.class(Class::ClosedLoop).iter().zip(&run.ticks) {
            // The command the cascade applied is the first input of the QP's optimum.
            let x = solver
                .solve(&instance.linear, &instance.bounds, None)
                .unwrap()
                .x;
            for axis in 0..3 {
                let u0 = x[axis * kestrel_bench::HORIZON];
                assert!(
                    (u0 - tick.acceleration[axis]).abs() < 1e-8,
                    "t = {}: {u0} vs {}",
                    tick.time,
                    tick.acceleration[axis]
                );
            }
            if tick.acceleration.norm() > 1e-6 {
                moving += 1;
            }
        }
        assert!(moving > 40, "{moving}");
    });
}

#[test]
fn jsonl_export_reads_back_exactly() {
    with_large_stack(|| {
        let mut config = CorpusConfig::small(5);
        config.closed_loop_duration = Some(0.1);
        let corpus = Corpus::generate(Weighting::Stiff, &config).unwrap();
        let mut buffer = Vec::new();
        let lines = export::write_jsonl(&corpus, &mut buffer).unwrap();
        assert_eq!(lines, corpus.instances.len());
        let text = String::from_utf8(buffer).unwrap();
        let mut records = text
            .lines()
            .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap());
        let problem = records.next().unwrap();
        assert_eq!(problem["record"], "problem");
        assert_eq!(problem["n"], 60);
        assert_eq!(problem["position_weight"], 100.0);
        let h = &problem["hessian"];
        for r in 0..NV {
            for c in 0..NV {
                assert_eq!(h[r][c].as_f64().unwrap(), corpus.hessian[(r, c)]);
                assert_eq!(
                    problem["constraint_matrix"][r][c].as_f64().unwrap(),
                    corpus.rate_matrix[(r, c)]
                );
            }
        }
        let mut count = 0;
        for (record, instance) in records.zip(&corpus.instances) {
            count += 1;
            assert_eq!(record["class"], instance.class.id());
            for i in 0..NV {
                assert_eq!(record["f"][i].as_f64().unwrap(), instance.linear[i]);
                assert_eq!(
                    record["lower"][i].as_f64().unwrap(),
                    instance.bounds.lower[i]
                );
                assert_eq!(
                    record["row_upper"][i].as_f64().unwrap(),
                    instance.bounds.row_upper[i]
                );
            }
            // The exported solution is feasible and its objective is the stated one.
            let x: Vec<f64> = record["solution"]["x"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            let x = nalgebra::SVector::<f64, NV>::from_column_slice(&x);
            assert!(corpus.violation(instance, &x) <= 1e-12);
            let objective = record["solution"]["objective"].as_f64().unwrap();
            assert!(objective_error(corpus.objective(instance, &x), objective) < 1e-12);
            assert_eq!(record["solution"]["status"], "optimal");
        }
        assert_eq!(count, corpus.instances.len());
    });
}

#[test]
fn kept_clarabel_matches_the_active_set_and_fresh_solvers() {
    with_large_stack(|| {
        let mut config = CorpusConfig::small(9);
        config.closed_loop_duration = Some(0.1);
        let corpus = Corpus::generate(Weighting::Soft, &config).unwrap();
        let mut kept =
            ClarabelQp::<NV, NV>::new(&corpus.hessian, &corpus.rate_matrix, reference_settings())
                .unwrap();
        let mut kept_default =
            ClarabelQp::<NV, NV>::new(&corpus.hessian, &corpus.rate_matrix, timing_settings())
                .unwrap();
        let mut active_set = ActiveSetSolver::new(
            &corpus.hessian,
            &corpus.rate_matrix,
            ActiveSetSettings::default(),
        )
        .unwrap();
        for instance in corpus
            .class(Class::Hard)
            .iter()
            .chain(corpus.class(Class::Random))
        {
            let a = kept.solve(&instance.linear, &instance.bounds).unwrap();
            assert!(a.is_solved());
            let exact = *active_set
                .solve(&instance.linear, &instance.bounds, None)
                .unwrap();
            let err = objective_error(
                corpus.objective(instance, &a.x),
                exact.certificate.objective,
            );
            assert!(err < 1e-9, "{err}");
            // A solver built for this instance alone gives the same answer as the kept one
            // updated with update_q / update_b.
            let mut fresh = ClarabelQp::<NV, NV>::new(
                &corpus.hessian,
                &corpus.rate_matrix,
                reference_settings(),
            )
            .unwrap();
            let b = fresh.solve(&instance.linear, &instance.bounds).unwrap();
            assert!((a.x - b.x).amax() < 1e-9);
            let d = kept_default
                .solve(&instance.linear, &instance.bounds)
                .unwrap();
            assert!(d.is_solved());
            assert!(
                objective_error(
                    corpus.objective(instance, &d.x),
                    exact.certificate.objective
                ) < 1e-6
            );
        }
    });
}

#[test]
fn harness_and_report_cover_every_path() {
    with_large_stack(|| {
        let mut config = CorpusConfig::small(2);
        config.hover = 2;
        config.step = 2;
        config.hard = 2;
        config.random = 3;
        config.closed_loop_duration = Some(0.2);
        let corpus = Corpus::generate(Weighting::Stiff, &config).unwrap();
        let results = run_corpus(&corpus, &Path::ALL, 1, |_| {}).unwrap();
        for path in Path::ALL {
            for class in Class::ALL {
                let run = results
                    .runs
                    .iter()
                    .find(|r| r.path == path && r.class == class);
                assert_eq!(run.is_some(), path.runs_on(class), "{path:?} {class:?}");
                if let Some(run) = run {
                    assert_eq!(run.samples.len(), corpus.class(class).len());
                    let s = report::stats(&corpus, &results, run);
                    // The report's statistics, recomputed here from the samples.
                    let mut times: Vec<f64> = run.samples.iter().map(|x| x.time_ns).collect();
                    times.sort_by(f64::total_cmp);
                    let n = times.len();
                    let median = if n % 2 == 1 {
                        times[n / 2]
                    } else {
                        0.5 * (times[n / 2 - 1] + times[n / 2])
                    };
                    let mut iterations: Vec<usize> =
                        run.samples.iter().map(|x| x.iterations).collect();
                    iterations.sort_unstable();
                    let what = format!("{path:?} {class:?}: {s:?}");
                    assert!(times[0] > 0.0, "{what}");
                    assert_eq!(s.count, n, "{what}");
                    assert_eq!(s.median_ns, median, "{what}");
                    assert_eq!(s.worst_ns, times[n - 1], "{what}");
                    assert_eq!(s.median_iterations, iterations[n / 2], "{what}");
                    assert_eq!(s.max_iterations, iterations[n - 1], "{what}");
                    let count = |f: fn(&kestrel_bench::harness::Sample) -> bool| {
                        run.samples.iter().filter(|x| f(x)).count()
                    };
                    assert_eq!(s.capped, count(|x| x.active_set_capped), "{what}");
                    assert_eq!(s.fallback_answers, count(|x| x.fallback_answered), "{what}");
                    if path.is_solver() {
                        let worst = run.samples.iter().map(|x| x.violation).fold(0.0, f64::max);
                        assert_eq!(s.max_violation, worst, "{what}");
                    }
                    if path.is_exact() {
                        assert!(s.max_objective_error < 1e-9, "{path:?} {class:?}");
                        assert!(s.max_violation < 1e-9);
                    }
                }
            }
        }
        let selection = kestrel_bench::harness::selection_iterations(&corpus).unwrap();
        // Every rule reaches the same optimum: the same number of instances per class, and
        // no rule hit the cap.
        assert_eq!(selection.len(), 9);
        assert!(selection.iter().all(|c| c.max < 300 && c.total > 0));
        let corpora = [corpus];
        let text = report::render(&report::ReportInput {
            corpora: &corpora,
            results: std::slice::from_ref(&results),
            ticks: &[],
            machine: report::Machine {
                cpu: "test".into(),
                cores: 1,
                rustc: "rustc".into(),
                load_before: "0".into(),
                load_after: "0".into(),
                date: report::utc_now(),
                wall_seconds: 1.0,
            },
            repeats: 1,
            command: "test".into(),
            floor_drift: None,
            selection: &[selection],
        });
        assert!(text.contains("| `structured-warm+qp` | e |"));
        assert!(text.contains("## Goals"));
        assert!(text.contains("| `LargestDualGain` | c |"));
        let kept = report::with_kept_notes(
            &text,
            Some(
                "old\n<!-- Hand-written notes below this line are kept by `cargo xtask bench-report`. -->\nmy notes\n",
            ),
        );
        assert!(kept.ends_with("my notes\n"));
        assert_eq!(kept.matches(report::NOTES_MARKER).count(), 1);
    });
}

#[test]
fn utc_date_is_well_formed() {
    let d = report::utc_now();
    assert_eq!(d.len(), 16, "{d}");
    assert!(d.starts_with("20"));
}
