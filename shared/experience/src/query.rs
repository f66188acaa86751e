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
//! agree bit for bit: `reference` computes every distance and sorts; `fast` skips records
//! (neighbourhoods, groups, blocks, entries) whose lower bound (exact spread term + gaps
//! between contacts and pad boxes) cannot beat the current best, and abandons a distance as
//! soon as its partial sum does. D is not a metric: no bound here uses the triangle
//! inequality, only that the distance between two points is at least the gap between boxes
//! that contain them.

use crate::reader::F32;
use crate::schema::{
    pad_bounds, ArchivedExperienceData, BLOCK_ENTRIES, GROUP_BLOCKS, PADS, PAD_BOUNDS_LEN,
};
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

/// `f32::min` for inputs that are never NaN (contacts are finite, empty boxes are +-inf):
/// a plain comparison, which compiles to one instruction and lets the loops vectorise.
/// Exact, like `f32::min`, so the paths still agree bit for bit.
#[inline(always)]
fn min_no_nan(a: f32, b: f32) -> f32 {
    if b < a {
        b
    } else {
        a
    }
}

#[inline(always)]
fn max_no_nan(a: f32, b: f32) -> f32 {
    if b > a {
        b
    } else {
        a
    }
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
            best = min_no_nan(best, d2(p, &point(j)));
        }
        term_a += best.sqrt();
    }
    let mut term_b = 0.0f32;
    for j in 0..n {
        let q = point(j);
        let mut best = f32::INFINITY;
        for p in a {
            best = min_no_nan(best, d2(p, &q));
        }
        term_b += best.sqrt();
    }
    0.5 * term_a + 0.5 * term_b
}

