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
//! ```
//!
//! `--scenario FILE` picks another scenario; `--help` lists every option.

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
    #[command(subcommand)]
    study: Study,
}

#[derive(Debug, Subcommand)]
enum Study {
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
    let base = match &cli.scenario {
        Some(path) => Scenario::load(path),
        None => Scenario::paper(),
    }
    .map_err(|e| e.to_string())?;
    println!(
        "Scenario `{}` ({}), cascade in {}; metrics over [{}, {}] s.\n",
        base.name,
        base.description,
        base.scalar,
        base.metric_window().0,
        base.metric_window().1
    );
    match cli.study {
        Study::SmcGain { gains, noise } => smc_gain(&base, &gains, noise),
        Study::Adaptation {
            rho_scales,
            stiffness_scales,
        } => adaptation(&base, &rho_scales, &stiffness_scales),
    }
}

fn simulate(scenario: &Scenario, kind: ControllerKind) -> Result<RunResult, String> {
    run(scenario, kind).map_err(|e| format!("{kind}: {e}"))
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
         max | roll–pitch RMSE | peak K_eff [rad/s²] | max ‖τ_φθ‖ SMC / ASMC [N m] |\n\
         |---|---|---|---|---|---|---|---|---|---|---|"
    );
    for &c in stiffness {
        let mut scenario = base.clone();
        for i in 0..3 {
            scenario.asmc.lambda[i] *= c;
            scenario.asmc.k1[i] *= c;
        }
        let smc = simulate(&scenario, ControllerKind::Smc)?;
        for &r in rho_scales {
            let mut adaptive = scenario.clone();
            for i in 0..3 {
                adaptive.asmc.rho0[i] *= r;
                adaptive.asmc.rho1[i] *= r;
                adaptive.asmc.rho2[i] *= r;
            }
            let asmc = simulate(&adaptive, ControllerKind::Asmc)?;
            let (s, a) = (&smc.metrics, &asmc.metrics);
            let control = |x: &RunResult| if x.summary.in_control { "" } else { " (lost)" };
            println!(
                "| {c} | {:.0} | {r} | {:.4}{} | {:.4}{} | {:+.1} | {:+.1} | {:+.1} | {:+.1} | \
                 {:.1} | {:.3} / {:.3} |",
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
            );
        }
    }
    Ok(())
}
