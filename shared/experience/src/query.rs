//! The paper's query: the grasp distance of Eq. 1, Algorithm 1 over the memory-mapped
//! database, and the decisions of Fig. 2.
//!
//! Eq. 1: `D = alpha |s1 - s2| + 1/2 sum_m min_n |c1_m - c2_n| + 1/2 sum_n min_m |c2_n - c1_m|`
//! over contact positions, with the spread as the selected DOF. When exactly one side has no
//! contacts, D is infinite: no contact set is similar to none. An actual grasp without
//! contacts has no similar experience at all, whatever the database holds.
//!
//! Local entries farther than t2 are not similar experience: a neighbourhood's reference
//! distance sums its best (up to `best_entries`) entries within t2, and one with fewer such
//! entries ranks after every full one. This is also what lets the search prune hard.
//!
//! Two implementations share the same arithmetic for every distance they finish, so they
//! agree bit for bit: `reference` computes every distance and sorts; `fast` skips entries
//! whose lower bound (exact spread term + contact-to-box distances) cannot beat the current
//! best, and abandons a distance as soon as its partial sum does. D is not a metric: no
//! bound here uses the triangle inequality, only that a nearest-neighbour distance is at
//! least the distance to the neighbour set's bounding box.

use crate::reader::F32;
use crate::schema::{pad_bounds, ArchivedExperienceData, BLOCK_ENTRIES, PADS, PAD_BOUNDS_LEN};
use nalgebra::{Matrix4, Quaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Parameters of the query (the paper's defaults).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QuerySettings {
    /// Weight of the spread term, per radian (alpha = 100: 0.01 rad counts as 1 mm).
    pub alpha: f32,
    /// Nearest stable grasps whose local experience is searched (more than there are: all).
    pub k: usize,
    /// Best local entries that make the reference distance and the adjustment.
    pub best_entries: usize,
    /// Below this distance to a stable grasp, the grasp is close enough to experience.
    pub t1: f32,
    /// Above this distance to all experience, there is no similar experience.
    pub t2: f32,
}

impl Default for QuerySettings {
    fn default() -> Self {
        QuerySettings {
            alpha: 100.0,
            // Every stable grasp of the default database (56). The k nearest by Eq. 1 to the
            // stable grasps alone miss the right neighbourhood when the pose error is large
            // (the distance to a stable grasp grows with the error): with k = 10, half the
            // primitive trials of `eval-adjust` found no similar experience; with all 56,
            // 9%. It costs query time: see bench/README.md.
            k: 56,
            best_entries: 5,
            t1: 10.0,
            t2: 30.0,
        }
    }
}

/// What the query decides (the paper's Fig. 2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Decision {
    /// Closer than t1 to a stable grasp: treat as stable.
    CloseEnough,
    /// Adjust the hand by the synthesised adjustment.
    Adjust,
    /// Farther than t2 from all experience: explore the local geometry.
    NoSimilarExperience,
}

/// The grasp as the hand felt it: spread (the selected DOF), tactile contact positions in
/// the hand frame (mm), and the tactile cell of each contact (which tells its pad).
#[derive(Clone, Copy, Debug)]
pub struct ActualGrasp<'a> {
    pub spread: f32,
    pub contacts: &'a [[f32; 3]],
    pub cells: &'a [u8],
}

/// A hand adjustment <p, o, s> in the hand frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Adjustment {
    pub position_mm: Vector3<f32>,
    pub orientation: UnitQuaternion<f32>,
    pub spread_rad: f32,
}

impl Adjustment {
    pub fn identity() -> Self {
        Adjustment {
            position_mm: Vector3::zeros(),
            orientation: UnitQuaternion::identity(),
            spread_rad: 0.0,
        }
    }
}

/// The answer to one query.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct QueryResult {
    pub decision: Decision,
    /// Distance to the nearest stable grasp.
    pub nearest_stable_distance: f32,
    /// The nearest distance to any experience searched (stable grasps and local entries).
    pub nearest_distance: f32,
    /// The k nearest stable grasps, (index, distance), nearest first.
    pub neighbours: Vec<(usize, f32)>,
    /// The stable grasp in whose neighbourhood the grasp is best located.
    pub chosen_stable: Option<usize>,
    /// Sum of the best entries' distances in that neighbourhood.
    pub reference_distance: f32,
    /// Its best local entries, (entry index, distance), nearest first.
    pub best_entries: Vec<(usize, f32)>,
    /// The synthesised adjustment (identity unless the decision is `Adjust`).
    pub adjustment: Adjustment,
}

