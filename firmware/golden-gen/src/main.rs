//! Records the golden vectors of the firmware's `golden` image.
//!
//! 1. Runs a scenario in the host simulator (f64) with the chosen controller (MPC–ASMC or
//!    MPC–SMC), a sample logged at every inner tick: the paper scenario
//!    (`kestrel_sim::scenario::Scenario::paper`) for the paper preset, `scenarios/flight.toml`
//!    for the flight preset. The recording only provides a realistic flight; the outputs
//!    stored come from step 3.
//! 2. Cuts windows around the Table II pulses. In each, the logged state (rounded to f32,
//!    the firmware's input type) and the reference preview sampled from the scenario's
//!    Bezier trajectory on the `T_s` grid are the inputs. With the paper preset (no sensor
//!    noise) the logged state is exactly what the controller measured; the flight
//!    scenario's controller measured it with noise and latency, and the replays get the
//!    true state as their measurement.
//! 3. Replays every window through a fresh `kestrel::PaperFlightController` in f32 and in
//!    f64 on the host (same inputs, `CascadeSettings::paper(kind)` or
//!    `CascadeSettings::flight(kind)`, which the firmware also uses) and stores both
//!    outputs `GF`.
//!
//! File layout (little-endian):
//! - header: `b"KGV1"`, `u32` horizon N, `u32` inner ticks per outer tick R, `u32` window
//!   count, `f32` inner period (s), `u32` controller (0 = MPC–ASMC, 1 = MPC–SMC, paper
//!   preset; 2 = MPC–ASMC, 3 = MPC–SMC, flight preset);
//! - per window: `u32` ticks T, `f32` start time (s), then `J + N − 1` reference samples
//!   (`J = ceil(T / R)` outer ticks) of 6 `f32` (position, velocity) at `t0 + m T_s`,
//!   `m = 1 … J + N − 1` (the preview of outer tick `j` is samples `j … j + N − 1`), then T
//!   ticks of: 12 `f32` measured state (p, v, η, ω), 4 `f32` host-f32 GF, 4 `f64` host-f64 GF.
//!
//! Usage: `kestrel-golden-gen OUT_FILE asmc|smc [paper|flight]` (default `paper`).

use std::error::Error;
use std::fs;
use std::path::Path;

use kestrel::{
    CascadeSettings, ControllerKind, PAPER_HORIZON, PaperFlightController, Reference,
    ReferencePreview, State,
};
use kestrel_sim::run::{self, cascade_settings};
use kestrel_sim::scenario::Scenario;
use nalgebra::{RealField, Vector3};

/// Windows (start s, length s): the Table II pulses on thrust at 25 s, roll torque at 30 s
/// and pitch torque at 40 s, each from 0.1 s before its onset to 0.1 s after its end
/// (pulses last 1.5 s).
const WINDOWS: [(f64, f64); 3] = [(24.9, 1.7), (29.9, 1.7), (39.9, 1.7)];

type Result<T> = std::result::Result<T, Box<dyn Error>>;

/// The inputs of one window, already in f32.
struct Window {
    start: f64,
    /// Measured states, one per inner tick.
    states: Vec<[f32; 12]>,
    /// Reference (position, velocity) at `start + m T_s`, `m = 1 ..`.
    references: Vec<[f32; 6]>,
}

/// Which preset a file is recorded for.
#[derive(Clone, Copy, PartialEq)]
enum Preset {
    Paper,
    Flight,
}

impl Preset {
    fn settings<T: RealField + Copy>(self, kind: ControllerKind) -> CascadeSettings<T> {
        match self {
            Preset::Paper => CascadeSettings::paper(kind),
            Preset::Flight => CascadeSettings::flight(kind),
        }
    }
}

