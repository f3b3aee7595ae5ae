//! A sweep's units of work: the jobs the pool executes, in their fixed order, both
//! controllers flown on each, and the bisections for the largest survivable scale.

use super::{
    ABLATION_FACTORS, Limit, Outcome, Perturbation, SweepSettings, fly, single_factor_scenarios,
};
use crate::run::{ControllerKind, SimError};
use crate::scenario::Scenario;

/// A unit of work: what the pool executes. Job `j` of a sweep is the `j`-th Monte Carlo
/// draw for `j < runs`, then the grid points (ideal actuator, then the rotor model), then
/// the single-factor scenarios.
#[derive(Debug, Clone)]
pub(crate) enum Job {
    MonteCarlo(Perturbation),
    Grid(f64, bool),
    Single(String, Box<Scenario>),
    /// Draw `.1`, factor `.2` removed: `.0` is the changed draw.
    Ablation(Perturbation, usize, usize),
}

/// Jobs of a sweep, in order (with [`SweepSettings::ablation`], the ablation runs last).
pub(crate) fn job_count(base: &Scenario, settings: &SweepSettings) -> usize {
    let ablation = if settings.ablation {
        settings.runs * ABLATION_FACTORS.len()
    } else {
        0
    };
    settings.runs + 2 * settings.grid_points() + single_factor_scenarios(base).len() + ablation
}

/// Job `index` of the sweep (see [`Job`]).
pub(crate) fn job(
    base: &Scenario,
    settings: &SweepSettings,
    singles: &[(String, Scenario)],
    index: usize,
) -> Job {
    let grid = settings.grid_points();
    if index < settings.runs {
        Job::MonteCarlo(Perturbation::sample_in(
            base,
            settings.seed,
            index,
            settings.max_scale,
            &settings.ranges,
        ))
    } else if index < settings.runs + 2 * grid {
        let k = index - settings.runs;
        Job::Grid((k % grid) as f64 * settings.grid_step, k >= grid)
    } else if index < settings.runs + 2 * grid + singles.len() {
        let (label, scenario) = &singles[index - settings.runs - 2 * grid];
        Job::Single(label.clone(), Box::new(scenario.clone()))
    } else {
        let k = index - settings.runs - 2 * grid - singles.len();
        let (draw, factor) = (k / ABLATION_FACTORS.len(), k % ABLATION_FACTORS.len());
        let p = Perturbation::sample_in(
            base,
            settings.seed,
            draw,
            settings.max_scale,
            &settings.ranges,
        );
        Job::Ablation(p.without(base, factor), draw, factor)
    }
}

/// Both controllers on `job`.
pub(crate) fn fly_job(
    base: &Scenario,
    job: &Job,
    tick: &(dyn Fn() + Sync),
) -> Result<[Outcome; 2], SimError> {
    let scenario = match job {
        Job::MonteCarlo(p) | Job::Ablation(p, _, _) => p.apply(base),
        Job::Grid(scale, actuator) => Perturbation::nominal(base, *scale, *actuator).apply(base),
        Job::Single(_, scenario) => (**scenario).clone(),
    };
    let smc = fly(&scenario, ControllerKind::Smc)?;
    tick();
    let asmc = fly(&scenario, ControllerKind::Asmc)?;
    tick();
    Ok([smc, asmc])
}

/// The bisection searches of a sweep, in order: (controller, rotor model).
pub(crate) fn searches() -> Vec<(ControllerKind, bool)> {
    [false, true]
        .into_iter()
        .flat_map(|a| ControllerKind::BOTH.map(|c| (c, a)))
        .collect()
}

/// One bisection for the largest survivable scale.
pub(crate) fn bisect(
    base: &Scenario,
    settings: &SweepSettings,
    controller: ControllerKind,
    actuator: bool,
    tick: &(dyn Fn() + Sync),
) -> Result<Limit, SimError> {
    let mut lo = 0.0;
    let mut hi = settings.bisection_max;
    let at = |scale: f64| -> Result<bool, SimError> {
        let s = Perturbation::nominal(base, scale, actuator).apply(base);
        let out = fly(&s, controller)?;
        tick();
        Ok(out.in_control)
    };
    if at(hi)? {
        // Survives the top of the range: no failure found.
        for _ in 1..settings.bisection_steps {
            tick();
        }
        return Ok(Limit {
            controller,
            actuator,
            survives: hi,
            fails: None,
        });
    }
    let mut fails = Some(hi);
    for _ in 1..settings.bisection_steps {
        let mid = 0.5 * (lo + hi);
        if at(mid)? {
            lo = mid;
        } else {
            hi = mid;
            fails = Some(mid);
        }
    }
    Ok(Limit {
        controller,
        actuator,
        survives: lo,
        fails,
    })
}
