//! The reference path of Algorithm 1: every local entry's distance computed and sorted, no
//! pruning. Kept for tests and benchmarks, which check the fast path against it.

use super::distance::grasp_distance;
use super::{sorted_n, ActualGrasp, ExperienceQuery, QueryResult};

impl ExperienceQuery<'_> {
    /// Every distance, sorted: the plain reference kept for tests.
    pub fn query_reference(&self, actual: &ActualGrasp) -> QueryResult {
        self.for_frame(actual.contacts.len())
            .query_reference_scaled(actual)
    }

    fn query_reference_scaled(&self, actual: &ActualGrasp) -> QueryResult {
        self.run(actual, |neighbours, _| {
            neighbours
                .iter()
                .map(|&(_, i)| {
                    let all = self
                        .local_range(i)
                        .map(|j| {
                            (
                                grasp_distance(
                                    self.settings.alpha,
                                    actual,
                                    self.entry_spread(j),
                                    self.data.entry_contacts(j),
                                ),
                                j,
                            )
                        })
                        .filter(|&(d, _)| d <= self.settings.t2)
                        .collect();
                    sorted_n(all, self.settings.best_entries)
                })
                .collect()
        })
    }
}
