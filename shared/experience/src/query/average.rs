//! The adjustment from the best entries: a weighted average of their adjustments (positions
//! and spreads by weighted mean, rotations by the eigenvector method), each entry weighted by
//! its inverse distance.

use super::Adjustment;
use nalgebra::{Matrix4, Quaternion, UnitQuaternion, Vector3};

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