/// Both terms of the chamfer part of Eq. 1, by plain loops: the reference arithmetic.
fn chamfer(a: &[[f32; 3]], b: &[F32]) -> f32 {
    let n = b.len() / 3;
    let point = |j: usize| {
        [
            b[3 * j].to_native(),
            b[3 * j + 1].to_native(),
            b[3 * j + 2].to_native(),
        ]
    };
    let d2 = |p: &[f32; 3], q: &[f32; 3]| {
        let (dx, dy, dz) = (p[0] - q[0], p[1] - q[1], p[2] - q[2]);
        dx * dx + dy * dy + dz * dz
    };
    let mut term_a = 0.0f32;
    for p in a {
        let mut best = f32::INFINITY;
        for j in 0..n {
            best = best.min(d2(p, &point(j)));
        }
        term_a += best.sqrt();
    }
    let mut term_b = 0.0f32;
    for j in 0..n {
        let q = point(j);
        let mut best = f32::INFINITY;
        for p in a {
            best = best.min(d2(p, &q));
        }
        term_b += best.sqrt();
    }
    0.5 * term_a + 0.5 * term_b
}

/// Eq. 1 between an actual grasp and a stored one (spread, flat x, y, z contacts).
pub fn grasp_distance(alpha: f32, actual: &ActualGrasp, spread: f32, contacts: &[F32]) -> f32 {
    match (actual.contacts.is_empty(), contacts.is_empty()) {
        (true, true) => return alpha * (actual.spread - spread).abs(),
        (true, false) | (false, true) => return f32::INFINITY,
        _ => {}
    }
    alpha * (actual.spread - spread).abs() + chamfer(actual.contacts, contacts)
}

/// Distance from a point to a box (0 inside; infinite for an empty box).
fn point_box(p: [f32; 3], b: &[f32]) -> f32 {
    let gap = |v: f32, lo: f32, hi: f32| (lo - v).max(v - hi).max(0.0);
    let (gx, gy, gz) = (
        gap(p[0], b[0], b[3]),
        gap(p[1], b[1], b[4]),
        gap(p[2], b[2], b[5]),
    );
    (gx * gx + gy * gy + gz * gz).sqrt()
}

/// Distance between two boxes (0 when they overlap).
fn box_box(a: &[f32], b: &[f32]) -> f32 {
    let gap = |k: usize| (a[k] - b[k + 3]).max(b[k] - a[k + 3]).max(0.0);
    let (gx, gy, gz) = (gap(0), gap(1), gap(2));
    (gx * gx + gy * gy + gz * gz).sqrt()
}

/// The actual grasp's contacts as structure of arrays, with its pad boxes, for the fast path.
struct SoaContacts {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    pad_boxes: [f32; PAD_BOUNDS_LEN],
    pad_counts: [u8; PADS],
    /// Per contact, the running minimum squared distance (scratch).
    row_min: Vec<f32>,
}

impl SoaContacts {
    fn new(actual: &ActualGrasp) -> Self {
        let (pad_boxes, pad_counts) = pad_bounds(actual.contacts, actual.cells);
        SoaContacts {
            x: actual.contacts.iter().map(|c| c[0]).collect(),
            y: actual.contacts.iter().map(|c| c[1]).collect(),
            z: actual.contacts.iter().map(|c| c[2]).collect(),
            pad_boxes,
            pad_counts,
            row_min: vec![0.0; actual.contacts.len()],
        }
    }

    /// A cheaper, looser bound of the chamfer part from pad boxes alone: every contact on
    /// a pad is at least as far from the other side as that pad's box is from the other
    /// side's nearest (non-empty) pad box. `counts` weigh the other side's pads: an entry's
    /// own counts, or a block's fewest.
    fn pad_bound(&self, boxes: &[f32; PAD_BOUNDS_LEN], counts: &[u8; PADS]) -> f32 {
        // Squared gaps between every actual pad box and every other box (inf when empty).
        let mut gap2 = [[f32::INFINITY; PADS]; PADS];
        for (p, row) in gap2.iter_mut().enumerate() {
            if self.pad_counts[p] == 0 {
                continue;
            }
            let a = &self.pad_boxes[6 * p..6 * p + 6];
            for (q, g) in row.iter_mut().enumerate() {
                let b = &boxes[6 * q..6 * q + 6];
                let (gx, gy, gz) = (
                    (a[0] - b[3]).max(b[0] - a[3]).max(0.0),
                    (a[1] - b[4]).max(b[1] - a[4]).max(0.0),
                    (a[2] - b[5]).max(b[2] - a[5]).max(0.0),
                );
                *g = gx * gx + gy * gy + gz * gz;
            }
        }
        let mut sum = 0.0;
        for p in 0..PADS {
            if self.pad_counts[p] > 0 {
                let best = gap2[p].iter().copied().fold(f32::INFINITY, f32::min);
                sum += self.pad_counts[p] as f32 * best.sqrt();
            }
            if counts[p] > 0 {
                let best = (0..PADS).map(|a| gap2[a][p]).fold(f32::INFINITY, f32::min);
                sum += counts[p] as f32 * best.sqrt();
            }
        }
        0.5 * sum
    }

