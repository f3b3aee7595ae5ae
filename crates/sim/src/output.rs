//! Files a simulation leaves behind: the CSV log, `results.json` and `report.md`.
//!
//! The formatting functions are pure (they return strings or write to any `io::Write`);
//! [`write_outputs`] puts everything into a folder, replacing what it held as a whole.

use std::fmt::Write as _;
use std::io;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::metrics::{Metrics, PAPER_ASMC, PAPER_SMC, PaperMetrics};
use crate::outdir::OutputDir;
use crate::run::{ControllerKind, RunResult, RunSummary};
use crate::scenario::{Channel, Scalar, Scenario};

mod csv;
pub mod flight_log;
pub use csv::{CSV_COLUMNS, CsvLog, write_csv};
pub use flight_log::{LogInfo, McapLog};

/// The content of `results.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResultsFile {
    /// Scenario name.
    pub scenario: String,
    /// Scenario description.
    pub description: String,
    /// Scalar type of the cascade.
    pub scalar: Scalar,
    /// Simulated time, s.
    pub duration: f64,
    /// Metric window [start, end], s.
    pub metric_window: [f64; 2],
    /// One entry per controller run.
    pub runs: Vec<RunRecord>,
}

/// One run in `results.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Inner-loop law.
    pub controller: ControllerKind,
    /// Eq. (34)–(36) over the window (NaN is written as `null`).
    pub metrics: Metrics,
    /// Table III of the paper for this controller.
    pub paper: PaperMetrics,
    /// Whole-run summary.
    pub summary: RunSummary,
    /// Wall-clock time of the simulation itself (no I/O), s, when measured.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wall_time_s: Option<f64>,
    /// CSV log file name, relative to the output folder.
    pub csv: String,
}

/// Table III values of the paper for `kind`.
pub fn paper_metrics(kind: ControllerKind) -> PaperMetrics {
    match kind {
        ControllerKind::Asmc => PAPER_ASMC,
        ControllerKind::Smc => PAPER_SMC,
    }
}

/// File name of the CSV log of `kind`.
pub fn csv_name(kind: ControllerKind) -> String {
    format!("{}.csv", kind.id())
}

/// File name of the MCAP flight log of one controller's run (`kestrel-sim --mcap`).
pub fn mcap_name(kind: ControllerKind) -> String {
    format!("{}.mcap", kind.id())
}

/// Builds `results.json`'s content; `wall_times[i]` belongs to `runs[i]`.
pub fn results_file(scenario: &Scenario, runs: &[RunResult], wall_times: &[f64]) -> ResultsFile {
    let (start, end) = scenario.metric_window();
    ResultsFile {
        scenario: scenario.name.clone(),
        description: scenario.description.clone(),
        scalar: scenario.scalar,
        duration: scenario.duration,
        metric_window: [start, end],
        runs: runs
            .iter()
            .enumerate()
            .map(|(i, r)| RunRecord {
                controller: r.controller,
                metrics: r.metrics,
                paper: paper_metrics(r.controller),
                summary: r.summary.clone(),
                wall_time_s: wall_times.get(i).copied(),
                csv: csv_name(r.controller),
            })
            .collect(),
    }
}

fn improvement(smc: f64, asmc: f64) -> String {
    let v = improvement_percent(smc, asmc);
    if v.is_finite() {
        format!("{v:.1} %")
    } else {
        "–".into()
    }
}

/// Improvement (SMC − ASMC) / SMC in percent, NaN when undefined.
fn improvement_percent(smc: f64, asmc: f64) -> f64 {
    if smc.is_finite() && asmc.is_finite() && smc > 0.0 {
        100.0 * (smc - asmc) / smc
    } else {
        f64::NAN
    }
}

/// Relative difference of ours from the paper's value, (ours − paper) / paper, signed.
fn relative_difference(ours: f64, paper: f64) -> String {
    if ours.is_finite() && paper.is_finite() && paper != 0.0 {
        format!("{:+.1} %", 100.0 * (ours - paper) / paper)
    } else {
        "–".into()
    }
}

/// Difference of two percentages in percentage points, signed.
fn points_difference(ours: f64, paper: f64) -> String {
    if ours.is_finite() && paper.is_finite() {
        format!("{:+.1} points", ours - paper)
    } else {
        "–".into()
    }
}

fn num(v: f64, digits: usize) -> String {
    if v.is_finite() {
        format!("{v:.digits$}")
    } else {
        "–".into()
    }
}

/// One Table III row: name, our value, the paper's value, decimals.
type TableRow = (
    &'static str,
    fn(&Metrics) -> f64,
    fn(&PaperMetrics) -> f64,
    usize,
);

