//! `kestrel-sim`: runs a scenario with MPC–SMC and/or MPC–ASMC and writes the CSV logs,
//! `results.json`, `report.md` and the figures. `cargo xtask sim ARGS` forwards here.

use std::io::BufWriter;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::{Parser, ValueEnum};
use kestrel_sim::console;
use kestrel_sim::outdir::OutputDir;
use kestrel_sim::output::{
    CsvLog, LogInfo, McapLog, csv_name, is_output_name, mcap_name, write_reports,
};
use kestrel_sim::plots::write_figures;
use kestrel_sim::run::{ControllerKind, RunResult, run_streaming};
use kestrel_sim::scenario::{Scalar, Scenario};

/// Closed-loop simulation of the Kestrel cascade (MPC outer loop, flatness mapping,
/// ASMC or SMC attitude loop) on the QDrone2 model, reproducing the paper's Section IV.
///
/// Prints the Table III metrics of each run and the folder the outputs went to: one CSV
/// log per controller (every signal), results.json, report.md (Table III beside the
/// paper's), scenario.toml (the scenario as run) and fig1..fig4 PNGs (and fig5, the
/// disturbance estimate against the true disturbance, when the estimator is on).
#[derive(Debug, Parser)]
#[command(name = "kestrel-sim", version)]
struct Cli {
    /// Scenario TOML file. Default: the built-in paper scenario (scenarios/paper.toml,
    /// embedded in the binary, so this works from any directory). Missing fields take the
    /// paper values; unknown or invalid fields are rejected with their name.
    #[arg(long, value_name = "FILE")]
    scenario: Option<PathBuf>,

    /// Inner-loop law: `asmc` (MPC–ASMC), `smc` (the MPC–SMC baseline) or `both`.
    #[arg(long, value_enum, default_value_t = ControllerArg::Both)]
    controller: ControllerArg,

    /// Output folder, created if needed. Default: out/<scenario name>, with a `-f32`
    /// suffix when the cascade runs in f32. Checked before the run; it must hold only
    /// files kestrel-sim writes, and is replaced as a whole once the new run is complete
    /// (until then it holds the previous run).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,

    /// Scalar type of the cascade (the plant is always f64): `f64`, or `f32` as flown on
    /// the Cortex-M4F. Default: the scenario's `scalar` field (f64 in the paper scenario).
    #[arg(long, value_enum)]
    scalar: Option<ScalarArg>,

    /// Seed of the sensor noise (and of anything else random in the scenario), replacing
    /// the scenario's `seed`; the output folder gets a `-seed<N>` suffix by default.
    #[arg(long)]
    seed: Option<u64>,

    /// Skip the PNG figures (the CSV, JSON and Markdown outputs are still written).
    #[arg(long)]
    no_plots: bool,

    /// Also write an MCAP flight log per controller (`asmc.mcap`, `smc.mcap`) for
    /// Foxglove Studio and PlotJuggler: one channel per record type, JSON with JSON
    /// Schemas, written as the run goes (docs/flight-logs.md).
    #[arg(long)]
    mcap: bool,

    /// Simulated duration, s, replacing the scenario's `duration`.
    #[arg(long, value_name = "SECONDS")]
    duration: Option<f64>,

