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

/// What a log recorded the cascade doing on a row, for the comparison.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Recorded {
    /// Commanded GF `[U_z τ_φ τ_θ τ_ψ]`, N and N m.
    pub gf: Option<[f64; 4]>,
    /// QP iterations of the last outer tick.
    pub qp_iterations: Option<f64>,
    /// Fault label.
    pub fault: Option<String>,
    /// 1 when the row's tick ran the outer loop.
    pub outer_tick: Option<bool>,
}

/// One row of a recorded flight.
#[derive(Debug, Clone, PartialEq)]
pub struct LogRow {
    /// Line of the CSV (from 1, the header is line 1) or sample number of the MCAP log.
    pub line: usize,
    /// Time, s.
    pub time: f64,
    /// The state the controller is given (measured columns, else the true state).
    pub state: State<f64>,
    /// Position reference at `time`, m.
    pub position_ref: [f64; 3],
    /// Velocity reference at `time`, m/s.
    pub velocity_ref: [f64; 3],
    /// Yaw command `[ψ_d ψ̇_d]`, rad and rad/s, when the log has it.
    pub yaw: Option<[f64; 2]>,
    /// What the log recorded the cascade doing.
    pub recorded: Recorded,
}

/// The reference preview an outer tick was given, as an MCAP log records it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoggedPreview {
    /// Time of the outer tick, s.
    pub time: f64,
    /// Positions at `t + k T_s`, k = 1..N, m.
    pub position: [[f64; 3]; PLAN_LEN],
    /// Velocities at `t + k T_s`, m/s.
    pub velocity: [[f64; 3]; PLAN_LEN],
}

/// A recorded flight, ready to replay.
#[derive(Debug, Clone, PartialEq)]
pub struct FlightLog {
    /// Rows in time order.
    pub rows: Vec<LogRow>,
    /// The previews of the outer ticks, in time order, when the log holds them (MCAP):
    /// used instead of the rows' reference on those ticks.
    pub previews: Vec<LoggedPreview>,
    /// Which state was read: `measured` or `true`.
    pub state_source: String,
    /// The scenario the log was written with (MCAP metadata), TOML.
    pub scenario_toml: Option<String>,
    /// The controller the log was written with (MCAP metadata).
    pub controller: Option<String>,
}

fn row_error(line: usize, message: impl Into<String>) -> ReplayError {
    ReplayError::Row {
        line,
        message: message.into(),
    }
}

/// The time checks of every log: finite and strictly increasing.
fn check_time(line: usize, time: f64, previous: Option<(usize, f64)>) -> Result<(), ReplayError> {
    if !time.is_finite() {
        return Err(row_error(line, format!("time t_s = {time} is not finite")));
    }
    if let Some((before, t)) = previous
        && time <= t
    {
        return Err(row_error(
            line,
            format!(
                "time t_s = {time} s is not after the previous row's (line {before}, t_s = {t} s)"
            ),
        ));
    }
    Ok(())
}

fn state_from(v: &[f64; 12]) -> State<f64> {
    State {
        position: Vector3::new(v[0], v[1], v[2]),
        velocity: Vector3::new(v[3], v[4], v[5]),
        attitude: Vector3::new(v[6], v[7], v[8]),
        body_rate: Vector3::new(v[9], v[10], v[11]),
    }
}

impl FlightLog {
    /// Reads a log from `path`: MCAP when the file starts with the MCAP magic, CSV
    /// otherwise.
    ///
    /// # Errors
    /// As [`FlightLog::read_csv`] and [`FlightLog::read_mcap`].
    pub fn read(path: &Path) -> Result<Self, ReplayError> {
        let bytes = std::fs::read(path)
            .map_err(|e| ReplayError::Io(format!("cannot read {}: {e}", path.display())))?;
        if bytes.starts_with(b"\x89MCAP") {
            Self::read_mcap(&bytes)
        } else {
            Self::read_csv(bytes.as_slice())
        }
    }