/// The squared distance from `p` to the nearest of the points (xs, ys, zs): four points
/// side by side, each lane with its own minimum (exact in any order, so the reference's
/// result bit for bit), so that the loop vectorises.
fn nearest_squared(xs: &[f32], ys: &[f32], zs: &[f32], p: (f32, f32, f32)) -> f32 {
    const LANES: usize = 4;
    let min = min_no_nan;
    let d2 = |x: f32, y: f32, z: f32| {
        let (dx, dy, dz) = (p.0 - x, p.1 - y, p.2 - z);
        dx * dx + dy * dy + dz * dz
    };
    let (x4, rx) = xs.as_chunks::<LANES>();
    let (y4, ry) = ys.as_chunks::<LANES>();
    let (z4, rz) = zs.as_chunks::<LANES>();
    let mut lanes = [f32::INFINITY; LANES];
    for ((x, y), z) in x4.iter().zip(y4).zip(z4) {
        for l in 0..LANES {
            lanes[l] = min(lanes[l], d2(x[l], y[l], z[l]));
        }
    }
    let mut best = min(min(lanes[0], lanes[1]), min(lanes[2], lanes[3]));
    for ((&x, &y), &z) in rx.iter().zip(ry).zip(rz) {
        best = min(best, d2(x, y, z));
    }
    best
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

/// A block's or group's bounds: union pad boxes, fewest contacts per pad, spread range.
type RecordBounds = ([f32; PAD_BOUNDS_LEN], [u8; PADS], [f32; 2]);

/// The actual grasp's contacts as structure of arrays, with its pad boxes, for the fast path.
struct SoaContacts {
    spread: f32,
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    pad_boxes: [f32; PAD_BOUNDS_LEN],
    pad_counts: [u8; PADS],
    /// The other side's contacts as x, y, z arrays (scratch).
    stored: [Vec<f32>; 3],
}

impl SoaContacts {
    fn new(actual: &ActualGrasp) -> Self {
        let (pad_boxes, pad_counts) = pad_bounds(actual.contacts, actual.cells);
        SoaContacts {
            spread: actual.spread,
            x: actual.contacts.iter().map(|c| c[0]).collect(),
            y: actual.contacts.iter().map(|c| c[1]).collect(),
            z: actual.contacts.iter().map(|c| c[2]).collect(),
            pad_boxes,
            pad_counts,
            stored: Default::default(),
        }
    }

    /// A lower bound of the distance to every entry of a block or group (infinite when no
    /// entry has contacts), cut short once it exceeds `bar`.
    fn record_bound(&self, bounds: &RecordBounds, alpha: f32, bar: f32) -> f32 {
        let (boxes, min_counts, spreads) = bounds;
        if (0..PADS).all(|q| boxes[6 * q] > boxes[6 * q + 3]) {
            return f32::INFINITY; // every pad box empty: no entry has contacts
        }
        let spread_gap = (spreads[0] - self.spread)
            .max(self.spread - spreads[1])
            .max(0.0);
        let base = alpha * spread_gap;
        if base > bar {
            return base;
        }
        base + self.chamfer_bound(boxes, min_counts, bar - base).0
    }

    /// The bound from box-to-box gaps alone (no loop over contacts): each actual
    /// pad's contacts are at least its box's gap from the nearest other box, and each other
    /// box's contacts at least the gap from the nearest actual pad box. Returns it with its
    /// second term.
    fn box_gaps_bound(
        &self,
        lo: &[[f32; PADS]; 3],
        hi: &[[f32; PADS]; 3],
        counts: &[u8; PADS],
    ) -> (f32, f32) {
        let (max, min) = (max_no_nan, min_no_nan);
        let mut column_min = [f32::INFINITY; PADS];
        let mut by_pads = 0.0;
        for p in 0..PADS {
            let a = &self.pad_boxes[6 * p..6 * p + 6];
            let mut row_min = f32::INFINITY;
            for q in 0..PADS {
                let gx = max(max(a[0] - hi[0][q], lo[0][q] - a[3]), 0.0);
                let gy = max(max(a[1] - hi[1][q], lo[1][q] - a[4]), 0.0);
                let gz = max(max(a[2] - hi[2][q], lo[2][q] - a[5]), 0.0);
                let g2 = gx * gx + gy * gy + gz * gz;
                column_min[q] = min(column_min[q], g2);
                row_min = min(row_min, g2);
            }
            if self.pad_counts[p] > 0 {
                by_pads += self.pad_counts[p] as f32 * row_min.sqrt();
            }
        }
        let mut term_b = 0.0;
        for q in (0..PADS).filter(|&q| counts[q] > 0) {
            term_b += counts[q] as f32 * column_min[q].sqrt();
        }
        (0.5 * by_pads + 0.5 * term_b, term_b)
    }

    /// Lower bound of the chamfer part against contacts known only by their pad boxes and
    /// (at least) these counts per pad, cut short once it exceeds `bar`. Every nearest
    /// neighbour of an actual contact lies in one of the other side's boxes; every other
    /// contact in box q is at least as far from its nearest actual contact as the box is
    /// from the nearest actual contact (or actual pad box).
    /// Empty boxes (min +inf, max -inf) give infinite gaps, so they never are the nearest.
    /// First the cheap bound from box-to-box gaps alone (no loop over contacts), then the
    /// per-contact one.
    /// Also returns the per-contact sum on its own (0 when cut short anywhere): a floor of
    /// the first chamfer term that `distance_within` abandons with.
    fn chamfer_bound(
        &self,
        boxes: &[f32; PAD_BOUNDS_LEN],
        counts: &[u8; PADS],
        bar: f32,
    ) -> (f32, f32) {
        // The other side's boxes transposed (per axis, per pad), so that the inner loops run
        // over its four pads side by side.
        let lo: [[f32; PADS]; 3] =
            std::array::from_fn(|k| std::array::from_fn(|q| boxes[6 * q + k]));
        let hi: [[f32; PADS]; 3] =
            std::array::from_fn(|k| std::array::from_fn(|q| boxes[6 * q + 3 + k]));
        let (max, min) = (max_no_nan, min_no_nan);
        let (cheap, term_b) = self.box_gaps_bound(&lo, &hi, counts);
        if cheap > bar {
            return (cheap, 0.0);
        }
        // Stops as soon as the partial sum exceeds the bar: most records are pruned.
        let stop = 2.0 * bar - term_b;
        // Per other box, its nearest actual contact: a second term at least as tight as the
        // one by actual pad boxes.
        let mut box_nearest = [f32::INFINITY; PADS];
        let mut term_a = 0.0;
        for m in 0..self.x.len() {
            let (x, y, z) = (self.x[m], self.y[m], self.z[m]);
            let mut best = f32::INFINITY;
            for q in 0..PADS {
                let gx = max(max(lo[0][q] - x, x - hi[0][q]), 0.0);
                let gy = max(max(lo[1][q] - y, y - hi[1][q]), 0.0);
                let gz = max(max(lo[2][q] - z, z - hi[2][q]), 0.0);
                let g2 = gx * gx + gy * gy + gz * gz;
                best = min(best, g2);
                box_nearest[q] = min(box_nearest[q], g2);
            }
            term_a += best.sqrt();
            if term_a > stop {
                return (cheap.max(0.5 * term_a + 0.5 * term_b), 0.0);
            }
        }
        let mut by_contacts = 0.0;
        for q in (0..PADS).filter(|&q| counts[q] > 0) {
            by_contacts += counts[q] as f32 * box_nearest[q].sqrt();
        }
        let term_b = term_b.max(by_contacts);
        (cheap.max(0.5 * term_a + 0.5 * term_b), term_a)
    }

    /// The exact distance with the reference arithmetic, or None once it is sure to exceed
    /// `bound` (`base` is the spread term).
    /// `term_a_floor` is a lower bound of the first chamfer term (the sum over actual
    /// contacts), so that the partial second term abandons sooner.
    fn distance_within(
        &mut self,
        base: f32,
        b: &[F32],
        bound: f32,
        term_a_floor: f32,
    ) -> Option<f32> {
        let n = b.len() / 3;
        // The stored contacts as structure of arrays too.
        let stored = &mut self.stored;
        for (k, axis) in stored.iter_mut().enumerate() {
            axis.clear();
            axis.extend((0..n).map(|j| b[3 * j + k].to_native()));
        }
        let [sx, sy, sz] = &self.stored;
        // First the second term (per stored contact its nearest actual one), abandoning as
        // soon as it can: most distances end here.
        let mut term_b = 0.0f32;
        for j in 0..n {
            term_b += nearest_squared(&self.x, &self.y, &self.z, (sx[j], sy[j], sz[j])).sqrt();
            if base + 0.5 * (term_a_floor + term_b) > bound {
                return None;
            }
        }
        // Then the first, with the second known.
        let mut term_a = 0.0f32;
        for m in 0..self.x.len() {
            term_a += nearest_squared(sx, sy, sz, (self.x[m], self.y[m], self.z[m])).sqrt();
            if base + 0.5 * (term_a + term_b) > bound {
                return None;
            }
        }
        Some(base + (0.5 * term_a + 0.5 * term_b))
    }
}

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
}