    /// Lower bound of the whole chamfer part. Every nearest neighbour of an actual contact
    /// lies in one of the entry's pad boxes; every entry contact on pad p has its nearest
    /// actual contact in one of the actual's pad boxes.
    fn chamfer_bound(&self, boxes: &[f32; PAD_BOUNDS_LEN], counts: &[u8; PADS]) -> f32 {
        let mut term_a = 0.0;
        for m in 0..self.x.len() {
            let p = [self.x[m], self.y[m], self.z[m]];
            let mut best = f32::INFINITY;
            // Every pad that holds contacts (for a block: in any of its entries, so by the
            // box, not by the fewest count).
            for q in (0..PADS).filter(|&q| boxes[6 * q] <= boxes[6 * q + 3]) {
                best = best.min(point_box(p, &boxes[6 * q..6 * q + 6]));
            }
            term_a += best;
        }
        let mut term_b = 0.0;
        for q in (0..PADS).filter(|&q| counts[q] > 0) {
            let mut best = f32::INFINITY;
            for p in (0..PADS).filter(|&p| self.pad_counts[p] > 0) {
                best = best.min(box_box(
                    &boxes[6 * q..6 * q + 6],
                    &self.pad_boxes[6 * p..6 * p + 6],
                ));
            }
            term_b += counts[q] as f32 * best;
        }
        0.5 * term_a + 0.5 * term_b
    }

    /// The exact distance with the reference arithmetic, or None once it is sure to exceed
    /// `bound` (`base` is the spread term).
    fn distance_within(&mut self, base: f32, b: &[F32], bound: f32) -> Option<f32> {
        let n = b.len() / 3;
        self.row_min.iter_mut().for_each(|r| *r = f32::INFINITY);
        let mut term_b = 0.0f32;
        for j in 0..n {
            let (qx, qy, qz) = (
                b[3 * j].to_native(),
                b[3 * j + 1].to_native(),
                b[3 * j + 2].to_native(),
            );
            let mut best = f32::INFINITY;
            for m in 0..self.x.len() {
                let (dx, dy, dz) = (self.x[m] - qx, self.y[m] - qy, self.z[m] - qz);
                let d2 = dx * dx + dy * dy + dz * dz;
                best = best.min(d2);
                self.row_min[m] = self.row_min[m].min(d2);
            }
            term_b += best.sqrt();
            if base + 0.5 * term_b > bound {
                return None;
            }
        }
        let mut term_a = 0.0f32;
        for r in &self.row_min {
            term_a += r.sqrt();
        }
        Some(base + (0.5 * term_a + 0.5 * term_b))
    }
}

/// (distance, index) pairs, nearest first.
type Ranked = Vec<(f32, usize)>;

/// A bar loosened by the rounding the lower bounds may carry.
fn with_slack(d: f32) -> f32 {
    d + d.abs() * 1e-5 + 1e-5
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

fn sorted_n(mut all: Vec<(f32, usize)>, n: usize) -> Vec<(f32, usize)> {
    all.retain(|(d, _)| d.is_finite());
    all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    all.truncate(n);
    all
}

/// Weighted average of adjustments (weights need not be normalised): positions and spreads
/// by weighted mean, orientations by the eigenvector method (Markley et al., 2007): the
/// unit quaternion maximising `sum w_i (q . q_i)^2`, the principal eigenvector of
/// `sum w_i q_i q_i^T`, which is sign-invariant and lies on the geodesic for two rotations.
pub fn weighted_average(items: &[(f32, [f32; 8])]) -> Adjustment {
    let total: f64 = items.iter().map(|(w, _)| *w as f64).sum();
    if items.is_empty() || total <= 0.0 {
        return Adjustment::identity();
    }
    let mut position = Vector3::<f64>::zeros();
    let mut spread = 0.0f64;
    let mut m = Matrix4::<f64>::zeros();
    for (w, a) in items {
        let w = *w as f64 / total;
        position += Vector3::new(a[0] as f64, a[1] as f64, a[2] as f64) * w;
        spread += a[7] as f64 * w;
        let q = nalgebra::Vector4::new(a[3] as f64, a[4] as f64, a[5] as f64, a[6] as f64);
        let q = q / q.norm().max(1e-12);
        m += q * q.transpose() * w;
    }
    let eigen = m.symmetric_eigen();
    let (best, _) = eigen
        .eigenvalues
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .expect("four eigenvalues");
    let v = eigen.eigenvectors.column(best);
    // Keep w >= 0 so that equal inputs give back the same quaternion, not its negative.
    let sign = if v[0] < 0.0 { -1.0 } else { 1.0 };
    let q = Quaternion::new(v[0] * sign, v[1] * sign, v[2] * sign, v[3] * sign);
    Adjustment {
        position_mm: position.cast::<f32>(),
        orientation: UnitQuaternion::from_quaternion(q.cast::<f32>()),
        spread_rad: spread as f32,
    }
}

/// Weight of an entry at distance `d`: inverse distance, so the nearest entries dominate and
/// an exact match (d = 0) decides alone. The floor (0.01, a hundredth of a mm) keeps it finite.
pub fn entry_weight(d: f32) -> f32 {
    1.0 / d.max(0.01)
}

/// Algorithm 1 over an open database.
#[derive(Clone, Copy)]
pub struct ExperienceQuery<'db> {
    pub data: &'db ArchivedExperienceData,
    pub settings: QuerySettings,
}

