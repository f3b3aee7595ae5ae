//! Closed-loop tuning studies on a scenario (the paper scenario by default), printed as
//! Markdown tables. Every number of the tuning study in `docs/results.md` comes from here.
//!
//! ```text
//! # SMC baseline: sweep its fixed switching gain K₂ (roll and pitch), the procedure of
//! # Section IV ("tuned ... until the RMSE no longer improved without increasing torque peaks
//! # and switching activity"). --noise adds the same runs with the scenario's sensor noise on.
//! cargo run --release -p kestrel-sim --example closed_loop_study -- smc-gain --noise
//!
//! # When does adaptation matter: the ASMC advantage over SMC against a scale on ρ and a
//! # scale on the nominal stiffness (Λ and K₁ multiplied by the scale, so K₁Λ by its square).
//! cargo run --release -p kestrel-sim --example closed_loop_study -- adaptation
//!
//! # Both controllers, Table III metrics and activity, for several noise seeds, here with
//! # the scenario's sensor noise and actuator model switched on.
//! cargo run --release -p kestrel-sim --example closed_loop_study -- \
//!     --scenario scenarios/tuned.toml --sensor-noise --actuator table --seeds 1,2,3,4
//! ```
//!
//! `--scenario FILE` picks another scenario, `--sensor-noise` and `--actuator` switch those
//! models on in every run of a study; `--help` lists every option.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use kestrel_sim::run::{ControllerKind, RunResult, run};
use kestrel_sim::scenario::Scenario;

/// Closed-loop tuning studies (Markdown tables on stdout).
#[derive(Debug, Parser)]
struct Cli {
    /// Scenario TOML file. Default: the built-in paper scenario.
    #[arg(long, global = true, value_name = "FILE")]
    scenario: Option<PathBuf>,
    /// Switch the scenario's sensor-noise model on in every run.
    #[arg(long, global = true)]
    sensor_noise: bool,
    /// Switch the scenario's actuator model (rotor limits, motor lag) on in every run.
    #[arg(long, global = true)]
    actuator: bool,
    /// Multiply the scenario's Λ and K₁ (all axes) by this before the study.
    #[arg(long, global = true, default_value_t = 1.0)]
    stiffness_scale: f64,
    /// Multiply the scenario's ρ₀, ρ₁, ρ₂ (all axes) by this before the study.
    #[arg(long, global = true, default_value_t = 1.0)]
    rho_scale: f64,
    /// Set the roll and pitch switching gain, rad/s², of both controllers (the SMC's fixed
    /// gain and the ASMC's nominal K₂) before the study.
    #[arg(long, global = true)]
    switching_gain: Option<f64>,
    /// Set the roll and pitch boundary-layer width φ, rad/s, before the study.
    #[arg(long, global = true)]
    boundary_layer: Option<f64>,
    #[command(subcommand)]
    study: Study,
}

#[derive(Debug, Subcommand)]
enum Study {
    /// Both controllers: Table III metrics, control, torque peak and activity, per seed.
    Table {
        /// Seeds of the sensor noise to run (the scenario's own seed by default).
        #[arg(long, value_delimiter = ',')]
        seeds: Vec<u64>,
    },
    /// MPC–SMC with fixed switching gains K₂ (roll and pitch; yaw as in the scenario).
    SmcGain {
        /// Roll/pitch switching gains to try, rad/s².
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "0,2.5,5,7.5,10,15,20,30,40,60"
        )]
        gains: Vec<f64>,
        /// Also run each gain with the scenario's sensor noise switched on (same seed).
        #[arg(long)]
        noise: bool,
    },
    /// ASMC advantage over SMC against a ρ scale and a stiffness scale.
    Adaptation {
        /// Factors applied to ρ₀, ρ₁, ρ₂ (all axes).
        #[arg(long, value_delimiter = ',', default_value = "1,10,100")]
        rho_scales: Vec<f64>,
        /// Factors applied to both Λ and K₁ (all axes); K₁Λ scales by the square.
        #[arg(long, value_delimiter = ',', default_value = "0.5,1,2.5")]
        stiffness_scales: Vec<f64>,
    },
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