/// (distance, index) pairs, nearest first.
type Ranked = Vec<(f32, usize)>;

/// A bar loosened by the rounding the lower bounds may carry (a count times a distance
/// against the same distances added one by one: under 96 x 2^-24 relative for the at most
/// 96 contacts of a grasp).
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

fn sorted_n_values(mut all: Vec<f32>, n: usize) -> Vec<f32> {
    all.retain(|d| d.is_finite());
    all.sort_by(f32::total_cmp);
    all.truncate(n);
    all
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

    /// The k nearest stable grasps, shared by both paths (56 distances, no pruning). The
    /// structure-of-arrays distance gives the reference arithmetic's result bit for bit
    /// (tested), faster.
    fn neighbours(&self, actual: &ActualGrasp, soa: &mut SoaContacts) -> Vec<(f32, usize)> {
        let alpha = self.settings.alpha;
        let all = (0..self.data.stable.len())
            .map(|i| {
                let contacts = self.data.stable_contacts_of(i);
                let d = if contacts.is_empty() {
                    grasp_distance(alpha, actual, self.stable_spread(i), contacts)
                } else {
                    let base = alpha * (actual.spread - self.stable_spread(i)).abs();
                    soa.distance_within(base, contacts, f32::INFINITY, 0.0)
                        .unwrap_or(f32::INFINITY)
                };
                (d, i)
            })
            .collect();
        sorted_n(all, self.settings.k)
    }

    /// The k nearest stable grasps by the reference arithmetic and by the fast one, for
    /// tests.
    pub fn neighbours_both_ways(&self, actual: &ActualGrasp) -> (Vec<f32>, Vec<f32>) {
        let mut soa = SoaContacts::new(actual);
        let fast = self
            .neighbours(actual, &mut soa)
            .iter()
            .map(|n| n.0)
            .collect();
        let reference = (0..self.data.stable.len())
            .map(|i| {
                grasp_distance(
                    self.settings.alpha,
                    actual,
                    self.stable_spread(i),
                    self.data.stable_contacts_of(i),
                )
            })
            .collect();
        (sorted_n_values(reference, self.settings.k), fast)
    }

    fn local_range(&self, i: usize) -> std::ops::Range<usize> {
        let s = &self.data.stable[i];
        let start = s.local_start.to_native() as usize;
        start..start + s.local_count.to_native() as usize
    }

    /// Every distance, sorted: the plain reference kept for tests.
    pub fn query_reference(&self, actual: &ActualGrasp) -> QueryResult {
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

    /// The lower bounds the fast path has for entry `j` (its group's, its block's, its
    /// own) and its exact distance, for tests: each bound must be at most the distance.
    pub fn bounds_of(&self, actual: &ActualGrasp, j: usize) -> [f32; 4] {
        let soa = SoaContacts::new(actual);
        let alpha = self.settings.alpha;
        let block = j / BLOCK_ENTRIES;
        let (boxes, counts) = self.data.entry_pad_bounds(j);
        let base = alpha * (actual.spread - self.entry_spread(j)).abs();
        [
            soa.record_bound(
                &self.data.group_bounds(block / GROUP_BLOCKS),
                alpha,
                f32::INFINITY,
            ),
            soa.record_bound(&self.data.block_bounds(block), alpha, f32::INFINITY),
            base + soa.chamfer_bound(&boxes, &counts, f32::INFINITY).0,
            grasp_distance(
                alpha,
                actual,
                self.entry_spread(j),
                self.data.entry_contacts(j),
            ),
        ]
    }

    /// Pruned and early-abandoned: same neighbours and adjustment as the reference.
    /// Neighbourhoods are searched most promising first (by their best group bound), and
    /// once one has its full best entries, a neighbourhood whose best-entries sum provably
    /// exceeds that one's is abandoned: it cannot be chosen.
    pub fn query(&self, actual: &ActualGrasp) -> QueryResult {
        self.query_with_stats(actual, &mut QueryStats::default())
    }

    /// `query`, counting how much the bounds pruned (for benchmarks).
    pub fn query_with_stats(&self, actual: &ActualGrasp, stats: &mut QueryStats) -> QueryResult {
        let n = self.settings.best_entries;
        let alpha = self.settings.alpha;
        let t2 = with_slack(self.settings.t2);
        self.run(actual, |neighbours, soa| {
            // Every neighbourhood's groups with their lower bounds, best first.
            let mut plans: Vec<(usize, Vec<(f32, usize)>)> = neighbours
                .iter()
                .enumerate()
                .map(|(rank, &(_, i))| {
                    let range = self.local_range(i);
                    let whole = self.data.neighbourhood_bounds(i);
                    if range.is_empty() || soa.record_bound(&whole, alpha, t2) > t2 {
                        stats.neighbourhoods_pruned += 1;
                        return (rank, Vec::new());
                    }
                    let (first, last) = (
                        range.start / BLOCK_ENTRIES / GROUP_BLOCKS,
                        (range.end - 1) / BLOCK_ENTRIES / GROUP_BLOCKS,
                    );
                    let mut groups: Vec<(f32, usize)> = (first..=last)
                        .map(|g| (soa.record_bound(&self.data.group_bounds(g), alpha, t2), g))
                        .filter(|&(bound, _)| bound <= t2)
                        .collect();
                    stats.groups += (last - first + 1) as u64;
                    stats.groups_pruned += (last - first + 1 - groups.len()) as u64;
                    groups.sort_by(|a, b| a.0.total_cmp(&b.0));
                    (rank, groups)
                })
                .collect();
            let lowest = |groups: &[(f32, usize)]| groups.first().map_or(f32::INFINITY, |g| g.0);
            plans.sort_by(|a, b| lowest(&a.1).total_cmp(&lowest(&b.1)).then(a.0.cmp(&b.0)));
            let mut found: Vec<Ranked> = vec![Vec::new(); neighbours.len()];
            // The smallest sum of full best entries so far.
            let mut best_reference = f32::INFINITY;
            for (rank, groups) in plans {
                let range = self.local_range(neighbours[rank].1);
                let mut best = Best::new(n);
                let bar_now = |best: &Best| best.bar().min(with_slack(best_reference)).min(t2);
                // Every entry still to come is at least `floor` away, so the final best
                // entries are at least the best so far capped at `floor`, padded with
                // `floor`: if even that sum exceeds the best so far, this neighbourhood loses.
                let loses = |best: &Best, floor: f32| {
                    let have: f32 = best.items.iter().map(|e| e.0.min(floor)).sum();
                    let to_come = n.saturating_sub(best.items.len()) as f32 * floor;
                    have + to_come > with_slack(best_reference)
                };
                let mut abandoned = false;
                let mut blocks: Vec<(f32, usize)> = Vec::with_capacity(GROUP_BLOCKS);
                for &(bound, group) in &groups {
                    if loses(&best, bound) {
                        abandoned = true;
                        break;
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
                                let bound = soa.record_bound(
                                    &self.data.block_bounds(b),
                                    alpha,
                                    bar_now(&best),
                                );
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
                            let base = alpha * (actual.spread - self.entry_spread(j)).abs();
                            if base > bar {
                                continue;
                            }
                            stats.entries += 1;
                            let (boxes, counts) = self.data.entry_pad_bounds(j);
                            let (bound, term_a_floor) =
                                soa.chamfer_bound(&boxes, &counts, bar - base);
                            if base + bound > bar {
                                continue;
                            }
                            stats.exact += 1;
                            if let Some(d) = soa.distance_within(base, contacts, bar, term_a_floor)
                            {
                                if d <= self.settings.t2 {
                                    best.offer(d, j);
                                }
                            }
                        }
                    }
                }
                if abandoned {
                    stats.abandoned += 1;
                    continue;
                }
                if best.items.len() == n {
                    best_reference = best_reference.min(best.items.iter().map(|e| e.0).sum());
                }
                found[rank] = best.items;
            }
            found
        })
    }

    /// The query around the per-neighbourhood search `best_in`: given the k nearest stable
    /// grasps, it returns for each (in that order) its best entries, or none when it cannot
    /// be chosen. The choice does not depend on the order of the search.
    fn run(
        &self,
        actual: &ActualGrasp,
        best_in: impl FnOnce(&[(f32, usize)], &mut SoaContacts) -> Vec<Ranked>,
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
        let mut soa = SoaContacts::new(actual);
        let neighbours = self.neighbours(actual, &mut soa);
        let listed: Vec<(usize, f32)> = neighbours.iter().map(|&(d, i)| (i, d)).collect();
        let nearest_stable = neighbours.first().map_or(f32::INFINITY, |n| n.0);
        // (reference distance, stable grasp, its best entries)
        let mut chosen: Option<(f32, usize, Ranked)> = None;
        for (&(_, i), entries) in neighbours.iter().zip(best_in(&neighbours, &mut soa)) {
            if entries.is_empty() {
                continue;
            }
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
        // The nearest experience: the nearest stable grasp or the chosen neighbourhood's
        // nearest entry (an abandoned neighbourhood's entries are not all known).
        let nearest_entry = chosen.as_ref().map_or(f32::INFINITY, |c| c.2[0].0);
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
