//! Lower bounds of Eq. 1 against records known only by their pad boxes, fewest contacts per
//! pad and spread range (a neighbourhood, a group, a block of entries, or one entry): the
//! exact spread term plus the gaps between contacts and boxes, never the triangle inequality.

use super::distance::{max_no_nan, min_no_nan, SoaContacts};
use crate::schema::{PADS, PAD_BOUNDS_LEN};

/// A block's or group's bounds: union pad boxes, fewest contacts per pad, spread range.
type RecordBounds = ([f32; PAD_BOUNDS_LEN], [u8; PADS], [f32; 2]);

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
    pub(super) fn chamfer_bound(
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
}
