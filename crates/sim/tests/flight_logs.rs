//! The flight logs (docs/flight-logs.md): the MCAP log read back with the `mcap` crate
//! against the CSV of the same run, and the replay of the simulator's own logs through the
//! cascade.

// Setup outside #[test] functions unwraps too (clippy's test allowance covers only those).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::{BTreeMap, BTreeSet};
use std::io::Cursor;

use kestrel_sim::output::flight_log::{CHANNELS, METADATA_NAME, PLAN_CHANNEL, PLAN_TOPIC};
use kestrel_sim::output::{CSV_COLUMNS, CsvLog, LogInfo, McapLog};
use kestrel_sim::replay::{FlightLog, ReplayError, ReplaySummary, replay};
use kestrel_sim::run::{ControllerKind, run_streaming};
use kestrel_sim::scenario::Scenario;
use serde_json::Value;

/// The paper scenario over its first second, logged at every inner tick (1 kHz), with the
/// trajectory and the Table II roll and thrust pulses moved into that second, and sensor
/// noise with 2 ms latency on: the adaptation, the MPC and the measured state all move.
fn scenario() -> Scenario {
    let mut s = Scenario::paper().unwrap();
    s.name = "flight-log-test".into();
    s.duration = 1.0;
    s.rates.log_period = s.rates.plant_step;
    assert_eq!(s.rates.plant_steps_per_inner(), 1);
    s.reference.start_time = 0.0;
    for (pulse, onset) in s.disturbances.iter_mut().zip([0.2, 0.4]) {
        pulse.onset = onset;
        pulse.duration = 0.4;
    }
    s.disturbances.truncate(2);
    s.sensor_noise.enabled = true;
    s.sensor_noise.latency = 0.002;
    s.validate().unwrap();
    s
}

/// One run written to a CSV and an MCAP log at once, as `kestrel-sim --mcap` does.
fn logs(s: &Scenario, kind: ControllerKind) -> (String, Vec<u8>) {
    let info = LogInfo {
        controller: kind.id().into(),
        scalar: s.scalar.to_string(),
        scenario_toml: s.to_toml_string().unwrap(),
        outer_period: s.rates.outer_period,
    };
    let mut csv = CsvLog::new(Vec::new()).unwrap();
    let mut mcap = McapLog::new(Cursor::new(Vec::new()), &info).unwrap();
    run_streaming(
        s,
        kind,
        &mut |sample| {
            csv.row(sample)?;
            mcap.write(sample)
        },
        0,
    )
    .unwrap();
    let csv = String::from_utf8(csv.finish().unwrap()).unwrap();
    (csv, mcap.finish().unwrap().into_inner())
}

/// The CSV as rows of named fields.
fn csv_rows(text: &str) -> Vec<BTreeMap<String, String>> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header, CSV_COLUMNS);
    lines
        .map(|l| {
            header
                .iter()
                .zip(l.split(','))
                .map(|(k, v)| ((*k).to_owned(), v.to_owned()))
                .collect()
        })
        .collect()
}

/// A CSV field or a JSON value as a number, `null` and `NaN` both NaN.
fn json_f64(v: &Value) -> f64 {
    match v {
        Value::Null => f64::NAN,
        v => v.as_f64().unwrap(),
    }
}

fn same(a: f64, b: f64) -> bool {
    a == b || (!a.is_finite() && !b.is_finite())
}

