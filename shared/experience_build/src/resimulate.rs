//! Is a database what this build's simulator makes? A sample of its grasps is simulated
//! again and compared with what the file holds, bit for bit.
//!
//! A database written by an older build whose hand, closure or tactile model has changed since
//! passes every structural check and its checksum, and its build config may be the same text,
//! yet the pipeline's frames would be matched against experience this simulator no longer
//! makes. The build is deterministic (the same bytes on any thread count), so any difference
//! is such a change. Only the quasi-static grasps are redone: whether each candidate holds in
//! the dynamic world (about a second each) is not.

use crate::{closed_as_planned, grid_points, local_entry, GraspRecord};
use config::DbConfig;
use experience::reader::F32;
use experience::schema::{ADJUSTMENT_LEN, JOINTS, PERTURBATION_LEN, READINGS};
use experience::ArchivedExperienceData;
use std::path::Path;
use std::sync::Arc;
use world::grasp::primitive_grasp;
use world::Object;

/// The stable grasps a check samples by default (each with one entry: 48 closures, some tens
/// of milliseconds), for the launcher before it reuses a database and for `tgrasp-db
/// verify`: a change to the closure or the tactile model shows on nearly every grasp.
pub const RESIMULATED_STABLE_GRASPS: usize = 24;

/// One grasp of the sample: a stable grasp's own record, or one of its local entries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SampledGrasp {
    pub stable: usize,
    /// The local entry (an index into all entries); None for the stable grasp itself.
    pub entry: Option<usize>,
}

/// A sampled grasp that this build simulates differently, or cannot simulate.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{grasp}: {what}")]
pub struct Drift {
    /// Which grasp, in words (`stable grasp 17 (box:..., side)`, `local entry 4100 of ...`).
    pub grasp: String,
    pub what: String,
}

/// `stable_grasps` of the database's stable grasps, evenly spread (all when it has fewer),
/// each with its own record and one of its local entries, at a different grid point for
/// each so that the sample covers the grid.
pub fn sampled_grasps(d: &ArchivedExperienceData, stable_grasps: usize) -> Vec<SampledGrasp> {
    let n = d.stable.len();
    let count = stable_grasps.min(n);
    let mut out = Vec::with_capacity(2 * count);
    for k in 0..count {
        let stable = k * n / count;
        out.push(SampledGrasp {
            stable,
            entry: None,
        });
        let record = &d.stable[stable];
        let local = record.local_count.to_native() as usize;
        if local > 0 {
            // A stride prime to any grid size the configs make, so consecutive samples land
            // on grid points far apart.
            let offset = (k * 4099 + local / 2) % local;
            out.push(SampledGrasp {
                stable,
                entry: Some(record.local_start.to_native() as usize + offset),
            });
        }
    }
    out
}