    /// Logging period, s, replacing the scenario's `rates.log_period` (a whole number of
    /// plant steps; the inner period logs every tick, what a replay needs).
    #[arg(long, value_name = "SECONDS")]
    log_period: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ControllerArg {
    /// MPC–ASMC only.
    Asmc,
    /// MPC–SMC only.
    Smc,
    /// MPC–SMC, then MPC–ASMC.
    Both,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ScalarArg {
    /// Double precision.
    F64,
    /// Single precision.
    F32,
}

fn main() -> ExitCode {
    // A panic is a bug, but it still ends with the error exit code and a message.
    std::panic::set_hook(Box::new(|info| {
        console::note(&format!("error: internal: {info}"));
    }));
    match std::panic::catch_unwind(try_main) {
        Ok(Ok(())) => ExitCode::SUCCESS,
        Ok(Err(e)) => {
            console::note(&format!("error: {e}"));
            ExitCode::FAILURE
        }
        Err(_) => ExitCode::FAILURE,
    }
}

/// Logged samples each run keeps in memory for the figures (the CSV gets all of them).
const FIGURE_SAMPLES: usize = 1 << 13;

fn try_main() -> Result<(), String> {
    let cli = Cli::parse();
    let mut scenario = match &cli.scenario {
        Some(path) => Scenario::load(path),
        None => Scenario::paper(),
    }
    .map_err(|e| e.to_string())?;
    if let Some(s) = cli.scalar {
        scenario.scalar = match s {
            ScalarArg::F64 => Scalar::F64,
            ScalarArg::F32 => Scalar::F32,
        };
    }
    if let Some(seed) = cli.seed {
        scenario.seed = seed;
    }
    if let Some(duration) = cli.duration {
        scenario.duration = duration;
    }
    if let Some(period) = cli.log_period {
        scenario.rates.log_period = period;
    }
    scenario.validate().map_err(|e| e.to_string())?;
    let kinds: &[ControllerKind] = match cli.controller {
        ControllerArg::Asmc => &[ControllerKind::Asmc],
        ControllerArg::Smc => &[ControllerKind::Smc],
        ControllerArg::Both => &ControllerKind::BOTH,
    };
    let out_path = cli.out.clone().unwrap_or_else(|| {
        let mut suffix = if scenario.scalar == Scalar::F32 {
            "-f32".to_owned()
        } else {
            String::new()
        };
        if let Some(seed) = cli.seed {
            suffix.push_str(&format!("-seed{seed}"));
        }
        PathBuf::from("out").join(format!("{}{suffix}", scenario.name))
    });
    // Checked before anything is simulated; the run is written beside it and replaces its
    // content only once complete.
    let out = OutputDir::prepare(&out_path, is_output_name).map_err(|e| e.to_string())?;
    for leftover in out.removed_leftovers() {
        console::note(&format!(
            "removed {}, left by an earlier run that did not finish",
            leftover.display()
        ));
    }

    let mut runs: Vec<RunResult> = Vec::new();
    let mut wall_times = Vec::new();
    for &kind in kinds {
        let csv = csv_name(kind);
        let file = std::fs::File::create(out.path(&csv))
            .map_err(|e| format!("cannot write {csv}: {e}"))?;
        let mut log = CsvLog::new(BufWriter::new(file)).map_err(|e| format!("{csv}: {e}"))?;
        let mcap_name = mcap_name(kind);
        let mut flight_log = if cli.mcap {
            let file = std::fs::File::create(out.path(&mcap_name))
                .map_err(|e| format!("cannot write {mcap_name}: {e}"))?;
            let info = LogInfo {
                controller: kind.id().to_owned(),
                scalar: scenario.scalar.to_string(),
                scenario_toml: scenario.to_toml_string().map_err(|e| e.to_string())?,
                outer_period: scenario.rates.outer_period,
            };
            Some(
                McapLog::new(BufWriter::new(file), &info)
                    .map_err(|e| format!("{mcap_name}: {e}"))?,
            )
        } else {
            None
        };
        // Wall time of the simulation alone: the time spent writing the log is taken out.
        let mut logging = Duration::ZERO;
        let started = Instant::now();
        let result = run_streaming(
            &scenario,
            kind,
            &mut |s| {
                let at = Instant::now();
                let written = log.row(s).and_then(|()| match &mut flight_log {
                    Some(mcap) => mcap.write(s),
                    None => Ok(()),
                });
                logging += at.elapsed();
                written
            },
            FIGURE_SAMPLES,
        )
        .map_err(|e| format!("{kind}: {e}"))?;
        let wall = started.elapsed().saturating_sub(logging).as_secs_f64();
        log.finish().map_err(|e| format!("{csv}: {e}"))?;
        if let Some(mcap) = flight_log {
            mcap.finish().map_err(|e| format!("{mcap_name}: {e}"))?;
        }
        let m = &result.metrics;
        console::line(&format!(
            "{:<9} ({}) {:>7.3} s wall | RMSE {:.4} m  MAE {:.4} m  max {:.4} m  \
             roll-pitch RMSE {:.3} deg | {}",
            kind.label(),
            scenario.scalar,
            wall,
            m.position_rmse,
            m.position_mae,
            m.position_max,
            m.roll_pitch_rmse_deg,
            result.summary.verdict,
        ));
        wall_times.push(wall);
        runs.push(result);
    }
    if wall_times.len() > 1 {
        console::line(&format!(
            "simulation total: {:.3} s wall",
            wall_times.iter().sum::<f64>()
        ));
    }

    let figures = if cli.no_plots {
        Vec::new()
    } else {
        write_figures(out.staging(), &scenario, &runs).map_err(|e| format!("figures: {e}"))?
    };
    let command = reproduce_command();
    write_reports(&out, &scenario, &runs, &wall_times, &command, &figures)
        .map_err(|e| format!("writing {}: {e}", out_path.display()))?;
    let committed = out
        .commit()
        .map_err(|e| format!("cannot put the run into {}: {e}", out_path.display()))?;
    committed.announce("run", &out_path);
    Ok(())
}

/// The command line that reproduces this run, as `cargo xtask sim ...`.
fn reproduce_command() -> String {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.is_empty() {
        "cargo xtask sim".into()
    } else {
        format!("cargo xtask sim {}", args.join(" "))
    }
}
