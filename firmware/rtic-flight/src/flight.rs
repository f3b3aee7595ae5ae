//! The demonstration flight and its checks: what the template flies in QEMU.
//!
//! A minimum-jerk move from [`START`] to [`GOAL`], a hold, and then the **stale-setpoint
//! demo**: from [`STOP_PUBLISHING_AT`] the MPC task keeps ticking but no longer publishes
//! its setpoint (as if it had hung), and the attitude task must raise
//! `InputFault::StaleSetpoint` once the setpoint is older than the cascade's limit (two
//! outer periods) and fly the cascade's safe command: level attitude at the setpoint's
//! yaw, hover thrust. [`Outcome::check`] states what must hold; the image exits non-zero
//! when anything does not.
//!
//! A real firmware replaces [`reference`] by its mission or pilot input and drops the demo
//! (`DEMO_STALE_SETPOINT = false`).

use kestrel::nalgebra::Vector3;
use kestrel::{InnerOutput, InputFault, PAPER_HORIZON, Reference, ReferencePreview, State};

/// Demo mode: stop publishing the setpoint at [`STOP_PUBLISHING_AT`].
pub const DEMO_STALE_SETPOINT: bool = true;
/// Hover position at start, m.
pub const START: [f32; 3] = [0.0, 0.0, 1.0];
/// Where the move ends, m.
pub const GOAL: [f32; 3] = [1.0, -1.0, 1.5];
/// Start of the move, s.
pub const MOVE_ONSET: f32 = 0.2;
/// Duration of the move, s.
pub const MOVE_DURATION: f32 = 2.0;
/// The outer task's last publication is before this time (monotonic ticks, ms).
pub const STOP_PUBLISHING_AT: u32 = 3_000;
/// End of the flight (monotonic ticks, ms): the tasks stop and the image reports.
pub const END_AT: u32 = 4_000;

/// The reference of the outer tick at `t` (s): the move's position and velocity at the
/// next `N` outer samples, yaw 0.
pub fn reference(t: f32, sample_time: f32) -> Reference<f32, PAPER_HORIZON> {
    Reference {
        preview: ReferencePreview::from_fn(|i| min_jerk(t + (i as f32 + 1.0) * sample_time)),
        yaw: 0.0,
        yaw_rate: 0.0,
    }
}

/// The minimum-jerk move: position and velocity at `t` (s).
fn min_jerk(t: f32) -> (Vector3<f32>, Vector3<f32>) {
    let tau = ((t - MOVE_ONSET) / MOVE_DURATION).clamp(0.0, 1.0);
    let s = tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau);
    let ds = 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / MOVE_DURATION;
    let start = Vector3::from(START);
    let span = Vector3::from(GOAL) - start;
    (start + span * s, span * ds)
}

/// Whether the outer task publishes the setpoint of its tick at `tick` (ms).
pub fn publishing(tick: u32) -> bool {
    !(DEMO_STALE_SETPOINT && tick >= STOP_PUBLISHING_AT)
}

/// What the attitude task saw of the flight.
#[derive(Clone, Copy, Debug, Default)]
pub struct Outcome {
    /// Ticks whose faults were not the stale setpoint (must be none).
    pub unexpected_faults: u32,
    /// Ticks with `InputFault::StaleSetpoint`.
    pub stale_ticks: u32,
    /// Stale ticks whose thrust was not the hover thrust (`U_z = 0`).
    pub stale_thrust_not_hover: u32,
    /// Ticks whose setpoint was older than the limit without the fault.
    pub stale_missed: u32,
    /// Age of the setpoint when the fault was first raised, µs.
    pub first_stale_age_us: Option<u64>,
    /// Distance to the goal when the setpoint stopped, µm.
    pub miss_at_stop_um: u32,
    /// Drift from the position at the stop to the end, µm.
    pub drift_after_stop_um: u32,
    /// Largest |roll|, |pitch| at the end, µrad.
    pub tilt_at_end_urad: u32,
    /// Position at the stop.
    pub stop_position: [f32; 3],
}

impl Outcome {
    /// Records one attitude tick at `tick` (ms) with the setpoint's age `age` (s) and the
    /// age limit `limit` (s).
    pub fn observe(
        &mut self,
        tick: u32,
        out: &InnerOutput<f32>,
        age: f32,
        limit: f32,
        age_us: u64,
    ) {
        let stale = out.faults.input == Some(InputFault::StaleSetpoint);
        let other = kestrel::Faults {
            input: out.faults.input.filter(|f| *f != InputFault::StaleSetpoint),
            ..out.faults
        };
        if !other.is_empty() {
            self.unexpected_faults += 1;
        }
        if stale {
            self.stale_ticks += 1;
            if out.command.thrust != 0.0 {
                self.stale_thrust_not_hover += 1;
            }
            if self.first_stale_age_us.is_none() {
                self.first_stale_age_us = Some(age_us);
            }
            // Before the demo stopped the setpoint, a stale fault is a scheduling failure.
            if tick < STOP_PUBLISHING_AT {
                self.unexpected_faults += 1;
            }
        } else if age > limit {
            self.stale_missed += 1;
        }
    }

    /// Records the state at the stop of the publication.
    pub fn at_stop(&mut self, state: &State<f32>) {
        let miss = (state.position - Vector3::from(GOAL)).norm();
        self.miss_at_stop_um = to_micro(miss);
        self.stop_position = state.position.into();
    }

    /// Records the state at the end.
    pub fn at_end(&mut self, state: &State<f32>) {
        let drift = (state.position - Vector3::from(self.stop_position)).norm();
        self.drift_after_stop_um = to_micro(drift);
        let tilt = state.attitude.x.abs().max(state.attitude.y.abs());
        self.tilt_at_end_urad = to_micro(tilt);
    }
}

/// `x` × 10⁶, saturated (NaN gives `u32::MAX`: a check on it fails).
fn to_micro(x: f32) -> u32 {
    if x.is_finite() {
        (x * 1.0e6).clamp(0.0, u32::MAX as f32) as u32
    } else {
        u32::MAX
    }
}