/// Simulates again the [`sampled_grasps`] of `d` with the settings of its own build config and
/// compares each with what `d` holds: joints, tactile readings and contacts (and for a local
/// entry its grid point and adjustment). The number of grasps simulated, or the first that
/// differs.
pub fn resimulate_sample(d: &ArchivedExperienceData, stable_grasps: usize) -> Result<usize, Drift> {
    let config = DbConfig::parse(
        d.build_config.as_str(),
        Path::new("the database's build config"),
    )
    .map_err(|e| Drift {
        grasp: "the database's build config".to_string(),
        what: e.to_string(),
    })?;
    let models = config.primitives.models();
    let candidates = &config.stable_grasps.candidates;
    let grid = grid_points(&config);
    let (table, settings) = (config.stable_grasps.table, config.world);
    let sample = sampled_grasps(d, stable_grasps);
    let drift = |grasp: &str, what: String| Drift {
        grasp: grasp.to_string(),
        what,
    };
    // Per stable grasp: its model, pose and object once, then its own record and entries.
    for of_one in sample.chunk_by(|a, b| a.stable == b.stable) {
        let i = of_one[0].stable;
        let record = &d.stable[i];
        let (m, c) = (
            record.model.to_native() as usize,
            record.grasp.to_native() as usize,
        );
        let (Some(model), Some(candidate)) = (models.get(m), candidates.get(c)) else {
            return Err(drift(
                &format!("stable grasp {i}"),
                format!("names model {m} and candidate {c}, which its build config does not have"),
            ));
        };
        let stable_name = format!("stable grasp {i} ({}, {candidate})", model.spec());
        let pose = primitive_grasp(model, candidate)
            .and_then(|spec| spec.to_pose().ok())
            .ok_or_else(|| drift(&stable_name, "this build has no such grasp".to_string()))?;
        let object = Arc::new(
            Object::from_primitive(model).map_err(|e| drift(&stable_name, e.to_string()))?,
        );
        for s in of_one {
            match s.entry {
                None => {
                    let (_, outcome) = closed_as_planned(&object, &pose, table, settings)
                        .ok_or_else(|| drift(&stable_name, "its approach is now blocked".into()))?;
                    let stored = Stored {
                        joints: std::array::from_fn(|k| record.joints[k].to_native()),
                        readings: &d.stable_readings[i * READINGS..(i + 1) * READINGS],
                        contacts: d.stable_contacts_of(i),
                    };
                    stored
                        .compare(&GraspRecord::from_outcome(&outcome))
                        .map_err(|what| drift(&stable_name, what))?;
                }
                Some(j) => {
                    let name = format!("local entry {j} of {stable_name}");
                    let offset = j - record.local_start.to_native() as usize;
                    let stored_point: [f32; PERTURBATION_LEN] = std::array::from_fn(|k| {
                        d.local_perturbations[j * PERTURBATION_LEN + k].to_native()
                    });
                    let point = grid.get(offset).copied().filter(|g| *g == stored_point).ok_or_else(
                        || drift(&name, format!("grid point {stored_point:?} is not its build config's grid point {offset}")),
                    )?;
                    let (adjustment, now) = local_entry(&object, &pose, point, table, settings);
                    let stored = Stored {
                        joints: d.entry_joints(j),
                        readings: &d.local_readings[j * READINGS..(j + 1) * READINGS],
                        contacts: d.entry_contacts(j),
                    };
                    stored.compare(&now).map_err(|what| drift(&name, what))?;
                    let stored_adjustment: [f32; ADJUSTMENT_LEN] = std::array::from_fn(|k| {
                        d.local_adjustments[j * ADJUSTMENT_LEN + k].to_native()
                    });
                    if stored_adjustment != adjustment {
                        return Err(drift(
                            &name,
                            format!(
                                "its adjustment was {stored_adjustment:?} and is now {adjustment:?}"
                            ),
                        ));
                    }
                }
            }
        }
    }
    Ok(sample.len())
}

/// What the file holds of one grasp.
struct Stored<'a> {
    joints: [f32; JOINTS],
    readings: &'a [u8],
    contacts: &'a [F32],
}

impl Stored<'_> {
    /// The first way `now` differs from what is stored, in words.
    fn compare(&self, now: &GraspRecord) -> Result<(), String> {
        if self.joints != now.joints {
            return Err(format!(
                "its joints were {:?} rad and are now {:?}",
                self.joints, now.joints
            ));
        }
        let stored_contacts = self.contacts.len() / 3;
        if stored_contacts != now.contacts.len() {
            return Err(format!(
                "it had {stored_contacts} contacts and now has {}",
                now.contacts.len()
            ));
        }
        let farthest = now
            .contacts
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let s = &self.contacts[3 * i..3 * i + 3];
                (0..3)
                    .map(|k| (s[k].to_native() - c[k]).abs())
                    .fold(0.0, f32::max)
            })
            .fold(0.0, f32::max);
        if farthest > 0.0 {
            return Err(format!(
                "its contacts moved, by up to {farthest:.3} mm along an axis"
            ));
        }
        let cells = self
            .readings
            .iter()
            .zip(&now.readings)
            .filter(|(a, b)| a != b)
            .count();
        if cells > 0 {
            return Err(format!("its tactile readings differ in {cells} cells"));
        }
        Ok(())
    }
}
