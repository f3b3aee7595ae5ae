//! Replay of a recorded flight: the logged measurements and references fed through the
//! cascade open loop, and what it commands set beside what was recorded
//! (`docs/flight-logs.md`; binary `kestrel-replay`, `cargo xtask replay`).
//!
//! The cascade is driven by [`CascadeDriver`], the very code the simulator's closed loop
//! runs: one row per inner tick, the outer loop on every `inner_ticks_per_outer`-th row from
//! the first, the preview of an outer tick at `t` read from the log's reference at
//! `t + k T_s` (k = 1..N; linear interpolation between rows, the last row held past the
//! end). A log is a CSV ([`FlightLog::read_csv`]: the simulator's own CSV is one) or an
//! MCAP file written by `kestrel-sim --mcap` ([`FlightLog::read_mcap`]).
//!
//! Bad input is an error naming the line: a missing column, a value that is not a number,
//! a row with the wrong number of fields, a time that is not finite or not after the row
//! before, a missing inner tick (a gap). Non-finite measurements are fed as they are: the
//! cascade reports them as faults ([`ReplaySummary::faults`]).

use std::collections::BTreeMap;
use std::fmt;
use std::fmt::Write as _;
use std::io::{self, BufRead, Write};
use std::path::Path;

use kestrel_plant::State;
use nalgebra::{RealField, Vector3};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::output::flight_log::METADATA_NAME;
use crate::output::flight_log::PLAN_TOPIC;
use crate::record::{ControlOutput, PLAN_LEN};
use crate::run::{CascadeDriver, ControllerKind, RUN_STACK_BYTES, SimError};
use crate::scenario::{Scalar, Scenario};

/// Columns a replay CSV must have (beside the state, see [`TRUE_STATE_COLUMNS`] and
/// [`MEASURED_STATE_COLUMNS`]): time and the reference at that time.
pub const REFERENCE_COLUMNS: [&str; 7] = [
    "t_s",
    "x_ref_m",
    "y_ref_m",
    "z_ref_m",
    "vx_ref_mps",
    "vy_ref_mps",
    "vz_ref_mps",
];

/// The state columns used when the measured ones are absent.
pub const TRUE_STATE_COLUMNS: [&str; 12] = [
    "x_m",
    "y_m",
    "z_m",
    "vx_mps",
    "vy_mps",
    "vz_mps",
    "roll_rad",
    "pitch_rad",
    "yaw_rad",
    "p_radps",
    "q_radps",
    "r_radps",
];

/// The measured-state columns: used, when all present, instead of the true state.
pub const MEASURED_STATE_COLUMNS: [&str; 12] = [
    "x_meas_m",
    "y_meas_m",
    "z_meas_m",
    "vx_meas_mps",
    "vy_meas_mps",
    "vz_meas_mps",
    "roll_meas_rad",
    "pitch_meas_rad",
    "yaw_meas_rad",
    "p_meas_radps",
    "q_meas_radps",
    "r_meas_radps",
];

/// Optional yaw command columns (default: the scenario's yaw, zero rate).
pub const YAW_COLUMNS: [&str; 2] = ["yaw_ref_in_rad", "yaw_rate_ref_in_radps"];

/// Optional recorded commands, compared with the replay's when present.
pub const COMMAND_COLUMNS: [&str; 4] = [
    "uz_cmd_n",
    "tau_roll_cmd_nm",
    "tau_pitch_cmd_nm",
    "tau_yaw_cmd_nm",
];

/// Why a log could not be replayed.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum ReplayError {
    /// The file could not be read.
    Io(String),
    /// Required columns (or fields) are missing.
    MissingColumns(Vec<String>),
    /// A row is malformed: `line` is the 1-based line of a CSV, or the sample number of an
    /// MCAP log.
    Row {
        /// Line (CSV) or sample (MCAP) number, from 1.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The log as a whole is unusable (empty, not MCAP, ...).
    Log(String),
    /// The scenario or the cascade could not be built.
    Sim(SimError),
}