    /// Reads a CSV log: a header line of column names, then one row per line (blank lines
    /// are skipped). See the module docs and `docs/flight-logs.md` for the columns.
    ///
    /// # Errors
    /// [`ReplayError::MissingColumns`]; [`ReplayError::Row`] for a row with the wrong
    /// number of fields, a value that is not a number, a time that is not finite or not
    /// after the row before; [`ReplayError::Log`] for a log without rows.
    pub fn read_csv<R: BufRead>(reader: R) -> Result<Self, ReplayError> {
        let mut lines = reader.lines().enumerate();
        let header = loop {
            match lines.next() {
                Some((_, Ok(line))) if line.trim().is_empty() => continue,
                Some((_, Ok(line))) => break line,
                Some((i, Err(e))) => return Err(row_error(i + 1, format!("cannot read: {e}"))),
                None => return Err(ReplayError::Log("the log is empty (no header)".into())),
            }
        };
        let names: Vec<&str> = header
            .trim_end_matches('\r')
            .split(',')
            .map(str::trim)
            .collect();
        let find = |name: &str| names.iter().position(|n| *n == name);
        let all = |cols: &[&str]| cols.iter().map(|c| find(c)).collect::<Option<Vec<_>>>();
        let measured = all(&MEASURED_STATE_COLUMNS);
        let (state_cols, state_source) = match measured {
            Some(cols) => (Some(cols), "measured"),
            None => (all(&TRUE_STATE_COLUMNS), "true"),
        };
        let reference = all(&REFERENCE_COLUMNS);
        let (Some(state_cols), Some(reference)) = (state_cols, reference) else {
            let missing = REFERENCE_COLUMNS
                .iter()
                .chain(&TRUE_STATE_COLUMNS)
                .filter(|c| find(c).is_none())
                .map(|c| (*c).to_owned())
                .collect();
            return Err(ReplayError::MissingColumns(missing));
        };
        let yaw = all(&YAW_COLUMNS);
        let command = all(&COMMAND_COLUMNS);
        let (qp, fault, outer) = (find("qp_iterations"), find("fault"), find("outer_tick"));

        let mut rows = Vec::new();
        let mut previous = None;
        for (i, line) in lines {
            let number = i + 1;
            let line = line.map_err(|e| row_error(number, format!("cannot read: {e}")))?;
            let line = line.trim_end_matches('\r');
            if line.trim().is_empty() {
                continue;
            }
            let fields: Vec<&str> = line.split(',').collect();
            if fields.len() != names.len() {
                return Err(row_error(
                    number,
                    format!(
                        "{} fields, the header has {} columns",
                        fields.len(),
                        names.len()
                    ),
                ));
            }
            let number_at = |col: usize| -> Result<f64, ReplayError> {
                let text = fields.get(col).map_or("", |s| s.trim());
                let name = names.get(col).copied().unwrap_or("?");
                text.parse::<f64>().map_err(|_| {
                    row_error(number, format!("column {name}: `{text}` is not a number"))
                })
            };
            let numbers = |cols: &[usize]| -> Result<Vec<f64>, ReplayError> {
                cols.iter().map(|&c| number_at(c)).collect()
            };
            let r = numbers(&reference)?;
            let time = r[0];
            check_time(number, time, previous)?;
            previous = Some((number, time));
            let s = numbers(&state_cols)?;
            let mut state = [0.0; 12];
            state.copy_from_slice(&s);
            let yaw = match &yaw {
                Some(cols) => {
                    let y = numbers(cols)?;
                    Some([y[0], y[1]])
                }
                None => None,
            };
            let gf = match &command {
                Some(cols) => {
                    let g = numbers(cols)?;
                    Some([g[0], g[1], g[2], g[3]])
                }
                None => None,
            };
            let recorded = Recorded {
                gf,
                qp_iterations: qp.map(number_at).transpose()?,
                fault: fault
                    .and_then(|c| fields.get(c))
                    .map(|s| s.trim().to_owned()),
                outer_tick: outer.map(number_at).transpose()?.map(|v| v != 0.0),
            };
            rows.push(LogRow {
                line: number,
                time,
                state: state_from(&state),
                position_ref: [r[1], r[2], r[3]],
                velocity_ref: [r[4], r[5], r[6]],
                yaw,
                recorded,
            });
        }
        if rows.is_empty() {
            return Err(ReplayError::Log("the log has a header but no rows".into()));
        }
        Ok(Self {
            rows,
            previews: Vec::new(),
            state_source: state_source.to_owned(),
            scenario_toml: None,
            controller: None,
        })
    }

