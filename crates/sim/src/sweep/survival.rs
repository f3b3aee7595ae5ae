//! The survival curve of a sweep: the share of runs in control against the disturbance
//! scale, beside the scales at which a Table II torque pulse asks for more torque than the
//! plant's rotors can produce ([`torque_authority`]).
//!
//! # Torque authority at hover thrust
//!
//! With the plant's rotors limited to `[f_min, f_max]` (N, `[actuator]`) and the collective
//! held at hover, each rotor carries `f_h = m g / 4` (the plant's mass). A torque about one
//! body axis alone moves every rotor's thrust by `±τ / (4 L)` (the rows of
//! `kestrel_core::Mixer`), with `L = L_φ` (roll), `L_θ` (pitch) or `K_τ` (yaw). Every rotor
//! stays within its limits while `τ / (4 L) ≤ min(f_max − f_h, f_h − f_min)`, so
//!
//! ```text
//! τ_max = 4 L min(f_max − f_h, f_h − f_min)
//! ```
//!
//! A pulse of peak `A` on that axis, scaled by `s`, exceeds it from `s = τ_max / |A|` on.
//! The limits are read from `[actuator]` whether the rotor model is on or not (with it off
//! the plant takes any torque, and the marker says where real rotors would stop).

use std::fmt::Write as _;

use super::{GridPoint, SweepResult, SweepSettings, slot};
use crate::run::ControllerKind;
use crate::scenario::{Channel, Scenario};

/// Width of the scale bins of the Monte Carlo share in control.
pub const SURVIVAL_BIN: f64 = 0.25;

/// The rotors' torque authority about one axis and where a pulse exceeds it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AuthorityCrossing {
    /// Axis of the pulse.
    pub channel: Channel,
    /// Lever of the axis: `L_φ`, `L_θ` (m) or `K_τ` (N m / N).
    pub lever: f64,
    /// Largest torque at hover thrust, N m.
    pub authority: f64,
    /// Peak of the pulse at scale 1, N m (its absolute value).
    pub peak: f64,
    /// Scale from which the pulse's peak exceeds the authority, `authority / peak`
    /// (infinite for a zero pulse).
    pub scale: f64,
}

/// Largest torque the plant's rotors produce about each body axis at hover thrust, N m:
/// `4 L min(f_max − f_h, f_h − f_min)` with `f_h = m g / 4`, for `L = [L_φ, L_θ, K_τ]`
/// (zero when hover needs more than `f_max` per rotor).
pub fn torque_authority(scenario: &Scenario) -> [f64; 3] {
    let v = scenario.plant_vehicle();
    let (lo, hi) = (
        scenario.actuator.rotor_thrust_min,
        scenario.actuator.rotor_thrust_max,
    );
    let share = v.mass * v.gravity / 4.0;
    let margin = (hi - share).min(share - lo).max(0.0);
    [v.roll_arm, v.pitch_arm, v.yaw_torque_ratio].map(|lever| 4.0 * lever * margin)
}

/// The torque pulses of `scenario`, in order, each with the authority of its axis and the
/// scale from which its peak exceeds it.
pub fn authority_crossings(scenario: &Scenario) -> Vec<AuthorityCrossing> {
    let authority = torque_authority(scenario);
    let v = scenario.plant_vehicle();
    scenario
        .disturbances
        .iter()
        .filter_map(|d| {
            let axis = match d.channel {
                Channel::Thrust => return None,
                Channel::Roll => 0,
                Channel::Pitch => 1,
                Channel::Yaw => 2,
            };
            let peak = d.amplitude.abs();
            Some(AuthorityCrossing {
                channel: d.channel,
                lever: [v.roll_arm, v.pitch_arm, v.yaw_torque_ratio][axis],
                authority: authority[axis],
                peak,
                scale: if peak > 0.0 {
                    authority[axis] / peak
                } else {
                    f64::INFINITY
                },
            })
        })
        .collect()
}

