//! What a replay writes: the replay CSV ([`ReplayCsv`]) and the Markdown summary.

#[allow(clippy::wildcard_imports)]
use super::*;

/// Columns of the replay CSV ([`ReplayCsv`]): the replayed values under the simulator's
/// column names, the recorded command (`*_rec_*`, NaN when the log has none) and the
/// differences replayed − recorded (`*_diff_*`).
pub const REPLAY_COLUMNS: [&str; 28] = [
    "t_s",
    "line",
    "outer_tick",
    "preview_in_log",
    "uz_cmd_n",
    "tau_roll_cmd_nm",
    "tau_pitch_cmd_nm",
    "tau_yaw_cmd_nm",
    "uz_rec_n",
    "tau_roll_rec_nm",
    "tau_pitch_rec_nm",
    "tau_yaw_rec_nm",
    "uz_diff_n",
    "tau_roll_diff_nm",
    "tau_pitch_diff_nm",
    "tau_yaw_diff_nm",
    "s_roll_radps",
    "s_pitch_radps",
    "s_yaw_radps",
    "k_eff_roll_radps2",
    "k_eff_pitch_radps2",
    "k_eff_yaw_radps2",
    "ax_cmd_mps2",
    "ay_cmd_mps2",
    "az_cmd_mps2",
    "qp_status",
    "qp_iterations",
    "fault",
];

/// The replay CSV, one row per replayed tick.
#[derive(Debug)]
pub struct ReplayCsv<W: Write> {
    w: W,
    line: String,
}

impl<W: Write> ReplayCsv<W> {
    /// Writes the header.
    ///
    /// # Errors
    /// The writer's.
    pub fn new(mut w: W) -> io::Result<Self> {
        writeln!(w, "{}", REPLAY_COLUMNS.join(","))?;
        Ok(Self {
            w,
            line: String::with_capacity(512),
        })
    }

    /// Writes one tick.
    ///
    /// # Errors
    /// The writer's.
    pub fn row(&mut self, tick: &ReplayTick<'_>) -> io::Result<()> {
        let (row, out) = (tick.row, tick.output);
        let l = &mut self.line;
        l.clear();
        let _ = write!(
            l,
            "{},{},{},{}",
            row.time,
            row.line,
            u8::from(out.outer_ran),
            u8::from(tick.preview_in_log)
        );
        let recorded = row.recorded.gf.unwrap_or([f64::NAN; 4]);
        let diff: [f64; 4] = [0, 1, 2, 3].map(|i| out.gf[i] - recorded[i]);
        let floats = out
            .gf
            .into_iter()
            .chain(recorded)
            .chain(diff)
            .chain(out.sliding_surface)
            .chain(out.switching_gain)
            .chain(out.acceleration_cmd);
        for v in floats {
            let _ = write!(l, ",{v}");
        }
        let _ = writeln!(l, ",{},{},{}", out.qp_status, out.qp_iterations, out.fault);
        self.w.write_all(l.as_bytes())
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

/// The summary as Markdown lines, for the console and `replay.md`.
pub fn summary_text(s: &ReplaySummary) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "replayed {} ticks ({} outer, {} with the logged preview) of {} rows with {} ({}), \
         {} state; {} rows skipped",
        s.ticks,
        s.outer_ticks,
        s.logged_previews,
        s.rows,
        s.controller,
        s.scalar,
        s.state_source,
        s.skipped_rows
    );
    if s.compared_ticks > 0 {
        let _ = writeln!(
            t,
            "{} ticks compared; {} not (their preview reaches past the log's end)",
            s.compared_ticks, s.preview_past_end_ticks
        );
        let _ = writeln!(t, "\n| command | max abs diff | RMS diff | at (s) |");
        let _ = writeln!(t, "|---|---|---|---|");
        for (name, d) in [
            ("U_z (N)", &s.thrust),
            ("tau_phi (N m)", &s.roll_torque),
            ("tau_theta (N m)", &s.pitch_torque),
            ("tau_psi (N m)", &s.yaw_torque),
        ] {
            let _ = writeln!(
                t,
                "| {name} | {:.3e} | {:.3e} | {} |",
                d.max, d.rms, d.max_at
            );
        }
        t.push('\n');
    } else {
        let _ = writeln!(t, "the log records no commands: nothing compared");
    }
    let faults = if s.faults.is_empty() {
        "none".to_owned()
    } else {
        s.faults
            .iter()
            .map(|(k, v)| format!("{k} ×{v}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let _ = writeln!(
        t,
        "faults: {} ticks ({faults}); recorded {}; label mismatches {}",
        s.fault_ticks,
        s.recorded_fault_ticks
            .map_or_else(|| "n/a".to_owned(), |n| format!("{n} ticks")),
        s.fault_mismatches
    );
    let _ = writeln!(
        t,
        "QP iterations: max {}, mean {:.2} per outer tick; {} ticks differ from the log; \
         outer-tick mismatches {}",
        s.max_qp_iterations,
        s.mean_qp_iterations,
        s.qp_iteration_mismatches,
        s.outer_tick_mismatches
    );
    t
}