    /// Reads an MCAP log written by `kestrel-sim --mcap`: the `/kestrel/measured`,
    /// `/kestrel/reference`, `/kestrel/command`, `/kestrel/mpc` and `/kestrel/faults`
    /// messages of each sample (joined by their sequence number), and the scenario and
    /// controller of its metadata record. Rows are numbered by sample, from 1.
    ///
    /// # Errors
    /// [`ReplayError::Log`] for a file that is not a readable MCAP log or has no samples;
    /// [`ReplayError::Row`] for a message that is not a JSON object, lacks a field or
    /// holds a time that is not finite or not after the sample before.
    pub fn read_mcap(bytes: &[u8]) -> Result<Self, ReplayError> {
        let bad = |e: ::mcap::McapError| ReplayError::Log(format!("not a readable MCAP log: {e}"));
        let mut samples: BTreeMap<u32, BTreeMap<String, Value>> = BTreeMap::new();
        let topics = [
            "/kestrel/measured",
            "/kestrel/reference",
            "/kestrel/command",
            "/kestrel/mpc",
            "/kestrel/faults",
        ];
        let mut previews = Vec::new();
        for message in ::mcap::MessageStream::new(bytes).map_err(bad)? {
            let message = message.map_err(bad)?;
            let topic = message.channel.topic.as_str();
            let is_plan = topic == PLAN_TOPIC;
            if !(is_plan || topics.contains(&topic)) {
                continue;
            }
            let line = message.sequence as usize + 1;
            let value: Value = serde_json::from_slice(&message.data)
                .map_err(|e| row_error(line, format!("{topic}: not JSON: {e}")))?;
            let Value::Object(fields) = value else {
                return Err(row_error(line, format!("{topic}: not a JSON object")));
            };
            if is_plan {
                previews.push(preview_from(line, &fields)?);
            } else {
                samples.entry(message.sequence).or_default().extend(fields);
            }
        }
        previews.sort_by(|a, b| a.time.total_cmp(&b.time));
        let mut scenario_toml = None;
        let mut controller = None;
        if let Ok(Some(summary)) = ::mcap::Summary::read(bytes) {
            for index in &summary.metadata_indexes {
                if index.name != METADATA_NAME {
                    continue;
                }
                if let Ok(m) = ::mcap::read::metadata(bytes, index) {
                    scenario_toml = m.metadata.get("scenario").cloned();
                    controller = m.metadata.get("controller").cloned();
                }
            }
        }
        let mut rows = Vec::with_capacity(samples.len());
        let mut previous = None;
        for (sequence, fields) in samples {
            let line = sequence as usize + 1;
            let get = |name: &str| json_number(line, fields.get(name), name);
            let numbers = |names: &[&str]| -> Result<Vec<f64>, ReplayError> {
                names.iter().map(|n| get(n)).collect()
            };
            let r = numbers(&REFERENCE_COLUMNS)?;
            let time = r[0];
            check_time(line, time, previous)?;
            previous = Some((line, time));
            let mut state = [0.0; 12];
            state.copy_from_slice(&numbers(&MEASURED_STATE_COLUMNS)?);
            let y = numbers(&YAW_COLUMNS)?;
            let g = numbers(&COMMAND_COLUMNS)?;
            rows.push(LogRow {
                line,
                time,
                state: state_from(&state),
                position_ref: [r[1], r[2], r[3]],
                velocity_ref: [r[4], r[5], r[6]],
                yaw: Some([y[0], y[1]]),
                recorded: Recorded {
                    gf: Some([g[0], g[1], g[2], g[3]]),
                    qp_iterations: get("qp_iterations").ok(),
                    fault: fields
                        .get("fault")
                        .and_then(Value::as_str)
                        .map(str::to_owned),
                    outer_tick: get("outer_tick").ok().map(|v| v != 0.0),
                },
            });
        }
        if rows.is_empty() {
            return Err(ReplayError::Log("the MCAP log holds no samples".into()));
        }
        Ok(Self {
            rows,
            previews,
            state_source: "measured".into(),
            scenario_toml,
            controller,
        })
    }

    /// The logged preview of the outer tick at `t` (within 1 ns), if the log has it.
    pub fn preview_at(&self, t: f64) -> Option<&LoggedPreview> {
        let i = self.previews.partition_point(|p| p.time < t - 1e-9);
        self.previews.get(i).filter(|p| (p.time - t).abs() <= 1e-9)
    }