#[test]
fn the_mcap_log_reads_back_with_every_channel_schema_and_the_csv_values() {
    let s = scenario();
    let (csv, bytes) = logs(&s, ControllerKind::Asmc);
    let rows = csv_rows(&csv);
    assert_eq!(rows.len(), 1001);
    let outer_ticks = rows.iter().filter(|r| r["outer_tick"] == "1").count();
    assert_eq!(outer_ticks, 51);

    // Summary: every channel, JSON Schema encoding, JSON messages, and the counts.
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let stats = summary.stats.as_ref().unwrap();
    let mut topics = BTreeMap::new();
    for channel in summary.channels.values() {
        let schema = channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "jsonschema");
        assert_eq!(channel.message_encoding, "json");
        let count = stats.channel_message_counts[&channel.id];
        topics.insert(channel.topic.clone(), (count, schema.clone()));
    }
    let expected: BTreeSet<&str> = CHANNELS
        .iter()
        .map(|c| c.topic)
        .chain([PLAN_TOPIC])
        .collect();
    assert_eq!(
        topics.keys().map(String::as_str).collect::<BTreeSet<_>>(),
        expected
    );
    for spec in &CHANNELS {
        assert_eq!(topics[spec.topic].0, rows.len() as u64, "{}", spec.topic);
    }
    assert_eq!(topics[PLAN_TOPIC].0, outer_ticks as u64);

    // The metadata record carries the run.
    let index = summary
        .metadata_indexes
        .iter()
        .find(|m| m.name == METADATA_NAME)
        .unwrap();
    let metadata = mcap::read::metadata(&bytes, index).unwrap();
    assert_eq!(metadata.metadata["controller"], "asmc");
    let stored = Scenario::from_toml_str(&metadata.metadata["scenario"]).unwrap();
    assert_eq!(stored, s);

    // Schemas: JSON objects whose properties are exactly the messages' fields, typed.
    let schemas: BTreeMap<String, Value> = topics
        .iter()
        .map(|(topic, (_, schema))| (topic.clone(), serde_json::from_slice(&schema.data).unwrap()))
        .collect();
    for (topic, schema) in &schemas {
        assert_eq!(schema["type"], "object", "{topic}");
        let properties = schema["properties"].as_object().unwrap();
        for (name, property) in properties {
            let description = property["description"].as_str().unwrap();
            assert!(!description.is_empty(), "{topic}.{name}");
        }
        let required: BTreeSet<&str> = schema["required"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        assert_eq!(required, properties.keys().map(String::as_str).collect());
    }
    assert_eq!(
        schemas[PLAN_TOPIC]["title"], PLAN_CHANNEL.schema,
        "the plan schema"
    );

    // Messages: every field in its schema with its type, times monotonic and the sample's,
    // and every field the CSV also has equal to the CSV's value, bit for bit.
    let mut last_time: BTreeMap<String, u64> = BTreeMap::new();
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    let mut compared = 0usize;
    let mut plans = Vec::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let topic = message.channel.topic.clone();
        let value: Value = serde_json::from_slice(&message.data).unwrap();
        let fields = value.as_object().unwrap();
        let properties = schemas[&topic]["properties"].as_object().unwrap();
        assert_eq!(
            fields.keys().collect::<BTreeSet<_>>(),
            properties.keys().collect::<BTreeSet<_>>(),
            "{topic}"
        );
        for (name, v) in fields {
            let ty = &properties[name]["type"];
            let ok = match ty.as_str() {
                Some("integer") => v.is_u64(),
                Some("string") => v.is_string(),
                Some("array") => {
                    let items = v.as_array().unwrap();
                    items.len() as u64 == properties[name]["minItems"].as_u64().unwrap()
                        && items.iter().all(|x| x.is_number() || x.is_null())
                }
                _ => v.is_number() || v.is_null(),
            };
            assert!(ok, "{topic}.{name} = {v} is not of type {ty}");
        }
        if let Some(before) = last_time.insert(topic.clone(), message.log_time) {
            assert!(message.log_time > before, "{topic}: time not increasing");
        }
        if topic == PLAN_TOPIC {
            let tick = json_f64(&fields["t_s"]);
            assert_eq!(message.publish_time, (tick * 1e9).round() as u64);
            plans.push(tick);
            continue;
        }
        let index = seen.entry(topic.clone()).or_default();
        let row = &rows[*index];
        *index += 1;
        assert_eq!(message.sequence as usize + 1, *index);
        let t: f64 = row["t_s"].parse().unwrap();
        assert_eq!(message.log_time, (t * 1e9).round() as u64);
        assert_eq!(message.publish_time, message.log_time);
        for (name, v) in fields {
            let Some(text) = row.get(name) else {
                continue;
            };
            match v {
                Value::String(label) => assert_eq!(label, text, "{topic}.{name}"),
                v => {
                    let csv: f64 = text.parse().unwrap();
                    assert!(
                        same(json_f64(v), csv),
                        "{topic}.{name} at {t}: {v} vs {text}"
                    );
                }
            }
            compared += 1;
        }
    }
    // Every CSV column but the derived ones appears on some channel.
    let in_messages: BTreeSet<&str> = schemas
        .iter()
        .filter(|(topic, _)| topic.as_str() != PLAN_TOPIC)
        .flat_map(|(_, s)| s["properties"].as_object().unwrap().keys())
        .map(String::as_str)
        .collect();
    for column in CSV_COLUMNS {
        assert!(
            in_messages.contains(column),
            "column {column} on no channel"
        );
    }
    assert!(compared > rows.len() * CSV_COLUMNS.len(), "{compared}");
    // One plan per outer tick, at the outer ticks' times.
    let ticks: Vec<f64> = rows
        .iter()
        .filter(|r| r["outer_tick"] == "1")
        .map(|r| r["t_s"].parse().unwrap())
        .collect();
    assert_eq!(plans, ticks);
}

