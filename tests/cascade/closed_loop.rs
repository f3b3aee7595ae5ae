//! Closed-loop integration tests: `kestrel::FlightController` against the QDrone2 plant of
//! `kestrel-sim`, on the shipped scenarios (`scenarios/paper.toml`, Section IV of the paper,
//! and `scenarios/tuned.toml`), 75 s at 1 kHz each.
//!
//! Each scenario/controller/scalar combination is simulated once per test binary and shared
//! between the tests (`OnceLock`); the two controllers of a scenario run in parallel.
//! The claims checked here are the ones `docs/results.md` makes:
//!
//! - the paper preset completes in control, with bounded position, tilt and torque;
//! - MPC–ASMC is better than MPC–SMC on all four Table III metrics in the paper preset;
//! - the tuned preset's MPC–ASMC beats the paper's MPC–ASMC row by at least 5× on every
//!   metric, and its adaptation matters (it beats its own fixed-gain SMC);
//! - the f32 cascade (as flown) gives the f64 metrics within a relative 1e-4;
//! - eq. (34)–(36) recomputed here from the written CSV agree with `results.json`.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use kestrel_sim::metrics::{Metrics, PAPER_ASMC};
use kestrel_sim::output::write_outputs;
use kestrel_sim::run::{ControllerKind, RunResult, run};
use kestrel_sim::scenario::{Scalar, Scenario};

/// MPC–SMC and MPC–ASMC on one scenario.
struct Pair {
    scenario: Scenario,
    smc: RunResult,
    asmc: RunResult,
}

fn load(file: &str, scalar: Scalar) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(file);
    let mut scenario = Scenario::load(&path).unwrap();
    scenario.scalar = scalar;
    scenario
}

fn simulate_pair(file: &str, scalar: Scalar) -> Pair {
    let scenario = load(file, scalar);
    let (smc, asmc) = std::thread::scope(|scope| {
        let smc = scope.spawn(|| run(&scenario, ControllerKind::Smc).unwrap());
        let asmc = run(&scenario, ControllerKind::Asmc).unwrap();
        (smc.join().unwrap(), asmc)
    });
    Pair {
        scenario,
        smc,
        asmc,
    }
}

fn paper() -> &'static Pair {
    static PAIR: OnceLock<Pair> = OnceLock::new();
    PAIR.get_or_init(|| simulate_pair("paper.toml", Scalar::F64))
}

fn paper_f32() -> &'static Pair {
    static PAIR: OnceLock<Pair> = OnceLock::new();
    PAIR.get_or_init(|| simulate_pair("paper.toml", Scalar::F32))
}

fn tuned() -> &'static Pair {
    static PAIR: OnceLock<Pair> = OnceLock::new();
    PAIR.get_or_init(|| simulate_pair("tuned.toml", Scalar::F64))
}