fn try_main() -> Result<(), String> {
    let cli = Cli::parse();
    let mut base = match &cli.scenario {
        Some(path) => Scenario::load(path),
        None => Scenario::paper(),
    }
    .map_err(|e| e.to_string())?;
    base.sensor_noise.enabled |= cli.sensor_noise;
    base.actuator.enabled |= cli.actuator;
    if let Some(k2) = cli.switching_gain {
        for i in 0..2 {
            base.asmc.k2[i] = k2;
            base.smc.switching_gain[i] = k2;
        }
        println!("Roll and pitch switching gain of both controllers: {k2} rad/s².");
    }
    if let Some(phi) = cli.boundary_layer {
        base.asmc.boundary_layer[0] = phi;
        base.asmc.boundary_layer[1] = phi;
        println!("Roll and pitch boundary layer: {phi} rad/s.");
    }
    scale_stiffness(&mut base, cli.stiffness_scale);
    scale_rho(&mut base, cli.rho_scale);
    if cli.stiffness_scale != 1.0 || cli.rho_scale != 1.0 {
        println!(
            "Λ and K₁ scaled by {}, ρ by {}: Λ = {:?} /s, K₁ = {:?} /s, ρ₀ = {:?}.",
            cli.stiffness_scale,
            cli.rho_scale,
            base.asmc.lambda,
            base.asmc.k1,
            base.asmc.adaptation.rho0
        );
    }
    println!(
        "Scenario `{}` ({}), cascade in {}; metrics over [{}, {}] s; sensor noise {}, \
         actuator model {}.\n",
        base.name,
        base.description,
        base.scalar,
        base.metric_window().0,
        base.metric_window().1,
        if base.sensor_noise.enabled {
            "on"
        } else {
            "off"
        },
        if base.actuator.enabled { "on" } else { "off" },
    );
    match cli.study {
        Study::Table { seeds } => table(&base, &seeds),
        Study::SmcGain { gains, noise } => smc_gain(&base, &gains, noise),
        Study::Adaptation {
            rho_scales,
            stiffness_scales,
        } => adaptation(&base, &rho_scales, &stiffness_scales),
    }
}

fn scale_stiffness(scenario: &mut Scenario, c: f64) {
    for i in 0..3 {
        scenario.asmc.lambda[i] *= c;
        scenario.asmc.k1[i] *= c;
    }
}

fn scale_rho(scenario: &mut Scenario, r: f64) {
    for i in 0..3 {
        scenario.asmc.adaptation.rho0[i] *= r;
        scenario.asmc.adaptation.rho1[i] *= r;
        scenario.asmc.adaptation.rho2[i] *= r;
    }
}

fn simulate(scenario: &Scenario, kind: ControllerKind) -> Result<RunResult, String> {
    run(scenario, kind).map_err(|e| format!("{kind}: {e}"))
}

fn table(base: &Scenario, seeds: &[u64]) -> Result<(), String> {
    let seeds = if seeds.is_empty() {
        vec![base.seed]
    } else {
        seeds.to_vec()
    };
    println!(
        "| seed | controller | RMSE [m] | MAE [m] | max [m] | roll–pitch RMSE [deg] | \
         in control | max ‖τ_φθ‖ [N m] | torque variation [N m/s] | peak K_eff [rad/s²] |\n\
         |---|---|---|---|---|---|---|---|---|---|"
    );
    for seed in seeds {
        let mut scenario = base.clone();
        scenario.seed = seed;
        for kind in ControllerKind::BOTH {
            let r = simulate(&scenario, kind)?;
            let (m, s) = (&r.metrics, &r.summary);
            println!(
                "| {seed} | {kind} | {:.4} | {:.4} | {:.4} | {:.3} | {} | {:.3} | {:.2} | {:.1} |",
                m.position_rmse,
                m.position_mae,
                m.position_max,
                m.roll_pitch_rmse_deg,
                if s.in_control { "yes" } else { "no" },
                s.max_roll_pitch_torque,
                s.torque_variation_rate,
                peak_gain(&r),
            );
        }
    }
    Ok(())
}