impl std::fmt::Debug for ExperienceQuery<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ExperienceQuery")
            .field("stable_grasps", &self.data.stable.len())
            .field("settings", &self.settings)
            .finish()
    }
}

impl<'db> ExperienceQuery<'db> {
    pub fn new(data: &'db ArchivedExperienceData, settings: QuerySettings) -> Self {
        ExperienceQuery { data, settings }
    }

    fn stable_spread(&self, i: usize) -> f32 {
        self.data.stable[i].joints[0].to_native()
    }

    fn entry_spread(&self, j: usize) -> f32 {
        self.data.local_joints[j * crate::schema::JOINTS].to_native()
    }

    /// The k nearest stable grasps (shared by both paths: 56 distances, no pruning needed).
    fn neighbours(&self, actual: &ActualGrasp) -> Vec<(f32, usize)> {
        let all = (0..self.data.stable.len())
            .map(|i| {
                let d = grasp_distance(
                    self.settings.alpha,
                    actual,
                    self.stable_spread(i),
                    self.data.stable_contacts_of(i),
                );
                (d, i)
            })
            .collect();
        sorted_n(all, self.settings.k)
    }

    fn local_range(&self, i: usize) -> std::ops::Range<usize> {
        let s = &self.data.stable[i];
        let start = s.local_start.to_native() as usize;
        start..start + s.local_count.to_native() as usize
    }