    /// The reference (position, velocity) at `t`: the row at `t` (within 1 ns), else
    /// linear interpolation between the rows around it, the first or last row beyond them.
    pub fn reference_at(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        let rows = &self.rows;
        let tol = 1e-9;
        let i = rows.partition_point(|r| r.time < t - tol);
        let at = |r: &LogRow| (r.position_ref, r.velocity_ref);
        match (i.checked_sub(1).and_then(|j| rows.get(j)), rows.get(i)) {
            (_, Some(r)) if (r.time - t).abs() <= tol => at(r),
            (Some(a), Some(b)) => {
                let w = (t - a.time) / (b.time - a.time);
                let lerp = |x: [f64; 3], y: [f64; 3]| [0, 1, 2].map(|k| x[k] + w * (y[k] - x[k]));
                (
                    lerp(a.position_ref, b.position_ref),
                    lerp(a.velocity_ref, b.velocity_ref),
                )
            }
            (Some(a), None) => at(a),
            (None, Some(b)) => at(b),
            (None, None) => ([0.0; 3], [0.0; 3]),
        }
    }
}

/// A number of a JSON message (`null` is NaN).
fn json_number(line: usize, value: Option<&Value>, name: &str) -> Result<f64, ReplayError> {
    match value {
        Some(Value::Number(n)) => n
            .as_f64()
            .ok_or_else(|| row_error(line, format!("field {name} is not a number"))),
        Some(Value::Null) => Ok(f64::NAN),
        Some(_) => Err(row_error(line, format!("field {name} is not a number"))),
        None => Err(row_error(line, format!("field {name} is missing"))),
    }
}

/// The preview of a plan message (`t_s`, `x_ref_m[N]` ... `vz_ref_mps[N]`).
fn preview_from(
    line: usize,
    fields: &serde_json::Map<String, Value>,
) -> Result<LoggedPreview, ReplayError> {
    let mut preview = LoggedPreview {
        time: json_number(line, fields.get("t_s"), "t_s")?,
        position: [[0.0; 3]; PLAN_LEN],
        velocity: [[0.0; 3]; PLAN_LEN],
    };
    let names = [
        "x_ref_m",
        "y_ref_m",
        "z_ref_m",
        "vx_ref_mps",
        "vy_ref_mps",
        "vz_ref_mps",
    ];
    for (n, name) in names.into_iter().enumerate() {
        let Some(Value::Array(values)) = fields.get(name) else {
            return Err(row_error(
                line,
                format!("plan field {name} is not an array"),
            ));
        };
        if values.len() != PLAN_LEN {
            return Err(row_error(
                line,
                format!(
                    "plan field {name} has {} values, not {PLAN_LEN}",
                    values.len()
                ),
            ));
        }
        let rows = if n < 3 {
            &mut preview.position
        } else {
            &mut preview.velocity
        };
        for (row, v) in rows.iter_mut().zip(values) {
            row[n % 3] = json_number(line, Some(v), name)?;
        }
    }
    Ok(preview)
}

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

/// Columns of the replay CSV ([`ReplayCsv`]): the replayed values under the simulator's
/// column names, the recorded command (`*_rec_*`, NaN when the log has none) and the
/// differences replayed − recorded (`*_diff_*`).
pub const REPLAY_COLUMNS: [&str; 28] = [
    "t_s",
    "line",
    "outer_tick",
    "preview_in_log",
    "uz_cmd_n",
    "tau_roll_cmd_nm",
    "tau_pitch_cmd_nm",
    "tau_yaw_cmd_nm",
    "uz_rec_n",
    "tau_roll_rec_nm",
    "tau_pitch_rec_nm",
    "tau_yaw_rec_nm",
    "uz_diff_n",
    "tau_roll_diff_nm",
    "tau_pitch_diff_nm",
    "tau_yaw_diff_nm",
    "s_roll_radps",
    "s_pitch_radps",
    "s_yaw_radps",
    "k_eff_roll_radps2",
    "k_eff_pitch_radps2",
    "k_eff_yaw_radps2",
    "ax_cmd_mps2",
    "ay_cmd_mps2",
    "az_cmd_mps2",
    "qp_status",
    "qp_iterations",
    "fault",
];

