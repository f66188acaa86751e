//! The fast path of Algorithm 1: neighbourhoods, groups, blocks and entries skipped by their
//! lower bounds, distances abandoned once they cannot beat the best so far; the same best
//! entries as the reference.

use super::bounds::with_slack;
use super::{ActualGrasp, ExperienceQuery, QueryResult, Ranked, SoaContacts};
use crate::schema::{BLOCK_ENTRIES, GROUP_BLOCKS};
use serde::Serialize;
use std::sync::atomic::{AtomicU32, AtomicUsize, Ordering};

/// What the fast path did in one query: blocks it bounded and pruned, entries it bounded,
/// entries whose exact distance it started.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct QueryStats {
    /// Neighbourhoods skipped whole by their bound.
    pub neighbourhoods_pruned: u64,
    pub groups: u64,
    pub groups_pruned: u64,
    pub blocks: u64,
    pub blocks_pruned: u64,
    /// Neighbourhoods given up once they could no longer be chosen.
    pub abandoned: u64,
    pub entries: u64,
    pub exact: u64,
    /// Stable grasps whose exact distance was started (for the nearest).
    pub stable_distances: u64,
}

/// The `n` smallest (distance, index) pairs seen, in order; ties go to the smaller index.
struct Best {
    n: usize,
    items: Vec<(f32, usize)>,
}

impl Best {
    fn new(n: usize) -> Self {
        Best {
            n,
            items: Vec::with_capacity(n + 1),
        }
    }

    /// Distances above this cannot enter (with slack for the bounds' rounding).
    fn bar(&self) -> f32 {
        match self.items.len() < self.n {
            true => f32::INFINITY,
            false => with_slack(self.items[self.n - 1].0),
        }
    }

    fn offer(&mut self, d: f32, i: usize) {
        if !d.is_finite() {
            return;
        }
        let at = self.items.partition_point(|&(e, j)| (e, j) < (d, i));
        if at < self.n {
            self.items.insert(at, (d, i));
            self.items.truncate(self.n);
        }
    }
}

/// The smallest sum of a neighbourhood's full best entries found so far, shared by the
/// search's threads. Sums are non-negative, and non-negative floats order as their bits.
struct SharedSum(AtomicU32);

impl SharedSum {
    /// Nothing found yet.
    fn infinite() -> Self {
        SharedSum(AtomicU32::new(f32::INFINITY.to_bits()))
    }

    fn get(&self) -> f32 {
        f32::from_bits(self.0.load(Ordering::Relaxed))
    }

    /// A neighbourhood's best entries: their sum counts only when they are all `n` there.
    fn offer(&self, entries: &[(f32, usize)], n: usize) {
        let sum: f32 = entries.iter().map(|e| e.0).sum();
        if entries.len() == n && sum >= 0.0 {
            self.0.fetch_min(sum.to_bits(), Ordering::Relaxed);
        }
    }

    /// A bar: distances above it cannot enter.
    fn lower_to(&self, bar: f32) {
        if bar >= 0.0 {
            self.0.fetch_min(bar.to_bits(), Ordering::Relaxed);
        }
    }
}

/// A neighbourhood whose groups several threads share: each takes the next untaken group
/// and publishes its own best entries' bar; the smallest bar bounds them all, since the
/// union's n-th best is no farther than any one thread's.
struct SplitNeighbourhood {
    next_group: AtomicUsize,
    bar: SharedSum,
}

impl QueryStats {
    fn add(&mut self, o: &QueryStats) {
        self.neighbourhoods_pruned += o.neighbourhoods_pruned;
        self.groups += o.groups;
        self.groups_pruned += o.groups_pruned;
        self.blocks += o.blocks;
        self.blocks_pruned += o.blocks_pruned;
        self.abandoned += o.abandoned;
        self.entries += o.entries;
        self.exact += o.exact;
        self.stable_distances += o.stable_distances;
    }
}

