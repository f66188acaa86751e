//! Fitting Eq. 2 to a contact region: linear least squares on the heights (faer's QR), then
//! Levenberg-Marquardt on the orthogonal distances (the heights' residual overweights the
//! patch's steep edges), with points farther than a robust multiple of the residual dropped
//! as outliers and the fit repeated without them.

pub use crate::error::FitError;
use crate::frame::local_frame;
use crate::quadratic::Quadratic;
use crate::regions::{group_regions, RegionSettings};
use crate::ContactPoint;
use faer::linalg::solvers::{Solve, SolveLstsq};
use faer::{Col, Mat};
use nalgebra::{Isometry3, Point3};
use serde::{Deserialize, Serialize};

/// Parameters of the fit.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FitSettings {
    /// Fewest points a patch is fitted to (six coefficients, and some to spare).
    pub min_points: usize,
    /// Points must spread at least this far across their main direction, mm; fewer is a line.
    pub min_spread_mm: f64,
    /// A point farther than this many robust standard deviations from the patch is an outlier.
    pub outlier_sigma: f64,
    /// ... and never closer than this, mm (the cells' own size makes a floor of noise).
    pub min_outlier_mm: f64,
    /// Rounds of rejecting outliers and fitting again.
    pub rejection_rounds: usize,
    /// Levenberg-Marquardt iterations per fit.
    pub lm_iterations: usize,
}

impl Default for FitSettings {
    fn default() -> Self {
        FitSettings {
            min_points: 8,
            min_spread_mm: 1.5,
            outlier_sigma: 3.0,
            min_outlier_mm: 1.0,
            rejection_rounds: 5,
            lm_iterations: 50,
        }
    }
}

/// A fitted patch.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Patch {
    pub quadratic: Quadratic,
    /// The patch's local frame in the hand frame (z out of the object).
    pub frame: Isometry3<f64>,
    /// Root mean square orthogonal distance of the inliers to the patch, mm.
    pub residual_mm: f64,
    /// Points given, and those kept.
    pub points: usize,
    pub inliers: usize,
    /// Which of the given points were kept.
    pub inlier_mask: Vec<bool>,
    /// The region the inliers cover, in the local frame: [u_min, u_max, v_min, v_max], mm.
    pub region: [f64; 4],
    /// The pads that felt it (0..=2 fingertips, 3 palm).
    pub pads: Vec<u8>,
}

impl Patch {
    /// The patch's principal curvatures at its centre, 1/mm, larger magnitude first.
    pub fn principal_curvatures(&self) -> (f64, f64) {
        let [u0, u1, v0, v1] = self.region;
        self.quadratic
            .principal_curvatures((u0 + u1) / 2.0, (v0 + v1) / 2.0)
    }

    /// A point of the patch at local (u, v), in the hand frame.
    pub fn point(&self, u: f64, v: f64) -> Point3<f64> {
        self.frame * Point3::new(u, v, self.quadratic.height(u, v))
    }
}

fn to_local(frame: &Isometry3<f64>, points: &[ContactPoint]) -> Vec<[f64; 3]> {
    let inv = frame.inverse();
    points
        .iter()
        .map(|c| {
            let p = inv * c.position.cast::<f64>();
            [p.x, p.y, p.z]
        })
        .collect()
}

/// Linear least squares on the heights: min |A a - z| with A's rows the monomials.
fn least_squares(local: &[[f64; 3]]) -> Result<Quadratic, FitError> {
    let a = Mat::<f64>::from_fn(local.len(), 6, |i, j| {
        Quadratic::monomials(local[i][0], local[i][1])[j]
    });
    let z = Col::<f64>::from_fn(local.len(), |i| local[i][2]);
    let c: Col<f64> = a.col_piv_qr().solve_lstsq(&z);
    let coefficients = [c[0], c[1], c[2], c[3], c[4], c[5]];
    if coefficients.iter().any(|v| !v.is_finite()) {
        return Err(FitError::Degenerate {
            why: "the least-squares solution is not finite".into(),
        });
    }
    Ok(Quadratic { coefficients })
}

fn sum_of_squares(q: &Quadratic, local: &[[f64; 3]]) -> f64 {
    local
        .iter()
        .map(|p| q.orthogonal_distance(*p).powi(2))
        .sum()
}

