//! Sweeps split over machines: [`sweep_shard`] flies a deterministic slice of a sweep and
//! returns a self-describing [`SweepPartial`]; [`merge`] puts the partials of all shards
//! back together into the [`SweepResult`] the whole sweep gives, bit for bit.
//!
//! Job `j` of a sweep (Monte Carlo draws, then the grid, then the single factors; see
//! [`super::sweep`]) belongs to shard `j mod N` (1-based: shard `K` takes `j ≡ K − 1`), and
//! bisection `b` of the four to shard `b mod N`. A draw depends only on the sweep seed and
//! its index, so a shard flies exactly what the whole sweep would for those jobs. A
//! partial names its shard, the base scenario (as TOML), the settings and the number of
//! jobs, so `merge` can check that the partials belong together and that none is missing.

use std::fmt;

use serde::{Deserialize, Serialize};

use super::{
    GridPoint, Job, Limit, Outcome, PairedRun, SweepError, SweepResult, SweepSettings, bisect,
    fly_job, job, job_count, searches, single_factor_scenarios,
};
use crate::run::SimError;
use crate::scenario::Scenario;

/// The `format` of a [`SweepPartial`] this version writes and reads.
pub const PARTIAL_FORMAT: &str = "kestrel-sweep partial 1";

/// Shard `index` of `count` (1-based), as `--shard K/N` gives it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// K, 1 ≤ K ≤ N.
    pub index: usize,
    /// N ≥ 1.
    pub count: usize,
}

impl Shard {
    /// The whole sweep, one shard.
    pub const WHOLE: Shard = Shard { index: 1, count: 1 };

    /// Parses `K/N` (1 ≤ K ≤ N ≤ 1 000 000).
    ///
    /// # Errors
    /// Anything else, with the reason.
    pub fn parse(text: &str) -> Result<Self, String> {
        let (k, n) = text
            .split_once('/')
            .ok_or_else(|| format!("expected K/N (e.g. 3/8), got `{text}`"))?;
        let k: usize = k
            .trim()
            .parse()
            .map_err(|_| format!("K of K/N is not a whole number: `{text}`"))?;
        let n: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("N of K/N is not a whole number: `{text}`"))?;
        if n == 0 || n > 1_000_000 || k == 0 || k > n {
            return Err(format!(
                "need 1 ≤ K ≤ N ≤ 1000000, got {k}/{n} (K counts from 1, as Slurm array \
                 indices 1-N do; a Kubernetes JOB_COMPLETION_INDEX counts from 0: add 1)"
            ));
        }
        Ok(Self { index: k, count: n })
    }

    /// Whether item `i` (a job or a bisection) is this shard's.
    pub fn owns(&self, i: usize) -> bool {
        i % self.count == self.index - 1
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// Both outcomes of one job of the sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobOutcome {
    /// Index of the job in the sweep.
    pub job: usize,
    /// MPC–SMC, then MPC–ASMC.
    pub outcomes: [Outcome; 2],
}

/// One bisection of the sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SearchOutcome {
    /// Index of the bisection (0–3: SMC, ASMC without the rotor model, then with it).
    pub search: usize,
    /// What it found.
    pub limit: Limit,
}

/// What one shard of a sweep produced (written as JSON, `shard-K-of-N.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepPartial {
    /// [`PARTIAL_FORMAT`].
    pub format: String,
    /// Which shard.
    pub shard: Shard,
    /// The base scenario, as TOML (every value resolved).
    pub scenario: String,
    /// The scenario file as the command line named it (`None`: the built-in paper
    /// scenario), for the reports' command lines.
    pub scenario_arg: Option<String>,
    /// The sweep's settings.
    pub settings: SweepSettings,
    /// Jobs of the whole sweep.
    pub jobs: usize,
    /// This shard's jobs, by index.
    pub outcomes: Vec<JobOutcome>,
    /// This shard's bisections, by index.
    pub limits: Vec<SearchOutcome>,
}

/// Flies shard `shard` of the sweep of `base` with `settings`, in parallel; `progress`
/// gets (done, total) flights of this shard. `scenario_arg` is how the command line named
/// the scenario file, kept for the reports.
///
/// # Errors
/// A setting out of range, an invalid base scenario, or a run that cannot start.
pub fn sweep_shard(
    base: &Scenario,
    settings: &SweepSettings,
    shard: Shard,
    scenario_arg: Option<String>,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<SweepPartial, SweepError> {
    use rayon::prelude::*;
    use std::sync::atomic::{AtomicU64, Ordering};

    settings.validate()?;
    base.validate().map_err(SimError::from)?;
    if shard.count == 0 || shard.index == 0 || shard.index > shard.count {
        return Err(SweepError::Setting(super::setting(
            "--shard",
            format!("need 1 ≤ K ≤ N, got {shard}"),
        )));
    }
    let scenario = base.to_toml_string().map_err(SimError::from)?;
    let singles = single_factor_scenarios(base);
    let jobs = job_count(base, settings);
    let mine: Vec<usize> = (shard.index - 1..jobs).step_by(shard.count).collect();
    let my_searches: Vec<(usize, _)> = searches()
        .into_iter()
        .enumerate()
        .filter(|(i, _)| shard.owns(*i))
        .collect();
    let total = (2 * mine.len() + settings.bisection_steps * my_searches.len()) as u64;
    let done = AtomicU64::new(0);
    let tick = || progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);

    let outcomes: Vec<Result<JobOutcome, SimError>> = mine
        .into_par_iter()
        .map(|j| {
            let work = job(base, settings, &singles, j);
            fly_job(base, &work, &tick).map(|outcomes| JobOutcome { job: j, outcomes })
        })
        .collect();
    let outcomes = outcomes.into_iter().collect::<Result<Vec<_>, _>>()?;
    let limits: Vec<Result<SearchOutcome, SimError>> = my_searches
        .into_par_iter()
        .map(|(i, (controller, actuator))| {
            bisect(base, settings, controller, actuator, &tick)
                .map(|limit| SearchOutcome { search: i, limit })
        })
        .collect();
    let limits = limits.into_iter().collect::<Result<Vec<_>, _>>()?;
    Ok(SweepPartial {
        format: PARTIAL_FORMAT.to_owned(),
        shard,
        scenario,
        scenario_arg,
        settings: *settings,
        jobs,
        outcomes,
        limits,
    })
}