/// The run is not trivial: commands, the adaptation and the MPC all move, and the measured
/// state differs from the true one.
fn assert_eventful(csv: &str) {
    let rows = csv_rows(csv);
    let f = |r: &BTreeMap<String, String>, k: &str| r[k].parse::<f64>().unwrap();
    let torque = rows
        .iter()
        .map(|r| f(r, "tau_roll_cmd_nm").abs())
        .fold(0.0, f64::max);
    assert!(torque > 0.1, "{torque}");
    let k_eff = rows
        .iter()
        .map(|r| f(r, "k_eff_roll_radps2"))
        .fold(0.0, f64::max);
    assert!(k_eff > 5.0, "the adaptation never moved: {k_eff}");
    let ax = rows
        .iter()
        .map(|r| f(r, "ax_cmd_mps2").abs())
        .fold(0.0, f64::max);
    assert!(ax > 0.01, "{ax}");
    assert!(rows.iter().all(|r| r["fault"] == "none"));
    assert!(rows.iter().any(|r| f(r, "x_m") != f(r, "x_meas_m")));
}

fn assert_clean(r: &ReplaySummary, ticks: u64) {
    assert_eq!(r.ticks, ticks);
    assert_eq!(r.skipped_rows, 0);
    assert_eq!(r.outer_tick_mismatches, 0);
    assert_eq!(r.qp_iteration_mismatches, 0);
    assert_eq!(r.fault_mismatches, 0);
    assert_eq!(r.fault_ticks, 0);
    assert_eq!(r.state_source, "measured");
}

#[test]
fn replaying_the_simulators_logs_reproduces_its_commands() {
    let s = scenario();
    let (csv, mcap) = logs(&s, ControllerKind::Asmc);
    assert_eventful(&csv);
    let mut ticks = Vec::new();

    // MCAP: it holds each outer tick's preview, so the replay is the run bit for bit.
    let log = FlightLog::read_mcap(&mcap).unwrap();
    assert_eq!(log.controller.as_deref(), Some("asmc"));
    let stored = Scenario::from_toml_str(log.scenario_toml.as_deref().unwrap()).unwrap();
    let r = replay(&log, &stored, ControllerKind::Asmc, &mut |t| {
        ticks.push((t.row.recorded.gf.unwrap(), t.output.gf));
        Ok(())
    })
    .unwrap();
    assert_clean(&r, 1001);
    assert_eq!((r.logged_previews, r.compared_ticks), (51, 1001));
    for d in [r.thrust, r.roll_torque, r.pitch_torque, r.yaw_torque] {
        assert_eq!((d.max, d.rms, d.non_finite_mismatches), (0.0, 0.0, 0));
    }
    assert!(
        ticks
            .iter()
            .all(|(recorded, replayed)| recorded == replayed)
    );

    // CSV: the preview is read from the rows' reference at t + k T_s, which the run
    // evaluated at times a rounding away: equal to the last bits, except the last N T_s,
    // whose preview reaches past the log and is not compared.
    let log = FlightLog::read_csv(csv.as_bytes()).unwrap();
    let r = replay(&log, &s, ControllerKind::Asmc, &mut |_| Ok(())).unwrap();
    assert_clean(&r, 1001);
    assert_eq!(r.logged_previews, 0);
    assert_eq!(r.compared_ticks + r.preview_past_end_ticks, 1001);
    // Outer ticks up to t = 1.0 s − N T_s = 0.6 s and the inner ticks after them.
    assert_eq!(r.compared_ticks, 620);
    for d in [r.thrust, r.roll_torque, r.pitch_torque, r.yaw_torque] {
        assert!(d.max <= 1e-12, "{d:?}");
        assert_eq!(d.non_finite_mismatches, 0);
    }
}

#[test]
fn replay_of_the_smc_baseline_in_f32_is_exact_from_its_mcap_log() {
    let mut s = scenario();
    s.duration = 0.3;
    s.scalar = kestrel_sim::scenario::Scalar::F32;
    let (_, mcap) = logs(&s, ControllerKind::Smc);
    let log = FlightLog::read_mcap(&mcap).unwrap();
    let r = replay(&log, &s, ControllerKind::Smc, &mut |_| Ok(())).unwrap();
    assert_clean(&r, 301);
    assert_eq!(r.scalar, "f32");
    assert_eq!(
        (r.thrust.max, r.roll_torque.max, r.pitch_torque.max),
        (0.0, 0.0, 0.0)
    );
}