/// The Markdown report: the scenario, Table III beside ours, run summaries and figures.
/// `command` is the command line that reproduces the run; `figures` the PNG file names
/// written (empty with `--no-plots`).
pub fn report_markdown(
    scenario: &Scenario,
    runs: &[RunResult],
    wall_times: &[f64],
    command: &str,
    figures: &[(String, String)],
) -> String {
    let mut md = String::new();
    let (start, end) = scenario.metric_window();
    let r = &scenario.rates;
    let _ = writeln!(md, "# Simulation report: `{}`\n", scenario.name);
    let _ = writeln!(md, "{}\n", scenario.description);
    let _ = writeln!(md, "Reproduce with:\n\n```sh\n{command}\n```\n");
    let _ = writeln!(md, "## Setup\n");
    let _ = writeln!(md, "| item | value |\n|---|---|");
    let _ = writeln!(md, "| simulated time | {} s |", scenario.duration);
    let _ = writeln!(
        md,
        "| rates | MPC T_s = {} s, attitude loop {} Hz, plant RK4 step {} s, log every {} s |",
        r.outer_period, r.inner_rate, r.plant_step, r.log_period
    );
    let _ = writeln!(md, "| cascade scalar | {} (plant: f64) |", scenario.scalar);
    let _ = writeln!(
        md,
        "| reference | Bezier of order {}, t_s = {} s, t_f = {} s, ψ_d = {}° |",
        scenario.reference.control_points.len().saturating_sub(1),
        scenario.reference.start_time,
        scenario.reference.duration,
        scenario.reference.yaw_deg
    );
    let pulses: Vec<String> = scenario
        .disturbances
        .iter()
        .map(|d| {
            let (name, unit) = match d.channel {
                Channel::Thrust => ("U_z", "N"),
                Channel::Roll => ("τ_φ", "N m"),
                Channel::Pitch => ("τ_θ", "N m"),
                Channel::Yaw => ("τ_ψ", "N m"),
            };
            format!(
                "{name} {} {unit} at {} s for {} s",
                d.amplitude, d.onset, d.duration
            )
        })
        .collect();
    let _ = writeln!(
        md,
        "| disturbances (eq. 33, half-sine) | {} |",
        if pulses.is_empty() {
            "none".to_string()
        } else {
            pulses.join("; ")
        }
    );
    for (i, w) in scenario.wind.iter().enumerate() {
        let until = w
            .end
            .map_or(String::new(), |e| format!(", falling from {e} s"));
        let _ = writeln!(
            md,
            "| wind {i} (eq. 4 d_p, inertial) | {:?} N from {} s, ramp {} s{until} |",
            w.force, w.onset, w.ramp
        );
    }
    let _ = writeln!(
        md,
        "| actuator model | {} |",
        if scenario.actuator.enabled {
            "on"
        } else {
            "off"
        }
    );
    let _ = writeln!(
        md,
        "| sensor noise | {} (seed {}) |",
        if scenario.sensor_noise.enabled {
            "on"
        } else {
            "off"
        },
        scenario.seed
    );
    let n_s = runs.first().map_or(0, |r| r.metrics.samples);
    let _ = writeln!(
        md,
        "| metric window | [{start}, {end}] s, N_s = {n_s} logged samples |\n"
    );

    let _ = writeln!(md, "## Table III: paper and this run\n");
    let find = |k: ControllerKind| runs.iter().find(|r| r.controller == k);
    let (smc, asmc) = (find(ControllerKind::Smc), find(ControllerKind::Asmc));
    let rows: [TableRow; 4] = [
        (
            "Position RMSE [m]",
            |m| m.position_rmse,
            |p| p.position_rmse,
            3,
        ),
        (
            "Position MAE [m]",
            |m| m.position_mae,
            |p| p.position_mae,
            3,
        ),
        (
            "Maximum position error [m]",
            |m| m.position_max,
            |p| p.position_max,
            3,
        ),
        (
            "Roll–pitch attitude RMSE [deg]",
            |m| m.roll_pitch_rmse_deg,
            |p| p.roll_pitch_rmse_deg,
            2,
        ),
    ];
    let _ = writeln!(
        md,
        "| metric | paper MPC–SMC | ours MPC–SMC | paper MPC–ASMC | ours MPC–ASMC | \
         paper improvement | our improvement |\n|---|---|---|---|---|---|---|"
    );
    for &(name, ours, paper, digits) in &rows {
        let o_smc = smc.map_or(f64::NAN, |r| ours(&r.metrics));
        let o_asmc = asmc.map_or(f64::NAN, |r| ours(&r.metrics));
        let _ = writeln!(
            md,
            "| {name} | {} | {} | {} | {} | {} | {} |",
            num(paper(&PAPER_SMC), digits),
            num(o_smc, digits),
            num(paper(&PAPER_ASMC), digits),
            num(o_asmc, digits),
            improvement(paper(&PAPER_SMC), paper(&PAPER_ASMC)),
            improvement(o_smc, o_asmc),
        );
    }
    let _ = writeln!(
        md,
        "\nImprovement = (SMC − ASMC) / SMC. Metrics as eq. (34)–(36) over the window above; \
         roll/pitch errors are taken against the attitude reference φ_d, θ_d of the flatness \
         mapping.\n"
    );
    let _ = writeln!(
        md,
        "Relative to the paper: (ours − paper) / paper per metric, and our improvement minus \
         the paper's in percentage points.\n"
    );
    let _ = writeln!(
        md,
        "| metric | MPC–SMC vs paper | MPC–ASMC vs paper | improvement vs paper |\n\
         |---|---|---|---|"
    );
    for &(name, ours, paper, _) in &rows {
        let o_smc = smc.map_or(f64::NAN, |r| ours(&r.metrics));
        let o_asmc = asmc.map_or(f64::NAN, |r| ours(&r.metrics));
        let (p_smc, p_asmc) = (paper(&PAPER_SMC), paper(&PAPER_ASMC));
        let _ = writeln!(
            md,
            "| {name} | {} | {} | {} |",
            relative_difference(o_smc, p_smc),
            relative_difference(o_asmc, p_asmc),
            points_difference(
                improvement_percent(o_smc, o_asmc),
                improvement_percent(p_smc, p_asmc)
            ),
        );
    }
    let _ = writeln!(md);

    md.push_str(&crate::wind_response::wind_markdown(scenario, runs));
    let _ = writeln!(md, "## Runs\n");
    let _ = writeln!(
        md,
        "| controller | verdict | max ‖e_p‖ [m] | final ‖e_p‖ [m] | max tilt [deg] | \
         max ‖τ_φθ‖ [N m] | fault ticks | max QP iterations | saturated steps | \
         wall time [s] |\n|---|---|---|---|---|---|---|---|---|---|"
    );
    for (i, run) in runs.iter().enumerate() {
        let s = &run.summary;
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            run.controller,
            s.verdict,
            num(s.max_position_error, 3),
            num(s.final_position_error, 3),
            num(s.max_tilt_deg, 2),
            num(s.max_roll_pitch_torque, 3),
            s.fault_ticks,
            s.max_qp_iterations,
            s.saturated_steps,
            wall_times.get(i).map_or("–".into(), |t| format!("{t:.3}")),
        );
    }
    let _ = writeln!(
        md,
        "\nIn control: the run reached its end with the position error under {} m and the \
         tilt under {}° at every plant step (not only at the logged samples). Wall time: the \
         simulation alone (no file output), release build.\n",
        crate::run::LOSS_OF_CONTROL_POSITION_ERROR,
        crate::run::LOSS_OF_CONTROL_TILT_DEG
    );

    if !figures.is_empty() {
        let _ = writeln!(md, "## Figures\n");
        for (file, caption) in figures {
            let _ = writeln!(md, "![{caption}]({file})\n\n*{caption}*\n");
        }
    }
    let _ = writeln!(
        md,
        "## Files\n\n- `results.json`: the numbers above\n- `scenario.toml`: the scenario as run \
         (every value resolved)"
    );
    for run in runs {
        let _ = writeln!(
            md,
            "- `{}`: every logged signal of {} (columns in the header, units in the names)",
            csv_name(run.controller),
            run.controller
        );
    }
    md
}

