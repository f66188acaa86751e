//! Eq. 1, the grasp distance: the spread term plus both chamfer terms over contact
//! positions, by plain loops (the reference arithmetic) and over the actual grasp's contacts
//! as structure of arrays (the fast path's, the same result bit for bit).

use super::ActualGrasp;
use crate::reader::F32;
use crate::schema::{pad_bounds, PADS, PAD_BOUNDS_LEN};

/// `f32::min` for inputs that are never NaN (contacts are finite, empty boxes are +-inf):
/// a plain comparison, which compiles to one instruction and lets the loops vectorise.
/// Exact, like `f32::min`, so the paths still agree bit for bit.
#[inline(always)]
pub(super) fn min_no_nan(a: f32, b: f32) -> f32 {
    if b < a {
        b
    } else {
        a
    }
}

#[inline(always)]
pub(super) fn max_no_nan(a: f32, b: f32) -> f32 {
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

/// Contacts side by side in the vectorised loops (four f32: one SSE register).
pub(super) const LANES: usize = 4;

/// Four of the actual grasp's contacts, for the bounds' loop over contacts; `real` is false
/// in the padding of the last group (which repeats a real contact).
#[derive(Clone, Copy, Debug)]
pub(super) struct ContactLanes {
    pub(super) x: [f32; LANES],
    pub(super) y: [f32; LANES],
    pub(super) z: [f32; LANES],
    pub(super) real: [bool; LANES],
}

/// The squared distance from `p` to the nearest of the points (xs, ys, zs): four points
/// side by side, each lane with its own minimum (exact in any order, so the reference's
/// result bit for bit), so that the loop vectorises.
fn nearest_squared(xs: &[f32], ys: &[f32], zs: &[f32], p: (f32, f32, f32)) -> f32 {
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

/// The actual grasp's contacts as structure of arrays, with its pad boxes, for the fast path
/// (cloned for each of its threads: the scratch is per thread).
#[derive(Clone)]
pub(super) struct SoaContacts {
    pub(super) spread: f32,
    pub(super) x: Vec<f32>,
    pub(super) y: Vec<f32>,
    pub(super) z: Vec<f32>,
    pub(super) pad_boxes: [f32; PAD_BOUNDS_LEN],
    pub(super) pad_counts: [u8; PADS],
    /// Half the smallest distance between two of the contacts (0 with fewer than two): no
    /// point lies within it of two of them (the count term of the bounds).
    pub(super) half_separation: f32,
    /// The contacts four at a time (the bounds' loop).
    pub(super) lanes: Vec<ContactLanes>,
    /// The other side's contacts as x, y, z arrays (scratch).
    stored: [Vec<f32>; 3],
}

impl SoaContacts {
    pub(super) fn new(actual: &ActualGrasp) -> Self {
        let (pad_boxes, pad_counts) = pad_bounds(actual.contacts, actual.cells);
        let mut closest2 = f32::INFINITY;
        for (i, a) in actual.contacts.iter().enumerate() {
            for b in &actual.contacts[i + 1..] {
                let (dx, dy, dz) = (a[0] - b[0], a[1] - b[1], a[2] - b[2]);
                closest2 = closest2.min(dx * dx + dy * dy + dz * dz);
            }
        }
        // Shaved by a relative 1e-4 so that rounding in the sums can never lift the count
        // term above the distance it bounds.
        let half_separation = match closest2.is_finite() {
            true => 0.5 * closest2.sqrt() * (1.0 - 1e-4),
            false => 0.0,
        };
        let lanes = actual
            .contacts
            .chunks(LANES)
            .map(|chunk| {
                let at = |k: usize| chunk[k.min(chunk.len() - 1)];
                ContactLanes {
                    x: std::array::from_fn(|k| at(k)[0]),
                    y: std::array::from_fn(|k| at(k)[1]),
                    z: std::array::from_fn(|k| at(k)[2]),
                    real: std::array::from_fn(|k| k < chunk.len()),
                }
            })
            .collect();
        SoaContacts {
            half_separation,
            lanes,
            spread: actual.spread,
            x: actual.contacts.iter().map(|c| c[0]).collect(),
            y: actual.contacts.iter().map(|c| c[1]).collect(),
            z: actual.contacts.iter().map(|c| c[2]).collect(),
            pad_boxes,
            pad_counts,
            stored: Default::default(),
        }
    }

    /// The exact distance with the reference arithmetic, or None once it is sure to exceed
    /// `bound` (`base` is the spread term).
    /// `term_a_floor` is a lower bound of the first chamfer term (the sum over actual
    /// contacts), so that the partial second term abandons sooner.
    pub(super) fn distance_within(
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
