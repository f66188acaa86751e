//! The reference path of Algorithm 1: every local entry's distance computed and sorted, no
//! pruning. Kept for tests and benchmarks, which check the fast path against it. Two of
//! them: the plain loops of Eq. 1 (`query_reference`), and the same exhaustive search with
//! the structure-of-arrays arithmetic (`query_exhaustive`, the plain loops' result bit for
//! bit, tested, and several times faster), so that a benchmark can check the fast path on
//! every one of its queries.

use super::distance::grasp_distance;
use super::{sorted_n, ActualGrasp, ExperienceQuery, QueryResult, SoaContacts};

impl ExperienceQuery<'_> {
    /// Every distance, sorted: the plain reference kept for tests.
    pub fn query_reference(&self, actual: &ActualGrasp) -> QueryResult {
        self.for_frame(actual.contacts.len())
            .every_distance(actual, |q, j, _| {
                grasp_distance(
                    q.settings.alpha,
                    actual,
                    q.entry_spread(j),
                    q.data.entry_contacts(j),
                )
            })
    }

    /// Every distance, by the structure-of-arrays arithmetic, sorted: no bound, no abandon.
    pub fn query_exhaustive(&self, actual: &ActualGrasp) -> QueryResult {
        self.for_frame(actual.contacts.len())
            .every_distance(actual, |q, j, soa| {
                let contacts = q.data.entry_contacts(j);
                if contacts.is_empty() {
                    return f32::INFINITY; // infinitely far from a grasp with contacts
                }
                let base = q.settings.alpha * (soa.spread - q.entry_spread(j)).abs();
                soa.distance_within(base, contacts, f32::INFINITY, 0.0)
                    .unwrap_or(f32::INFINITY)
            })
    }

    /// Algorithm 1 with `distance(query, entry, actual)` for every entry of every searched
    /// neighbourhood, those within t2 sorted (thresholds already in Eq. 1's units).
    fn every_distance(
        &self,
        actual: &ActualGrasp,
        distance: impl Fn(&Self, usize, &mut SoaContacts) -> f32,
    ) -> QueryResult {
        let nearest =
            |candidates: &[usize], soa: &mut _| self.ranked(candidates, soa).first().copied();
        self.run(actual, nearest, |searched, _, soa| {
            searched
                .iter()
                .map(|&i| {
                    let all = self
                        .local_range(i)
                        .map(|j| (distance(self, j, soa), j))
                        .filter(|&(d, _)| d <= self.settings.t2)
                        .collect();
                    sorted_n(all, self.settings.best_entries)
                })
                .collect()
        })
    }
}