fn smc_gain(base: &Scenario, gains: &[f64], noise: bool) -> Result<(), String> {
    println!(
        "MPC–SMC, fixed switching gain K₂ on roll and pitch (yaw {} rad/s²); Λ = {:?} /s, \
         K₁ = {:?} /s, φ = {:?} rad/s.\n",
        base.smc.switching_gain[2], base.asmc.lambda, base.asmc.k1, base.asmc.boundary_layer
    );
    print!(
        "| K₂ [rad/s²] | RMSE [m] | MAE [m] | max [m] | roll–pitch RMSE [deg] | \
         max ‖τ_φθ‖ [N m] | torque variation [N m/s] | sign changes of s [1/s] |"
    );
    if noise {
        print!(
            " with noise: RMSE [m] | torque variation [N m/s] | sign changes of s [1/s] | \
             in control |"
        );
    }
    println!();
    println!("|{}", "---|".repeat(if noise { 12 } else { 8 }));
    for &gain in gains {
        let mut scenario = base.clone();
        scenario.smc.switching_gain[0] = gain;
        scenario.smc.switching_gain[1] = gain;
        let r = simulate(&scenario, ControllerKind::Smc)?;
        let (m, s) = (&r.metrics, &r.summary);
        print!(
            "| {gain} | {:.4} | {:.4} | {:.4} | {:.3} | {:.3} | {:.3} | {:.1} |",
            m.position_rmse,
            m.position_mae,
            m.position_max,
            m.roll_pitch_rmse_deg,
            s.max_roll_pitch_torque,
            s.torque_variation_rate,
            s.surface_sign_changes_rate,
        );
        if noise {
            scenario.sensor_noise.enabled = true;
            let n = simulate(&scenario, ControllerKind::Smc)?;
            print!(
                " {:.4} | {:.1} | {:.1} | {} |",
                n.metrics.position_rmse,
                n.summary.torque_variation_rate,
                n.summary.surface_sign_changes_rate,
                if n.summary.in_control { "yes" } else { "no" },
            );
        }
        println!();
    }
    println!(
        "\nTorque variation: Σ(|Δτ_φ| + |Δτ_θ|) over the inner ticks per second; sign \
         changes: of s_φ and s_θ between inner ticks, both axes, per second; max ‖τ_φθ‖: the \
         largest commanded roll–pitch torque."
    );
    Ok(())
}

/// Largest roll or pitch effective gain K₂ + γ̂ logged, rad/s².
fn peak_gain(r: &RunResult) -> f64 {
    r.samples
        .iter()
        .map(|x| x.control.switching_gain[0].max(x.control.switching_gain[1]))
        .fold(0.0, f64::max)
}

fn pct(smc: f64, asmc: f64) -> f64 {
    100.0 * (smc - asmc) / smc
}

fn adaptation(base: &Scenario, rho_scales: &[f64], stiffness: &[f64]) -> Result<(), String> {
    println!(
        "MPC–ASMC against MPC–SMC (fixed K₂ = {:?} rad/s²; ASMC nominal K₂ = {:?} rad/s²). \
         Improvement = (SMC − ASMC) / SMC, %; positive: ASMC better.\n",
        base.smc.switching_gain, base.asmc.k2
    );
    println!(
        "| Λ, K₁ scale | λ_φ K₁,φ [1/s²] | ρ scale | SMC RMSE [m] | ASMC RMSE [m] | RMSE | MAE | \
         max | roll–pitch RMSE | peak K_eff [rad/s²] | max ‖τ_φθ‖ SMC / ASMC [N m] | \
         torque variation SMC / ASMC [N m/s] |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for &c in stiffness {
        let mut scenario = base.clone();
        scale_stiffness(&mut scenario, c);
        let smc = simulate(&scenario, ControllerKind::Smc)?;
        for &r in rho_scales {
            let mut adaptive = scenario.clone();
            scale_rho(&mut adaptive, r);
            let asmc = simulate(&adaptive, ControllerKind::Asmc)?;
            let (s, a) = (&smc.metrics, &asmc.metrics);
            let control = |x: &RunResult| if x.summary.in_control { "" } else { " (lost)" };
            println!(
                "| {c} | {:.0} | {r} | {:.4}{} | {:.4}{} | {:+.1} | {:+.1} | {:+.1} | {:+.1} | \
                 {:.1} | {:.3} / {:.3} | {:.2} / {:.2} |",
                scenario.asmc.lambda[0] * scenario.asmc.k1[0],
                s.position_rmse,
                control(&smc),
                a.position_rmse,
                control(&asmc),
                pct(s.position_rmse, a.position_rmse),
                pct(s.position_mae, a.position_mae),
                pct(s.position_max, a.position_max),
                pct(s.roll_pitch_rmse_deg, a.roll_pitch_rmse_deg),
                peak_gain(&asmc),
                smc.summary.max_roll_pitch_torque,
                asmc.summary.max_roll_pitch_torque,
                smc.summary.torque_variation_rate,
                asmc.summary.torque_variation_rate,
            );
        }
    }
    Ok(())
}
