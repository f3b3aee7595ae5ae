//! Reading a recorded flight: [`FlightLog`] from the simulator's CSV or its MCAP log.

#[allow(clippy::wildcard_imports)]
use super::*;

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

pub(super) fn row_error(line: usize, message: impl Into<String>) -> ReplayError {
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
