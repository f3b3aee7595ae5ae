//! The closed loop around any per-inner-tick control law: the scenario's [`Engine`], a
//! [`Sample`] logged every `log_period`, the metrics accumulated, and the [`RunSummary`]
//! and its verdict kept over every plant step.

use kestrel_plant::GeneralizedInput;

use super::{
    ControllerKind, LOSS_OF_CONTROL_POSITION_ERROR, LOSS_OF_CONTROL_TILT_DEG, RunResult,
    SampleSink, SimError,
};
use crate::engine::{ControlInput, End, Engine, tilt_deg};
use crate::metrics::MetricsAccumulator;
use crate::record::{ControlOutput, MeasuredState, RunSummary, Sample};
use crate::scenario::Scenario;

/// The closed loop around any per-inner-tick control law, samples kept in memory
/// (tests).
#[cfg(test)]
pub(crate) fn simulate<F>(
    scenario: &Scenario,
    controller: ControllerKind,
    control: F,
) -> Result<RunResult, SimError>
where
    F: FnMut(&ControlInput<'_>) -> ControlOutput,
{
    let mut samples = Vec::new();
    let mut result = simulate_into(
        scenario,
        controller,
        &mut |s: &Sample| {
            samples.push(s.clone());
            Ok(())
        },
        control,
    )?;
    result.samples = samples;
    Ok(result)
}

/// ‖p − p^r‖ as the metrics compute it, m.
fn position_error(position: &[f64; 3], reference: &[f64; 3]) -> f64 {
    (0..3)
        .map(|i| (position[i] - reference[i]).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The closed loop around any per-inner-tick control law: the [`Engine`] of the scenario,
/// with every `log_period` a [`Sample`] handed to `log`, the metrics accumulated and the
/// [`RunSummary`] kept over every plant step. [`RunResult::samples`] is left empty.
pub(crate) fn simulate_into<F>(
    scenario: &Scenario,
    controller: ControllerKind,
    log: &mut SampleSink<'_>,
    mut control: F,
) -> Result<RunResult, SimError>
where
    F: FnMut(&ControlInput<'_>) -> ControlOutput,
{
    let mut engine = Engine::for_scenario(scenario)?;
    let per_log = scenario.rates.plant_steps_per_log();
    let (window_start, window_end) = scenario.metric_window();
    let mut metrics = MetricsAccumulator::new(window_start, window_end);
    let mut output = ControlOutput::default();
    let mut measured = MeasuredState::default();
    let mut summary = RunSummary {
        verdict: String::new(),
        completed: false,
        end_time: 0.0,
        failure: None,
        lost_control_at: None,
        max_position_error: 0.0,
        final_position_error: f64::NAN,
        max_tilt_deg: 0.0,
        in_control: false,
        max_roll_pitch_torque: 0.0,
        inner_ticks: 0,
        fault_ticks: 0,
        max_qp_iterations: 0,
        saturated_steps: 0,
        torque_variation_rate: 0.0,
        surface_sign_changes_rate: 0.0,
    };
    // Why control was lost, first time only.
    let mut loss: Option<Loss> = None;
    // Switching-activity accumulators (roll and pitch), over the inner ticks.
    let (mut torque_variation, mut sign_changes) = (0.0_f64, 0u64);
    let mut previous: Option<ControlOutput> = None;

    for k in 0.. {
        let step = engine.step(|input| {
            let m = input.measured;
            measured = MeasuredState {
                position: m.position.into(),
                velocity: m.velocity.into(),
                attitude: m.attitude.into(),
                body_rate: m.body_rate.into(),
            };
            output = control(input);
            GeneralizedInput::from_array(output.gf)
        });
        let step = match step {
            Ok(step) => step,
            Err(failure) => {
                summary.failure = Some(failure.reason);
                break;
            }
        };
        let record = &step.record;
        let t = record.time;
        if record.inner_tick {
            summary.inner_ticks += 1;
            if output.fault != "none" {
                summary.fault_ticks += 1;
            }
            summary.max_qp_iterations = summary.max_qp_iterations.max(output.qp_iterations);
            let [_, roll, pitch, _] = output.gf;
            summary.max_roll_pitch_torque = summary.max_roll_pitch_torque.max(roll.hypot(pitch));
            if let Some(p) = &previous {
                torque_variation += (roll - p.gf[1]).abs() + (pitch - p.gf[2]).abs();
                let roll_pitch = |x: &ControlOutput| [x.sliding_surface[0], x.sliding_surface[1]];
                for (before, now) in roll_pitch(p).into_iter().zip(roll_pitch(&output)) {
                    if (before > 0.0 && now < 0.0) || (before < 0.0 && now > 0.0) {
                        sign_changes += 1;
                    }
                }
            }
            previous = Some(output.clone());
        }
        if !record.saturation.is_empty() {
            summary.saturated_steps += 1;
        }
        summary.end_time = t;

        // Every plant step: the verdict does not depend on the logging period.
        let state = &record.state;
        let logged = k % per_log == 0;
        let reference = if logged {
            Some(engine.reference().sample(t))
        } else {
            None
        };
        let reference_position = match &reference {
            Some(r) => r.position,
            None => engine.reference().position(t),
        };
        let position = [state.position.x, state.position.y, state.position.z];
        let error = position_error(&position, &reference_position);
        let tilt = tilt_deg(&state.attitude);
        metrics.push_step_error(t, error);
        summary.final_position_error = error;
        if error.is_finite() && tilt.is_finite() {
            summary.max_position_error = summary.max_position_error.max(error);
            summary.max_tilt_deg = summary.max_tilt_deg.max(tilt);
        } else {
            summary.max_position_error = f64::NAN;
            summary.max_tilt_deg = f64::NAN;
        }
        if loss.is_none() {
            loss = if !(error.is_finite() && tilt.is_finite()) {
                Some(Loss::NonFinite)
            } else if error >= LOSS_OF_CONTROL_POSITION_ERROR {
                Some(Loss::Position)
            } else if tilt >= LOSS_OF_CONTROL_TILT_DEG {
                Some(Loss::Tilt)
            } else {
                None
            };
            if loss.is_some() {
                summary.lost_control_at = Some(t);
            }
        }

        if let Some(reference) = reference {
            let acceleration = engine
                .acceleration(record)
                .map_or([f64::NAN; 3], Into::into);
            let sample = Sample {
                time: t,
                position: state.position.into(),
                velocity: state.velocity.into(),
                attitude: state.attitude.into(),
                body_rate: state.body_rate.into(),
                position_ref: reference.position,
                velocity_ref: reference.velocity,
                control: output.clone(),
                disturbance: record.disturbance.to_array(),
                applied: record.applied.to_array(),
                rotor_saturation: record.saturation.bits(),
                wind: record.wind.into(),
                acceleration,
                measured,
            };
            metrics.push(&sample.metric_sample());
            log(&sample).map_err(|e| SimError::Output(e.to_string()))?;
        }
        match step.end {
            None => {}
            Some(End::Completed) => {
                summary.completed = true;
                break;
            }
            Some(End::Failed(reason)) => {
                summary.failure = Some(reason);
                break;
            }
        }
    }
    if summary.end_time > 0.0 {
        summary.torque_variation_rate = torque_variation / summary.end_time;
        summary.surface_sign_changes_rate = sign_changes as f64 / summary.end_time;
    }
    summary.in_control = summary.completed
        && loss.is_none()
        && summary.max_position_error < LOSS_OF_CONTROL_POSITION_ERROR
        && summary.max_tilt_deg < LOSS_OF_CONTROL_TILT_DEG;
    summary.verdict = verdict(&summary, loss);

    Ok(RunResult {
        controller,
        scalar: scenario.scalar,
        samples: Vec::new(),
        metrics: metrics.finish(),
        summary,
    })
}

/// What crossed a loss-of-control threshold first.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Loss {
    Position,
    Tilt,
    NonFinite,
}

/// The one-line verdict of a run.
fn verdict(summary: &RunSummary, loss: Option<Loss>) -> String {
    let mut text = match (summary.in_control, summary.lost_control_at, loss) {
        (true, _, _) => "in control".to_owned(),
        (false, Some(at), Some(Loss::Position)) => format!(
            "lost control at {at:.3} s: position error ≥ {LOSS_OF_CONTROL_POSITION_ERROR} m \
             (largest {:.3} m)",
            summary.max_position_error
        ),
        (false, Some(at), Some(Loss::Tilt)) => format!(
            "lost control at {at:.3} s: tilt ≥ {LOSS_OF_CONTROL_TILT_DEG}° (largest {:.1}°)",
            summary.max_tilt_deg
        ),
        (false, Some(at), Some(Loss::NonFinite)) => {
            format!("lost control at {at:.3} s: the state is no longer finite")
        }
        _ => "not in control".to_owned(),
    };
    if let Some(failure) = &summary.failure {
        text.push_str(&format!(
            "; stopped early at {:.3} s: {failure}",
            summary.end_time
        ));
    } else if !summary.in_control {
        text.push_str(&format!(
            "; ran to the end ({:.3} s), {:.3} m from the reference there",
            summary.end_time, summary.final_position_error
        ));
    }
    text
}
