//! `kestrel-sweep`: Monte Carlo robustness sweeps and long flights of the Kestrel cascade.
//! `cargo xtask sweep ARGS` forwards here (release build).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Parser;
use kestrel_sim::console::{self, Progress};
use kestrel_sim::long_flight::{self, Law, LongFlight};
use kestrel_sim::outdir::OutputDir;
use kestrel_sim::robustness_plots;
use kestrel_sim::run::ControllerKind;
use kestrel_sim::scenario::Scenario;
use kestrel_sim::sweep::{
    self, DrawRanges, PARTIAL_FORMAT, Shard, SweepPartial, SweepSettings, slot,
};

/// Robustness campaign of the cascade on the QDrone2 model.
///
/// Default mode, Monte Carlo: RUNS parameter draws (disturbance scale 0..MAX_SCALE × Table
/// II with random signs, pulse onsets ±5 s and durations 0.5–3 s, plant mass and inertia
/// ±30 % from the controller's, sensor noise 0–2× and latency 0–30 ms, the rotor model with
/// motor lag 5–50 ms and rotor limits 6–9 N in three draws of four, inner rate 100–1000 Hz),
/// each flown by MPC–SMC and MPC–ASMC; a scale grid of the base scenario with and without
/// the rotor model; and a bisection for the largest survivable scale. Writes runs.csv,
/// grid.csv, summary.md, sweep.json and the figures (RMSE, success and survival against the
/// rotors' torque authority, by scale) to OUT.
///
/// With --long-flight: DURATION seconds (default one hour) of the base trajectory flown
/// back and forth with sensor noise, by MPC–ASMC with the plain adaptation law and with
/// the safeguarded one; writes long_flight.csv, long_flight.md and long_flight_gains.png.
#[derive(Debug, Parser)]
#[command(name = "kestrel-sweep", version)]
struct Cli {
    /// Base scenario TOML. Default: the built-in paper scenario.
    #[arg(long, value_name = "FILE")]
    scenario: Option<PathBuf>,
    /// Output folder. Default: out/sweep (out/long-flight with --long-flight).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Monte Carlo parameter draws (each flown by both controllers).
    #[arg(long, default_value_t = 200)]
    runs: usize,
    /// Seed of the draws.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Largest disturbance scale of the draws and the grid (× Table II).
    #[arg(long, default_value_t = 3.0)]
    max_scale: f64,
    /// Step of the scale grid.
    #[arg(long, default_value_t = 0.25)]
    grid_step: f64,
    /// Upper end of the survivable-scale bisection (× Table II).
    #[arg(long, default_value_t = 12.0)]
    bisection_max: f64,
    /// Steps of the bisection: the limit is known to BISECTION_MAX / 2^(STEPS − 1).
    #[arg(long, default_value_t = 10)]
    bisection_steps: usize,
    /// Fly only shard K of N of the sweep (1 ≤ K ≤ N) and write its partial result,
    /// `shard-K-of-N.json`, into the output folder (default out/sweep-shards); combine
    /// the N partials with `kestrel-sweep merge` (`cargo xtask sweep merge`).
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
    /// Largest measurement latency of the draws, whole ms.
    #[arg(long, default_value_t = 30)]
    max_latency_ms: u32,
    /// Motor time-constant range of the draws, s: `LO,HI`.
    #[arg(long, value_name = "LO,HI", default_value = "0.005,0.05")]
    motor_lag: String,
    /// Longest pulse duration of the draws, s (shortest 0.5 s).
    #[arg(long, default_value_t = 3.0)]
    max_pulse_duration: f64,
    /// Largest pulse-onset shift of the draws, s (either way).
    #[arg(long, default_value_t = 5.0)]
    max_onset_shift: f64,
    /// The rotor model on in every draw (default: in three of four).
    #[arg(long)]
    rotor_model_always: bool,
    /// Fly every draw at this inner rate, Hz (default: drawn from 1000, 500, 250, 100).
    #[arg(long)]
    inner_rate: Option<f64>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Also fly every draw once per factor (disturbance scale, pulse timing, mass,
    /// inertia, noise, latency, rotor model, inner rate) with that factor removed, and
    /// report how many draws each factor alone loses (9 × the Monte Carlo flights).
    #[arg(long)]
    ablation: bool,
    /// Skip the figures.
    #[arg(long)]
    no_plots: bool,
    /// Long-flight mode instead of the Monte Carlo sweep.
    #[arg(long)]
    long_flight: bool,
    /// Long flight: simulated duration, s.
    #[arg(long, default_value_t = 3600.0)]
    duration: f64,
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

/// `kestrel-sweep merge`: partial results of the shards of one sweep into its outputs.
#[derive(Debug, Parser)]
#[command(name = "kestrel-sweep merge", version)]
struct MergeCli {
    /// The partial results (`shard-K-of-N.json`) of every shard, in any order.
    #[arg(required = true, value_name = "PARTIAL")]
    partials: Vec<PathBuf>,
    /// Output folder. Default: out/sweep.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Skip the figures.
    #[arg(long)]
    no_plots: bool,
}

/// Whether `name` is a file the Monte Carlo sweep writes into its folder.
fn is_sweep_output(name: &str) -> bool {
    matches!(
        name,
        "runs.csv"
            | "grid.csv"
            | "sweep.json"
            | "summary.md"
            | "rmse_vs_scale.png"
            | "success_vs_scale.png"
            | "survival_vs_scale.png"
    )
}

/// Whether `name` is a file the long flight writes into its folder.
fn is_long_flight_output(name: &str) -> bool {
    matches!(
        name,
        "long_flight.csv" | "long_flight.md" | "long_flight_gains.png"
    )
}

fn try_main() -> Result<(), String> {
    let args: Vec<std::ffi::OsString> = std::env::args_os().collect();
    if args.get(1).is_some_and(|a| a == "merge") {
        let cli = MergeCli::parse_from(
            std::iter::once(std::ffi::OsString::from("kestrel-sweep merge"))
                .chain(args.into_iter().skip(2)),
        );
        return merge_main(&cli);
    }
    let cli = Cli::parse();
    let base = match &cli.scenario {
        Some(path) => Scenario::load(path),
        None => Scenario::paper(),
    }
    .map_err(|e| e.to_string())?;
    if let Some(n) = cli.threads {
        if n == 0 {
            return Err("--threads: at least 1".into());
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .map_err(|e| format!("cannot size the worker pool: {e}"))?;
    }
    if cli.long_flight {
        long_flights(&cli, &base)
    } else {
        monte_carlo(&cli, &base)
    }
}

/// Progress lines of a batch without a terminal: every 10 s.
const PROGRESS_EVERY: Duration = Duration::from_secs(10);

fn settings_of(cli: &Cli) -> Result<SweepSettings, String> {
    let settings = SweepSettings {
        runs: cli.runs,
        seed: cli.seed,
        max_scale: cli.max_scale,
        grid_step: cli.grid_step,
        bisection_max: cli.bisection_max,
        bisection_steps: cli.bisection_steps,
        ranges: draw_ranges(cli)?,
        ablation: cli.ablation,
    };
    settings.validate().map_err(|e| e.to_string())?;
    Ok(settings)
}

fn monte_carlo(cli: &Cli, base: &Scenario) -> Result<(), String> {
    let settings = settings_of(cli)?;
    let scenario_arg = cli.scenario.as_ref().map(|p| p.display().to_string());
    if let Some(shard) = &cli.shard {
        let shard = Shard::parse(shard).map_err(|e| format!("--shard: {e}"))?;
        return one_shard(cli, base, &settings, shard, scenario_arg);
    }
    let out_path = cli
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out/sweep"));
    let out = OutputDir::prepare(&out_path, is_sweep_output).map_err(|e| e.to_string())?;
    let started = Instant::now();
    let progress = Progress::new("sweep", PROGRESS_EVERY);
    let partial = sweep::sweep_shard(base, &settings, Shard::WHOLE, scenario_arg, &|d, t| {
        progress.update(d, t)
    })
    .map_err(|e| e.to_string())?;
    progress.finish();
    let wall = started.elapsed().as_secs_f64();
    let (base, settings, result) = sweep::merge(&[partial]).map_err(|e| e.to_string())?;
    let scenario_arg = cli.scenario.as_ref().map(|p| p.display().to_string());
    write_sweep(
        out,
        cli.no_plots,
        &base,
        scenario_arg.as_deref(),
        &settings,
        &result,
    )?;
    console::line(&format!(
        "{} flights in {wall:.1} s wall time on {} worker threads",
        sweep::flight_count(&result, &settings),
        rayon::current_num_threads()
    ));
    Ok(())
}

/// `--shard K/N`: flies the shard and writes its partial result, atomically, as
/// `shard-K-of-N.json` in the output folder (which many shards may share).
fn one_shard(
    cli: &Cli,
    base: &Scenario,
    settings: &SweepSettings,
    shard: Shard,
    scenario_arg: Option<String>,
) -> Result<(), String> {
    let dir = cli
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out/sweep-shards"));
    let name = format!("shard-{}-of-{}.json", shard.index, shard.count);
    let path = dir.join(&name);
    // Checked before the flights: a folder that can be written.
    if dir.exists() && !dir.is_dir() {
        return Err(format!(
            "output folder `{}`: exists and is not a folder",
            dir.display()
        ));
    }
    std::fs::create_dir_all(&dir)
        .map_err(|e| format!("output folder `{}`: cannot be created: {e}", dir.display()))?;
    // Temporary files of killed runs of this shard.
    let stale_prefix = format!(".{name}.partial-");
    if let Ok(entries) = std::fs::read_dir(&dir) {
        for entry in entries.flatten() {
            let file_name = entry.file_name().to_string_lossy().into_owned();
            let dead = file_name
                .strip_prefix(&stale_prefix)
                .and_then(|pid| pid.parse::<u32>().ok())
                .is_some_and(|pid| {
                    cfg!(target_os = "linux")
                        && !std::path::Path::new("/proc").join(pid.to_string()).exists()
                });
            if dead {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
    let temp = dir.join(format!(".{name}.partial-{}", std::process::id()));
    std::fs::write(&temp, b"")
        .map_err(|e| format!("output folder `{}`: cannot be written: {e}", dir.display()))?;
    let started = Instant::now();
    let progress = Progress::new(&format!("shard {shard}"), PROGRESS_EVERY);
    let flown = sweep::sweep_shard(base, settings, shard, scenario_arg, &|d, t| {
        progress.update(d, t)
    });
    progress.finish();
    let partial = match flown {
        Ok(p) => p,
        Err(e) => {
            let _ = std::fs::remove_file(&temp);
            return Err(e.to_string());
        }
    };
    let json = serde_json::to_string(&partial).map_err(|e| e.to_string())?;
    let written = std::fs::write(&temp, json + "\n").and_then(|()| std::fs::rename(&temp, &path));
    if let Err(e) = written {
        let _ = std::fs::remove_file(&temp);
        return Err(format!("cannot write {}: {e}", path.display()));
    }
    console::line(&format!(
        "shard {shard}: {} jobs and {} bisections in {:.1} s; partial result in {}",
        partial.outcomes.len(),
        partial.limits.len(),
        started.elapsed().as_secs_f64(),
        path.display()
    ));
    Ok(())
}

fn merge_main(cli: &MergeCli) -> Result<(), String> {
    let out_path = cli
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out/sweep"));
    let out = OutputDir::prepare(&out_path, is_sweep_output).map_err(|e| e.to_string())?;
    let mut partials = Vec::new();
    for path in &cli.partials {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let partial: SweepPartial = serde_json::from_str(&text).map_err(|e| {
            format!(
                "{}: not a partial sweep result ({PARTIAL_FORMAT}): {e}",
                path.display()
            )
        })?;
        partials.push(partial);
    }
    let scenario_arg = partials.first().and_then(|p| p.scenario_arg.clone());
    let (base, settings, result) = sweep::merge(&partials).map_err(|e| e.to_string())?;
    write_sweep(
        out,
        cli.no_plots,
        &base,
        scenario_arg.as_deref(),
        &settings,
        &result,
    )
}

/// The sweep's files (runs.csv, grid.csv, sweep.json, summary.md and the figures) into
/// `out`, which then holds them and nothing else; the verdict lines on stdout.
fn write_sweep(
    out: OutputDir,
    no_plots: bool,
    base: &Scenario,
    scenario_arg: Option<&str>,
    settings: &SweepSettings,
    result: &sweep::SweepResult,
) -> Result<(), String> {
    let fail = |e: std::io::Error| format!("writing {}: {e}", out.target().display());
    out.write("runs.csv", sweep::runs_csv(result))
        .map_err(fail)?;
    out.write("grid.csv", sweep::grid_csv(result))
        .map_err(fail)?;
    let json = serde_json::to_string_pretty(result).map_err(|e| e.to_string())?;
    out.write("sweep.json", json).map_err(fail)?;
    if !no_plots {
        robustness_plots::rmse_vs_scale(&out.path("rmse_vs_scale.png"), result, settings.max_scale)
            .map_err(|e| format!("rmse_vs_scale.png: {e}"))?;
        robustness_plots::success_vs_scale(
            &out.path("success_vs_scale.png"),
            result,
            settings.max_scale,
        )
        .map_err(|e| format!("success_vs_scale.png: {e}"))?;
        robustness_plots::survival_vs_scale(
            &out.path("survival_vs_scale.png"),
            base,
            result,
            settings.max_scale,
        )
        .map_err(|e| format!("survival_vs_scale.png: {e}"))?;
    }
    out.write(
        "summary.md",
        sweep::summary_file(base, scenario_arg, settings, result),
    )
    .map_err(fail)?;
    let target = out.target().to_path_buf();
    let committed = out
        .commit()
        .map_err(|e| format!("cannot put the sweep into {}: {e}", target.display()))?;
    for c in ControllerKind::BOTH {
        let ok = result
            .runs
            .iter()
            .filter(|r| r.outcomes[slot(c)].in_control)
            .count();
        console::line(&format!(
            "{:<9} in control in {ok}/{} draws; first failure at scale {}",
            c.label(),
            result.runs.len(),
            sweep::first_failure_scale(result, c)
                .map_or_else(|| "none".to_string(), |s| format!("{s:.3}"))
        ));
    }
    for l in &result.limits {
        console::line(&format!(
            "{:<9} rotor model {:<3}: in control up to scale {:.3}, lost at {} (bisection \
             resolution {:.3})",
            l.controller.label(),
            if l.actuator { "on" } else { "off" },
            l.survives,
            l.fails
                .map_or_else(|| "-".to_string(), |f| format!("{f:.3}")),
            settings.bisection_resolution()
        ));
    }
    committed.announce("sweep", &target);
    Ok(())
}

fn long_flights(cli: &Cli, base: &Scenario) -> Result<(), String> {
    long_flight::check_duration(cli.duration).map_err(|e| format!("--duration: {e}"))?;
    let out_path = cli
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out/long-flight"));
    let out = OutputDir::prepare(&out_path, is_long_flight_output).map_err(|e| e.to_string())?;
    let started = Instant::now();
    console::note(&format!(
        "flying {:.0} s with the plain and the safeguarded law",
        cli.duration
    ));
    let flights: Vec<Result<LongFlight, String>> = {
        use rayon::prelude::*;
        Law::BOTH
            .par_iter()
            .map(|law| long_flight::fly(base, *law, cli.duration, 1.0).map_err(|e| e.to_string()))
            .collect()
    };
    let flights = flights.into_iter().collect::<Result<Vec<_>, _>>()?;
    let wall = started.elapsed().as_secs_f64();
    let fail = |e: std::io::Error| format!("writing {}: {e}", out_path.display());
    out.write("long_flight.csv", long_flight::samples_csv(&flights))
        .map_err(fail)?;
    let mut md = format!(
        "# Long flight\n\nBase scenario `{}` flown forward and back (period {:.0} s) for {:.0} s \
         with sensor noise (σ = {} m, {} m/s, {}°, {}°/s), measurement latency {} s, the \
         rotor model {}, and the disturbance pulses on every forward leg; MPC–ASMC, 1 \
         sample per second. The maxima are over every plant step.\n\n\
         Command: `cargo xtask sweep{} --long-flight --duration {}`\n\n\
         | law | completed | in control | max position error [m] | RMSE last period [m] | max tilt [°] | â₀ at end (roll, pitch, yaw) [rad/s²] | â₀ growth, 2nd half (roll, pitch, yaw) [rad/s² per h] | K_eff max (roll, pitch) [rad/s²] |\n\
         |---|---|---|---|---|---|---|---|---|\n",
        base.name,
        2.0 * base.duration,
        cli.duration,
        base.sensor_noise.position_std,
        base.sensor_noise.velocity_std,
        base.sensor_noise.attitude_std_deg,
        base.sensor_noise.rate_std_deg,
        base.sensor_noise.latency,
        if base.actuator.enabled {
            format!(
                "on (rotor thrust {}–{} N, motor time constant {} s)",
                base.actuator.rotor_thrust_min,
                base.actuator.rotor_thrust_max,
                base.actuator.motor_time_constant
            )
        } else {
            "off".to_string()
        },
        scenario_arg(cli),
        cli.duration
    );
    for f in &flights {
        let end = f.last().map_or([f64::NAN; 3], |s| s.a0);
        let growth = f.a0_growth_per_hour();
        let k_max = f.samples.iter().fold([0.0_f64; 2], |m, s| {
            [m[0].max(s.effective_gain[0]), m[1].max(s.effective_gain[1])]
        });
        md.push_str(&format!(
            "| {} | {} | {} | {:.3} | {:.4} | {:.1} | {:.2}, {:.2}, {:.2} | {:.2}, {:.2}, {:.2} | {:.1}, {:.1} |\n",
            f.law.id(),
            f.failure.is_none(),
            f.in_control,
            f.max_position_error,
            f.last_period_rmse,
            f.max_tilt_deg,
            end[0],
            end[1],
            end[2],
            growth[0],
            growth[1],
            growth[2],
            k_max[0],
            k_max[1]
        ));
        console::line(&format!(
            "{:<12} completed {} in control {} max error {:.3} m, a0 end {:.2?}, growth {:.2?} per h",
            f.law.id(),
            f.failure.is_none(),
            f.in_control,
            f.max_position_error,
            end,
            growth
        ));
        if let Some(reason) = &f.failure {
            md.push_str(&format!("\n{}: {reason}\n", f.law.id()));
        }
    }
    if !cli.no_plots {
        robustness_plots::long_flight_gains(&out.path("long_flight_gains.png"), &flights)
            .map_err(|e| format!("long_flight_gains.png: {e}"))?;
    }
    out.write("long_flight.md", &md).map_err(fail)?;
    out.commit()
        .map_err(|e| format!("cannot put the flight into {}: {e}", out_path.display()))?;
    console::line(&format!(
        "{wall:.1} s wall time; outputs in {}",
        out_path.display()
    ));
    Ok(())
}

/// The draw ranges of the command line (checked with the other settings by
/// [`SweepSettings::validate`]).
fn draw_ranges(cli: &Cli) -> Result<DrawRanges, String> {
    let lag: Vec<f64> = cli
        .motor_lag
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("--motor-lag: {e} (expected LO,HI in s)"))?;
    let [lo, hi] = lag[..] else {
        return Err("--motor-lag: expected two values LO,HI in s".into());
    };
    Ok(DrawRanges {
        max_latency_ms: cli.max_latency_ms,
        motor_time_constant: [lo, hi],
        max_pulse_duration: cli.max_pulse_duration,
        max_onset_shift: cli.max_onset_shift,
        rotor_model_always: cli.rotor_model_always,
        inner_rate: cli.inner_rate,
    })
}

/// ` --scenario FILE` when a scenario file was given (for the command lines the reports
/// print), else nothing.
fn scenario_arg(cli: &Cli) -> String {
    cli.scenario
        .as_ref()
        .map(|p| format!(" --scenario {}", p.display()))
        .unwrap_or_default()
}