/// A channel's name in the tables.
pub fn channel_name(c: Channel) -> &'static str {
    match c {
        Channel::Thrust => "thrust U_z",
        Channel::Roll => "roll τ_φ",
        Channel::Pitch => "pitch τ_θ",
        Channel::Yaw => "yaw τ_ψ",
    }
}

/// One bin of the survival curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurvivalBin {
    /// Bin [lo, hi) of the disturbance scale.
    pub range: (f64, f64),
    /// Monte Carlo draws in the bin.
    pub draws: usize,
    /// Of them in control: MPC–SMC, MPC–ASMC.
    pub in_control: [usize; 2],
}

/// The Monte Carlo draws in control per [`SURVIVAL_BIN`]-wide bin of the scale, from 0 to
/// `max_scale`.
pub fn survival_bins(result: &SweepResult, max_scale: f64) -> Vec<SurvivalBin> {
    let bins = (max_scale / SURVIVAL_BIN - 1e-9).ceil().max(0.0) as usize;
    (0..bins)
        .map(|b| {
            let (lo, hi) = (b as f64 * SURVIVAL_BIN, (b + 1) as f64 * SURVIVAL_BIN);
            let in_bin: Vec<_> = result
                .runs
                .iter()
                .filter(|r| r.perturbation.scale >= lo && r.perturbation.scale < hi)
                .collect();
            let ok = |c: ControllerKind| {
                in_bin
                    .iter()
                    .filter(|r| r.outcomes[slot(c)].in_control)
                    .count()
            };
            SurvivalBin {
                range: (lo, hi),
                draws: in_bin.len(),
                in_control: [ok(ControllerKind::Smc), ok(ControllerKind::Asmc)],
            }
        })
        .collect()
}

/// The grid points of one half (rotor model on or off), by scale.
fn grid_half(result: &SweepResult, actuator: bool) -> Vec<&GridPoint> {
    let mut half: Vec<&GridPoint> = result
        .grid
        .iter()
        .filter(|g| g.actuator == actuator)
        .collect();
    half.sort_by(|a, b| a.scale.total_cmp(&b.scale));
    half
}

