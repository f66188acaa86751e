//! Convex hull in six dimensions (the grasp wrench space) and the distance from the origin
//! to its boundary: the Ferrari-Canny epsilon.
//!
//! An incremental (beneath-beyond) hull: start from a full-dimensional simplex, add one
//! point at a time, replace the facets it sees by cones from the horizon to the point. The
//! input is joggled by a tiny deterministic amount, as GraspIt!'s qhull call does (`QJ`), so
//! that every facet is a simplex and every ridge is shared by exactly two facets: the
//! horizon is then the set of ridges that appear once among the visible facets, and no
//! adjacency structure is needed. Exactness is checked against brute-force facet
//! enumeration in the tests.

use nalgebra::{Matrix5, SVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;

/// Dimension of the wrench space.
pub const DIM: usize = 6;
pub type Wrench = SVector<f64, DIM>;

/// Relative size of the joggle applied to the points. Smaller joggles leave slivers so thin
/// that f64 cannot orient them (1e-6 already breaks the hull of a 6-cube); 1e-5 moves a facet
/// distance by at most about sqrt(6) * 1e-5 of the largest coordinate, which the tests bound
/// against brute-force enumeration.
const JOGGLE: f64 = 1e-5;

#[derive(Clone, Debug)]
struct Facet {
    vertices: [u32; DIM],
    normal: Wrench,
    offset: f64,
}

/// Unit normal of the hyperplane through six points (null space of the five edge vectors,
/// by cofactors), or None when they are affinely dependent. Public for the tests' brute-force
/// reference, which enumerates hyperplanes the same way.
pub fn hyperplane(points: &[Wrench], vertices: &[u32; DIM]) -> Option<(Wrench, f64)> {
    let origin = points[vertices[0] as usize];
    let edges: Vec<Wrench> = vertices[1..]
        .iter()
        .map(|&v| points[v as usize] - origin)
        .collect();
    let mut normal = Wrench::zeros();
    for (col, n) in normal.iter_mut().enumerate() {
        let minor = Matrix5::from_fn(|r, c| {
            let c = if c < col { c } else { c + 1 };
            edges[r][c]
        });
        let sign = if col % 2 == 0 { 1.0 } else { -1.0 };
        *n = sign * minor.determinant();
    }
    let norm = normal.norm();
    let scale: f64 = edges.iter().map(|e| e.norm()).product();
    if norm <= 1e-30 * scale.max(1e-300) {
        return None;
    }
    normal /= norm;
    Some((normal, normal.dot(&origin)))
}

/// Picks DIM + 1 affinely independent points, greedily maximising the simplex volume.
fn initial_simplex(points: &[Wrench]) -> Option<[u32; DIM + 1]> {
    let centroid = points.iter().fold(Wrench::zeros(), |a, p| a + p) / points.len() as f64;
    let first = (0..points.len()).max_by(|&a, &b| {
        (points[a] - centroid)
            .norm()
            .total_cmp(&(points[b] - centroid).norm())
    })?;
    let mut chosen = vec![first];
    let mut basis: Vec<Wrench> = Vec::new();
    let scale = points
        .iter()
        .map(|p| (p - points[first]).norm())
        .fold(0.0, f64::max);
    while chosen.len() < DIM + 1 {
        let residual = |p: &Wrench| {
            let mut r = p - points[first];
            for b in &basis {
                r -= b * b.dot(&r);
            }
            r
        };
        let (best, r) = points
            .iter()
            .enumerate()
            .map(|(i, p)| (i, residual(p)))
            .max_by(|a, b| a.1.norm().total_cmp(&b.1.norm()))?;
        if r.norm() <= 1e-9 * scale.max(1e-300) {
            return None;
        }
        basis.push(r / r.norm());
        chosen.push(best);
    }
    let mut out = [0u32; DIM + 1];
    for (o, c) in out.iter_mut().zip(chosen) {
        *o = c as u32;
    }
    Some(out)
}

fn oriented_facet(points: &[Wrench], vertices: [u32; DIM], interior: &Wrench) -> Option<Facet> {
    let (mut normal, mut offset) = hyperplane(points, &vertices)?;
    if normal.dot(interior) > offset {
        normal = -normal;
        offset = -offset;
    }
    Some(Facet {
        vertices,
        normal,
        offset,
    })
}

/// The convex hull's facets as (unit outward normal, offset): the hull is
/// `{x : normal . x <= offset}` for all facets. None when the points do not span six
/// dimensions (then no wrench set around the origin exists).
pub fn hull_facets(input: &[Wrench]) -> Option<Vec<(Wrench, f64)>> {
    if input.len() <= DIM {
        return None;
    }
    let scale = input
        .iter()
        .map(|p| p.amax())
        .fold(0.0, f64::max)
        .max(1e-300);
    let mut rng = ChaCha8Rng::seed_from_u64(0x7a11);
    let points: Vec<Wrench> = input
        .iter()
        .map(|p| p + Wrench::from_fn(|_, _| rng.random_range(-1.0..1.0) * JOGGLE * scale))
        .collect();
    let simplex = initial_simplex(&points)?;
    let interior = simplex
        .iter()
        .fold(Wrench::zeros(), |a, &i| a + points[i as usize])
        / (DIM + 1) as f64;
    let mut facets: Vec<Facet> = Vec::new();
    for skip in 0..=DIM {
        let mut vertices = [0u32; DIM];
        let mut k = 0;
        for (i, &v) in simplex.iter().enumerate() {
            if i != skip {
                vertices[k] = v;
                k += 1;
            }
        }
        vertices.sort_unstable();
        facets.push(oriented_facet(&points, vertices, &interior)?);
    }
    let visible_tolerance = 1e-10 * scale;
    let mut ridges: HashMap<[u32; DIM - 1], u32> = HashMap::new();
    for (index, point) in points.iter().enumerate() {
        if simplex.contains(&(index as u32)) {
            continue;
        }
        ridges.clear();
        let mut kept = Vec::with_capacity(facets.len());
        let mut any_visible = false;
        for facet in facets.drain(..) {
            if facet.normal.dot(point) - facet.offset > visible_tolerance {
                any_visible = true;
                for skip in 0..DIM {
                    let mut ridge = [0u32; DIM - 1];
                    let mut k = 0;
                    for (i, &v) in facet.vertices.iter().enumerate() {
                        if i != skip {
                            ridge[k] = v;
                            k += 1;
                        }
                    }
                    *ridges.entry(ridge).or_insert(0) += 1;
                }
            } else {
                kept.push(facet);
            }
        }
        facets = kept;
        if !any_visible {
            continue;
        }
        for (ridge, count) in &ridges {
            if *count != 1 {
                continue;
            }
            let mut vertices = [0u32; DIM];
            vertices[..DIM - 1].copy_from_slice(ridge);
            vertices[DIM - 1] = index as u32;
            vertices.sort_unstable();
            if let Some(f) = oriented_facet(&points, vertices, &interior) {
                facets.push(f);
            }
        }
    }
    Some(facets.into_iter().map(|f| (f.normal, f.offset)).collect())
}

/// Signed distance from the origin to the hull boundary: positive when the origin lies
/// inside (the Ferrari-Canny epsilon), negative or zero when it does not; 0 when the points
/// do not span six dimensions.
pub fn origin_depth(points: &[Wrench]) -> f64 {
    match hull_facets(points) {
        Some(facets) => facets
            .iter()
            .map(|(_, offset)| *offset)
            .fold(f64::INFINITY, f64::min),
        None => 0.0,
    }
}
