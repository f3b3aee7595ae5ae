//! The attitude loop alone on the QDrone2 plant (RK4, 1 kHz, f64) under the Table II roll
//! torque pulse (half-sine, 1.30 N·m, 1.5 s), for the SMC baseline and the ASMC presets;
//! then 60 s of hover with gyro noise, to show the drift of the plain adaptation law.
//!
//! `cargo run -p kestrel-asmc --example attitude_pulse` prints the tables quoted in
//! `docs/tuning.md`.

use kestrel_asmc::{Adaptation, AsmcSettings, AttitudeController, AttitudeReference};
use kestrel_plant::{GeneralizedInput, Quadrotor, State};
use nalgebra::Vector3;

const DT: f64 = 1e-3;

fn pulse(t: f64) -> f64 {
    let (onset, duration, amplitude) = (1.0, 1.5, 1.30);
    if t > onset && t < onset + duration {
        amplitude * (core::f64::consts::PI * (t - onset) / duration).sin()
    } else {
        0.0
    }
}

fn presets() -> [(&'static str, AsmcSettings<f64>); 5] {
    let fast = Adaptation {
        rho0: Vector3::repeat(20.0),
        ..Adaptation::paper()
    };
    [
        ("SMC (defaults)", AsmcSettings::smc()),
        (
            "SMC, stiffer: lambda 10, K1 40, K2 10, phi 0.3",
            AsmcSettings {
                lambda: Vector3::repeat(10.0),
                k1: Vector3::repeat(40.0),
                k2: Vector3::repeat(10.0),
                boundary_layer: Vector3::repeat(0.3),
                ..AsmcSettings::smc()
            },
        ),
        ("ASMC, paper rho, plain law", AsmcSettings::asmc()),
        (
            "ASMC, rho0 = 20, plain law",
            AsmcSettings {
                adaptation: fast,
                ..AsmcSettings::default()
            },
        ),
        (
            "ASMC, Adaptation::flight()",
            AsmcSettings {
                adaptation: Adaptation::flight(),
                ..AsmcSettings::default()
            },
        ),
    ]
}

fn run_pulse(name: &str, settings: AsmcSettings<f64>) -> Result<(), Box<dyn std::error::Error>> {
    let plant = Quadrotor::<f64>::qdrone2();
    let mut ctrl = AttitudeController::new(settings, plant.vehicle().inertia)?;
    let mut state = State::hover_at(Vector3::zeros());
    let reference = AttitudeReference::hold(Vector3::zeros());
    let (mut peak, mut sq, mut peak_tau, mut peak_gain, mut n) =
        (0.0_f64, 0.0, 0.0_f64, 0.0_f64, 0);
    for k in 0..5000 {
        let t = k as f64 * DT;
        let out = ctrl.step(state.attitude, state.body_rate, &reference, DT);
        let input = GeneralizedInput {
            thrust: 0.0,
            torque: out.torque + Vector3::new(pulse(t), 0.0, 0.0),
        };
        plant.step(&mut state, &input, DT)?;
        let roll = state.attitude.x.abs();
        peak = peak.max(roll);
        sq += roll * roll;
        n += 1;
        peak_tau = peak_tau.max(out.torque.x.abs());
        peak_gain = peak_gain.max(out.diagnostics.effective_gain.x);
    }
    let end = ctrl.estimates();
    println!(
        "| {name} | {:.2} | {:.2} | {:.3} | {:.2} | {:.3} |",
        peak.to_degrees(),
        (sq / n as f64).sqrt().to_degrees(),
        peak_tau,
        peak_gain,
        end.a0.x
    );
    Ok(())
}

fn run_noise(name: &str, settings: AsmcSettings<f64>) -> Result<(), Box<dyn std::error::Error>> {
    let plant = Quadrotor::<f64>::qdrone2();
    let mut ctrl = AttitudeController::new(settings, plant.vehicle().inertia)?;
    let mut state = State::hover_at(Vector3::zeros());
    let reference = AttitudeReference::hold(Vector3::zeros());
    // Uniform gyro noise of ±0.05 rad/s and attitude noise of ±0.005 rad, from a fixed LCG.
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut uniform = || {
        x = x
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((x >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let mut at_30 = 0.0;
    let mut torque_sq = 0.0_f64;
    for k in 0..60_000 {
        let noise_rate = Vector3::new(uniform(), uniform(), uniform()) * 0.05;
        let noise_att = Vector3::new(uniform(), uniform(), uniform()) * 0.005;
        let out = ctrl.step(
            state.attitude + noise_att,
            state.body_rate + noise_rate,
            &reference,
            DT,
        );
        torque_sq += out.torque.x * out.torque.x;
        plant.step(
            &mut state,
            &GeneralizedInput {
                thrust: 0.0,
                torque: out.torque,
            },
            DT,
        )?;
        if k + 1 == 30_000 {
            at_30 = ctrl.settings().k2.x + ctrl.estimates().a0.x;
        }
    }
    let last = ctrl.settings().k2.x + ctrl.estimates().a0.x;
    let torque_rms = (torque_sq / 60_000.0).sqrt();
    println!("| {name} | {at_30:.3} | {last:.3} | {torque_rms:.4} |");
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!("Roll pulse 1.30 N m, half-sine, 1.0-2.5 s; 5 s at 1 kHz; level hold.\n");
    println!(
        "| controller | peak roll [deg] | roll RMS over 5 s [deg] | peak roll torque [N m] | peak K_eff [rad/s^2] | final a0 roll [rad/s^2] |"
    );
    println!("|---|---|---|---|---|---|");
    for (name, s) in presets() {
        run_pulse(name, s)?;
    }
    println!(
        "\nHover with gyro noise +-0.05 rad/s and attitude noise +-0.005 rad (uniform), 60 s.\n"
    );
    println!(
        "| controller | roll K2 + a0 at 30 s [rad/s^2] | at 60 s [rad/s^2] | roll torque RMS [N m] |"
    );
    println!("|---|---|---|---|");
    for (name, s) in presets() {
        run_noise(name, s)?;
    }
    Ok(())
}