/// The survival section of `summary.md`: the torque authority and its crossings, the
/// Monte Carlo share in control by scale bin, and where the nominal-plant grid is lost.
pub fn survival_markdown(
    base: &Scenario,
    result: &SweepResult,
    settings: &SweepSettings,
) -> String {
    let mut md = String::new();
    let v = base.plant_vehicle();
    let a = &base.actuator;
    let share = v.mass * v.gravity / 4.0;
    let _ = writeln!(
        md,
        "\n## Survival against the rotors' torque authority (scale 0–{})\n",
        settings.max_scale
    );
    let _ = writeln!(
        md,
        "Torque authority at hover thrust: τ_max = 4 L min(f_max − f_h, f_h − f_min), with the \
         plant's rotor limits f ∈ [{}, {}] N (`[actuator]`, rotor model {}), hover share \
         f_h = m g / 4 = {share:.3} N and L = L_φ, L_θ, K_τ. A pulse of peak A exceeds it \
         from scale τ_max / |A| on.\n",
        a.rotor_thrust_min,
        a.rotor_thrust_max,
        if a.enabled { "on" } else { "off" }
    );
    let _ = writeln!(
        md,
        "| torque pulse | L | τ_max [N m] | peak at scale 1 [N m] | exceeds τ_max from scale |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|");
    for c in authority_crossings(base) {
        let _ = writeln!(
            md,
            "| {} | {:.4} | {:.3} | {:.3} | {:.3}{} |",
            channel_name(c.channel),
            c.lever,
            c.authority,
            c.peak,
            c.scale,
            if c.scale > settings.max_scale {
                " (beyond the curve)"
            } else {
                ""
            }
        );
    }
    let crossings = authority_crossings(base);
    let n = result.runs.len();
    let _ = writeln!(
        md,
        "\nMonte Carlo: {n} draws, in control per scale bin of {SURVIVAL_BIN}; the last column \
         names the torque pulses whose peak exceeds τ_max somewhere in the bin.\n"
    );
    let _ = writeln!(
        md,
        "| scale | draws | MPC–SMC in control | MPC–ASMC in control | beyond τ_max |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|");
    for b in survival_bins(result, settings.max_scale) {
        let pct = |k: usize| {
            if b.draws == 0 {
                "–".to_string()
            } else {
                format!(
                    "{}/{} ({:.0} %)",
                    k,
                    b.draws,
                    100.0 * k as f64 / b.draws as f64
                )
            }
        };
        let beyond: Vec<&str> = crossings
            .iter()
            .filter(|c| c.scale < b.range.1)
            .map(|c| channel_name(c.channel))
            .collect();
        let _ = writeln!(
            md,
            "| {:.2}–{:.2} | {} | {} | {} | {} |",
            b.range.0,
            b.range.1,
            b.draws,
            pct(b.in_control[0]),
            pct(b.in_control[1]),
            if beyond.is_empty() {
                "–".to_string()
            } else {
                beyond.join(", ")
            }
        );
    }
    let _ = writeln!(
        md,
        "\nNominal plant (the scale grid, step {}): the first grid scale out of control.\n",
        settings.grid_step
    );
    let _ = writeln!(md, "| rotor model | MPC–SMC lost at | MPC–ASMC lost at |");
    let _ = writeln!(md, "|---|---|---|");
    for actuator in [false, true] {
        let half = grid_half(result, actuator);
        // With the rotor model on in the base scenario both halves fly it: one row.
        if half.is_empty() || (!actuator && base.actuator.enabled) {
            continue;
        }
        let lost = |c: ControllerKind| {
            half.iter()
                .find(|g| !g.outcomes[slot(c)].in_control)
                .map_or_else(
                    || format!("in control to {:.2}", settings.max_scale),
                    |g| format!("{:.2}", g.scale),
                )
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} |",
            if actuator { "on" } else { "off" },
            lost(ControllerKind::Smc),
            lost(ControllerKind::Asmc)
        );
    }
    md.push_str(&draws_against_authority(base, result));
    md
}

/// The largest torque pulse of a drawn scenario over its own rotors' [`torque_authority`]
/// (its mass and rotor limit, the drawn amplitudes): above 1 the draw asks a rotor for more
/// than it can give at hover thrust. 0 for a draw without torque pulses.
pub(crate) fn authority_ratio(drawn: &Scenario) -> f64 {
    authority_crossings(drawn)
        .iter()
        .map(|c| {
            if c.peak == 0.0 {
                0.0
            } else {
                c.peak / c.authority
            }
        })
        .fold(0.0, f64::max)
}

