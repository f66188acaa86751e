//! Contact regions: explored points grouped by where they are and which way the pads faced.
//! Points of one region are within `link_mm` of another of its points, with pad normals
//! within `normal_deg` of each other (single linkage), so that the palm's face and a
//! fingertip's opposite side of an object fall into different regions even when the object
//! is small.

use crate::ContactPoint;
use serde::{Deserialize, Serialize};

/// How points are linked into regions.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RegionSettings {
    /// Two points this close may be in one region, mm (a little more than two cells' pitch).
    pub link_mm: f32,
    /// ... if their pads faced within this angle of each other, deg.
    pub normal_deg: f32,
    /// Regions with fewer points are dropped.
    pub min_points: usize,
}

impl Default for RegionSettings {
    fn default() -> Self {
        RegionSettings {
            link_mm: 13.0,
            normal_deg: 45.0,
            min_points: 3,
        }
    }
}

/// The regions, each a list of indices into `points`, largest first.
pub fn group_regions(points: &[ContactPoint], settings: &RegionSettings) -> Vec<Vec<usize>> {
    let n = points.len();
    let cos = settings.normal_deg.to_radians().cos();
    let linked = |a: &ContactPoint, b: &ContactPoint| {
        (a.position - b.position).norm() <= settings.link_mm
            && a.pad_normal.normalize().dot(&b.pad_normal.normalize()) >= cos
    };
    let mut region = vec![usize::MAX; n];
    let mut out: Vec<Vec<usize>> = Vec::new();
    for seed in 0..n {
        if region[seed] != usize::MAX {
            continue;
        }
        let id = out.len();
        let mut members = vec![seed];
        region[seed] = id;
        let mut k = 0;
        while k < members.len() {
            let i = members[k];
            for j in 0..n {
                if region[j] == usize::MAX && linked(&points[i], &points[j]) {
                    region[j] = id;
                    members.push(j);
                }
            }
            k += 1;
        }
        members.sort_unstable();
        out.push(members);
    }
    out.retain(|r| r.len() >= settings.min_points);
    out.sort_by(|a, b| b.len().cmp(&a.len()).then(a[0].cmp(&b[0])));
    out
}
