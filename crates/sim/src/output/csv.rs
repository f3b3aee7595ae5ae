//! The CSV log of a run: [`CSV_COLUMNS`], one row per logged [`Sample`].

use std::fmt::Write as _;
use std::io::{self, Write};

use crate::run::Sample;

/// Column names of the CSV log, in order. Units are in the names (`_rad`, `_n`, `_nm`, ...).
///
/// `*_cmd` is the controller's output (held between its ticks), `*_dist` the eq. (33)
/// disturbance and `*_plant` what reaches the rigid body (actuator output plus disturbance).
/// `wind_*_n` is the inertial `[[wind]]` force on the plant; `a*_mps2` the plant's true
/// acceleration p̈, `a*_flat_mps2` the acceleration the flatness output asked for (a_f),
/// `dhat_*_mps2` the estimator's d̂ and `d_*_mps2` the true disturbance p̈ − a_f
/// ([`Sample::true_disturbance`]).
///
/// Then what a replay needs (`docs/flight-logs.md`): `*_meas_*` the state the controller
/// was given on its last inner tick (the true state through the sensor model),
/// `yaw_ref_in_rad` and `yaw_rate_ref_in_radps` the yaw command of its reference,
/// `outer_tick` 1 when that tick ran the outer loop, and `rotor*_cmd_n` the rotor thrusts
/// the cascade allocated (NaN without allocation).
pub const CSV_COLUMNS: [&str; 90] = [
    "t_s",
    "x_m",
    "y_m",
    "z_m",
    "vx_mps",
    "vy_mps",
    "vz_mps",
    "roll_rad",
    "pitch_rad",
    "yaw_rad",
    "p_radps",
    "q_radps",
    "r_radps",
    "x_ref_m",
    "y_ref_m",
    "z_ref_m",
    "vx_ref_mps",
    "vy_ref_mps",
    "vz_ref_mps",
    "ax_cmd_mps2",
    "ay_cmd_mps2",
    "az_cmd_mps2",
    "roll_ref_rad",
    "pitch_ref_rad",
    "yaw_ref_rad",
    "roll_rate_ref_radps",
    "pitch_rate_ref_radps",
    "yaw_rate_ref_radps",
    "uz_cmd_n",
    "tau_roll_cmd_nm",
    "tau_pitch_cmd_nm",
    "tau_yaw_cmd_nm",
    "uz_dist_n",
    "tau_roll_dist_nm",
    "tau_pitch_dist_nm",
    "tau_yaw_dist_nm",
    "uz_plant_n",
    "tau_roll_plant_nm",
    "tau_pitch_plant_nm",
    "tau_yaw_plant_nm",
    "s_roll_radps",
    "s_pitch_radps",
    "s_yaw_radps",
    "k_eff_roll_radps2",
    "k_eff_pitch_radps2",
    "k_eff_yaw_radps2",
    "qp_status",
    "qp_iterations",
    "solver",
    "fault",
    "rotor_saturation",
    "position_error_m",
    "roll_error_rad",
    "pitch_error_rad",
    "tilt_deg",
    "roll_pitch_torque_nm",
    "wind_x_n",
    "wind_y_n",
    "wind_z_n",
    "ax_mps2",
    "ay_mps2",
    "az_mps2",
    "ax_flat_mps2",
    "ay_flat_mps2",
    "az_flat_mps2",
    "dhat_x_mps2",
    "dhat_y_mps2",
    "dhat_z_mps2",
    "d_x_mps2",
    "d_y_mps2",
    "d_z_mps2",
    "x_meas_m",
    "y_meas_m",
    "z_meas_m",
    "vx_meas_mps",
    "vy_meas_mps",
    "vz_meas_mps",
    "roll_meas_rad",
    "pitch_meas_rad",
    "yaw_meas_rad",
    "p_meas_radps",
    "q_meas_radps",
    "r_meas_radps",
    "yaw_ref_in_rad",
    "yaw_rate_ref_in_radps",
    "outer_tick",
    "rotor0_cmd_n",
    "rotor1_cmd_n",
    "rotor2_cmd_n",
    "rotor3_cmd_n",
];

/// Writes the CSV log: a header of [`CSV_COLUMNS`] and one row per sample. Floats are
/// written in Rust's shortest round-trip form, so values read back are bit-identical.
pub fn write_csv<W: Write>(w: W, samples: &[Sample]) -> io::Result<()> {
    let mut log = CsvLog::new(w)?;
    for s in samples {
        log.row(s)?;
    }
    log.finish().map(drop)
}

/// The CSV log written one row at a time ([`write_csv`] in pieces), for runs streamed to
/// disk ([`crate::run::run_streaming`]).
#[derive(Debug)]
pub struct CsvLog<W: Write> {
    w: W,
    line: String,
}

impl<W: Write> CsvLog<W> {
    /// Writes the header.
    ///
    /// # Errors
    /// The writer's.
    pub fn new(mut w: W) -> io::Result<Self> {
        writeln!(w, "{}", CSV_COLUMNS.join(","))?;
        Ok(Self {
            w,
            line: String::with_capacity(1024),
        })
    }

    /// Writes the row of `s`.
    ///
    /// # Errors
    /// The writer's.
    pub fn row(&mut self, s: &Sample) -> io::Result<()> {
        let line = &mut self.line;
        line.clear();
        let c = &s.control;
        let position_error = s.position_error();
        let tilt = s.tilt_deg();
        let [roll_error, pitch_error] = s.roll_pitch_error();
        let floats = std::iter::once(s.time)
            .chain(s.position)
            .chain(s.velocity)
            .chain(s.attitude)
            .chain(s.body_rate)
            .chain(s.position_ref)
            .chain(s.velocity_ref)
            .chain(c.acceleration_cmd)
            .chain(c.attitude_ref)
            .chain(c.attitude_rate_ref)
            .chain(c.gf)
            .chain(s.disturbance)
            .chain(s.applied)
            .chain(c.sliding_surface)
            .chain(c.switching_gain);
        for (i, v) in floats.enumerate() {
            if i > 0 {
                line.push(',');
            }
            let _ = write!(line, "{v}");
        }
        let _ = write!(
            line,
            ",{},{},{},{},{},{},{},{},{},{}",
            c.qp_status,
            c.qp_iterations,
            c.solver,
            c.fault,
            s.rotor_saturation,
            position_error,
            roll_error,
            pitch_error,
            tilt,
            c.gf[1].hypot(c.gf[2]),
        );
        let appended = s
            .wind
            .into_iter()
            .chain(s.acceleration)
            .chain(c.flatness_acceleration)
            .chain(c.disturbance_estimate)
            .chain(s.true_disturbance());
        for v in appended {
            let _ = write!(line, ",{v}");
        }
        let m = &s.measured;
        let replay = m
            .position
            .into_iter()
            .chain(m.velocity)
            .chain(m.attitude)
            .chain(m.body_rate)
            .chain(c.yaw_reference);
        for v in replay {
            let _ = write!(line, ",{v}");
        }
        let _ = write!(line, ",{}", u8::from(c.outer_ran));
        for v in c.rotor_thrusts.unwrap_or([f64::NAN; 4]) {
            let _ = write!(line, ",{v}");
        }
        line.push('\n');
        self.w.write_all(line.as_bytes())
    }

    /// Flushes and returns the writer.
    ///
    /// # Errors
    /// The writer's.
    pub fn finish(mut self) -> io::Result<W> {
        self.w.flush()?;
        Ok(self.w)
    }
}
