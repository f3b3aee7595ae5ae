//! Helpers shared by the cascade's tests (the fault tests `faults`, `faults_bounds`,
//! `faults_settings` and `flight_faults` above all); [`faults`]: those of the bad-input
//! tests alone.

pub(crate) mod faults;

use kestrel::{
    CascadeSettings, ControllerKind, PaperFlightController, Reference, State, TickOutput,
};
use nalgebra::{RealField, Vector3};

pub(crate) type Ref64 = Reference<f64, { kestrel::PAPER_HORIZON }>;

pub(crate) const HOVER: [f64; 3] = [0.0, 0.0, 1.0];
/// Inner ticks per outer tick of the paper preset (1 kHz inner, 50 Hz outer).
pub(crate) const TICKS_PER_OUTER: usize = 20;

pub(crate) fn hover_point<T: RealField + Copy>() -> Vector3<T> {
    Vector3::new(
        nalgebra::convert(HOVER[0]),
        nalgebra::convert(HOVER[1]),
        nalgebra::convert(HOVER[2]),
    )
}

/// Runs `body` on a thread with a large stack: the paper-size cascade holds several 60 × 60
/// matrices (a few hundred kB in `f64`) and unoptimized test builds keep copies of it on the
/// stack while constructing it.
pub(crate) fn with_large_stack(body: impl FnOnce() + Send + 'static) {
    std::thread::Builder::new()
        .stack_size(64 << 20)
        .spawn(body)
        .unwrap()
        .join()
        .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
}

pub(crate) fn controller<T: RealField + Copy>(kind: ControllerKind) -> PaperFlightController<T> {
    PaperFlightController::new(&CascadeSettings::paper(kind)).unwrap()
}

pub(crate) fn finite<T: RealField + Copy>(out: &TickOutput<T>) -> bool {
    out.command.thrust.is_finite() && out.command.torque.iter().all(|x| x.is_finite())
}

/// A command a QDrone2 could fly at or near hover: `|U_z| ≤ m g`, `|τ| ≤ 1 N m`.
pub(crate) fn sensible(out: &TickOutput<f64>) -> bool {
    finite(out) && out.command.thrust.abs() <= 1.504 * 9.81 && out.command.torque.norm() <= 1.0
}

pub(crate) fn assert_finite<T: RealField + Copy>(out: &TickOutput<T>, what: &str) {
    assert!(finite(out), "{what}: non-finite command {:?}", out.command);
}

/// Runs `ticks` inner ticks at rest on the reference and checks every one is nominal.
pub(crate) fn assert_recovers_at_rest(
    c: &mut PaperFlightController<f64>,
    ticks: usize,
    what: &str,
) {
    let state = State::hover_at(hover_point());
    let reference = Ref64::hold(hover_point(), 0.0);
    for k in 0..ticks {
        let out = c.step(&state, &reference);
        assert!(
            out.faults.is_empty(),
            "{what}: fault {:?} on recovery tick {k}",
            out.faults
        );
        assert!(
            sensible(&out),
            "{what}: recovery tick {k}: {:?}",
            out.command
        );
        // The adaptive gain must not have been wound up by the bad input (K₂ ≤ 2 rad/s²
        // at the start; 100 rad/s² is far above anything a nominal flight reaches).
        let gain = out.attitude.effective_gain.amax();
        assert!(
            gain < 100.0,
            "{what}: K_eff = {gain} rad/s² after the bad input"
        );
    }
}