/// Why partials do not merge.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MergeError(pub String);

impl fmt::Display for MergeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for MergeError {}

/// The whole sweep from the partials of all its shards (in any order): the base scenario,
/// the settings and the result, identical to what [`super::sweep`] gives in one run.
///
/// # Errors
/// No partials, partials of different sweeps or formats, a shard missing or given twice,
/// or a partial without all of its jobs.
pub fn merge(
    partials: &[SweepPartial],
) -> Result<(Scenario, SweepSettings, SweepResult), MergeError> {
    let fail = |m: String| Err(MergeError(m));
    let Some(first) = partials.first() else {
        return fail("no partial results to merge".into());
    };
    let count = first.shard.count;
    let mut seen = vec![false; count];
    for p in partials {
        if p.format != PARTIAL_FORMAT {
            return fail(format!(
                "shard {}: format `{}`, expected `{PARTIAL_FORMAT}`",
                p.shard, p.format
            ));
        }
        if p.shard.count != count
            || p.scenario != first.scenario
            || p.settings != first.settings
            || p.jobs != first.jobs
        {
            return fail(format!(
                "shard {} is not of the same sweep as shard {} (its shard count, base \
                 scenario, settings or job count differ)",
                p.shard, first.shard
            ));
        }
        let k = p.shard.index;
        if k == 0 || k > count {
            return fail(format!("shard {}: K out of range", p.shard));
        }
        if seen[k - 1] {
            return fail(format!("shard {}/{count} is given twice", k));
        }
        seen[k - 1] = true;
    }
    let missing: Vec<String> = (1..=count)
        .filter(|k| !seen[k - 1])
        .map(|k| format!("{k}/{count}"))
        .collect();
    if !missing.is_empty() {
        return fail(format!("missing shard(s): {}", missing.join(", ")));
    }
    let base = Scenario::from_toml_str(&first.scenario)
        .map_err(|e| MergeError(format!("the partials' base scenario: {e}")))?;
    let settings = first.settings;
    if job_count(&base, &settings) != first.jobs {
        return fail(format!(
            "the partials count {} jobs, their scenario and settings give {}",
            first.jobs,
            job_count(&base, &settings)
        ));
    }

    let mut by_job: Vec<Option<[Outcome; 2]>> = vec![None; first.jobs];
    let mut by_search: Vec<Option<Limit>> = vec![None; searches().len()];
    for p in partials {
        for o in &p.outcomes {
            if o.job >= first.jobs || !p.shard.owns(o.job) || by_job[o.job].is_some() {
                return fail(format!("shard {}: job {} is not its own", p.shard, o.job));
            }
            by_job[o.job] = Some(o.outcomes.clone());
        }
        for l in &p.limits {
            if l.search >= by_search.len() || !p.shard.owns(l.search) {
                return fail(format!(
                    "shard {}: bisection {} is not its own",
                    p.shard, l.search
                ));
            }
            by_search[l.search] = Some(l.limit);
        }
    }
    let singles = single_factor_scenarios(&base);
    let mut result = SweepResult {
        runs: Vec::new(),
        grid: Vec::new(),
        limits: Vec::new(),
        single_factors: Vec::new(),
        ablation: Vec::new(),
    };
    for (j, outcomes) in by_job.into_iter().enumerate() {
        let Some(outcomes) = outcomes else {
            return fail(format!(
                "job {j} is missing from shard {}/{count}",
                j % count + 1
            ));
        };
        match job(&base, &settings, &singles, j) {
            Job::MonteCarlo(perturbation) => result.runs.push(PairedRun {
                perturbation,
                outcomes,
            }),
            Job::Grid(scale, actuator) => result.grid.push(GridPoint {
                scale,
                actuator,
                outcomes,
            }),
            Job::Single(label, _) => result.single_factors.push((label, outcomes)),
            Job::Ablation(_, index, factor) => result.ablation.push(super::AblationRun {
                index,
                factor,
                outcomes,
            }),
        }
    }
    for (i, limit) in by_search.into_iter().enumerate() {
        match limit {
            Some(l) => result.limits.push(l),
            None => {
                return fail(format!(
                    "bisection {i} is missing from shard {}/{count}",
                    i % count + 1
                ));
            }
        }
    }
    Ok((base, settings, result))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_and_partition() {
        assert_eq!(Shard::parse("3/8").unwrap(), Shard { index: 3, count: 8 });
        for bad in ["0/3", "4/3", "1/0", "x/3", "3", "1/2/3"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
        // Every item belongs to exactly one shard.
        for i in 0..20 {
            let owners = (1..=3)
                .filter(|&k| Shard { index: k, count: 3 }.owns(i))
                .count();
            assert_eq!(owners, 1);
        }
    }
}