/// Paths of what [`write_outputs`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WrittenFiles {
    /// The output folder.
    pub dir: PathBuf,
    /// Every file written, in order.
    pub files: Vec<PathBuf>,
    /// Files of an earlier run in the folder that this run did not write (removed).
    pub cleared: Vec<String>,
}

/// Whether `name` is a file `kestrel-sim` writes into its output folder (the folder may
/// hold nothing else, [`OutputDir::prepare`]).
pub fn is_output_name(name: &str) -> bool {
    matches!(name, "scenario.toml" | "results.json" | "report.md")
        || ControllerKind::BOTH
            .iter()
            .any(|&k| name == csv_name(k) || name == mcap_name(k))
        || (name.starts_with("fig") && name.ends_with(".png"))
}

/// Writes `scenario.toml`, `report.md` and, last, `results.json` into the staging folder
/// of `out`; returns their names.
///
/// # Errors
/// A file cannot be written.
pub fn write_reports(
    out: &OutputDir,
    scenario: &Scenario,
    runs: &[RunResult],
    wall_times: &[f64],
    command: &str,
    figures: &[(String, String)],
) -> io::Result<Vec<String>> {
    let text = scenario
        .to_toml_string()
        .map_err(|e| io::Error::other(e.to_string()))?;
    out.write("scenario.toml", text)?;
    out.write(
        "report.md",
        report_markdown(scenario, runs, wall_times, command, figures),
    )?;
    let json = serde_json::to_string_pretty(&results_file(scenario, runs, wall_times))
        .map_err(io::Error::other)?;
    out.write("results.json", json + "\n")?;
    Ok(vec![
        "scenario.toml".into(),
        "report.md".into(),
        "results.json".into(),
    ])
}

