//! How a run answered the scenario's `[[wind]]`: the largest position error from the first
//! onset on, the largest from a settling delay after it, and when the error last exceeded a
//! band. Computed from the logged samples of the run ([`RunResult::samples`]; at the log
//! rate unless the run was thinned for the figures, which the report says).

use std::fmt::Write as _;

use crate::run::{RunResult, Sample};
use crate::scenario::Scenario;

/// Delay after the onset from which the settled error is taken, s.
pub const SETTLING_DELAY: f64 = 5.0;
/// The band the settled error is compared with, m.
pub const SETTLING_BAND: f64 = 1e-3;

/// The wind response of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindResponse {
    /// First onset of the scenario's wind, s.
    pub onset: f64,
    /// Largest ‖p − p^r‖ of the samples with `t ≥ onset`, m.
    pub peak: f64,
    /// Time of that peak, s.
    pub peak_time: f64,
    /// Largest ‖p − p^r‖ of the samples with `t ≥ onset + SETTLING_DELAY`, m (NaN when the
    /// run has none).
    pub settled: f64,
    /// Last sample time with `t ≥ onset` and ‖p − p^r‖ > [`SETTLING_BAND`], s; `None` when
    /// the error stayed in the band from the onset on.
    pub last_outside_band: Option<f64>,
    /// Largest ‖p − p^r‖ of the samples in the `SETTLING_DELAY` seconds before the onset
    /// (the hover's own error, e.g. from sensor noise), m (NaN when there are none).
    pub before: f64,
}

