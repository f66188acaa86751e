//! The reference path of Algorithm 1: every local entry's distance computed and sorted, no
//! pruning. Kept for tests and benchmarks, which check the fast path against it. Two of
//! them: the plain loops of Eq. 1 (`query_reference`), and the same exhaustive search with
//! the structure-of-arrays arithmetic (`query_exhaustive`, the plain loops' result bit for
//! bit, tested, and several times faster), so that a benchmark can check the fast path on
//! every one of its queries.

use super::distance::grasp_distance;
use super::{sorted_n, ActualGrasp, ExperienceQuery, QueryResult};

impl ExperienceQuery<'_> {
    /// Every distance, sorted: the plain reference kept for tests.
    pub fn query_reference(&self, actual: &ActualGrasp) -> QueryResult {
        self.for_frame(actual.contacts.len())
            .query_reference_scaled(actual)
    }

    /// Every distance, by the structure-of-arrays arithmetic, sorted: no bound, no abandon.
    pub fn query_exhaustive(&self, actual: &ActualGrasp) -> QueryResult {
        let q = self.for_frame(actual.contacts.len());
        let nearest =
            |candidates: &[usize], soa: &mut _| q.ranked(candidates, soa).first().copied();
        q.run(actual, nearest, |searched, _, soa| {
            searched
                .iter()
                .map(|&i| {
                    let all = q
                        .local_range(i)
                        .filter_map(|j| {
                            let contacts = q.data.entry_contacts(j);
                            if contacts.is_empty() {
                                return None; // infinitely far from a grasp with contacts
                            }
                            let base = q.settings.alpha * (soa.spread - q.entry_spread(j)).abs();
                            let d = soa.distance_within(base, contacts, f32::INFINITY, 0.0)?;
                            (d <= q.settings.t2).then_some((d, j))
                        })
                        .collect();
                    sorted_n(all, q.settings.best_entries)
                })
                .collect()
        })
    }

    fn query_reference_scaled(&self, actual: &ActualGrasp) -> QueryResult {
        let nearest =
            |candidates: &[usize], soa: &mut _| self.ranked(candidates, soa).first().copied();
        self.run(actual, nearest, |searched, _, _| {
            searched
                .iter()
                .map(|&i| {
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