impl fmt::Display for ReplayError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io(e) => write!(f, "{e}"),
            Self::MissingColumns(c) => write!(f, "missing columns: {}", c.join(", ")),
            Self::Row { line, message } => write!(f, "line {line}: {message}"),
            Self::Log(e) => write!(f, "{e}"),
            Self::Sim(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for ReplayError {}

impl From<SimError> for ReplayError {
    fn from(e: SimError) -> Self {
        Self::Sim(e)
    }
}

use log::row_error;
pub use log::{FlightLog, LogRow, LoggedPreview, Recorded};
pub use output::{REPLAY_COLUMNS, ReplayCsv, summary_text};

mod log;
mod output;

/// Largest and RMS absolute difference over the compared ticks.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Difference {
    /// Largest |replayed − recorded|.
    #[serde(with = "crate::json_float")]
    pub max: f64,
    /// RMS of replayed − recorded.
    #[serde(with = "crate::json_float")]
    pub rms: f64,
    /// Time of the largest difference, s.
    #[serde(with = "crate::json_float")]
    pub max_at: f64,
    /// Ticks where exactly one of the two was not finite (not in `max`, `rms`).
    pub non_finite_mismatches: u64,
}

/// What a replay found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReplaySummary {
    /// Controller replayed.
    pub controller: String,
    /// Cascade scalar.
    pub scalar: String,
    /// Which state the log's rows gave the controller: `measured` or `true`.
    pub state_source: String,
    /// Rows in the log.
    pub rows: usize,
    /// Inner ticks replayed (rows on the inner-tick grid).
    pub ticks: u64,
    /// Rows between inner ticks, skipped (a log at a finer rate than the inner loop).
    pub skipped_rows: u64,
    /// Outer ticks replayed.
    pub outer_ticks: u64,
    /// Outer ticks whose preview came from the log (MCAP); the others' were read from
    /// the rows' reference at `t + k T_s`.
    pub logged_previews: u64,
    /// Ticks whose recorded command was compared: those whose preview lies within the
    /// log.
    pub compared_ticks: u64,
    /// Ticks after an outer tick whose preview reaches past the log's last row (the last
    /// N T_s of a CSV log, where the rows cannot give it): not compared.
    pub preview_past_end_ticks: u64,
    /// U_z replayed − recorded, N.
    pub thrust: Difference,
    /// τ_φ replayed − recorded, N m.
    pub roll_torque: Difference,
    /// τ_θ replayed − recorded, N m.
    pub pitch_torque: Difference,
    /// τ_ψ replayed − recorded, N m.
    pub yaw_torque: Difference,
    /// Ticks on which the replay faulted.
    pub fault_ticks: u64,
    /// Replay faults by label (`mpc`, `input+attitude`, ...), in ticks.
    pub faults: BTreeMap<String, u64>,
    /// Ticks on which the log recorded a fault (when it has a `fault` column).
    pub recorded_fault_ticks: Option<u64>,
    /// Ticks where the replayed fault label differs from the recorded one.
    pub fault_mismatches: u64,
    /// Largest QP iteration count of the replay.
    pub max_qp_iterations: u32,
    /// Mean QP iterations per outer tick of the replay.
    #[serde(with = "crate::json_float")]
    pub mean_qp_iterations: f64,
    /// Ticks where the replayed QP iteration count differs from the recorded one.
    pub qp_iteration_mismatches: u64,
    /// Ticks where the log says the outer loop ran and the replay did not, or the reverse.
    pub outer_tick_mismatches: u64,
}

/// One replayed tick: the row, and the cascade's output for it.
#[derive(Debug, Clone, Copy)]
pub struct ReplayTick<'a> {
    /// The log row.
    pub row: &'a LogRow,
    /// The replay's output.
    pub output: &'a ControlOutput,
    /// The preview of the outer tick this tick follows lies within the log (or was
    /// logged): the tick is compared.
    pub preview_in_log: bool,
}