/// The Monte Carlo draws split by [`authority_ratio`], with the draws each controller lost.
fn draws_against_authority(base: &Scenario, result: &SweepResult) -> String {
    let mut md = String::new();
    let ratios: Vec<f64> = result
        .runs
        .iter()
        .map(|r| authority_ratio(&r.perturbation.apply(base)))
        .collect();
    let _ = writeln!(
        md,
        "\n### Monte Carlo draws against their own torque authority\n\n\
         Each draw's largest torque pulse over τ_max of its own plant (its mass and rotor \
         limit, the formula above): above 1 no allocation keeps every rotor within its \
         limits through the pulse at hover thrust.\n"
    );
    let _ = writeln!(
        md,
        "| draws | count | MPC–SMC in control | MPC–ASMC in control |"
    );
    let _ = writeln!(md, "|---|---|---|---|");
    for (label, beyond) in [
        ("within τ_max (ratio ≤ 1)", false),
        ("beyond τ_max (ratio > 1)", true),
    ] {
        let runs: Vec<_> = result
            .runs
            .iter()
            .zip(&ratios)
            .filter(|(_, k)| (**k > 1.0) == beyond)
            .map(|(r, _)| r)
            .collect();
        let ok = |c: ControllerKind| {
            runs.iter()
                .filter(|r| r.outcomes[slot(c)].in_control)
                .count()
        };
        let _ = writeln!(
            md,
            "| {label} | {} | {} | {} |",
            runs.len(),
            ok(ControllerKind::Smc),
            ok(ControllerKind::Asmc)
        );
    }
    for c in [ControllerKind::Smc, ControllerKind::Asmc] {
        let lost: Vec<String> = result
            .runs
            .iter()
            .zip(&ratios)
            .filter(|(r, _)| !r.outcomes[slot(c)].in_control)
            .map(|(r, k)| format!("{} ({k:.2})", r.perturbation.index))
            .collect();
        let _ = writeln!(
            md,
            "
{} lost {} draws, by index (ratio): {}",
            c.label(),
            lost.len(),
            if lost.is_empty() {
                "none".to_string()
            } else {
                lost.join(", ")
            }
        );
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn qdrone2_authority_follows_the_formula() {
        let mut s = Scenario::paper().unwrap();
        s.actuator.rotor_thrust_min = 0.0;
        s.actuator.rotor_thrust_max = 9.0;
        // f_h = 1.504 · 9.81 / 4 = 3.68856 N, below 9 − f_h: the lower limit binds.
        let f_h = 1.504 * 9.81 / 4.0;
        let [roll, pitch, yaw] = torque_authority(&s);
        assert!((roll - 4.0 * 0.254 * f_h).abs() < 1e-12, "{roll}");
        assert!((pitch - 4.0 * 0.2032 * f_h).abs() < 1e-12, "{pitch}");
        assert!((yaw - 4.0 * 0.01454 * f_h).abs() < 1e-12, "{yaw}");
        // Table II: 1.30 N m on roll and pitch; the thrust pulse has no torque crossing.
        let c = authority_crossings(&s);
        assert_eq!(c.len(), 2);
        assert_eq!(
            (c[0].channel, c[1].channel),
            (Channel::Roll, Channel::Pitch)
        );
        assert!((c[0].scale - 2.8827).abs() < 1e-4, "{}", c[0].scale);
        assert!((c[1].scale - 2.3062).abs() < 1e-4, "{}", c[1].scale);
        // A low upper limit binds instead; a heavier plant has less margin below it.
        s.actuator.rotor_thrust_max = 5.0;
        let roll = torque_authority(&s)[0];
        assert!((roll - 4.0 * 0.254 * (5.0 - f_h)).abs() < 1e-12);
        s.plant.mass_scale = 1.2;
        assert!(torque_authority(&s)[0] < roll);
        // Hover beyond the rotors: no authority left.
        s.actuator.rotor_thrust_max = 3.0;
        assert_eq!(torque_authority(&s), [0.0; 3]);
    }

    fn outcome(controller: ControllerKind, in_control: bool) -> super::super::Outcome {
        super::super::Outcome {
            controller,
            completed: true,
            in_control,
            position_rmse: 0.01,
            position_mae: 0.01,
            position_max: 0.05,
            roll_pitch_rmse_deg: 1.0,
            max_tilt_deg: 5.0,
            saturated_steps: 0,
            fault_ticks: 0,
            max_qp_iterations: 3,
        }
    }

    #[test]
    fn the_summary_section_bins_the_draws_and_names_the_crossings() {
        use super::super::{PairedRun, Perturbation};
        let mut base = Scenario::paper().unwrap();
        base.actuator.enabled = true;
        let draw = |scale: f64, smc: bool, asmc: bool| PairedRun {
            perturbation: Perturbation::nominal(&base, scale, true),
            outcomes: [
                outcome(ControllerKind::Smc, smc),
                outcome(ControllerKind::Asmc, asmc),
            ],
        };
        let point = |scale: f64, asmc: bool| GridPoint {
            scale,
            actuator: true,
            outcomes: [
                outcome(ControllerKind::Smc, true),
                outcome(ControllerKind::Asmc, asmc),
            ],
        };
        let result = SweepResult {
            runs: vec![
                draw(0.1, true, true),
                draw(0.2, false, true),
                draw(2.4, false, false),
                draw(2.3, false, true),
            ],
            grid: vec![point(0.0, true), point(1.0, true), point(2.0, false)],
            limits: Vec::new(),
            single_factors: Vec::new(),
            ablation: Vec::new(),
        };
        let settings = SweepSettings {
            max_scale: 2.5,
            grid_step: 1.0,
            ..SweepSettings::default()
        };
        let bins = survival_bins(&result, 2.5);
        assert_eq!(bins[0].draws, 2);
        assert_eq!(bins[0].in_control, [1, 2]);
        assert_eq!(bins[9].draws, 2);
        assert_eq!(bins[9].in_control, [0, 1]);
        let md = survival_markdown(&base, &result, &settings);
        assert!(
            md.contains("| roll τ_φ | 0.2540 | 3.748 | 1.300 | 2.883 (beyond the curve) |"),
            "{md}"
        );
        assert!(
            md.contains("| pitch τ_θ | 0.2032 | 2.998 | 1.300 | 2.306 |"),
            "{md}"
        );
        assert!(
            md.contains("| 0.00–0.25 | 2 | 1/2 (50 %) | 2/2 (100 %) | – |"),
            "{md}"
        );
        assert!(
            md.contains("| 2.25–2.50 | 2 | 0/2 (0 %) | 1/2 (50 %) | pitch τ_θ |"),
            "{md}"
        );
        assert!(md.contains("| 1.00–1.25 | 0 | – | – | – |"), "{md}");
        assert!(md.contains("| on | in control to 2.50 | 2.00 |"), "{md}");
        // Nominal plant, 0–9 N rotors: the pitch pulse passes τ_max from 2.306 on, so
        // only the draw at 2.4 is beyond it.
        assert!(
            md.contains("| within τ_max (ratio ≤ 1) | 3 | 1 | 3 |"),
            "{md}"
        );
        assert!(
            md.contains("| beyond τ_max (ratio > 1) | 1 | 0 | 0 |"),
            "{md}"
        );
        assert!(
            md.contains("MPC–ASMC lost 1 draws, by index (ratio): 0 (1.04)"),
            "{md}"
        );
    }

    #[test]
    fn the_authority_ratio_is_the_largest_torque_pulse_over_its_axis_authority() {
        let mut s = Scenario::paper().unwrap();
        s.actuator.rotor_thrust_min = 0.0;
        s.actuator.rotor_thrust_max = 9.0;
        let f_h = 1.504 * 9.81 / 4.0;
        // Table II: 1.3 N m on roll and pitch; pitch has the shorter arm.
        let pitch = 1.3 / (4.0 * 0.2032 * f_h);
        assert!((authority_ratio(&s) - pitch).abs() < 1e-12);
        s.disturbances.retain(|d| d.channel == Channel::Thrust);
        assert_eq!(authority_ratio(&s), 0.0);
    }

    #[test]
    fn survival_bins_cover_the_scale_range() {
        let result = SweepResult {
            runs: Vec::new(),
            grid: Vec::new(),
            limits: Vec::new(),
            single_factors: Vec::new(),
            ablation: Vec::new(),
        };
        let bins = survival_bins(&result, 2.5);
        assert_eq!(bins.len(), 10);
        assert_eq!(bins[0].range, (0.0, 0.25));
        assert_eq!(bins[9].range, (2.25, 2.5));
        assert!(bins.iter().all(|b| b.draws == 0));
    }
}