fn main() -> Result<()> {
    const USAGE: &str = "usage: kestrel-golden-gen OUT_FILE asmc|smc [paper|flight]";
    let out = std::env::args().nth(1).ok_or(USAGE)?;
    let (kind, sim_kind, kind_code) = match std::env::args().nth(2).as_deref() {
        Some("asmc") => (ControllerKind::Asmc, run::ControllerKind::Asmc, 0u32),
        Some("smc") => (ControllerKind::Smc, run::ControllerKind::Smc, 1u32),
        _ => return Err(USAGE.into()),
    };
    let (preset, kind_code) = match std::env::args().nth(3).as_deref() {
        None | Some("paper") => (Preset::Paper, kind_code),
        Some("flight") => (Preset::Flight, kind_code + 2),
        _ => return Err(USAGE.into()),
    };
    let mut scenario = match preset {
        Preset::Paper => Scenario::paper()?,
        Preset::Flight => Scenario::load(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/flight.toml"),
        )?,
    };
    if preset == Preset::Paper && scenario.sensor_noise.enabled {
        return Err(
            "the paper scenario has sensor noise on: logged states are not measurements".into(),
        );
    }
    let rates = scenario.rates;
    let inner_period = rates.inner_period();
    let per_outer = rates.inner_ticks_per_outer();
    if rates.plant_steps_per_inner() != 1 {
        return Err("expected one plant step per inner tick".into());
    }
    // Log every plant step (= every inner tick); stop after the last window.
    scenario.rates.log_period = rates.plant_step;
    scenario.duration = WINDOWS.iter().map(|(s, l)| s + l).fold(0.0, f64::max) + 0.1;
    if cascade_settings::<f64>(&scenario, sim_kind)? != preset.settings::<f64>(kind) {
        eprintln!(
            "note: the scenario's cascade settings differ from the preset's (the recording loop uses the scenario's; the replays use the preset's)"
        );
    }
    let result = run::run(&scenario, sim_kind)?;
    if !result.summary.in_control {
        return Err("the recording run lost control".into());
    }
    let trajectory = scenario.reference.trajectory()?;
    let sample_time = rates.outer_period;

    let mut windows = Vec::new();
    for (start, length) in WINDOWS {
        let first = (start / rates.plant_step).round() as usize;
        let ticks = (length / inner_period).round() as usize;
        let states = result
            .samples
            .get(first..first + ticks)
            .ok_or("window beyond the recorded run")?
            .iter()
            .map(|s| {
                let mut x = [0.0f32; 12];
                for (i, v) in [s.position, s.velocity, s.attitude, s.body_rate]
                    .iter()
                    .flatten()
                    .enumerate()
                {
                    x[i] = *v as f32;
                }
                x
            })
            .collect::<Vec<_>>();
        let outer_ticks = ticks.div_ceil(per_outer);
        let references = (1..outer_ticks + PAPER_HORIZON)
            .map(|m| {
                let r = trajectory.sample(start + m as f64 * sample_time);
                let mut x = [0.0f32; 6];
                for (i, v) in r.position.iter().chain(&r.velocity).enumerate() {
                    x[i] = *v as f32;
                }
                x
            })
            .collect::<Vec<_>>();
        windows.push(Window {
            start,
            states,
            references,
        });
    }

    let mut bytes = Vec::new();
    bytes.extend_from_slice(b"KGV1");
    put_u32(&mut bytes, PAPER_HORIZON as u32);
    put_u32(&mut bytes, per_outer as u32);
    put_u32(&mut bytes, windows.len() as u32);
    bytes.extend_from_slice(&(inner_period as f32).to_le_bytes());
    put_u32(&mut bytes, kind_code);
    let mut deviation = [0.0f64; 4];
    for w in &windows {
        let out32 = replay::<f32>(w, per_outer, preset.settings(kind))?;
        let out64 = replay::<f64>(w, per_outer, preset.settings(kind))?;
        put_u32(&mut bytes, w.states.len() as u32);
        bytes.extend_from_slice(&(w.start as f32).to_le_bytes());
        for r in &w.references {
            for v in r {
                bytes.extend_from_slice(&v.to_le_bytes());
            }
        }
        for ((state, g32), g64) in w.states.iter().zip(&out32).zip(&out64) {
            for v in state.iter().chain(g32) {
                bytes.extend_from_slice(&v.to_le_bytes());
            }
            for (c, v) in g64.iter().enumerate() {
                bytes.extend_from_slice(&v.to_le_bytes());
                deviation[c] = deviation[c].max((f64::from(g32[c]) - v).abs());
            }
        }
        eprintln!(
            "window at {:.2} s: {} ticks, {} reference samples",
            w.start,
            w.states.len(),
            w.references.len()
        );
    }
    eprintln!(
        "largest |host f32 - host f64| per GF channel [U_z N, tau_phi, tau_theta, tau_psi N m]: {:.3e} {:.3e} {:.3e} {:.3e}",
        deviation[0], deviation[1], deviation[2], deviation[3]
    );
    fs::write(&out, &bytes)?;
    eprintln!("wrote {} bytes to {out}", bytes.len());
    Ok(())
}

fn put_u32(bytes: &mut Vec<u8>, v: u32) {
    bytes.extend_from_slice(&v.to_le_bytes());
}

/// Runs a fresh cascade in `T` over the window's inputs, exactly as the firmware does.
fn replay<T: RealField + Copy>(
    w: &Window,
    per_outer: usize,
    settings: CascadeSettings<T>,
) -> Result<Vec<[T; 4]>> {
    let mut controller = Box::new(PaperFlightController::<T>::new(&settings)?);
    let c = |x: f32| -> T { nalgebra::convert(f64::from(x)) };
    let v3 = |a: &[f32]| Vector3::new(c(a[0]), c(a[1]), c(a[2]));
    let mut reference = Reference::<T, PAPER_HORIZON>::hold(Vector3::zeros(), T::zero());
    let mut out = Vec::with_capacity(w.states.len());
    for (k, s) in w.states.iter().enumerate() {
        if k % per_outer == 0 {
            if !controller.outer_due() {
                return Err("outer tick out of phase".into());
            }
            let j = k / per_outer;
            reference.preview = ReferencePreview::from_fn(|i| {
                let r = &w.references[j + i];
                (v3(&r[0..3]), v3(&r[3..6]))
            });
        }
        let measured = State {
            position: v3(&s[0..3]),
            velocity: v3(&s[3..6]),
            attitude: v3(&s[6..9]),
            body_rate: v3(&s[9..12]),
        };
        let tick = controller.step(&measured, &reference);
        if !tick.faults.is_empty() {
            return Err(format!("replay fault at tick {k}: {:?}", tick.faults).into());
        }
        out.push(tick.command.to_array());
    }
    Ok(out)
}