/// Writes `scenario.toml`, one CSV per run (from [`RunResult::samples`]), `report.md` and
/// `results.json` into `dir`, which then holds this run and nothing else: the files are
/// written beside it and replace its content in one step ([`OutputDir`]), so `dir` holds
/// either its previous run or this one, whatever happens meanwhile. The figures named in
/// `figures` are taken over from `dir` when they are there (write them first, with
/// [`crate::plots::write_figures`]), and the report links them.
///
/// # Errors
/// `dir` is not a folder or holds files `kestrel-sim` does not write, or a file cannot be
/// written; `dir` then still holds its previous run.
pub fn write_outputs(
    dir: &Path,
    scenario: &Scenario,
    runs: &[RunResult],
    wall_times: &[f64],
    command: &str,
    figures: &[(String, String)],
) -> io::Result<WrittenFiles> {
    let out =
        OutputDir::prepare(dir, is_output_name).map_err(|e| io::Error::other(e.to_string()))?;
    let mut names = vec![];
    for (file, _) in figures {
        let existing = dir.join(file);
        if existing.is_file() {
            std::fs::copy(&existing, out.path(file))?;
        }
    }
    for run in runs {
        let name = csv_name(run.controller);
        let file = std::fs::File::create(out.path(&name))?;
        write_csv(io::BufWriter::new(file), &run.samples)?;
        names.push(name);
    }
    let reports = write_reports(&out, scenario, runs, wall_times, command, figures)?;
    names.splice(0..0, reports.first().cloned());
    names.extend(reports.into_iter().skip(1));
    let committed = out.commit()?;
    Ok(WrittenFiles {
        dir: dir.to_path_buf(),
        files: names.iter().map(|n| dir.join(n)).collect(),
        cleared: committed.cleared,
    })
}

#[cfg(test)]
#[allow(clippy::field_reassign_with_default)]
mod tests {
    use super::*;
    use crate::run::simulate;
    use crate::run::tests::pd_law;

    fn short_runs() -> (Scenario, Vec<RunResult>) {
        let mut s = Scenario::default();
        s.duration = 3.0;
        s.reference.start_time = 1.0;
        s.reference.duration = 1.5;
        s.disturbances[0].onset = 1.5;
        let runs = ControllerKind::BOTH
            .iter()
            .map(|&k| simulate(&s, k, pd_law(&s)).unwrap())
            .collect();
        (s, runs)
    }

