//! `kestrel-sweep`: Monte Carlo robustness sweeps and long flights of the Kestrel cascade.
//! `cargo xtask sweep ARGS` forwards here (release build).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use kestrel_sim::long_flight::{self, Law, LongFlight};
use kestrel_sim::robustness_plots;
use kestrel_sim::run::ControllerKind;
use kestrel_sim::scenario::Scenario;
use kestrel_sim::sweep::{self, DrawRanges, INNER_RATES, SweepSettings, slot};

/// Robustness campaign of the cascade on the QDrone2 model.
///
/// Default mode, Monte Carlo: RUNS parameter draws (disturbance scale 0..MAX_SCALE × Table
/// II with random signs, pulse onsets ±5 s and durations 0.5–3 s, plant mass and inertia
/// ±30 % from the controller's, sensor noise 0–2× and latency 0–30 ms, the rotor model with
/// motor lag 5–50 ms and rotor limits 6–9 N in three draws of four, inner rate 100–1000 Hz),
/// each flown by MPC–SMC and MPC–ASMC; a scale grid of the base scenario with and without
/// the rotor model; and a bisection for the largest survivable scale. Writes runs.csv,
/// grid.csv, summary.md, sweep.json and the figures to OUT.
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
    /// Upper end of the survivable-scale bisection.
    #[arg(long, default_value_t = 12.0)]
    bisection_max: f64,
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
    match try_main() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn write(path: &Path, text: &str) -> Result<(), String> {
    std::fs::write(path, text).map_err(|e| format!("cannot write {}: {e}", path.display()))
}

fn progress_bar(total: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(total);
    let style = ProgressStyle::with_template(
        "{msg} [{bar:40}] {pos}/{len} flights, {elapsed_precise} elapsed, about {eta} left",
    )
    .map(|s| s.progress_chars("=> "))
    .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style);
    bar.set_message(what.to_string());
    bar.enable_steady_tick(Duration::from_millis(500));
    bar
}