/// The replay CSV, one row per replayed tick.
#[derive(Debug)]
pub struct ReplayCsv<W: Write> {
    w: W,
    line: String,
}

impl<W: Write> ReplayCsv<W> {
    /// Writes the header.
    ///
    /// # Errors
    /// The writer's.
    pub fn new(mut w: W) -> io::Result<Self> {
        writeln!(w, "{}", REPLAY_COLUMNS.join(","))?;
        Ok(Self {
            w,
            line: String::with_capacity(512),
        })
    }

    /// Writes one tick.
    ///
    /// # Errors
    /// The writer's.
    pub fn row(&mut self, tick: &ReplayTick<'_>) -> io::Result<()> {
        let (row, out) = (tick.row, tick.output);
        let l = &mut self.line;
        l.clear();
        let _ = write!(
            l,
            "{},{},{},{}",
            row.time,
            row.line,
            u8::from(out.outer_ran),
            u8::from(tick.preview_in_log)
        );
        let recorded = row.recorded.gf.unwrap_or([f64::NAN; 4]);
        let diff: [f64; 4] = [0, 1, 2, 3].map(|i| out.gf[i] - recorded[i]);
        let floats = out
            .gf
            .into_iter()
            .chain(recorded)
            .chain(diff)
            .chain(out.sliding_surface)
            .chain(out.switching_gain)
            .chain(out.acceleration_cmd);
        for v in floats {
            let _ = write!(l, ",{v}");
        }
        let _ = writeln!(l, ",{},{},{}", out.qp_status, out.qp_iterations, out.fault);
        self.w.write_all(l.as_bytes())
    }

    /// Flushes and returns the writer.
    ///
    /// # Errors
    /// The writer's.
    pub fn finish(mut self) -> io::Result<W> {
        self.w.flush()?;
        Ok(self.w)
    }
}

/// The summary as Markdown lines, for the console and `replay.md`.
pub fn summary_text(s: &ReplaySummary) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "replayed {} ticks ({} outer, {} with the logged preview) of {} rows with {} ({}), \
         {} state; {} rows skipped",
        s.ticks,
        s.outer_ticks,
        s.logged_previews,
        s.rows,
        s.controller,
        s.scalar,
        s.state_source,
        s.skipped_rows
    );
    if s.compared_ticks > 0 {
        let _ = writeln!(
            t,
            "{} ticks compared; {} not (their preview reaches past the log's end)",
            s.compared_ticks, s.preview_past_end_ticks
        );
        let _ = writeln!(t, "\n| command | max abs diff | RMS diff | at (s) |");
        let _ = writeln!(t, "|---|---|---|---|");
        for (name, d) in [
            ("U_z (N)", &s.thrust),
            ("tau_phi (N m)", &s.roll_torque),
            ("tau_theta (N m)", &s.pitch_torque),
            ("tau_psi (N m)", &s.yaw_torque),
        ] {
            let _ = writeln!(
                t,
                "| {name} | {:.3e} | {:.3e} | {} |",
                d.max, d.rms, d.max_at
            );
        }
        t.push('\n');
    } else {
        let _ = writeln!(t, "the log records no commands: nothing compared");
    }
    let faults = if s.faults.is_empty() {
        "none".to_owned()
    } else {
        s.faults
            .iter()
            .map(|(k, v)| format!("{k} ×{v}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let _ = writeln!(
        t,
        "faults: {} ticks ({faults}); recorded {}; label mismatches {}",
        s.fault_ticks,
        s.recorded_fault_ticks
            .map_or_else(|| "n/a".to_owned(), |n| format!("{n} ticks")),
        s.fault_mismatches
    );
    let _ = writeln!(
        t,
        "QP iterations: max {}, mean {:.2} per outer tick; {} ticks differ from the log; \
         outer-tick mismatches {}",
        s.max_qp_iterations,
        s.mean_qp_iterations,
        s.qp_iteration_mismatches,
        s.outer_tick_mismatches
    );
    t
}

/// The controller a log names (`asmc`, `smc`).
pub fn controller_from_id(id: &str) -> Option<ControllerKind> {
    ControllerKind::BOTH.into_iter().find(|k| k.id() == id)
}
