//! How tight the fast path's lower bounds are: per level (neighbourhood, group, block,
//! entry) each record's bound against the nearest exact distance inside it. A diagnostic
//! (`bench query-profile --tightness`), for choosing where a better bound would pay: a bound
//! far below the distance it bounds lets the search look inside records it could skip.

use super::{grasp_distance, ActualGrasp, ExperienceQuery, SoaContacts};
use crate::schema::{BLOCK_ENTRIES, GROUP_BLOCKS};

/// A level of the fast path's bounds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BoundLevel {
    Neighbourhood,
    Group,
    Block,
    Entry,
}

/// One record's lower bound and the nearest exact distance of the entries it covers (in the
/// neighbourhoods searched; infinite when none has contacts).
#[derive(Clone, Copy, Debug)]
pub struct BoundTightness {
    pub level: BoundLevel,
    pub bound: f32,
    pub nearest: f32,
}

impl ExperienceQuery<'_> {
    /// Every record of the neighbourhoods the query searches, with its bound and the nearest
    /// distance inside it (every distance computed: slow on purpose). A group straddling two
    /// neighbourhoods counts the entries of the one at hand.
    pub fn bound_tightness(&self, actual: &ActualGrasp) -> Vec<BoundTightness> {
        let query = self.for_frame(actual.contacts.len());
        let alpha = query.settings.alpha;
        let mut soa = SoaContacts::new(actual);
        let (searched, _) = query.searched_stable(actual, &mut soa, |candidates, soa| {
            query.nearest_stable_pruned(candidates, soa, &mut 0)
        });
        let unbounded = f32::INFINITY;
        let mut out = Vec::new();
        for i in searched {
            let range = query.local_range(i);
            if range.is_empty() {
                continue;
            }
            let exact: Vec<f32> = range
                .clone()
                .map(|j| {
                    let contacts = query.data.entry_contacts(j);
                    grasp_distance(alpha, actual, query.entry_spread(j), contacts)
                })
                .collect();
            let nearest_in = |entries: std::ops::Range<usize>| {
                let (a, b) = (entries.start.max(range.start), entries.end.min(range.end));
                exact[a - range.start..b.max(a) - range.start]
                    .iter()
                    .copied()
                    .fold(f32::INFINITY, f32::min)
            };
            let mut push = |level, bound, nearest| {
                out.push(BoundTightness {
                    level,
                    bound,
                    nearest,
                })
            };
            let bounds = query.data.neighbourhood_bounds(i);
            let bound = soa.record_bound(&bounds, alpha, unbounded);
            push(BoundLevel::Neighbourhood, bound, nearest_in(range.clone()));
            let blocks = range.start / BLOCK_ENTRIES..(range.end - 1) / BLOCK_ENTRIES + 1;
            let groups = blocks.start / GROUP_BLOCKS..(blocks.end - 1) / GROUP_BLOCKS + 1;
            let group_entries = BLOCK_ENTRIES * GROUP_BLOCKS;
            for g in groups {
                let bound = soa.record_bound(&query.data.group_bounds(g), alpha, unbounded);
                let nearest = nearest_in(g * group_entries..(g + 1) * group_entries);
                push(BoundLevel::Group, bound, nearest);
            }
            for b in blocks {
                let bound = soa.record_bound(&query.data.block_bounds(b), alpha, unbounded);
                let nearest = nearest_in(b * BLOCK_ENTRIES..(b + 1) * BLOCK_ENTRIES);
                push(BoundLevel::Block, bound, nearest);
            }
            for j in range.clone() {
                let contacts = query.data.entry_contacts(j);
                if contacts.is_empty() {
                    continue;
                }
                let (boxes, counts) = query.data.entry_pad_bounds(j);
                let base = alpha * (actual.spread - query.entry_spread(j)).abs();
                let (chamfer, _) =
                    soa.chamfer_bound(&boxes, &counts, contacts.len() / 3, unbounded);
                push(BoundLevel::Entry, base + chamfer, exact[j - range.start]);
            }
        }
        out
    }
}