fn try_main() -> Result<(), String> {
    let cli = Cli::parse();
    let base = match &cli.scenario {
        Some(path) => Scenario::load(path),
        None => Scenario::paper(),
    }
    .map_err(|e| e.to_string())?;
    if let Some(n) = cli.threads {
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

fn monte_carlo(cli: &Cli, base: &Scenario) -> Result<(), String> {
    if !(cli.max_scale.is_finite() && cli.max_scale > 0.0) {
        return Err("--max-scale must be positive".into());
    }
    if !(cli.grid_step.is_finite() && cli.grid_step > 0.0) {
        return Err("--grid-step must be positive".into());
    }
    let ranges = draw_ranges(cli)?;
    let settings = SweepSettings {
        runs: cli.runs,
        seed: cli.seed,
        max_scale: cli.max_scale,
        grid_step: cli.grid_step,
        bisection_max: cli.bisection_max,
        ranges,
        ..SweepSettings::default()
    };
    let out = cli
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out/sweep"));
    std::fs::create_dir_all(&out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let started = Instant::now();
    let bar = progress_bar(0, "sweep");
    let result = sweep::sweep(base, &settings, &|done, total| {
        if bar.length() != Some(total) {
            bar.set_length(total);
        }
        bar.set_position(done);
    })
    .map_err(|e| e.to_string())?;
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();

    write(&out.join("runs.csv"), &sweep::runs_csv(&result))?;
    write(&out.join("grid.csv"), &grid_csv(&result))?;
    let json = serde_json::to_string_pretty(&result).map_err(|e| e.to_string())?;
    write(&out.join("sweep.json"), &json)?;
    let mut md = format!(
        "# Robustness sweep\n\nBase scenario `{}`; {} draws, seed {}; {} flights in {:.1} s \
         wall time on {} worker threads.\n\nCommand: `cargo xtask sweep{} --runs {} --seed {} \
         --max-scale {} --grid-step {} --bisection-max {}{}`\n\n",
        base.name,
        settings.runs,
        settings.seed,
        2 * (result.runs.len() + result.grid.len() + result.single_factors.len())
            + 4 * settings.bisection_steps,
        wall,
        rayon::current_num_threads(),
        scenario_arg(cli),
        settings.runs,
        settings.seed,
        settings.max_scale,
        settings.grid_step,
        settings.bisection_max,
        ranges_args(&settings.ranges)
    );
    md.push_str(&sweep::summary_markdown(&result, &settings));
    write(&out.join("summary.md"), &md)?;
    if !cli.no_plots {
        robustness_plots::rmse_vs_scale(
            &out.join("rmse_vs_scale.png"),
            &result,
            settings.max_scale,
        )
        .map_err(|e| format!("rmse_vs_scale.png: {e}"))?;
        robustness_plots::success_vs_scale(
            &out.join("success_vs_scale.png"),
            &result,
            settings.max_scale,
        )
        .map_err(|e| format!("success_vs_scale.png: {e}"))?;
    }
    for c in ControllerKind::BOTH {
        let ok = result
            .runs
            .iter()
            .filter(|r| r.outcomes[slot(c)].in_control)
            .count();
        println!(
            "{:<9} in control in {ok}/{} draws; first failure at scale {}",
            c.label(),
            result.runs.len(),
            sweep::first_failure_scale(&result, c)
                .map_or_else(|| "none".to_string(), |s| format!("{s:.3}"))
        );
    }
    for l in &result.limits {
        println!(
            "{:<9} rotor model {:<3}: in control up to scale {:.3}, lost at {}",
            l.controller.label(),
            if l.actuator { "on" } else { "off" },
            l.survives,
            l.fails
                .map_or_else(|| "-".to_string(), |f| format!("{f:.3}"))
        );
    }
    println!(
        "{} flights in {wall:.1} s; outputs in {}",
        2 * (result.runs.len() + result.grid.len() + result.single_factors.len())
            + 4 * settings.bisection_steps,
        out.display()
    );
    Ok(())
}

fn grid_csv(result: &sweep::SweepResult) -> String {
    use std::fmt::Write as _;
    let mut out = String::from("scale,actuator");
    for c in ControllerKind::BOTH {
        let id = c.id();
        let _ = write!(
            out,
            ",{id}_in_control,{id}_position_rmse_m,{id}_position_mae_m,{id}_position_max_m,\
             {id}_roll_pitch_rmse_deg,{id}_max_tilt_deg,{id}_saturated_steps"
        );
    }
    out.push('\n');
    for g in &result.grid {
        let _ = write!(out, "{:.4},{}", g.scale, g.actuator);
        for o in &g.outcomes {
            let _ = write!(
                out,
                ",{},{:.6},{:.6},{:.6},{:.6},{:.3},{}",
                o.in_control,
                o.position_rmse,
                o.position_mae,
                o.position_max,
                o.roll_pitch_rmse_deg,
                o.max_tilt_deg,
                o.saturated_steps
            );
        }
        out.push('\n');
    }
    out
}

fn long_flights(cli: &Cli, base: &Scenario) -> Result<(), String> {
    if !(cli.duration.is_finite() && cli.duration > 0.0) {
        return Err("--duration must be positive".into());
    }
    let out = cli
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out/long-flight"));
    std::fs::create_dir_all(&out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let started = Instant::now();
    let bar = ProgressBar::new_spinner();
    bar.set_message(format!(
        "flying {:.0} s with the plain and the safeguarded law",
        cli.duration
    ));
    bar.enable_steady_tick(Duration::from_millis(500));
    let flights: Vec<Result<LongFlight, String>> = {
        use rayon::prelude::*;
        Law::BOTH
            .par_iter()
            .map(|law| long_flight::fly(base, *law, cli.duration, 1.0).map_err(|e| e.to_string()))
            .collect()
    };
    bar.finish_and_clear();
    let flights = flights.into_iter().collect::<Result<Vec<_>, _>>()?;
    let wall = started.elapsed().as_secs_f64();
    write(
        &out.join("long_flight.csv"),
        &long_flight::samples_csv(&flights),
    )?;
    let mut md = format!(
        "# Long flight\n\nBase scenario `{}` flown forward and back (period {:.0} s) for {:.0} s \
         with sensor noise (σ = {} m, {} m/s, {}°, {}°/s) and the disturbance pulses on \
         every forward leg; MPC–ASMC, 1 sample per second. {wall:.1} s wall time.\n\n\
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
        println!(
            "{:<12} completed {} in control {} max error {:.3} m, a0 end {:.2?}, growth {:.2?} per h",
            f.law.id(),
            f.failure.is_none(),
            f.in_control,
            f.max_position_error,
            end,
            growth
        );
        if let Some(reason) = &f.failure {
            md.push_str(&format!("\n{}: {reason}\n", f.law.id()));
        }
    }
    write(&out.join("long_flight.md"), &md)?;
    if !cli.no_plots {
        robustness_plots::long_flight_gains(&out.join("long_flight_gains.png"), &flights)
            .map_err(|e| format!("long_flight_gains.png: {e}"))?;
    }
    println!("{wall:.1} s wall time; outputs in {}", out.display());
    Ok(())
}

/// The draw-range options that differ from their defaults, as command-line text.
fn ranges_args(r: &DrawRanges) -> String {
    let d = DrawRanges::default();
    let mut out = String::new();
    if r.max_latency_ms != d.max_latency_ms {
        out.push_str(&format!(" --max-latency-ms {}", r.max_latency_ms));
    }
    if r.motor_time_constant != d.motor_time_constant {
        let [lo, hi] = r.motor_time_constant;
        out.push_str(&format!(" --motor-lag {lo},{hi}"));
    }
    if r.max_pulse_duration != d.max_pulse_duration {
        out.push_str(&format!(" --max-pulse-duration {}", r.max_pulse_duration));
    }
    if r.max_onset_shift != d.max_onset_shift {
        out.push_str(&format!(" --max-onset-shift {}", r.max_onset_shift));
    }
    if r.rotor_model_always {
        out.push_str(" --rotor-model-always");
    }
    if let Some(rate) = r.inner_rate {
        out.push_str(&format!(" --inner-rate {rate}"));
    }
    out
}

/// The draw ranges of the command line, checked.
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
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi > lo) {
        return Err("--motor-lag: need 0 < LO < HI (a zero lag: use a small LO)".into());
    }
    if !(cli.max_pulse_duration.is_finite() && cli.max_pulse_duration > 0.5) {
        return Err("--max-pulse-duration must be above 0.5 s".into());
    }
    if !(cli.max_onset_shift.is_finite() && cli.max_onset_shift >= 0.0) {
        return Err("--max-onset-shift must be finite and >= 0".into());
    }
    if let Some(rate) = cli.inner_rate
        && !INNER_RATES.contains(&rate)
    {
        return Err(format!(
            "--inner-rate must be one of {INNER_RATES:?} Hz (whole plant steps per tick)"
        ));
    }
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