    /// Every distance, sorted: the plain reference kept for tests.
    pub fn query_reference(&self, actual: &ActualGrasp) -> QueryResult {
        self.run(actual, |i| {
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
    }

    /// Pruned and early-abandoned: same neighbours and adjustment as the reference.
    /// Besides each neighbourhood's own fifth-best distance, an entry farther than the best
    /// reference distance found so far cannot matter: every entry of a winning neighbourhood
    /// is within its sum.
    /// The bounds the fast path computes for entry `j`, and its exact distance: (block pad
    /// bound, block chamfer bound, entry pad bound, entry chamfer bound, exact). For tests.
    pub fn bounds_of(&self, actual: &ActualGrasp, j: usize) -> [f32; 5] {
        let soa = SoaContacts::new(actual);
        let (bb, bc, bs) = self.data.block_bounds(j / BLOCK_ENTRIES);
        let gap = (bs[0] - actual.spread).max(actual.spread - bs[1]).max(0.0) * self.settings.alpha;
        let (eb, ec) = self.data.entry_pad_bounds(j);
        let base = self.settings.alpha * (actual.spread - self.entry_spread(j)).abs();
        [
            gap + soa.pad_bound(&bb, &bc),
            gap + soa.chamfer_bound(&bb, &bc),
            base + soa.pad_bound(&eb, &ec),
            base + soa.chamfer_bound(&eb, &ec),
            grasp_distance(
                self.settings.alpha,
                actual,
                self.entry_spread(j),
                self.data.entry_contacts(j),
            ),
        ]
    }

    pub fn query(&self, actual: &ActualGrasp) -> QueryResult {
        let mut soa = SoaContacts::new(actual);
        let mut best_reference = f32::INFINITY;
        let n = self.settings.best_entries;
        let alpha = self.settings.alpha;
        self.run(actual, |i| {
            let mut best = Best::new(n);
            let range = self.local_range(i);
            if range.is_empty() {
                return best.items;
            }
            let bar_now = |best: &Best| {
                best.bar()
                    .min(with_slack(best_reference))
                    .min(with_slack(self.settings.t2))
            };
            // Blocks of neighbouring grid entries first: skip a block whose bound fails.
            for block in range.start / BLOCK_ENTRIES..=(range.end - 1) / BLOCK_ENTRIES {
                let (boxes, min_counts, spreads) = self.data.block_bounds(block);
                if (0..PADS).all(|q| boxes[6 * q] > boxes[6 * q + 3]) {
                    continue; // every pad box empty: no entry of the block has contacts
                }
                let bar = bar_now(&best);
                let spread_gap = (spreads[0] - actual.spread)
                    .max(actual.spread - spreads[1])
                    .max(0.0);
                let base = alpha * spread_gap;
                if base + soa.pad_bound(&boxes, &min_counts) > bar
                    || base + soa.chamfer_bound(&boxes, &min_counts) > bar
                {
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
                    let base = alpha * (actual.spread - self.entry_spread(j)).abs();
                    if base > bar {
                        continue;
                    }
                    let (boxes, counts) = self.data.entry_pad_bounds(j);
                    if base + soa.pad_bound(&boxes, &counts) > bar {
                        continue;
                    }
                    if base + soa.chamfer_bound(&boxes, &counts) > bar {
                        continue;
                    }
                    if let Some(d) = soa.distance_within(base, contacts, bar) {
                        if d <= self.settings.t2 {
                            best.offer(d, j);
                        }
                    }
                }
            }
            if best.items.len() == n {
                best_reference = best_reference.min(best.items.iter().map(|e| e.0).sum());
            }
            best.items
        })
    }

    fn run(
        &self,
        actual: &ActualGrasp,
        best_in: impl FnMut(usize) -> Vec<(f32, usize)>,
    ) -> QueryResult {
        let s = self.settings;
        let no_experience = |nearest_stable: f32, neighbours: Vec<(usize, f32)>| QueryResult {
            decision: Decision::NoSimilarExperience,
            nearest_stable_distance: nearest_stable,
            nearest_distance: nearest_stable,
            neighbours,
            chosen_stable: None,
            reference_distance: f32::INFINITY,
            best_entries: Vec::new(),
            adjustment: Adjustment::identity(),
        };
        if actual.contacts.is_empty() {
            return no_experience(f32::INFINITY, Vec::new());
        }
        let neighbours = self.neighbours(actual);
        let listed: Vec<(usize, f32)> = neighbours.iter().map(|&(d, i)| (i, d)).collect();
        let nearest_stable = neighbours.first().map_or(f32::INFINITY, |n| n.0);
        let mut best_in = best_in;
        // (reference distance, stable grasp, its best entries)
        let mut chosen: Option<(f32, usize, Ranked)> = None;
        let mut nearest_entry = f32::INFINITY;
        for &(_, i) in &neighbours {
            let entries = best_in(i);
            if entries.is_empty() {
                continue;
            }
            nearest_entry = nearest_entry.min(entries[0].0);
            let reference: f32 = entries.iter().map(|e| e.0).sum();
            // A neighbourhood with fewer usable entries (the rest have no contacts) ranks
            // after every full one; among equals, the smaller sum wins, then the nearer.
            let missing = s.best_entries - entries.len();
            let better = chosen
                .as_ref()
                .is_none_or(|(r, _, e)| (missing, reference) < (s.best_entries - e.len(), *r));
            if better {
                chosen = Some((reference, i, entries));
            }
        }
        let nearest = nearest_stable.min(nearest_entry);
        let Some((reference, stable, entries)) = chosen else {
            return no_experience(nearest_stable, listed);
        };
        let decision = if nearest_stable < s.t1 {
            Decision::CloseEnough
        } else if nearest > s.t2 {
            Decision::NoSimilarExperience
        } else {
            Decision::Adjust
        };
        let adjustment = match decision {
            Decision::Adjust => weighted_average(
                &entries
                    .iter()
                    .map(|&(d, j)| (entry_weight(d), self.data.entry_adjustment(j)))
                    .collect::<Vec<_>>(),
            ),
            _ => Adjustment::identity(),
        };
        QueryResult {
            decision,
            nearest_stable_distance: nearest_stable,
            nearest_distance: nearest,
            neighbours: listed,
            chosen_stable: Some(stable),
            reference_distance: reference,
            best_entries: entries.iter().map(|&(d, j)| (j, d)).collect(),
            adjustment,
        }
    }
}