/// The four Table III metrics, in its order.
fn table3(m: &Metrics) -> [(&'static str, f64); 4] {
    [
        ("position RMSE", m.position_rmse),
        ("position MAE", m.position_mae),
        ("max position error", m.position_max),
        ("roll-pitch RMSE", m.roll_pitch_rmse_deg),
    ]
}

#[test]
fn paper_preset_completes_in_control_with_bounded_errors() {
    let pair = paper();
    assert_eq!(pair.scenario.name, "paper");
    for r in [&pair.smc, &pair.asmc] {
        let s = &r.summary;
        let who = r.controller;
        assert!(s.completed && s.in_control, "{who}: {s:?}");
        assert_eq!(s.end_time, 75.0, "{who}");
        assert_eq!(s.fault_ticks, 0, "{who}");
        // Measured 0.19 m, 7.8 deg and 1.31 N m (the 1.30 N m pulses must be countered).
        assert!(
            s.max_position_error < 0.3,
            "{who}: {}",
            s.max_position_error
        );
        assert!(s.max_tilt_deg < 15.0, "{who}: {}", s.max_tilt_deg);
        assert!(
            s.max_roll_pitch_torque > 1.2 && s.max_roll_pitch_torque < 1.6,
            "{who}: {}",
            s.max_roll_pitch_torque
        );
        // Metric window: the whole run, every 10 ms.
        assert_eq!(r.metrics.samples, 7501, "{who}");
        assert!(table3(&r.metrics).iter().all(|(_, v)| v.is_finite()));
        // Away from the Table II pulses the Bezier is tracked to within a millimetre.
        let calm = r
            .samples
            .iter()
            .filter(|x| x.time < 24.0 || x.time > 50.0)
            .map(|x| {
                (0..3)
                    .map(|i| (x.position[i] - x.position_ref[i]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .fold(0.0, f64::max);
        assert!(calm < 1e-3, "{who}: {calm}");
        // Back on the reference at the end, level.
        let last = r.samples.last().unwrap();
        assert!((last.position[0] - 3.0).abs() < 1e-3 && (last.position[1] - 4.0).abs() < 1e-3);
        assert!(last.attitude[0].abs() < 1e-3 && last.attitude[1].abs() < 1e-3);
    }
}

#[test]
fn paper_preset_asmc_beats_smc_on_all_four_metrics() {
    for (pair, scalar) in [(paper(), "f64"), (paper_f32(), "f32")] {
        let (smc, asmc) = (table3(&pair.smc.metrics), table3(&pair.asmc.metrics));
        for ((name, s), (_, a)) in smc.into_iter().zip(asmc) {
            assert!(a < s, "{scalar} {name}: ASMC {a} vs SMC {s}");
        }
    }
}

/// The README's claim: at least 6× better than the paper's MPC–ASMC on every metric
/// (measured 6.4× on the maximum error to 48× on the MAE).
#[test]
fn tuned_preset_beats_the_papers_asmc_by_six_times() {
    let pair = tuned();
    assert_eq!(pair.scenario.name, "tuned");
    assert_eq!(
        pair.scenario.disturbances,
        Scenario::paper().unwrap().disturbances,
        "Table II pulses"
    );
    assert!(!pair.scenario.sensor_noise.enabled && !pair.scenario.actuator.enabled);
    let a = &pair.asmc;
    assert!(
        a.summary.completed && a.summary.in_control,
        "{:?}",
        a.summary
    );
    let paper = [
        PAPER_ASMC.position_rmse,
        PAPER_ASMC.position_mae,
        PAPER_ASMC.position_max,
        PAPER_ASMC.roll_pitch_rmse_deg,
    ];
    for ((name, ours), theirs) in table3(&a.metrics).into_iter().zip(paper) {
        println!(
            "{name}: ours {ours}, paper {theirs} ({:.2}x)",
            theirs / ours
        );
        assert!(
            6.0 * ours <= theirs,
            "{name}: ours {ours}, paper {theirs} ({:.2}x)",
            theirs / ours
        );
    }
}

#[test]
fn tuned_preset_adaptation_matters() {
    // Same gains, adaptation off: the fixed-gain loop is clearly worse on roll-pitch and
    // position RMSE (measured 1.26 deg vs 0.45 deg, 0.0101 m vs 0.0076 m); the maximum error
    // is the thrust pulse's, which the attitude loop does not affect.
    let pair = tuned();
    let (s, a) = (&pair.smc.metrics, &pair.asmc.metrics);
    assert!(
        a.roll_pitch_rmse_deg < 0.5 * s.roll_pitch_rmse_deg,
        "{a:?} {s:?}"
    );
    assert!(a.position_rmse < 0.85 * s.position_rmse, "{a:?} {s:?}");
    assert!(a.position_mae < 0.85 * s.position_mae, "{a:?} {s:?}");
    assert!(
        a.position_max <= s.position_max * (1.0 + 1e-6),
        "{a:?} {s:?}"
    );
    // The effective gain really rose (K_2 = 5 rad/s^2 nominal) and relaxed afterwards.
    let gain = |t0: f64, t1: f64| {
        pair.asmc
            .samples
            .iter()
            .filter(|x| x.time >= t0 && x.time <= t1)
            .map(|x| x.control.switching_gain[0])
            .fold(0.0, f64::max)
    };
    assert!(gain(30.0, 31.5) > 40.0, "{}", gain(30.0, 31.5));
    assert!(gain(38.0, 39.0) < 10.0, "{}", gain(38.0, 39.0));
}

#[test]
fn f32_cascade_matches_f64_metrics() {
    // Measured: relative differences of 1.8e-8 to 6.8e-7 on the paper preset
    // (`cargo test --test cascade closed_loop::f32_cascade -- --nocapture`).
    const TOLERANCE: f64 = 1e-6;
    let (d, s) = (paper(), paper_f32());
    assert_eq!(s.asmc.scalar, Scalar::F32);
    for (r64, r32) in [(&d.smc, &s.smc), (&d.asmc, &s.asmc)] {
        assert!(r32.summary.completed && r32.summary.in_control);
        for ((name, x64), (_, x32)) in table3(&r64.metrics).into_iter().zip(table3(&r32.metrics)) {
            let rel = (x32 - x64).abs() / x64;
            println!(
                "{} {name}: relative f32-f64 difference {rel:.2e}",
                r64.controller
            );
            assert!(
                rel < TOLERANCE,
                "{} {name}: f64 {x64}, f32 {x32}",
                r64.controller
            );
        }
    }
}

/// A scratch folder removed when dropped.
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Eq. (34)–(36) from the CSV text alone, over `start ≤ t ≤ end`: (RMSE, MAE, max, RMSE_φθ
/// in deg, N_s).
fn metrics_from_csv(text: &str, start: f64, end: f64) -> (f64, f64, f64, f64, usize) {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let t = col("t_s");
    let p = [col("x_m"), col("y_m"), col("z_m")];
    let p_ref = [col("x_ref_m"), col("y_ref_m"), col("z_ref_m")];
    let angles = [col("roll_rad"), col("pitch_rad")];
    let angle_refs = [col("roll_ref_rad"), col("pitch_ref_rad")];
    let wrap = |a: f64| {
        let w = a.rem_euclid(std::f64::consts::TAU);
        if w > std::f64::consts::PI {
            w - std::f64::consts::TAU
        } else {
            w
        }
    };
    let (mut n, mut sq, mut abs, mut max) = (0usize, 0.0, 0.0, 0.0_f64);
    let mut angle_sq = [0.0; 2];
    for line in lines {
        let fields: Vec<&str> = line.split(',').collect();
        let v = |i: usize| fields[i].parse::<f64>().unwrap();
        let time = v(t);
        if time < start || time > end {
            continue;
        }
        // eq. (34)
        let e = (0..3)
            .map(|i| (v(p[i]) - v(p_ref[i])).powi(2))
            .sum::<f64>()
            .sqrt();
        n += 1;
        sq += e * e;
        abs += e;
        max = max.max(e);
        for k in 0..2 {
            angle_sq[k] += wrap(v(angles[k]) - v(angle_refs[k])).powi(2);
        }
    }
    let count = n as f64;
    // eq. (35), (36)
    let roll = (angle_sq[0] / count).sqrt().to_degrees();
    let pitch = (angle_sq[1] / count).sqrt().to_degrees();
    (
        (sq / count).sqrt(),
        abs / count,
        max,
        (roll * roll + pitch * pitch).sqrt(),
        n,
    )
}

#[test]
fn metrics_recomputed_from_the_csv_agree_with_results_json() {
    let pair = paper();
    let dir = Scratch(std::env::temp_dir().join(format!(
        "kestrel-closed-loop-{}-{:?}",
        std::process::id(),
        std::thread::current().id()
    )));
    let runs = [pair.smc.clone(), pair.asmc.clone()];
    write_outputs(&dir.0, &pair.scenario, &runs, &[], "test", &[]).unwrap();

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.0.join("results.json")).unwrap())
            .unwrap();
    let window = &json["metric_window"];
    let (start, end) = (window[0].as_f64().unwrap(), window[1].as_f64().unwrap());
    assert_eq!((start, end), (0.0, 75.0));
    let records = json["runs"].as_array().unwrap();
    assert_eq!(records.len(), 2);
    for record in records {
        let csv = std::fs::read_to_string(dir.0.join(record["csv"].as_str().unwrap())).unwrap();
        let (rmse, mae, max, roll_pitch, n) = metrics_from_csv(&csv, start, end);
        let m = &record["metrics"];
        let field = |name: &str| m[name].as_f64().unwrap();
        assert_eq!(n as u64, m["samples"].as_u64().unwrap());
        for (name, ours) in [
            ("position_rmse", rmse),
            ("position_mae", mae),
            ("position_max", max),
            ("roll_pitch_rmse_deg", roll_pitch),
        ] {
            let theirs = field(name);
            assert!(
                (ours - theirs).abs() <= 1e-12 * theirs.abs(),
                "{} {name}: CSV {ours}, results.json {theirs}",
                record["controller"]
            );
        }
    }
    // The JSON says which run is which, and the ASMC row is the better one.
    assert_eq!(records[0]["controller"], "smc");
    assert_eq!(records[1]["controller"], "asmc");
    let rmse = |i: usize| records[i]["metrics"]["position_rmse"].as_f64().unwrap();
    assert!(rmse(1) < rmse(0));
}
