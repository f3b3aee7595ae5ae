//! Host simulator for the Kestrel cascade: the paper's Section IV experiment, and any other
//! scenario, run with the very controller code that flies.
//!
//! The simulator adds only what is not the controller: the QDrone2 plant of
//! `kestrel-plant` (eq. (1)–(5), RK4 at the plant step, zero-order hold on the commands),
//! the generalized-input disturbances added at the plant input, eq. (33), the optional
//! actuator and sensor-noise models, the Bezier reference of Section IV, the metrics of
//! eq. (34)–(36), and the reports. The control law is `kestrel::FlightController` alone.
//!
//! - [`scenario`]: TOML scenario files ([`scenario::Scenario`]), validated field by field;
//!   `scenarios/paper.toml` is the default and is embedded in the crate.
//! - [`bezier`]: the Bernstein-form Bezier reference with analytic derivatives.
//! - [`engine`]: the closed loop, [`engine::Engine`]: plant, actuators, disturbances and
//!   sensor model behind one `step`; every closed loop here (and the benchmark corpus)
//!   drives it. [`record`]: the typed records it produces.
//! - [`run`]: [`run::run`]`(&Scenario, ControllerKind) -> Result<RunResult, SimError>`,
//!   one deterministic closed-loop run of the flight controller, no I/O (reusable by
//!   sweeps).
//! - [`metrics`]: eq. (34)–(36) and the paper's Table III values.
//! - [`output`]: CSV log, `results.json`, `report.md`; [`plots`]: Fig. 1–4 as PNG (and
//!   Fig. 5, the disturbance estimate against the true disturbance, with the estimator on);
//!   [`wind_response`]: the report's peak and settled error under `[[wind]]`;
//!   [`outdir`]: output folders replaced as a whole, so they hold one complete run;
//!   [`json_float`]: NaN and ±∞ in JSON; [`console`]: output lines that survive a closed
//!   pipe, and progress without a terminal.
//! - [`sweep`]: Monte Carlo robustness sweeps (disturbance scale and sign, pulse timing,
//!   mass/inertia mismatch, sensor noise and latency, rotor model, inner rate), in parallel;
//!   [`long_flight`]: an hour of flight with sensor noise, plain vs safeguarded adaptation;
//!   [`robustness_plots`]: their figures (the survival curve against the rotors' torque
//!   authority among them). Binary `kestrel-sweep` (`cargo xtask sweep`).
//!
//! The binary `kestrel-sim` (also `cargo xtask sim`) ties them together.
//!
//! ```
//! use kestrel_sim::metrics::{MetricSample, Metrics};
//! use kestrel_sim::scenario::Scenario;
//!
//! // The paper scenario: 75 s, Table II pulses, an 11th-order Bezier peaking near 1.5 m.
//! let paper = Scenario::paper()?;
//! let reference = paper.reference.trajectory()?;
//! assert_eq!(reference.degree(), 11);
//! let peak = reference.sample(45.0).position[2];
//! assert!((peak - 1.5).abs() < 1e-3);
//!
//! // A bad value is rejected with its field name.
//! let err = Scenario::from_toml_str("[rates]\ninner_rate = 300.0").unwrap_err();
//! assert!(err.to_string().contains("rates.inner_rate"));
//!
//! // Eq. (35) on two samples with errors 3 m and 4 m: RMSE = sqrt(12.5), MAE = 3.5.
//! let at = |time, x| MetricSample {
//!     time,
//!     position: [x, 0.0, 0.0],
//!     position_ref: [0.0; 3],
//!     roll_pitch: [0.0; 2],
//!     roll_pitch_ref: [0.0; 2],
//! };
//! let m = Metrics::compute([at(0.0, 3.0), at(1.0, 4.0)], 0.0, 1.0);
//! assert!((m.position_rmse - 12.5_f64.sqrt()).abs() < 1e-12);
//! assert_eq!(m.position_mae, 3.5);
//! # Ok::<(), kestrel_sim::scenario::ScenarioError>(())
//! ```
//!
//! No optional features. MSRV: the workspace's (Rust 1.95).
#![deny(missing_docs)]

pub mod bezier;
mod chart;
pub mod console;
pub mod engine;
pub mod json_float;
pub mod long_flight;
pub mod metrics;
pub mod outdir;
pub mod output;
pub mod plots;
pub mod record;
pub mod replay;
pub mod robustness_plots;
pub mod run;
pub mod scenario;
pub mod sweep;
pub mod wind_response;
