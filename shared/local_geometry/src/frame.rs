//! A contact region's local frame by principal component analysis: the origin at the
//! points' centroid, z along the direction of least spread (the surface normal), turned out of
//! the object (against the pads' normals, which point into it), x along the greatest spread.

use crate::error::FitError;
use crate::ContactPoint;
use faer::{Mat, Side};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// The frame of a set of points (hand frame), and the points' spread along its axes (the
/// square roots of the covariance's eigenvalues, largest first), mm.
pub fn local_frame(points: &[ContactPoint]) -> Result<(Isometry3<f64>, [f64; 3]), FitError> {
    let n = points.len();
    if n < 3 {
        return Err(FitError::TooFewPoints {
            found: n,
            needed: 3,
        });
    }
    let p: Vec<Vector3<f64>> = points
        .iter()
        .map(|c| c.position.coords.cast::<f64>())
        .collect();
    let centroid = p.iter().fold(Vector3::zeros(), |a, q| a + q) / n as f64;
    let cov = Mat::<f64>::from_fn(3, 3, |r, c| {
        p.iter()
            .map(|q| (q[r] - centroid[r]) * (q[c] - centroid[c]))
            .sum::<f64>()
            / n as f64
    });
    let evd = cov
        .self_adjoint_eigen(Side::Lower)
        .map_err(|_| FitError::Degenerate {
            why: "the points' covariance has no eigen decomposition".into(),
        })?;
    let (s, u) = (evd.S(), evd.U());
    // Eigenvalues come in ascending order: the normal is the first eigenvector.
    let axis = |k: usize| Vector3::new(u[(0, k)], u[(1, k)], u[(2, k)]);
    let spread = [
        s[2].max(0.0).sqrt(),
        s[1].max(0.0).sqrt(),
        s[0].max(0.0).sqrt(),
    ];
    let mut z = axis(0);
    let mean_pad = points
        .iter()
        .fold(Vector3::zeros(), |a, c| a + c.pad_normal.cast::<f64>());
    if z.dot(&mean_pad) > 0.0 {
        z = -z;
    }
    let x0 = axis(2);
    let x = (x0 - z * z.dot(&x0)).normalize();
    let y = z.cross(&x);
    let rotation = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Ok((
        Isometry3::from_parts(
            Translation3::from(centroid),
            UnitQuaternion::from_rotation_matrix(&rotation),
        ),
        spread,
    ))
}
