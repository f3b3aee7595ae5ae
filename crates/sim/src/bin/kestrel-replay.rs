//! `kestrel-replay`: feeds a recorded flight (a CSV of time, state and reference, or an
//! MCAP log of `kestrel-sim --mcap`) through the cascade open loop and writes what it
//! commands beside what was recorded. `cargo xtask replay ARGS` forwards here.

use std::io::BufWriter;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, ValueEnum};
use kestrel_sim::console;
use kestrel_sim::replay::{FlightLog, ReplayCsv, controller_from_id, replay, summary_text};
use kestrel_sim::run::ControllerKind;
use kestrel_sim::scenario::{Scalar, Scenario};

/// Replays a recorded flight through the Kestrel cascade (the code the simulator and the
/// firmware run) and compares its commands with the recorded ones.
///
/// Writes replay.csv (one row per inner tick: replayed command, recorded command,
/// difference, s, K_eff, QP status and iterations, fault), replay.json and replay.md (the
/// summary) into the output folder. The log must hold a row at every inner tick of the
/// scenario's inner rate (rows between inner ticks are skipped); docs/flight-logs.md lists
/// the columns.
#[derive(Debug, Parser)]
#[command(name = "kestrel-replay", version)]
struct Cli {
    /// The recorded flight: a CSV (the simulator's own CSV is one) or an MCAP log written
    /// by `kestrel-sim --mcap`.
    #[arg(long, value_name = "FILE")]
    log: PathBuf,

    /// Output folder, created if needed.
    #[arg(long, value_name = "DIR", default_value = "out/replay")]
    out: PathBuf,

    /// Scenario whose cascade settings, rates and input bounds are replayed. Default: the
    /// scenario stored in an MCAP log, else the built-in paper scenario.
    #[arg(long, value_name = "FILE")]
    scenario: Option<PathBuf>,

    /// Inner-loop law. Default: the one an MCAP log names, else `asmc`.
    #[arg(long, value_enum)]
    controller: Option<ControllerArg>,

    /// Scalar type of the cascade. Default: the scenario's.
    #[arg(long, value_enum)]
    scalar: Option<ScalarArg>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ControllerArg {
    /// MPC–ASMC.
    Asmc,
    /// MPC–SMC.
    Smc,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ScalarArg {
    /// Double precision.
    F64,
    /// Single precision.
    F32,
}

fn main() -> ExitCode {
    std::panic::set_hook(Box::new(|info| {
        console::note(&format!("error: internal: {info}"));
    }));
    match std::panic::catch_unwind(try_main) {
        Ok(Ok(())) => ExitCode::SUCCESS,
        Ok(Err(e)) => {
            console::note(&format!("error: {e}"));
            ExitCode::FAILURE
        }
        Err(_) => ExitCode::FAILURE,
    }
}

fn try_main() -> Result<(), String> {
    let cli = Cli::parse();
    let log = FlightLog::read(&cli.log).map_err(|e| format!("{}: {e}", cli.log.display()))?;
    let mut scenario = match (&cli.scenario, &log.scenario_toml) {
        (Some(path), _) => Scenario::load(path),
        (None, Some(text)) => Scenario::from_toml_str(text),
        (None, None) => Scenario::paper(),
    }
    .map_err(|e| e.to_string())?;
    if let Some(s) = cli.scalar {
        scenario.scalar = match s {
            ScalarArg::F64 => Scalar::F64,
            ScalarArg::F32 => Scalar::F32,
        };
    }
    let controller = match (cli.controller, &log.controller) {
        (Some(ControllerArg::Asmc), _) => ControllerKind::Asmc,
        (Some(ControllerArg::Smc), _) => ControllerKind::Smc,
        (None, Some(id)) => controller_from_id(id)
            .ok_or_else(|| format!("the log names an unknown controller `{id}`"))?,
        (None, None) => ControllerKind::Asmc,
    };
    std::fs::create_dir_all(&cli.out)
        .map_err(|e| format!("cannot create {}: {e}", cli.out.display()))?;
    let csv_path = cli.out.join("replay.csv");
    let file = std::fs::File::create(&csv_path)
        .map_err(|e| format!("cannot write {}: {e}", csv_path.display()))?;
    let mut csv = ReplayCsv::new(BufWriter::new(file)).map_err(|e| e.to_string())?;
    let summary = replay(&log, &scenario, controller, &mut |tick| csv.row(tick))
        .map_err(|e| format!("{}: {e}", cli.log.display()))?;
    csv.finish()
        .map_err(|e| format!("{}: {e}", csv_path.display()))?;
    let json = serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?;
    let text = summary_text(&summary);
    for (name, content) in [("replay.json", json + "\n"), ("replay.md", text.clone())] {
        let path = cli.out.join(name);
        std::fs::write(&path, content)
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    console::line(text.trim_end());
    console::line(&format!("wrote {}", cli.out.display()));
    Ok(())
}
