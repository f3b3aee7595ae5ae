//! The sweep's reports: the per-run CSV and the Markdown summary. They read a
//! [`SweepResult`] and run nothing.

use std::fmt::Write as _;

use super::{
    Distribution, DrawRanges, Outcome, PairedRun, Perturbation, SweepResult, SweepSettings,
    first_failure_scale, slot,
};
use crate::run::ControllerKind;
use crate::scenario::Scenario;

/// The grid CSV: one row per grid point, both controllers' metrics.
pub fn grid_csv(result: &SweepResult) -> String {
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
            outcome_columns(&mut out, o);
        }
        out.push('\n');
    }
    out
}

/// The metric columns of one outcome that `grid.csv` and `runs.csv` share, each with a
/// leading comma.
fn outcome_columns(out: &mut String, o: &Outcome) {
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

/// Flights a sweep with `settings` and this result flies.
pub fn flight_count(result: &SweepResult, settings: &SweepSettings) -> usize {
    2 * (result.runs.len()
        + result.grid.len()
        + result.single_factors.len()
        + result.ablation.len())
        + 4 * settings.bisection_steps
}

/// The command line that reproduces a sweep (`scenario_arg`: the `--scenario` file as
/// given, `None` for the built-in paper scenario).
pub fn sweep_command(scenario_arg: Option<&str>, settings: &SweepSettings) -> String {
    let mut out = String::from("cargo xtask sweep");
    if let Some(path) = scenario_arg {
        out.push_str(&format!(" --scenario {path}"));
    }
    out.push_str(&format!(
        " --runs {} --seed {} --max-scale {} --grid-step {} --bisection-max {}",
        settings.runs,
        settings.seed,
        settings.max_scale,
        settings.grid_step,
        settings.bisection_max
    ));
    if settings.ablation {
        out.push_str(" --ablation");
    }
    if settings.bisection_steps != SweepSettings::default().bisection_steps {
        out.push_str(&format!(" --bisection-steps {}", settings.bisection_steps));
    }
    out.push_str(&ranges_args(&settings.ranges));
    out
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

/// `summary.md`: a header naming the base scenario and the command, then
/// [`summary_markdown`]. Deterministic (no wall time), so a merged sharded sweep writes the
/// same file as the sweep in one run.
pub fn summary_file(
    base: &Scenario,
    scenario_arg: Option<&str>,
    settings: &SweepSettings,
    result: &SweepResult,
) -> String {
    let mut md = format!(
        "# Robustness sweep\n\nBase scenario `{}`; {} draws, seed {}; {} flights.\n\n\
         Command: `{}`\n\n",
        base.name,
        settings.runs,
        settings.seed,
        flight_count(result, settings),
        sweep_command(scenario_arg, settings)
    );
    md.push_str(&summary_markdown(result, settings));
    md.push_str(&super::survival_markdown(base, result, settings));
    md
}

/// The per-run CSV: the draw's parameters and both controllers' metrics, one row per run.
pub fn runs_csv(result: &SweepResult) -> String {
    let pulses = result
        .runs
        .first()
        .map_or(0, |r| r.perturbation.pulses.len());
    let mut out = String::from(
        "index,scale,mass_scale,inertia_scale_x,inertia_scale_y,inertia_scale_z,noise_level,\
         latency_s,actuator,motor_time_constant_s,rotor_thrust_max_n,inner_rate_hz",
    );
    for i in 0..pulses {
        let _ = write!(
            out,
            ",pulse{i}_sign,pulse{i}_onset_shift_s,pulse{i}_duration_s"
        );
    }
    for c in ControllerKind::BOTH {
        let id = c.id();
        let _ = write!(
            out,
            ",{id}_in_control,{id}_position_rmse_m,{id}_position_mae_m,{id}_position_max_m,\
             {id}_roll_pitch_rmse_deg,{id}_max_tilt_deg,{id}_saturated_steps,{id}_fault_ticks,\
             {id}_max_qp_iterations"
        );
    }
    out.push('\n');
    for r in &result.runs {
        let p = &r.perturbation;
        let _ = write!(
            out,
            "{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.3},{},{:.6},{:.6},{}",
            p.index,
            p.scale,
            p.mass_scale,
            p.inertia_scale[0],
            p.inertia_scale[1],
            p.inertia_scale[2],
            p.noise_level,
            p.latency,
            p.actuator,
            p.motor_time_constant,
            p.rotor_thrust_max,
            p.inner_rate
        );
        for q in &p.pulses {
            let _ = write!(out, ",{},{:.6},{:.6}", q.sign, q.onset_shift, q.duration);
        }
        for o in &r.outcomes {
            outcome_columns(&mut out, o);
            let _ = write!(out, ",{},{}", o.fault_ticks, o.max_qp_iterations);
        }
        out.push('\n');
    }
    out
}

/// A Table III metric: its label and how to read it from an outcome.
type MetricColumn = (&'static str, fn(&Outcome) -> f64);

fn fmt_distribution(d: Option<Distribution>) -> String {
    match d {
        Some(d) => format!(
            "{:.3} | {:.3} | {:.3} | {:.3} | {:.3}",
            d.p5, d.median, d.mean, d.p95, d.max
        ),
        None => "– | – | – | – | –".into(),
    }
}

/// A parameter of the draws for the per-parameter table: name, value (None: not
/// applicable to this draw), bin edges.
type Factor = (
    &'static str,
    fn(&Perturbation) -> Option<f64>,
    &'static [f64],
);

fn factors() -> [Factor; 9] {
    [
        (
            "disturbance scale",
            |p| Some(p.scale),
            &[0.0, 0.5, 1.0, 1.5, 2.0, 3.0],
        ),
        (
            "mass scale",
            |p| Some(p.mass_scale),
            &[0.7, 0.85, 1.0, 1.15, 1.3],
        ),
        (
            "smallest inertia scale",
            |p| {
                Some(
                    p.inertia_scale
                        .iter()
                        .copied()
                        .fold(f64::INFINITY, f64::min),
                )
            },
            &[0.7, 0.85, 1.0, 1.3],
        ),
        (
            "noise level (× scenario σ)",
            |p| Some(p.noise_level),
            &[0.0, 0.5, 1.0, 1.5, 2.0],
        ),
        (
            "latency [s]",
            |p| Some(p.latency),
            &[0.0, 0.005, 0.01, 0.02, 0.031],
        ),
        (
            "rotor model (0 off, 1 on)",
            |p| Some(f64::from(u8::from(p.actuator))),
            &[0.0, 0.5, 1.5],
        ),
        (
            "motor time constant [s] (rotor model on)",
            |p| p.actuator.then_some(p.motor_time_constant),
            &[0.005, 0.015, 0.025, 0.035, 0.05],
        ),
        (
            "rotor thrust limit [N] (rotor model on)",
            |p| p.actuator.then_some(p.rotor_thrust_max),
            &[6.0, 7.0, 8.0, 9.0],
        ),
        (
            "inner rate [Hz]",
            |p| Some(p.inner_rate),
            &[100.0, 200.0, 400.0, 800.0, 1200.0],
        ),
    ]
}

/// The ablation table: in-control counts with each factor of the draws removed in turn.
fn ablation_markdown(md: &mut String, result: &SweepResult) {
    let n = result.runs.len();
    let full = |c: usize| {
        result
            .runs
            .iter()
            .filter(|r| r.outcomes[c].in_control)
            .count()
    };
    let _ = writeln!(
        md,
        "\n### Ablation: the draws with one factor removed (set to the base scenario's value)\n"
    );
    let _ = writeln!(
        md,
        "Each row flies all {n} draws again with that factor alone back at its base value; \
         the gain over all factors is how many draws that factor alone loses.\n"
    );
    let _ = writeln!(
        md,
        "| factor removed | MPC–SMC in control | gain | MPC–ASMC in control | gain |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|");
    let _ = writeln!(
        md,
        "| none (all factors) | {}/{n} | – | {}/{n} | – |",
        full(0),
        full(1)
    );
    for (f, name) in super::ABLATION_FACTORS.iter().enumerate() {
        let ok = |c: usize| {
            result
                .ablation
                .iter()
                .filter(|a| a.factor == f && a.outcomes[c].in_control)
                .count()
        };
        let gain = |c: usize| ok(c) as i64 - full(c) as i64;
        let _ = writeln!(
            md,
            "| {name} | {}/{n} | {:+} | {}/{n} | {:+} |",
            ok(0),
            gain(0),
            ok(1),
            gain(1)
        );
    }
}

/// The Markdown summary: success rates, metric distributions (all runs, and runs in
/// control), survival by scale bin, grid table, limits, and where the rotors saturate.
pub fn summary_markdown(result: &SweepResult, settings: &SweepSettings) -> String {
    let mut md = String::new();
    let n = result.runs.len();
    let _ = writeln!(
        md,
        "## Monte Carlo: {n} draws (seed {}), each flown by both controllers\n",
        settings.seed
    );
    let _ = writeln!(
        md,
        "Success: position error < 1 m and tilt < 60° at every plant step of the run.\n"
    );
    let _ = writeln!(md, "| controller | in control | first failure at scale |");
    let _ = writeln!(md, "|---|---|---|");
    for c in ControllerKind::BOTH {
        let ok = result
            .runs
            .iter()
            .filter(|r| r.outcomes[slot(c)].in_control)
            .count();
        let first = first_failure_scale(result, c).map_or_else(
            || format!("none up to {:.2}", settings.max_scale),
            |s| format!("{s:.3}"),
        );
        let _ = writeln!(
            md,
            "| {} | {ok}/{n} ({:.1} %) | {first} |",
            c.label(),
            100.0 * ok as f64 / n.max(1) as f64
        );
    }
    let metrics: [MetricColumn; 4] = [
        ("Position RMSE [m]", |o| o.position_rmse),
        ("Position MAE [m]", |o| o.position_mae),
        ("Maximum position error [m]", |o| o.position_max),
        ("Roll–pitch RMSE [deg]", |o| o.roll_pitch_rmse_deg),
    ];
    for (title, only_ok) in [
        ("all draws", false),
        ("draws both controllers kept in control", true),
    ] {
        let _ = writeln!(
            md,
            "\n### Table III metrics over {title}: p5 | median | mean | p95 | max\n"
        );
        let _ = writeln!(
            md,
            "| metric | controller | p5 | median | mean | p95 | max |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|---|---|");
        for (name, pick) in metrics {
            for c in ControllerKind::BOTH {
                let d = Distribution::of(
                    result
                        .runs
                        .iter()
                        .filter(|r| !only_ok || r.outcomes.iter().all(|o| o.in_control))
                        .map(|r| pick(&r.outcomes[slot(c)])),
                );
                let _ = writeln!(md, "| {name} | {} | {} |", c.label(), fmt_distribution(d));
            }
        }
    }
    let asmc_better = result
        .runs
        .iter()
        .filter(|r| r.outcomes[1].position_rmse < r.outcomes[0].position_rmse)
        .count();
    let _ = writeln!(
        md,
        "\nPaired: MPC–ASMC has the lower position RMSE in {asmc_better} of {n} draws."
    );

    let _ = writeln!(
        md,
        "\n### One factor at a time (Table II at scale 1, everything else as the base scenario)\n"
    );
    let _ = writeln!(
        md,
        "| factor | SMC in control | ASMC in control | SMC RMSE [m] | ASMC RMSE [m] | SMC max [m] | ASMC max [m] | SMC max tilt [°] | ASMC max tilt [°] |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|");
    for (label, [s, a]) in &result.single_factors {
        let _ = writeln!(
            md,
            "| {label} | {} | {} | {:.4} | {:.4} | {:.3} | {:.3} | {:.1} | {:.1} |",
            s.in_control,
            a.in_control,
            s.position_rmse,
            a.position_rmse,
            s.position_max,
            a.position_max,
            s.max_tilt_deg,
            a.max_tilt_deg
        );
    }
    if !result.ablation.is_empty() {
        ablation_markdown(&mut md, result);
    }
    let _ = writeln!(
        md,
        "\n### In control by parameter (each row: the draws in that range)\n"
    );
    let _ = writeln!(md, "| parameter | range | draws | MPC–SMC | MPC–ASMC |");
    let _ = writeln!(md, "|---|---|---|---|---|");
    for (name, value, edges) in factors() {
        for w in edges.windows(2) {
            let (lo, hi) = (w[0], w[1]);
            let in_bin: Vec<&PairedRun> = result
                .runs
                .iter()
                .filter(|r| value(&r.perturbation).is_some_and(|v| v >= lo && v < hi))
                .collect();
            if in_bin.is_empty() {
                continue;
            }
            let share = |c: usize| {
                let ok = in_bin.iter().filter(|r| r.outcomes[c].in_control).count();
                format!("{:.0} %", 100.0 * ok as f64 / in_bin.len() as f64)
            };
            let _ = writeln!(
                md,
                "| {name} | [{lo}, {hi}) | {} | {} | {} |",
                in_bin.len(),
                share(0),
                share(1)
            );
        }
    }
    for (label, keep) in [
        (
            "draws without the rotor model",
            (|p: &Perturbation| !p.actuator) as fn(&Perturbation) -> bool,
        ),
        (
            "draws without the rotor model, latency < 10 ms, inner rate ≥ 250 Hz",
            |p: &Perturbation| !p.actuator && p.latency < 0.01 && p.inner_rate >= 250.0,
        ),
    ] {
        for c in ControllerKind::BOTH {
            let subset: Vec<&PairedRun> = result
                .runs
                .iter()
                .filter(|r| keep(&r.perturbation))
                .collect();
            let first = subset
                .iter()
                .filter(|r| !r.outcomes[slot(c)].in_control)
                .map(|r| r.perturbation.scale)
                .min_by(f64::total_cmp);
            let ok = subset
                .iter()
                .filter(|r| r.outcomes[slot(c)].in_control)
                .count();
            let _ = writeln!(
                md,
                "\n{}, {label}: {ok}/{} in control; first failure at scale {}.",
                c.label(),
                subset.len(),
                first.map_or_else(|| "none".to_string(), |s| format!("{s:.3}"))
            );
        }
    }

    let _ = writeln!(md, "\n### In control by disturbance-scale bin\n");
    let _ = writeln!(
        md,
        "| scale | draws | MPC–SMC | MPC–ASMC | rotor saturation (draws with the rotor model) |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|");
    let bins = (settings.max_scale / 0.5).ceil() as usize;
    for b in 0..bins {
        let (lo, hi) = (b as f64 * 0.5, (b + 1) as f64 * 0.5);
        let in_bin: Vec<&PairedRun> = result
            .runs
            .iter()
            .filter(|r| r.perturbation.scale >= lo && r.perturbation.scale < hi)
            .collect();
        let ok = |c: usize| in_bin.iter().filter(|r| r.outcomes[c].in_control).count();
        let with_rotors: Vec<&&PairedRun> =
            in_bin.iter().filter(|r| r.perturbation.actuator).collect();
        let saturated = with_rotors
            .iter()
            .filter(|r| r.outcomes.iter().any(|o| o.saturated_steps > 0))
            .count();
        let _ = writeln!(
            md,
            "| {lo:.1}–{hi:.1} | {} | {} | {} | {saturated}/{} |",
            in_bin.len(),
            ok(0),
            ok(1),
            with_rotors.len()
        );
    }

    let _ = writeln!(
        md,
        "\n## Scale grid (base scenario, only the Table II amplitudes scaled)\n"
    );
    let _ = writeln!(
        md,
        "| scale | rotor model | SMC RMSE [m] | ASMC RMSE [m] | SMC max [m] | ASMC max [m] | SMC in control | ASMC in control | saturated steps SMC / ASMC |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|");
    for g in &result.grid {
        let [s, a] = &g.outcomes;
        let _ = writeln!(
            md,
            "| {:.2} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {} | {} | {} / {} |",
            g.scale,
            if g.actuator { "on" } else { "off" },
            s.position_rmse,
            a.position_rmse,
            s.position_max,
            a.position_max,
            s.in_control,
            a.in_control,
            s.saturated_steps,
            a.saturated_steps
        );
    }
    for c in ControllerKind::BOTH {
        let first = result
            .grid
            .iter()
            .filter(|g| g.actuator && g.outcomes[slot(c)].saturated_steps > 0)
            .map(|g| g.scale)
            .min_by(f64::total_cmp);
        let _ = writeln!(
            md,
            "\nRotor model on, {}: first saturation at scale {}.",
            c.label(),
            first.map_or_else(|| "none on the grid".to_string(), |s| format!("{s:.2}"))
        );
    }

    let _ = writeln!(
        md,
        "\n## Largest survivable scale (base scenario, bisection on [0, {}], {} steps: the limit \
         lies between the two columns, known to {:.3})\n",
        settings.bisection_max,
        settings.bisection_steps,
        settings.bisection_resolution()
    );
    let _ = writeln!(md, "| controller | rotor model | in control at | lost at |");
    let _ = writeln!(md, "|---|---|---|---|");
    for l in &result.limits {
        let _ = writeln!(
            md,
            "| {} | {} | {:.3} | {} |",
            l.controller.label(),
            if l.actuator { "on" } else { "off" },
            l.survives,
            l.fails
                .map_or_else(|| "not lost".to_string(), |f| format!("{f:.3}"))
        );
    }
    md
}
