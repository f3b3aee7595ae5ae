//! Loading a warm-start working set into the factors: reuse, edit or rebuild.

use nalgebra::RealField;

use super::{ActiveSetCore, ActiveSetSettings};
use crate::problem::Problem;
use crate::types::{Activity, WorkingSet};

impl<T: RealField + Copy, const N: usize, const M: usize> ActiveSetCore<T, N, M> {
    /// Activity of constraint `k` in a working set.
    pub(super) fn activity_in(set: &WorkingSet<N, M>, k: usize) -> Activity {
        if k < N {
            set.bounds.get(k).copied().unwrap_or_default()
        } else {
            set.rows.get(k - N).copied().unwrap_or_default()
        }
    }

    /// Factor updates needed to turn the held set into `warm`: drops plus adds.
    pub(super) fn edit_cost(&self, warm: &WorkingSet<N, M>) -> usize {
        let pairs = self.set.bounds.iter().zip(warm.bounds.iter());
        let rows = self.set.rows.iter().zip(warm.rows.iter());
        pairs
            .chain(rows)
            .map(|(held, wanted)| match (held, wanted) {
                (a, b) if a == b => 0,
                (Activity::Inactive, _) | (_, Activity::Inactive) => 1,
                _ => 2,
            })
            .sum()
    }

    /// Drops the held constraints that `warm` does not hold on the same side (last slot
    /// first, the cheapest order); returns the number of drops (at most `max_iterations`).
    pub(super) fn drop_outside(
        &mut self,
        problem: &Problem<T, N, M>,
        settings: &ActiveSetSettings<T>,
        warm: &WorkingSet<N, M>,
    ) -> usize {
        let mut updates = 0usize;
        for pos in (0..self.active_count()).rev() {
            if updates >= settings.max_iterations {
                break;
            }
            let (k, upper) = (self.active[pos], self.upper[pos]);
            let side = if upper {
                Activity::Upper
            } else {
                Activity::Lower
            };
            if Self::activity_in(warm, k) != side {
                self.drop_slot(problem, pos);
                updates += 1;
            }
        }
        updates
    }

    /// Adds the constraints of a warm-start working set that the factors do not hold yet
    /// (no steps; linearly dependent ones are skipped); returns the number of factor updates
    /// made, stopping when `done + updates` reaches `max_iterations`.
    pub(super) fn load(
        &mut self,
        problem: &Problem<T, N, M>,
        settings: &ActiveSetSettings<T>,
        warm: &WorkingSet<N, M>,
        done: usize,
    ) -> usize {
        let mut updates = 0usize;
        let bounds = warm.bounds.iter().enumerate();
        let rows = warm.rows.iter().enumerate().map(|(j, a)| (N + j, a));
        for (k, activity) in bounds.chain(rows) {
            let upper = match activity {
                Activity::Inactive => continue,
                Activity::Lower => false,
                Activity::Upper => true,
            };
            if self.q >= N || done + updates >= settings.max_iterations {
                break;
            }
            if Self::activity_in(&self.set, k) == *activity {
                continue;
            }
            self.compute_d(problem, k, upper);
            if !self.is_dependent(settings) && self.add(problem, k, upper, T::zero()) {
                updates += 1;
            }
        }
        updates
    }
}
