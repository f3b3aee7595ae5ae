//! `kestrel-bench`: generate the QP corpus (`corpus`) or run the timing report (`report`).
//! `cargo xtask qp-corpus` and `cargo xtask bench-report` forward here.

use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::{Args, Parser, Subcommand};
use kestrel_bench::corpus::{Class, Corpus, CorpusConfig, Weighting};
use kestrel_bench::harness::{
    CorpusResults, Path, PathRun, merge_min, reference_answers, run_paths, run_ticks,
    selection_iterations,
};
use kestrel_bench::report::{self, Machine, ReportInput};
use kestrel_bench::{BenchError, export};

#[derive(Parser, Debug)]
#[command(
    name = "kestrel-bench",
    about = "Kestrel QP corpus and solver timing report"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Args, Debug, Clone, Copy)]
struct CorpusArgs {
    /// Seed of every random draw of classes a-d.
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// A small corpus (10/10/10/20 instances, 2 s closed loop) for smoke runs.
    #[arg(long)]
    small: bool,
}

impl CorpusArgs {
    fn config(&self) -> CorpusConfig {
        if self.small {
            CorpusConfig::small(self.seed)
        } else {
            CorpusConfig {
                seed: self.seed,
                ..CorpusConfig::default()
            }
        }
    }
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Generate the corpus (both weightings) and write it as JSON lines.
    Corpus {
        #[command(flatten)]
        corpus: CorpusArgs,
        /// Output folder; gets `soft.jsonl` and `stiff.jsonl`.
        #[arg(long, default_value = "target/qp-corpus")]
        out: PathBuf,
    },
    /// Time every path on every instance and write the Markdown report.
    Report {
        #[command(flatten)]
        corpus: CorpusArgs,
        /// Rounds: every path times every instance once per round; the minimum is kept.
        #[arg(long, default_value_t = 5)]
        repeats: usize,
        /// Report file; hand-written notes after its marker line are kept.
        #[arg(long, default_value = "docs/benchmarks.md")]
        out: PathBuf,
    },
    /// Search for the outer tick with the most QP iterations (random restarts and hill
    /// climbing inside a flight envelope); prints the result and writes it as JSON.
    Worst {
        /// Seed of every random draw.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Independent random starts.
        #[arg(long, default_value_t = 40)]
        restarts: usize,
        /// Hill-climbing steps per start.
        #[arg(long, default_value_t = 2000)]
        steps: usize,
        /// Largest distance of a reference sample from the position, per axis, m.
        #[arg(long, default_value_t = 10.0)]
        position_error: f64,
        /// Largest measured and reference speed, per axis, m/s.
        #[arg(long, default_value_t = 5.0)]
        speed: f64,
        /// The JSON result.
        #[arg(long, default_value = "target/qp-worst.json")]
        out: PathBuf,
        /// Also write the worst inputs as the firmware's stress inputs (Rust source).
        #[arg(long)]
        firmware: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    match try_main() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn generate(args: &CorpusArgs) -> Result<Vec<Corpus>, BenchError> {
    let config = args.config();
    Weighting::ALL
        .iter()
        .map(|w| {
            eprintln!("generating the {} corpus (seed {})", w.id(), config.seed);
            Corpus::generate(*w, &config)
        })
        .collect()
}

fn try_main() -> Result<(), BenchError> {
    match Cli::parse().command {
        Command::Worst {
            seed,
            restarts,
            steps,
            position_error,
            speed,
            out,
            firmware,
        } => {
            let positive = |v: f64| v.is_finite() && v > 0.0;
            if !(positive(position_error) && positive(speed)) || restarts == 0 {
                return Err(BenchError::ClosedLoop(
                    "qp-worst: --position-error and --speed must be finite and positive, \
                     --restarts at least 1"
                        .into(),
                ));
            }
            let config = kestrel_bench::worst::SearchConfig {
                seed,
                restarts,
                steps,
                envelope: kestrel_bench::worst::Envelope {
                    position_error,
                    speed,
                },
            };
            let start = Instant::now();
            let result = kestrel_bench::worst::search(&config)?;
            let (work, _) = &result.worst_tick;
            println!(
                "qp-worst: seed {seed}, {restarts} starts x {steps} steps ({} cold ticks, {:.1} s), \
                 envelope |p_ref - p| <= {position_error} m, |v|, |v_ref| <= {speed} m/s per axis, \
                 last acceleration in the box",
                result.evaluations,
                start.elapsed().as_secs_f64()
            );
            println!(
                "worst tick: {} QP iterations (x {}, y {}, z {}); in f32: {} (x {}, y {}, z {})",
                work.total,
                work.per_axis[0],
                work.per_axis[1],
                work.per_axis[2],
                result.worst_tick_f32.total,
                result.worst_tick_f32.per_axis[0],
                result.worst_tick_f32.per_axis[1],
                result.worst_tick_f32.per_axis[2],
            );
            println!("worst axis: {} QP iterations", result.worst_axis.0);
            if let Some(dir) = out.parent() {
                std::fs::create_dir_all(dir)?;
            }
            let mut file = BufWriter::new(std::fs::File::create(&out)?);
            serde_json::to_writer_pretty(&mut file, &result)
                .map_err(|e| BenchError::ClosedLoop(format!("qp-worst: {e}")))?;
            file.flush()?;
            println!("-> {}", out.display());
            if let Some(path) = firmware {
                std::fs::write(&path, kestrel_bench::worst::firmware_source(&result))?;
                println!("-> {}", path.display());
            }
            Ok(())
        }
        Command::Corpus { corpus, out } => {
            let corpora = generate(&corpus)?;
            std::fs::create_dir_all(&out)?;
            for c in &corpora {
                let path = out.join(format!("{}.jsonl", c.weighting.id()));
                let mut file = BufWriter::new(std::fs::File::create(&path)?);
                let lines = export::write_jsonl(c, &mut file)?;
                file.flush()?;
                let counts: Vec<String> = Class::ALL
                    .iter()
                    .map(|k| format!("{}={}", k.id(), c.class(*k).len()))
                    .collect();
                println!(
                    "{}: {lines} instances ({}) -> {}",
                    c.weighting.id(),
                    counts.join(" "),
                    path.display()
                );
            }
            Ok(())
        }
        Command::Report {
            corpus,
            repeats,
            out,
        } => {
            let start = Instant::now();
            let load_before = report::load_average();
            let corpora = generate(&corpus)?;
            let mut results = Vec::new();
            for c in &corpora {
                eprintln!(
                    "{}: clarabel reference (tight tolerances)",
                    c.weighting.id()
                );
                results.push(CorpusResults {
                    weighting: c.weighting,
                    reference: reference_answers(c)?,
                    runs: Vec::new(),
                });
            }
            // Rounds: every path runs every instance once per round and the per-instance
            // minimum over the rounds is kept, so the repeats of all paths are spread over
            // the whole run and see the same mix of machine load.
            let rounds = repeats.max(1);
            let mut floor_first = None;
            let mut floor_last = None;
            for round in 1..=rounds {
                for (c, r) in corpora.iter().zip(results.iter_mut()) {
                    let runs = run_paths(c, &Path::ALL, 1, |what| {
                        eprintln!("round {round}/{rounds}: timing {what}");
                    })?;
                    if c.weighting == Weighting::Soft {
                        let floor = floor_median(c, &runs);
                        if round == 1 {
                            floor_first = floor;
                        }
                        floor_last = floor;
                    }
                    merge_min(&mut r.runs, runs);
                }
            }
            eprintln!("counting iterations per selection rule");
            let selection = corpora
                .iter()
                .map(selection_iterations)
                .collect::<Result<Vec<_>, _>>()?;
            eprintln!("timing the control ticks");
            let ticks = match corpora.first() {
                Some(c) => run_ticks(c, repeats)?,
                None => Vec::new(),
            };
            let floor_drift = floor_first.zip(floor_last);
            let machine = Machine {
                cpu: report::cpu_model(),
                cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
                rustc: report::rustc_version(),
                load_before,
                load_after: report::load_average(),
                date: report::utc_now(),
                wall_seconds: start.elapsed().as_secs_f64(),
            };
            let mut command = String::from("cargo xtask bench-report");
            if corpus.seed != 7 {
                command.push_str(&format!(" --seed {}", corpus.seed));
            }
            if corpus.small {
                command.push_str(" --small");
            }
            if repeats != 5 {
                command.push_str(&format!(" --repeats {repeats}"));
            }
            let rendered = report::render(&ReportInput {
                corpora: &corpora,
                results: &results,
                ticks: &ticks,
                machine,
                repeats,
                command,
                floor_drift,
                selection: &selection,
            });
            let previous = std::fs::read_to_string(&out).ok();
            let text = report::with_kept_notes(&rendered, previous.as_deref());
            if let Some(parent) = out.parent() {
                std::fs::create_dir_all(parent)?;
            }
            std::fs::write(&out, &text)?;
            print!("{rendered}");
            println!("\nwritten to {}", out.display());
            Ok(())
        }
    }
}

/// The floor's median on class e in one round of runs, ns.
fn floor_median(corpus: &Corpus, runs: &[PathRun]) -> Option<f64> {
    let results = CorpusResults {
        weighting: corpus.weighting,
        reference: Vec::new(),
        runs: Vec::new(),
    };
    runs.iter()
        .find(|r| r.path == Path::Floor && r.class == Class::ClosedLoop)
        .map(|r| report::stats(corpus, &results, r).median_ns)
}
