//! Lower bounds of Eq. 1 against records known only by their pad boxes, fewest contacts per
//! pad, spread range and most contacts (a neighbourhood, a group, a block of entries, or one
//! entry): the exact spread term, the gaps between contacts and boxes, and a count term.
//! D is not a metric and no bound uses the triangle inequality on D; the count term uses it
//! on the Euclidean distance between contacts (below).
//!
//! The count term: the actual grasp's contacts are cell centres at least `2 h` apart (h:
//! `SoaContacts::half_separation`), so no stored contact is within h of two of them. A
//! stored grasp with at most `k` contacts therefore leaves at least `n - k` of the `n`
//! actual contacts h or farther from their nearest stored one: the first chamfer term is at
//! least `(n - k) h`, however the contacts lie.

use super::distance::{max_no_nan, min_no_nan, SoaContacts, LANES};
use crate::reader::RecordBounds;
use crate::schema::{PADS, PAD_BOUNDS_LEN};

/// A bar loosened by the rounding the lower bounds may carry (a count times a distance
/// against the same distances added one by one: under 96 x 2^-24 relative for the at most
/// 96 contacts of a grasp).
pub(super) fn with_slack(d: f32) -> f32 {
    d + d.abs() * 1e-5 + 1e-5
}

impl SoaContacts {
    /// A lower bound of the distance to every entry of a block or group (infinite when no
    /// entry has contacts), cut short once it exceeds `bar`.
    pub(super) fn record_bound(&self, bounds: &RecordBounds, alpha: f32, bar: f32) -> f32 {
        let RecordBounds {
            boxes,
            min_counts,
            spreads,
            max_contacts,
        } = bounds;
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
        base + self
            .chamfer_bound(boxes, min_counts, *max_contacts as usize, bar - base)
            .0
    }

    /// The count term: a floor of the first chamfer term against any stored grasp with at
    /// most `max_contacts` contacts (module comment).
    pub(super) fn count_floor(&self, max_contacts: usize) -> f32 {
        self.x.len().saturating_sub(max_contacts) as f32 * self.half_separation
    }

    /// The bound from box-to-box gaps alone (no loop over contacts): each actual
    /// pad's contacts are at least its box's gap from the nearest other box, and each other
    /// box's contacts at least the gap from the nearest actual pad box. Returns its first
    /// and second terms.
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
        (by_pads, term_b)
    }

    /// Lower bound of the chamfer part against contacts known only by their pad boxes and
    /// (at least) these counts per pad, cut short once it exceeds `bar`. Every nearest
    /// neighbour of an actual contact lies in one of the other side's boxes; every other
    /// contact in box q is at least as far from its nearest actual contact as the box is
    /// from the nearest actual contact (or actual pad box).
    /// Empty boxes (min +inf, max -inf) give infinite gaps, so they never are the nearest.
    /// First the cheap bound from box-to-box gaps alone (no loop over contacts), then the
    /// per-contact one.
    /// The first term is also at least the count term against `max_contacts`.
    /// Also returns the floor of the first chamfer term it found (0 when cut short
    /// anywhere), which `distance_within` abandons with.
    pub(super) fn chamfer_bound(
        &self,
        boxes: &[f32; PAD_BOUNDS_LEN],
        counts: &[u8; PADS],
        max_contacts: usize,
        bar: f32,
    ) -> (f32, f32) {
        // The other side's boxes transposed (per axis, per pad), so that the inner loops run
        // over its four pads side by side.
        let lo: [[f32; PADS]; 3] =
            std::array::from_fn(|k| std::array::from_fn(|q| boxes[6 * q + k]));
        let hi: [[f32; PADS]; 3] =
            std::array::from_fn(|k| std::array::from_fn(|q| boxes[6 * q + 3 + k]));
        let (max, min) = (max_no_nan, min_no_nan);
        let by_count = self.count_floor(max_contacts);
        let (by_pads, term_b) = self.box_gaps_bound(&lo, &hi, counts);
        let cheap = 0.5 * by_pads.max(by_count) + 0.5 * term_b;
        if cheap > bar {
            return (cheap, 0.0);
        }
        // Stops as soon as the partial sum exceeds the bar: most records are pruned.
        let stop = 2.0 * bar - term_b;
        // Per other box, its nearest actual contact: a second term at least as tight as the
        // one by actual pad boxes.
        let mut box_nearest = [f32::INFINITY; PADS];
        let mut term_a = 0.0;
        // Four actual contacts side by side against each box (padded lanes repeat a real
        // contact, which leaves every minimum as it is, and add nothing to the sum).
        for lanes in &self.lanes {
            let mut best = [f32::INFINITY; LANES];
            for q in 0..PADS {
                let (l, h) = (
                    [lo[0][q], lo[1][q], lo[2][q]],
                    [hi[0][q], hi[1][q], hi[2][q]],
                );
                let mut g2 = [0.0f32; LANES];
                for k in 0..LANES {
                    let (x, y, z) = (lanes.x[k], lanes.y[k], lanes.z[k]);
                    let gx = max(max(l[0] - x, x - h[0]), 0.0);
                    let gy = max(max(l[1] - y, y - h[1]), 0.0);
                    let gz = max(max(l[2] - z, z - h[2]), 0.0);
                    g2[k] = gx * gx + gy * gy + gz * gz;
                    best[k] = min(best[k], g2[k]);
                }
                box_nearest[q] = min(min(box_nearest[q], min(g2[0], g2[1])), min(g2[2], g2[3]));
            }
            for (b, real) in best.iter().zip(lanes.real) {
                term_a += if real { b.sqrt() } else { 0.0 };
            }
            if term_a > stop {
                return (cheap.max(0.5 * term_a + 0.5 * term_b), 0.0);
            }
        }
        let mut by_contacts = 0.0;
        for q in (0..PADS).filter(|&q| counts[q] > 0) {
            by_contacts += counts[q] as f32 * box_nearest[q].sqrt();
        }
        let term_b = term_b.max(by_contacts);
        let term_a = term_a.max(by_count);
        (cheap.max(0.5 * term_a + 0.5 * term_b), term_a)
    }
}
