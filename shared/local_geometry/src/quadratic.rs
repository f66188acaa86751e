//! The paper's quadratic patch, Eq. 2: z = a20 x^2 + a11 xy + a02 y^2 + a10 x + a01 y + a00,
//! in a patch's local frame (z along the surface normal, out of the object).

use serde::{Deserialize, Serialize};

/// The six coefficients `[a20, a11, a02, a10, a01, a00]` (mm, 1/mm for the quadratic terms).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quadratic {
    pub coefficients: [f64; 6],
}

impl Quadratic {
    /// The monomials of Eq. 2 at (x, y), in coefficient order.
    pub fn monomials(x: f64, y: f64) -> [f64; 6] {
        [x * x, x * y, y * y, x, y, 1.0]
    }

    pub fn height(&self, x: f64, y: f64) -> f64 {
        Self::monomials(x, y)
            .iter()
            .zip(&self.coefficients)
            .map(|(m, a)| m * a)
            .sum()
    }

    /// (dz/dx, dz/dy) at (x, y).
    pub fn gradient(&self, x: f64, y: f64) -> (f64, f64) {
        let [a20, a11, a02, a10, a01, _] = self.coefficients;
        (2.0 * a20 * x + a11 * y + a10, a11 * x + 2.0 * a02 * y + a01)
    }

    /// The point of the surface nearest `p` (local frame), by Newton's method on the squared
    /// distance, started below `p`; returns (u, v) of that point.
    pub fn foot(&self, p: [f64; 3]) -> (f64, f64) {
        let [a20, a11, a02, ..] = self.coefficients;
        let (mut u, mut v) = (p[0], p[1]);
        for _ in 0..20 {
            let h = self.height(u, v) - p[2];
            let (fu, fv) = self.gradient(u, v);
            // g = 1/2 grad |(u, v, f) - p|^2
            let g = [u - p[0] + h * fu, v - p[1] + h * fv];
            let (fuu, fuv, fvv) = (2.0 * a20, a11, 2.0 * a02);
            let hess = [
                [1.0 + fu * fu + h * fuu, fu * fv + h * fuv],
                [fu * fv + h * fuv, 1.0 + fv * fv + h * fvv],
            ];
            let det = hess[0][0] * hess[1][1] - hess[0][1] * hess[1][0];
            if det.abs() < 1e-12 {
                break;
            }
            let du = (hess[1][1] * g[0] - hess[0][1] * g[1]) / det;
            let dv = (hess[0][0] * g[1] - hess[1][0] * g[0]) / det;
            u -= du;
            v -= dv;
            if du.abs() + dv.abs() < 1e-9 {
                break;
            }
        }
        (u, v)
    }

    /// Signed orthogonal distance of `p` to the surface, mm (positive on the +z side).
    pub fn orthogonal_distance(&self, p: [f64; 3]) -> f64 {
        let (u, v) = self.foot(p);
        let d = [p[0] - u, p[1] - v, p[2] - self.height(u, v)];
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if d[2] >= 0.0 {
            len
        } else {
            -len
        }
    }

    /// The principal curvatures at (x, y), 1/mm, larger magnitude first (from the first and
    /// second fundamental forms of the graph surface). Positive: the surface bends towards
    /// +z (away from a convex object's outside, whose normal is +z, it is negative).
    pub fn principal_curvatures(&self, x: f64, y: f64) -> (f64, f64) {
        let [a20, a11, a02, ..] = self.coefficients;
        let (fx, fy) = self.gradient(x, y);
        let (fxx, fxy, fyy) = (2.0 * a20, a11, 2.0 * a02);
        let w = (1.0 + fx * fx + fy * fy).sqrt();
        // First fundamental form E, F, G; second L, M, N.
        let (e, f, g) = (1.0 + fx * fx, fx * fy, 1.0 + fy * fy);
        let (l, m, n) = (fxx / w, fxy / w, fyy / w);
        let det1 = e * g - f * f;
        let mean = (e * n - 2.0 * f * m + g * l) / (2.0 * det1);
        let gauss = (l * n - m * m) / det1;
        let disc = (mean * mean - gauss).max(0.0).sqrt();
        let (k1, k2) = (mean + disc, mean - disc);
        if k1.abs() >= k2.abs() {
            (k1, k2)
        } else {
            (k2, k1)
        }
    }
}