fn error(s: &Sample) -> f64 {
    (0..3)
        .map(|i| (s.position[i] - s.position_ref[i]).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The response of `run` to the wind of `scenario`; `None` without wind.
pub fn wind_response(scenario: &Scenario, run: &RunResult) -> Option<WindResponse> {
    let onset = scenario
        .wind
        .iter()
        .map(|w| w.onset)
        .min_by(f64::total_cmp)?;
    let mut r = WindResponse {
        onset,
        peak: f64::NAN,
        peak_time: f64::NAN,
        settled: f64::NAN,
        last_outside_band: None,
        before: f64::NAN,
    };
    let max = |a: f64, b: f64| if a.is_nan() || b > a { b } else { a };
    for s in &run.samples {
        let e = error(s);
        if s.time >= onset {
            if r.peak.is_nan() || e > r.peak {
                r.peak = e;
                r.peak_time = s.time;
            }
            if s.time >= onset + SETTLING_DELAY {
                r.settled = max(r.settled, e);
            }
            if e.is_nan() || e > SETTLING_BAND {
                r.last_outside_band = Some(s.time);
            }
        } else if s.time >= onset - SETTLING_DELAY {
            r.before = max(r.before, e);
        }
    }
    Some(r)
}

fn mm(v: f64) -> String {
    if v.is_finite() {
        format!("{:.2}", 1e3 * v)
    } else {
        "–".into()
    }
}

/// The report's wind section (empty without wind).
pub fn wind_markdown(scenario: &Scenario, runs: &[RunResult]) -> String {
    let mut md = String::new();
    let responses: Vec<(&RunResult, WindResponse)> = runs
        .iter()
        .filter_map(|r| Some((r, wind_response(scenario, r)?)))
        .collect();
    let Some((_, first)) = responses.first() else {
        return md;
    };
    let _ = writeln!(md, "## Wind response\n");
    let _ = writeln!(
        md,
        "From the logged samples: the largest ‖e_p‖ from the wind's onset at {} s, the \
         largest from {SETTLING_DELAY} s after it, the last time ‖e_p‖ exceeded {} mm, and \
         the largest ‖e_p‖ in the {SETTLING_DELAY} s before the onset (the hover's own \
         error).\n",
        first.onset,
        1e3 * SETTLING_BAND
    );
    let _ = writeln!(
        md,
        "| controller | peak ‖e_p‖ [mm] | at [s] | max ‖e_p‖ from onset + {SETTLING_DELAY} s \
         [mm] | last ‖e_p‖ > {} mm at [s] | max ‖e_p‖ before onset [mm] |\n\
         |---|---|---|---|---|---|",
        1e3 * SETTLING_BAND
    );
    for (run, w) in &responses {
        let _ = writeln!(
            md,
            "| {} | {} | {:.2} | {} | {} | {} |",
            run.controller,
            mm(w.peak),
            w.peak_time,
            mm(w.settled),
            w.last_outside_band
                .map_or_else(|| "never".to_string(), |t| format!("{t:.2}")),
            mm(w.before)
        );
    }
    let logged = (scenario.duration / scenario.rates.log_period).round() as usize + 1;
    if runs.iter().any(|r| r.samples.len() < logged) {
        let _ = writeln!(
            md,
            "\nThe figures' samples were thinned for this long run: these values are taken \
             over a subset of the logged samples (the CSV has them all)."
        );
    }
    md.push('\n');
    md
}

#[cfg(test)]
#[allow(clippy::field_reassign_with_default)]
mod tests {
    use super::*;
    use crate::run::simulate;
    use crate::run::tests::pd_law;
    use crate::scenario::ConstantForce;

    #[test]
    fn the_wind_pushes_the_vehicle_off_and_the_response_is_reported() {
        let mut s = Scenario::default();
        s.duration = 8.0;
        s.disturbances.clear();
        s.reference.start_time = 10.0;
        let quiet = simulate(&s, crate::run::ControllerKind::Asmc, pd_law(&s)).unwrap();
        assert!(wind_response(&s, &quiet).is_none());
        assert!(wind_markdown(&s, &[quiet]).is_empty());

        s.wind = vec![ConstantForce {
            force: [3.0, 0.0, 0.0],
            onset: 1.0,
            ramp: 0.0,
            end: None,
        }];
        let run = simulate(&s, crate::run::ControllerKind::Asmc, pd_law(&s)).unwrap();
        let w = wind_response(&s, &run).unwrap();
        // Hover is exact before the onset; the PD law without integral action is pushed
        // off along +x and stays off.
        assert_eq!(w.before, 0.0);
        assert!(w.peak > 0.05, "{w:?}");
        assert!(
            w.settled > SETTLING_BAND && w.last_outside_band == Some(8.0),
            "{w:?}"
        );
        assert!(w.peak >= w.settled && w.peak_time > 1.0, "{w:?}");
        let pushed = run.samples.last().unwrap();
        assert!(pushed.position[0] > pushed.position_ref[0] + 0.05);
        assert_eq!(pushed.wind, [3.0, 0.0, 0.0]);
        let before = &run.samples[50];
        assert_eq!(before.wind, [0.0; 3]);
        assert_eq!(before.acceleration, [0.0; 3]);
        let md = wind_markdown(&s, &[run]);
        assert!(md.contains("## Wind response"), "{md}");
        assert!(md.contains("| MPC–ASMC | "), "{md}");
    }

    #[test]
    fn a_level_hover_under_wind_accelerates_by_force_over_mass() {
        let mut s = Scenario::default();
        s.duration = 2.0;
        s.disturbances.clear();
        s.wind = vec![ConstantForce {
            force: [3.0, -1.5, 0.0],
            onset: 0.5,
            ramp: 0.5,
            end: None,
        }];
        // Hover thrust, no torque: the vehicle stays level and the wind alone moves it.
        let run = simulate(&s, crate::run::ControllerKind::Asmc, |_| {
            crate::run::ControlOutput::default()
        })
        .unwrap();
        let m = s.vehicle.mass;
        for sample in &run.samples {
            let k = s.wind[0].share(sample.time);
            assert_eq!(sample.wind, [3.0 * k, -1.5 * k, 0.0]);
            let expected = [3.0 * k / m, -1.5 * k / m, 0.0];
            for (i, want) in expected.iter().enumerate() {
                assert!((sample.acceleration[i] - want).abs() < 1e-12);
                // Nothing asked for (a_f = 0): the true disturbance is all of it.
                assert_eq!(sample.true_disturbance()[i], sample.acceleration[i]);
            }
        }
        // A step at 0.5 s (the force is held over each plant step, so a ramp is followed
        // step-wise): from there x = ½ (F/m) t², exactly for RK4.
        s.wind[0].ramp = 0.0;
        let run = simulate(&s, crate::run::ControllerKind::Asmc, |_| {
            crate::run::ControlOutput::default()
        })
        .unwrap();
        let end = run.samples.last().unwrap();
        let x = 0.5 * (3.0 / m) * 1.5f64.powi(2);
        assert!(
            (end.position[0] - x).abs() < 1e-9,
            "{} vs {x}",
            end.position[0]
        );
        assert!(
            (end.position[1] + 0.5 * x).abs() < 1e-9,
            "{}",
            end.position[1]
        );
    }
}
