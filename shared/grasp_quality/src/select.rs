//! Choosing a few contacts of a patch to stand for it: the analysis keeps the hull small
//! without losing the patch's extent (a line contact needs its two ends to resist torque).

use crate::wrench::ObjectContact;
use nalgebra::Vector3;

/// Up to `n` contacts of a patch, greedily farthest apart (first the one farthest from the
/// patch centre, then each next farthest from those taken).
pub fn spread_out(patch: Vec<ObjectContact>, n: usize) -> Vec<ObjectContact> {
    if patch.len() <= n {
        return patch;
    }
    let centre = patch
        .iter()
        .fold(Vector3::zeros(), |a, c| a + c.position.coords)
        / patch.len() as f32;
    let mut taken: Vec<ObjectContact> = Vec::with_capacity(n);
    while taken.len() < n {
        let score = |c: &ObjectContact| {
            if taken.is_empty() {
                (c.position.coords - centre).norm()
            } else {
                taken
                    .iter()
                    .map(|t| (t.position - c.position).norm())
                    .fold(f32::INFINITY, f32::min)
            }
        };
        let best = patch
            .iter()
            .max_by(|a, b| score(a).total_cmp(&score(b)))
            .copied();
        match best {
            Some(b) if taken.is_empty() || score(&b) > 1.0 => taken.push(b),
            _ => break,
        }
    }
    taken
}