    #[test]
    fn csv_has_header_and_one_row_per_sample_that_reads_back() {
        let (_, runs) = short_runs();
        let mut buf = Vec::new();
        write_csv(&mut buf, &runs[0].samples).unwrap();
        let text = String::from_utf8(buf).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(header, CSV_COLUMNS);
        let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
        assert_eq!(rows.len(), runs[0].samples.len());
        let col = |name: &str| CSV_COLUMNS.iter().position(|c| *c == name).unwrap();
        for (row, s) in rows.iter().zip(&runs[0].samples) {
            assert_eq!(row.len(), CSV_COLUMNS.len());
            assert_eq!(row[col("t_s")].parse::<f64>().unwrap(), s.time);
            assert_eq!(row[col("z_m")].parse::<f64>().unwrap(), s.position[2]);
            assert_eq!(
                row[col("uz_dist_n")].parse::<f64>().unwrap(),
                s.disturbance[0]
            );
            assert_eq!(row[col("solver")], "pd");
            let d = s.true_disturbance();
            for (i, axis) in ["x", "y", "z"].iter().enumerate() {
                let f = |name: String| row[col(&name)].parse::<f64>().unwrap();
                assert_eq!(f(format!("wind_{axis}_n")), s.wind[i]);
                assert_eq!(f(format!("a{axis}_mps2")), s.acceleration[i]);
                assert_eq!(
                    f(format!("dhat_{axis}_mps2")),
                    s.control.disturbance_estimate[i]
                );
                assert_eq!(f(format!("d_{axis}_mps2")), d[i]);
            }
        }
        // The columns of earlier versions keep their places; the new ones come last.
        assert_eq!(col("roll_pitch_torque_nm"), 55);
        assert_eq!(col("wind_x_n"), 56);
        assert_eq!(col("d_z_mps2"), 70);
        assert_eq!(col("x_meas_m"), 71);
        // Metrics recomputed from the CSV text equal the run's.
        let samples = rows.iter().map(|r| {
            let f = |name: &str| r[col(name)].parse::<f64>().unwrap();
            crate::metrics::MetricSample {
                time: f("t_s"),
                position: [f("x_m"), f("y_m"), f("z_m")],
                position_ref: [f("x_ref_m"), f("y_ref_m"), f("z_ref_m")],
                roll_pitch: [f("roll_rad"), f("pitch_rad")],
                roll_pitch_ref: [f("roll_ref_rad"), f("pitch_ref_rad")],
            }
        });
        let mut m = Metrics::compute(samples, 0.0, 3.0);
        // The largest error over every plant step is at least that of the logged samples;
        // the CSV has only the latter.
        assert!(runs[0].metrics.position_max_all_steps >= m.position_max);
        assert!(m.position_max_all_steps.is_nan());
        m.position_max_all_steps = runs[0].metrics.position_max_all_steps;
        assert_eq!(m, runs[0].metrics);
    }

    #[test]
    fn report_and_json_carry_both_controllers_and_paper_values() {
        let (s, runs) = short_runs();
        let md = report_markdown(&s, &runs, &[0.5, 0.25], "cargo xtask sim", &[]);
        assert!(md.contains("| Position RMSE [m] | 0.336 |"), "{md}");
        assert!(md.contains("0.114"));
        assert!(md.contains("66.1 %"));
        assert!(md.contains("[0, 3] s, N_s = 301"));
        let json = serde_json::to_string(&results_file(&s, &runs, &[0.5, 0.25])).unwrap();
        let back: ResultsFile = serde_json::from_str(&json).unwrap();
        assert_eq!(back.runs.len(), 2);
        assert_eq!(back.runs[0].controller, ControllerKind::Smc);
        assert_eq!(back.runs[1].paper, PAPER_ASMC);
        assert_eq!(back.runs[0].metrics, runs[0].metrics);
        assert_eq!(back.runs[1].wall_time_s, Some(0.25));
    }

    #[test]
    fn report_gives_relative_differences_to_the_paper() {
        let (s, mut runs) = short_runs();
        // Ours = paper × 1.1 (SMC) and × 0.5 (ASMC) on every metric.
        for run in &mut runs {
            let (p, f) = match run.controller {
                ControllerKind::Smc => (PAPER_SMC, 1.1),
                ControllerKind::Asmc => (PAPER_ASMC, 0.5),
            };
            run.metrics.position_rmse = f * p.position_rmse;
            run.metrics.position_mae = f * p.position_mae;
            run.metrics.position_max = f * p.position_max;
            run.metrics.roll_pitch_rmse_deg = f * p.roll_pitch_rmse_deg;
        }
        let md = report_markdown(&s, &runs, &[], "cargo xtask sim", &[]);
        // RMSE: ours 0.3696 / 0.057 → improvement 84.6 % against the paper's 66.1 %.
        assert!(
            md.contains("| Position RMSE [m] | +10.0 % | -50.0 % | +18.5 points |"),
            "{md}"
        );
        assert!(
            md.contains("| Roll–pitch attitude RMSE [deg] | +10.0 % | -50.0 % |"),
            "{md}"
        );
        assert_eq!(relative_difference(1.0, 0.0), "–");
        assert_eq!(points_difference(f64::NAN, 66.1), "–");
    }

    #[test]
    fn writes_all_files() {
        let (s, runs) = short_runs();
        let dir = std::env::temp_dir().join(format!("kestrel-sim-output-{}", std::process::id()));
        let written = write_outputs(&dir, &s, &runs, &[], "cmd", &[]).unwrap();
        let names: Vec<String> = written
            .files
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            [
                "scenario.toml",
                "smc.csv",
                "asmc.csv",
                "report.md",
                "results.json"
            ]
        );
        let again = Scenario::load(&dir.join("scenario.toml")).unwrap();
        assert_eq!(again, s);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