/// Accumulates a [`Difference`].
#[derive(Default)]
struct DiffAcc {
    max: f64,
    max_at: f64,
    sum_sq: f64,
    n: u64,
    mismatches: u64,
}

impl DiffAcc {
    fn push(&mut self, t: f64, replayed: f64, recorded: f64) {
        match (replayed.is_finite(), recorded.is_finite()) {
            (true, true) => {
                let d = replayed - recorded;
                if self.n == 0 || d.abs() > self.max {
                    self.max = d.abs();
                    self.max_at = t;
                }
                self.sum_sq += d * d;
                self.n += 1;
            }
            (false, false) => {}
            _ => self.mismatches += 1,
        }
    }

    fn finish(&self) -> Difference {
        Difference {
            max: if self.n > 0 { self.max } else { f64::NAN },
            rms: if self.n > 0 {
                (self.sum_sq / self.n as f64).sqrt()
            } else {
                f64::NAN
            },
            max_at: if self.n > 0 { self.max_at } else { f64::NAN },
            non_finite_mismatches: self.mismatches,
        }
    }
}

/// Replays `log` through the cascade of `scenario` with the inner law `controller`, in the
/// scenario's scalar type, handing each tick to `sink`.
///
/// # Errors
/// The cascade cannot be built; [`ReplayError::Row`] for a missing inner tick (a gap in
/// the log's times); [`ReplayError::Io`] when `sink` fails.
pub fn replay(
    log: &FlightLog,
    scenario: &Scenario,
    controller: ControllerKind,
    sink: &mut (dyn FnMut(&ReplayTick<'_>) -> io::Result<()> + Send),
) -> Result<ReplaySummary, ReplayError> {
    scenario.validate().map_err(SimError::from)?;
    std::thread::scope(|scope| {
        let handle = std::thread::Builder::new()
            .name("kestrel-replay".into())
            .stack_size(RUN_STACK_BYTES)
            .spawn_scoped(scope, || match scenario.scalar {
                Scalar::F64 => replay_in::<f64>(log, scenario, controller, sink),
                Scalar::F32 => replay_in::<f32>(log, scenario, controller, sink),
            })
            .map_err(|e| ReplayError::Io(format!("cannot start the replay thread: {e}")))?;
        handle
            .join()
            .unwrap_or_else(|_| Err(ReplayError::Log("the replay thread panicked".into())))
    })
}

fn replay_in<T>(
    log: &FlightLog,
    scenario: &Scenario,
    controller: ControllerKind,
    sink: &mut (dyn FnMut(&ReplayTick<'_>) -> io::Result<()> + Send),
) -> Result<ReplaySummary, ReplayError>
where
    T: RealField + Copy + Serialize + DeserializeOwned,
{
    let mut driver = CascadeDriver::<T>::new(scenario, controller)?;
    let inner_period = 1.0 / scenario.rates.inner_rate;
    let outer_period = scenario.rates.outer_period;
    let default_yaw = [scenario.reference.yaw_deg.to_radians(), 0.0];
    let t0 = log.rows.first().map_or(0.0, |r| r.time);
    let mut summary = ReplaySummary {
        controller: controller.id().to_owned(),
        scalar: scenario.scalar.to_string(),
        state_source: log.state_source.clone(),
        rows: log.rows.len(),
        ticks: 0,
        skipped_rows: 0,
        outer_ticks: 0,
        logged_previews: 0,
        compared_ticks: 0,
        preview_past_end_ticks: 0,
        thrust: Difference::default(),
        roll_torque: Difference::default(),
        pitch_torque: Difference::default(),
        yaw_torque: Difference::default(),
        fault_ticks: 0,
        faults: BTreeMap::new(),
        recorded_fault_ticks: None,
        fault_mismatches: 0,
        max_qp_iterations: 0,
        mean_qp_iterations: f64::NAN,
        qp_iteration_mismatches: 0,
        outer_tick_mismatches: 0,
    };
    let mut diffs: [DiffAcc; 4] = Default::default();
    let mut qp_sum = 0u64;
    let mut previous: Option<(u64, &LogRow)> = None;
    let last_time = log.rows.last().map_or(0.0, |r| r.time);
    let mut preview_in_log = true;
    for row in &log.rows {
        // The row's place on the inner-tick grid from the first row.
        let ticks = (row.time - t0) / inner_period;
        let tick = ticks.round();
        if (ticks - tick).abs() > 1e-6 {
            summary.skipped_rows += 1;
            continue;
        }
        let tick = tick as u64;
        if let Some((before, prev)) = previous
            && tick != before + 1
        {
            return Err(row_error(
                row.line,
                format!(
                    "gap: t_s = {} s comes {} inner ticks after line {} (t_s = {} s); the \
                     log must hold a row at every inner tick ({inner_period} s)",
                    row.time,
                    tick.saturating_sub(before),
                    prev.line,
                    prev.time
                ),
            ));
        }
        previous = Some((tick, row));
        let outer_time = row.time;
        let logged = if driver.outer_due() {
            log.preview_at(outer_time)
        } else {
            None
        };
        if logged.is_some() {
            summary.logged_previews += 1;
        }
        if driver.outer_due() {
            // The preview this outer tick is given, and the inner ticks after it use, lies
            // within the log (or was logged itself).
            preview_in_log =
                logged.is_some() || outer_time + PLAN_LEN as f64 * outer_period <= last_time + 1e-9;
        }
        let output = driver.tick(
            row.time,
            &row.state,
            |i| match logged {
                Some(p) => match (p.position.get(i), p.velocity.get(i)) {
                    (Some(position), Some(velocity)) => (*position, *velocity),
                    _ => log.reference_at(outer_time + (i + 1) as f64 * outer_period),
                },
                None => log.reference_at(outer_time + (i + 1) as f64 * outer_period),
            },
            row.yaw.unwrap_or(default_yaw),
        );
        summary.ticks += 1;
        if output.outer_ran {
            summary.outer_ticks += 1;
            qp_sum += u64::from(output.qp_iterations);
        }
        summary.max_qp_iterations = summary.max_qp_iterations.max(output.qp_iterations);
        if output.fault != "none" {
            summary.fault_ticks += 1;
            *summary.faults.entry(output.fault.to_owned()).or_default() += 1;
        }
        let rec = &row.recorded;
        if !preview_in_log {
            summary.preview_past_end_ticks += 1;
        } else if let Some(gf) = rec.gf {
            summary.compared_ticks += 1;
            for ((acc, replayed), recorded) in diffs.iter_mut().zip(output.gf).zip(gf) {
                acc.push(row.time, replayed, recorded);
            }
        }
        if let Some(fault) = &rec.fault {
            if fault != "none" {
                *summary.recorded_fault_ticks.get_or_insert(0) += 1;
            } else {
                summary.recorded_fault_ticks.get_or_insert(0);
            }
            if fault != output.fault {
                summary.fault_mismatches += 1;
            }
        }
        if let Some(q) = rec.qp_iterations
            && q != f64::from(output.qp_iterations)
        {
            summary.qp_iteration_mismatches += 1;
        }
        if let Some(outer) = rec.outer_tick
            && outer != output.outer_ran
        {
            summary.outer_tick_mismatches += 1;
        }
        sink(&ReplayTick {
            row,
            output: &output,
            preview_in_log,
        })
        .map_err(|e| ReplayError::Io(format!("writing the replay: {e}")))?;
    }
    let [thrust, roll, pitch, yaw] = diffs.map(|d| d.finish());
    summary.thrust = thrust;
    summary.roll_torque = roll;
    summary.pitch_torque = pitch;
    summary.yaw_torque = yaw;
    if summary.outer_ticks > 0 {
        summary.mean_qp_iterations = qp_sum as f64 / summary.outer_ticks as f64;
    }
    Ok(summary)
}

/// The controller a log names (`asmc`, `smc`).
pub fn controller_from_id(id: &str) -> Option<ControllerKind> {
    ControllerKind::BOTH.into_iter().find(|k| k.id() == id)
}