/// Levenberg-Marquardt on the orthogonal distances. The Jacobian is exact to first order: at
/// the foot point the distance changes with a coefficient by minus its monomial over the
/// surface's slope factor (the foot slides along the surface, which does not change it).
fn refine(q: Quadratic, local: &[[f64; 3]], iterations: usize) -> Quadratic {
    let mut q = q;
    let mut cost = sum_of_squares(&q, local);
    let mut lambda = 1e-3;
    for _ in 0..iterations {
        let mut jtj = Mat::<f64>::zeros(6, 6);
        let mut jtr = Col::<f64>::zeros(6);
        for p in local {
            let (u, v) = q.foot(*p);
            let (fu, fv) = q.gradient(u, v);
            let w = (1.0 + fu * fu + fv * fv).sqrt();
            let r = q.orthogonal_distance(*p);
            let m = Quadratic::monomials(u, v);
            let jac: [f64; 6] = m.map(|mj| -mj / w);
            for a in 0..6 {
                jtr[a] += jac[a] * r;
                for b in 0..6 {
                    jtj[(a, b)] += jac[a] * jac[b];
                }
            }
        }
        let mut improved = false;
        for _ in 0..10 {
            let mut damped = jtj.clone();
            for k in 0..6 {
                damped[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
            }
            let step: Col<f64> = damped.partial_piv_lu().solve(-&jtr);
            let mut next = q;
            for k in 0..6 {
                next.coefficients[k] += step[k];
            }
            let next_cost = sum_of_squares(&next, local);
            if next_cost.is_finite() && next_cost < cost {
                let gain = cost - next_cost;
                q = next;
                cost = next_cost;
                lambda = (lambda / 3.0).max(1e-12);
                improved = gain > 1e-12 * cost.max(1e-12);
                break;
            }
            lambda *= 4.0;
        }
        if !improved {
            break;
        }
    }
    q
}

/// The median of absolute values.
fn median_abs(values: &[f64]) -> f64 {
    let mut v: Vec<f64> = values.iter().map(|x| x.abs()).collect();
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(0.0)
}

/// Fits a patch to points in a given local frame (z along the normal): least squares, LM,
/// and rejection of outliers. The frame is kept as given.
pub fn fit_patch_in_frame(
    points: &[ContactPoint],
    frame: &Isometry3<f64>,
    settings: &FitSettings,
) -> Result<Patch, FitError> {
    fit(points, settings, |_| Ok(*frame))
}

/// Fits a patch to the points of one contact region, in the frame PCA gives their inliers.
pub fn fit_patch(points: &[ContactPoint], settings: &FitSettings) -> Result<Patch, FitError> {
    fit(points, settings, |kept| {
        let (frame, spread) = local_frame(kept)?;
        if spread[1] < settings.min_spread_mm {
            return Err(FitError::Collinear {
                spread_mm: spread[1],
                needed_mm: settings.min_spread_mm,
            });
        }
        Ok(frame)
    })
}

fn fit(
    points: &[ContactPoint],
    settings: &FitSettings,
    frame_of: impl Fn(&[ContactPoint]) -> Result<Isometry3<f64>, FitError>,
) -> Result<Patch, FitError> {
    let needed = settings.min_points.max(6);
    if points.len() < needed {
        return Err(FitError::TooFewPoints {
            found: points.len(),
            needed,
        });
    }
    let mut mask = vec![true; points.len()];
    let mut round = 0;
    loop {
        let kept: Vec<ContactPoint> = points
            .iter()
            .zip(&mask)
            .filter(|(_, &k)| k)
            .map(|(p, _)| *p)
            .collect();
        if kept.len() < needed {
            return Err(FitError::TooFewPoints {
                found: kept.len(),
                needed,
            });
        }
        let frame = frame_of(&kept)?;
        let local = to_local(&frame, &kept);
        let quadratic = refine(least_squares(&local)?, &local, settings.lm_iterations);
        let all_local = to_local(&frame, points);
        let distances: Vec<f64> = all_local
            .iter()
            .map(|p| quadratic.orthogonal_distance(*p))
            .collect();
        let kept_distances: Vec<f64> = distances
            .iter()
            .zip(&mask)
            .filter(|(_, &k)| k)
            .map(|(d, _)| *d)
            .collect();
        let sigma = 1.4826 * median_abs(&kept_distances);
        let limit = (settings.outlier_sigma * sigma).max(settings.min_outlier_mm);
        let next: Vec<bool> = distances.iter().map(|d| d.abs() <= limit).collect();
        round += 1;
        if next == mask || round > settings.rejection_rounds {
            let inliers: Vec<usize> = (0..points.len()).filter(|&i| mask[i]).collect();
            let residual_mm = (inliers
                .iter()
                .map(|&i| distances[i] * distances[i])
                .sum::<f64>()
                / inliers.len() as f64)
                .sqrt();
            let mut region = [
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
            ];
            for &i in &inliers {
                let [u, v, _] = all_local[i];
                region = [
                    region[0].min(u),
                    region[1].max(u),
                    region[2].min(v),
                    region[3].max(v),
                ];
            }
            let mut pads: Vec<u8> = inliers.iter().map(|&i| points[i].pad).collect();
            pads.sort_unstable();
            pads.dedup();
            return Ok(Patch {
                quadratic,
                frame,
                residual_mm,
                points: points.len(),
                inliers: inliers.len(),
                inlier_mask: mask,
                region,
                pads,
            });
        }
        mask = next;
    }
}

/// Groups explored points into contact regions and fits a patch to each: the patches, and
/// for each region that gave none, why.
pub fn fit_patches(
    points: &[ContactPoint],
    regions: &RegionSettings,
    settings: &FitSettings,
) -> (Vec<Patch>, Vec<FitError>) {
    let (mut patches, mut failures) = (Vec::new(), Vec::new());
    for region in group_regions(points, regions) {
        let members: Vec<ContactPoint> = region.iter().map(|&i| points[i]).collect();
        match fit_patch(&members, settings) {
            Ok(p) => patches.push(p),
            Err(e) => failures.push(e),
        }
    }
    (patches, failures)
}