impl ExperienceQuery<'_> {
    /// Pruned and early-abandoned: the same result as the reference.
    /// Neighbourhoods are searched most promising first (the nearest stable grasp's, then by
    /// their whole bound), and
    /// once one has its full best entries, a neighbourhood whose best-entries sum provably
    /// exceeds that one's is abandoned: it cannot be chosen. With `settings.threads` above
    /// one, that many threads take the neighbourhoods in that order and share the best sum;
    /// the choice does not depend on which thread searched what, so the result is the same.
    pub fn query(&self, actual: &ActualGrasp) -> QueryResult {
        self.query_with_stats(actual, &mut QueryStats::default())
    }

    /// `query`, counting how much the bounds pruned (for benchmarks).
    pub fn query_with_stats(&self, actual: &ActualGrasp, stats: &mut QueryStats) -> QueryResult {
        self.for_frame(actual.contacts.len())
            .query_scaled(actual, stats)
    }

    /// `query_with_stats` with the thresholds already in Eq. 1's units.
    fn query_scaled(&self, actual: &ActualGrasp, stats: &mut QueryStats) -> QueryResult {
        let alpha = self.settings.alpha;
        let t2 = with_slack(self.settings.t2);
        let n = self.settings.best_entries as f32;
        let mut stable_distances = 0;
        let nearest = |candidates: &[usize], soa: &mut SoaContacts| {
            self.nearest_stable_pruned(candidates, soa, &mut stable_distances)
        };
        let result = self.run(actual, nearest, |searched, nearest, soa| {
            // The neighbourhoods within t2 by their whole bound: the nearest stable grasp's
            // first (its experience is the likeliest to be chosen, and an early small sum
            // abandons most others before their groups are bounded), then by bound.
            let mut order: Vec<(f32, usize)> = searched
                .iter()
                .enumerate()
                .filter_map(|(at, &i)| {
                    let bound = match self.local_range(i).is_empty() {
                        true => f32::INFINITY,
                        false => soa.record_bound(&self.data.neighbourhood_bounds(i), alpha, t2),
                    };
                    if bound > t2 {
                        stats.neighbourhoods_pruned += 1;
                        return None;
                    }
                    Some((bound, at))
                })
                .collect();
            order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            if let Some(at) = nearest.and_then(|i| order.iter().position(|o| searched[o.1] == i)) {
                order[..=at].rotate_right(1);
            }
            let best_reference = SharedSum::infinite();
            let next = AtomicUsize::new(0);
            // Takes the next neighbourhood in order until none is left. One whose n best
            // entries provably sum past the best sum so far is abandoned, first by its whole
            // bound, then by its groups' (bounded only up to what abandons it).
            let work = |soa: &mut SoaContacts, stats: &mut QueryStats| {
                let mut out = Vec::new();
                while let Some(&(bound, at)) = order.get(next.fetch_add(1, Ordering::Relaxed)) {
                    let bar = with_slack(best_reference.get());
                    if n * bound > bar {
                        stats.abandoned += 1;
                        continue;
                    }
                    let range = self.local_range(searched[at]);
                    let groups = self.bounded_groups(range.clone(), soa, (bar / n).min(t2), stats);
                    if let Some(best) =
                        self.search_neighbourhood(range, &groups, soa, &best_reference, None, stats)
                    {
                        out.push((at, best));
                    }
                }
                out
            };
            let threads = self.settings.threads.max(1);
            let searched_ranked = match order.first() {
                Some(&(_, first)) if threads > 1 => {
                    // The first neighbourhood holds most of the work (the others are mostly
                    // abandoned against it), so all threads share its groups first; then
                    // they take the other neighbourhoods, one each.
                    let range = self.local_range(searched[first]);
                    let groups = self.bounded_groups(range.clone(), soa, t2, stats);
                    let best = self.search_split(range, &groups, soa, threads, stats);
                    best_reference.offer(&best, self.settings.best_entries);
                    next.store(1, Ordering::Relaxed);
                    let mut all = on_threads(threads, soa, stats, &work);
                    all.push((first, best));
                    all
                }
                _ => work(soa, stats),
            };
            let mut found: Vec<Ranked> = vec![Vec::new(); searched.len()];
            for (at, best) in searched_ranked {
                found[at] = best;
            }
            found
        });
        stats.stable_distances += stable_distances;
        result
    }

    /// The nearest of the `candidates` stable grasps (ties: the smaller index), its exact
    /// distance computed only for those whose bound (from their pad boxes) can beat the
    /// nearest so far.
    pub(super) fn nearest_stable_pruned(
        &self,
        candidates: &[usize],
        soa: &mut SoaContacts,
        distances: &mut u64,
    ) -> Option<(f32, usize)> {
        let alpha = self.settings.alpha;
        let mut order: Vec<(f32, usize)> = candidates
            .iter()
            .map(|&i| {
                (
                    soa.record_bound(&self.data.stable_bounds(i), alpha, f32::INFINITY),
                    i,
                )
            })
            .filter(|b| b.0.is_finite())
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut nearest: Option<(f32, usize)> = None;
        for (bound, i) in order {
            let bar = nearest.map_or(f32::INFINITY, |n| with_slack(n.0));
            if bound > bar {
                break; // every one after has a larger bound
            }
            *distances += 1;
            if let Some(d) = self.stable_distance_within(i, soa, bar) {
                if nearest.is_none_or(|n| (d, i) < n) {
                    nearest = Some((d, i));
                }
            }
        }
        nearest
    }

    /// The groups of a neighbourhood's local `range` with their lower bounds (each bounded
    /// only until it passes `bar`), those within t2, best first.
    fn bounded_groups(
        &self,
        range: std::ops::Range<usize>,
        soa: &SoaContacts,
        bar: f32,
        stats: &mut QueryStats,
    ) -> Vec<(f32, usize)> {
        let alpha = self.settings.alpha;
        let t2 = with_slack(self.settings.t2);
        let (first, last) = (
            range.start / BLOCK_ENTRIES / GROUP_BLOCKS,
            (range.end - 1) / BLOCK_ENTRIES / GROUP_BLOCKS,
        );
        let mut groups: Vec<(f32, usize)> = (first..=last)
            .map(|g| (soa.record_bound(&self.data.group_bounds(g), alpha, bar), g))
            .filter(|&(bound, _)| bound <= t2)
            .collect();
        stats.groups += (last - first + 1) as u64;
        stats.groups_pruned += (last - first + 1 - groups.len()) as u64;
        groups.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        groups
    }

    /// One neighbourhood's best entries, its groups shared by `threads` threads: the same
    /// entries as one thread finds (the n smallest of the threads' own best entries).
    fn search_split(
        &self,
        range: std::ops::Range<usize>,
        groups: &[(f32, usize)],
        soa: &mut SoaContacts,
        threads: usize,
        stats: &mut QueryStats,
    ) -> Ranked {
        let split = SplitNeighbourhood {
            next_group: AtomicUsize::new(0),
            bar: SharedSum::infinite(),
        };
        // Nothing to lose against yet: this neighbourhood is searched first.
        let no_reference = SharedSum::infinite();
        let work = |soa: &mut SoaContacts, stats: &mut QueryStats| {
            let found = self.search_neighbourhood(
                range.clone(),
                groups,
                soa,
                &no_reference,
                Some(&split),
                stats,
            );
            found.unwrap_or_default()
        };
        let mut all = on_threads(threads, soa, stats, &work);
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        all.truncate(self.settings.best_entries);
        all
    }

    /// One neighbourhood's best entries (its local `range`, its `groups` with their bounds,
    /// best first), or None once it provably loses to `best_reference`. With `split`, only
    /// the groups this thread takes, and never abandoned: the groups before the current one
    /// may still be in another thread's hands, so no floor holds for what is to come.
    fn search_neighbourhood(
        &self,
        range: std::ops::Range<usize>,
        groups: &[(f32, usize)],
        soa: &mut SoaContacts,
        best_reference: &SharedSum,
        split: Option<&SplitNeighbourhood>,
        stats: &mut QueryStats,
    ) -> Option<Ranked> {
        let n = self.settings.best_entries;
        let alpha = self.settings.alpha;
        let t2 = with_slack(self.settings.t2);
        let actual_spread = soa.spread;
        let mut best = Best::new(n);
        let shared_bar = || split.map_or(f32::INFINITY, |s| s.bar.get());
        let bar_now = |best: &Best| {
            best.bar()
                .min(with_slack(best_reference.get()))
                .min(t2)
                .min(shared_bar())
        };
        // Every entry still to come is at least `floor` away, so the final best entries are
        // at least the best so far capped at `floor`, padded with `floor`: if even that sum
        // exceeds the best so far, this neighbourhood loses.
        let loses = |best: &Best, floor: f32| {
            let have: f32 = best.items.iter().map(|e| e.0.min(floor)).sum();
            let to_come = n.saturating_sub(best.items.len()) as f32 * floor;
            have + to_come > with_slack(best_reference.get())
        };
        let mut blocks: Vec<(f32, usize)> = Vec::with_capacity(GROUP_BLOCKS);
        let mut own_next = 0;
        let mut take = || match split {
            Some(s) => s.next_group.fetch_add(1, Ordering::Relaxed),
            None => {
                own_next += 1;
                own_next - 1
            }
        };
        while let Some(&(bound, group)) = groups.get(take()) {
            if split.is_none() && loses(&best, bound) {
                stats.abandoned += 1;
                return None;
            }
            if bound > bar_now(&best) {
                stats.groups_pruned += 1;
                continue;
            }
            blocks.clear();
            blocks.extend(
                ((group * GROUP_BLOCKS).max(range.start / BLOCK_ENTRIES)
                    ..((group + 1) * GROUP_BLOCKS).min(range.end.div_ceil(BLOCK_ENTRIES)))
                    .map(|b| {
                        let bound =
                            soa.record_bound(&self.data.block_bounds(b), alpha, bar_now(&best));
                        (bound, b)
                    }),
            );
            stats.blocks += blocks.len() as u64;
            blocks.sort_by(|a, b| a.0.total_cmp(&b.0));
            for &(bound, block) in &blocks {
                if bound > bar_now(&best) {
                    stats.blocks_pruned += 1;
                    continue;
                }
                let first = (block * BLOCK_ENTRIES).max(range.start);
                let last = ((block + 1) * BLOCK_ENTRIES).min(range.end);
                for j in first..last {
                    let contacts = self.data.entry_contacts(j);
                    if contacts.is_empty() {
                        continue; // infinitely far from a grasp with contacts
                    }
                    let bar = bar_now(&best);
                    let base = alpha * (actual_spread - self.entry_spread(j)).abs();
                    if base > bar {
                        continue;
                    }
                    stats.entries += 1;
                    let (boxes, counts) = self.data.entry_pad_bounds(j);
                    let (bound, term_a_floor) =
                        soa.chamfer_bound(&boxes, &counts, contacts.len() / 3, bar - base);
                    if base + bound > bar {
                        continue;
                    }
                    stats.exact += 1;
                    if let Some(d) = soa.distance_within(base, contacts, bar, term_a_floor) {
                        if d <= self.settings.t2 {
                            best.offer(d, j);
                            if let Some(s) = split {
                                s.bar.lower_to(best.bar());
                            }
                        }
                    }
                }
            }
        }
        // A thread's share of a split neighbourhood is not the neighbourhood's sum.
        if split.is_none() {
            best_reference.offer(&best.items, n);
        }
        Some(best.items)
    }
}

/// `work` on `threads` threads (this one and `threads - 1` helpers, each with its own copy of
/// the actual grasp's scratch), their findings and statistics gathered.
fn on_threads<T: Send>(
    threads: usize,
    soa: &mut SoaContacts,
    stats: &mut QueryStats,
    work: &(impl Fn(&mut SoaContacts, &mut QueryStats) -> Vec<T> + Sync),
) -> Vec<T> {
    std::thread::scope(|scope| {
        let helpers: Vec<_> = (1..threads)
            .map(|_| {
                let mut soa = soa.clone();
                scope.spawn(move || {
                    let mut stats = QueryStats::default();
                    (work(&mut soa, &mut stats), stats)
                })
            })
            .collect();
        let mut all = work(soa, stats);
        for h in helpers {
            match h.join() {
                Ok((found, theirs)) => {
                    all.extend(found);
                    stats.add(&theirs);
                }
                Err(panic) => std::panic::resume_unwind(panic),
            }
        }
        all
    })
}