/// A small CSV log: hover at 1 m, rows every inner tick from t = 0.
fn hover_csv(rows: usize) -> String {
    let columns = [
        "t_s",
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
        "x_ref_m",
        "y_ref_m",
        "z_ref_m",
        "vx_ref_mps",
        "vy_ref_mps",
        "vz_ref_mps",
    ];
    let mut text = columns.join(",") + "\n";
    for k in 0..rows {
        let t = k as f64 * 0.001;
        text.push_str(&format!("{t},0,0,1,0,0,0,0,0,0,0,0,0,0,0,1,0,0,0\n"));
    }
    text
}

fn read_err(text: &str) -> ReplayError {
    FlightLog::read_csv(text.as_bytes()).unwrap_err()
}

#[test]
fn bad_logs_are_errors_naming_the_line_and_nan_rows_are_faults() {
    let good = hover_csv(50);
    let log = FlightLog::read_csv(good.as_bytes()).unwrap();
    assert_eq!(log.state_source, "true");
    let s = Scenario::paper().unwrap();
    let r = replay(&log, &s, ControllerKind::Asmc, &mut |_| Ok(())).unwrap();
    assert_eq!((r.ticks, r.fault_ticks, r.compared_ticks), (50, 0, 0));

    // A missing column.
    let missing = good.replacen("vz_ref_mps", "vz_reference", 1);
    match read_err(&missing) {
        ReplayError::MissingColumns(c) => assert_eq!(c, ["vz_ref_mps"]),
        e => panic!("{e}"),
    }
    // A value that is not a number, on line 5 (the header is line 1).
    let lines: Vec<&str> = good.lines().collect();
    let with_line = |n: usize, text: &str| {
        let mut l = lines.clone();
        l[n - 1] = text;
        l.join("\n")
    };
    let e = read_err(&with_line(5, "0.003,0,0,1,0,0,0,0,0,0,0,0,0,0,0,abc,0,0,0"));
    assert_eq!(
        e.to_string(),
        "line 5: column z_ref_m: `abc` is not a number"
    );
    // Too few fields.
    let e = read_err(&with_line(7, "0.005,0,0,1"));
    assert_eq!(e.to_string(), "line 7: 4 fields, the header has 19 columns");
    // Time going back, and a time that is not finite.
    let e = read_err(&with_line(9, "0.001,0,0,1,0,0,0,0,0,0,0,0,0,0,0,1,0,0,0"));
    assert!(
        e.to_string()
            .starts_with("line 9: time t_s = 0.001 s is not after"),
        "{e}"
    );
    let e = read_err(&with_line(9, "NaN,0,0,1,0,0,0,0,0,0,0,0,0,0,0,1,0,0,0"));
    assert_eq!(e.to_string(), "line 9: time t_s = NaN is not finite");
    // Empty logs.
    assert!(matches!(read_err(""), ReplayError::Log(_)));
    assert!(matches!(read_err(lines[0]), ReplayError::Log(_)));
    // A gap: line 12 (t = 0.010 s) removed.
    let mut gap = lines.clone();
    gap.remove(11);
    let log = FlightLog::read_csv(gap.join("\n").as_bytes()).unwrap();
    let e = replay(&log, &s, ControllerKind::Asmc, &mut |_| Ok(())).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("line 12: gap: t_s = 0.011 s comes 2 inner ticks after line 11"),
        "{e}"
    );
    // NaN in the state: fed to the cascade, which reports it, and recovers.
    let nan = with_line(20, "0.018,0,0,NaN,0,0,0,NaN,0,0,0,0,0,0,0,1,0,0,0");
    let log = FlightLog::read_csv(nan.as_bytes()).unwrap();
    let mut faults = Vec::new();
    let r = replay(&log, &s, ControllerKind::Asmc, &mut |t| {
        faults.push(t.output.fault);
        Ok(())
    })
    .unwrap();
    assert_eq!(r.ticks, 50);
    assert!(r.fault_ticks >= 1, "{r:?}");
    assert_ne!(faults[18], "none");
    assert_eq!(*faults.last().unwrap(), "none");
    assert_eq!(r.faults.values().sum::<u64>(), r.fault_ticks);
    // Not an MCAP file.
    assert!(matches!(
        FlightLog::read_mcap(b"\x89MCAP0\r\nnot really"),
        Err(ReplayError::Log(_))
    ));
}
