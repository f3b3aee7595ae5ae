//! The factors a sweep removes one at a time, [`ABLATION_FACTORS`], the draws flown with one
//! of them removed, [`AblationRun`], and the single-factor scenarios of
//! [`single_factor_scenarios`].

use serde::Serialize;

use super::Outcome;
use crate::scenario::Scenario;

/// The factors of a draw that an ablation removes one at a time (sets back to the base
/// scenario's value).
pub const ABLATION_FACTORS: [&str; 8] = [
    "disturbance scale and signs",
    "pulse onsets and durations",
    "plant mass mismatch",
    "plant inertia mismatch",
    "sensor noise",
    "latency",
    "rotor model",
    "inner rate",
];

/// A draw flown with one factor removed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AblationRun {
    /// Index of the draw.
    pub index: usize,
    /// Index in [`ABLATION_FACTORS`] of the factor removed.
    pub factor: usize,
    /// MPC–SMC, then MPC–ASMC.
    pub outcomes: [Outcome; 2],
}

/// The base scenario at Table II scale 1 with one factor set to an extreme of the
/// Monte Carlo ranges (everything else nominal), labelled.
pub fn single_factor_scenarios(base: &Scenario) -> Vec<(String, Scenario)> {
    let mut out = vec![("none (base scenario)".to_string(), base.clone())];
    let mut push = |label: String, edit: &dyn Fn(&mut Scenario)| {
        let mut s = base.clone();
        edit(&mut s);
        out.push((label, s));
    };
    for m in [0.7, 1.3] {
        push(format!("plant mass × {m}"), &|s| s.plant.mass_scale = m);
    }
    for j in [0.7, 1.3] {
        push(format!("plant inertia × {j}"), &|s| {
            s.plant.inertia_scale = [j; 3]
        });
    }
    for n in [1.0, 2.0] {
        push(format!("sensor noise × {n}"), &|s| {
            let c = &mut s.sensor_noise;
            c.enabled = true;
            c.position_std *= n;
            c.velocity_std *= n;
            c.attitude_std_deg *= n;
            c.rate_std_deg *= n;
        });
    }
    for l in [0.01, 0.02, 0.03] {
        push(format!("latency {:.0} ms", l * 1e3), &|s| {
            s.sensor_noise.latency = l
        });
    }
    for tau in [0.005, 0.03, 0.05] {
        push(
            format!("rotor model, motor lag {:.0} ms", tau * 1e3),
            &|s| {
                s.actuator.enabled = true;
                s.actuator.motor_time_constant = tau;
            },
        );
    }
    push("rotor model, rotor limit 6 N".to_string(), &|s| {
        s.actuator.enabled = true;
        s.actuator.rotor_thrust_max = 6.0;
    });
    push(
        "rotor model (30 ms) and sensor noise × 1".to_string(),
        &|s| {
            s.actuator.enabled = true;
            s.sensor_noise.enabled = true;
        },
    );
    push(
        "rotor model (5 ms) and sensor noise × 1".to_string(),
        &|s| {
            s.actuator.enabled = true;
            s.actuator.motor_time_constant = 0.005;
            s.sensor_noise.enabled = true;
        },
    );
    for hz in [250.0, 100.0] {
        push(format!("inner rate {hz:.0} Hz"), &|s| {
            s.rates.inner_rate = hz
        });
    }
    out
}
