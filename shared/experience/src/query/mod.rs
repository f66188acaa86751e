//! The paper's query: the grasp distance of Eq. 1, Algorithm 1 over the memory-mapped
//! database, and the decisions of Fig. 2.
//!
//! Eq. 1: `D = alpha |s1 - s2| + 1/2 sum_m min_n |c1_m - c2_n| + 1/2 sum_n min_m |c2_n - c1_m|`
//! over contact positions, with the spread as the selected DOF. When exactly one side has no
//! contacts, D is infinite: no contact set is similar to none. An actual grasp without
//! contacts has no similar experience at all, whatever the database holds.
//!
//! Local entries farther than t2 are not similar experience: a neighbourhood's reference
//! distance sums its best (up to `best_entries`) entries within t2, and one with fewer such
//! entries ranks after every full one. This is also what lets the search prune hard.
//!
//! Two implementations share the same arithmetic for every distance they finish, so they
//! agree bit for bit: `reference` computes every distance and sorts; `fast` skips records
//! (neighbourhoods, groups, blocks, entries) whose lower bound (exact spread term + gaps
//! between contacts and pad boxes) cannot beat the current best, and abandons a distance as
//! soon as its partial sum does. D is not a metric: no bound here uses the triangle
//! inequality, only that the distance between two points is at least the gap between boxes
//! that contain them.
//!
//! The files: `distance` (Eq. 1, the chamfer terms, the actual grasp's contacts as structure
//! of arrays), `bounds` (lower bounds against pad boxes), `average` (the adjustment from the
//! best entries), `reference` (every distance, sorted), `search` (the pruned search) and
//! `tightness` (each level's bounds against the distances they bound, a diagnostic).
//! This one holds the settings, the results, and Algorithm 1 around either path.

mod average;
mod bounds;
mod distance;
mod reference;
mod search;
#[cfg(test)]
mod tests;
mod tightness;

pub use average::{entry_weight, weighted_average};
pub use distance::grasp_distance;
pub use search::QueryStats;
pub use tightness::{BoundLevel, BoundTightness};

use crate::schema::ArchivedExperienceData;
use distance::SoaContacts;
use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Parameters of the query (the paper's defaults).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QuerySettings {
    /// Weight of the spread term, per radian (alpha = 100: 0.01 rad counts as 1 mm).
    pub alpha: f32,
    /// Nearest stable grasps whose local experience is searched (more than there are: all).
    pub k: usize,
    /// Best local entries that make the reference distance and the adjustment.
    pub best_entries: usize,
    /// Below this distance to a stable grasp, the grasp is close enough to experience.
    pub t1: f32,
    /// Above this distance to all experience, there is no similar experience.
    pub t2: f32,
    /// Threads the fast path searches the neighbourhoods on (1: the caller's alone). The
    /// result does not depend on it.
    pub threads: usize,
    /// What t1 and t2 are measured in (the paper's: Eq. 1's sums as they are).
    pub scale: DistanceScale,
    /// Stable grasps whose approach made an angle with gravity more than this many degrees
    /// from the actual grasp's are not compared (0 is from above, 90 from the side); 180
    /// compares with all. The contacts alone do not say where the table and gravity are,
    /// and an adjustment learned approaching from another side moves the hand wrongly:
    /// matched to a top grasp's experience, a side grasp turns about its approach axis and
    /// slides along the object's height (on the five novel objects, 100 pose errors each,
    /// the wineglass fell from 0.88 to 0.77 when top grasps joined the database; README,
    /// "The experience query"). The roll about the approach is not compared: a side grasp
    /// with the thumb up matches one with the thumb down (the canteen's). Needs the actual
    /// grasp's `down`.
    pub max_approach_tilt_deg: f32,
}

/// How the thresholds meet Eq. 1. Eq. 1 sums over contacts, so a frame with many contacts
/// is far from everything by its count alone; per contact, t1 and t2 are millimetres per
/// contact of the frame, that is Eq. 1 is compared with `t * contacts`. The frame's count
/// is the same for every entry of one query, so the ranking, the neighbourhood chosen and
/// the adjustment are Eq. 1's exactly (the fast path stays exact); only the decisions move.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DistanceScale {
    /// Eq. 1 against t1 and t2 as they are.
    #[default]
    Paper,
    /// Eq. 1 per contact of the frame against t1 and t2.
    PerContact,
}

/// t1 and t2 per contact, calibrated on the primitives alone: on the unstable touch frames
/// of `tgrasp-db eval-adjust --objects primitives --trials 200 --judge classifier` (seed 1,
/// dynamic world), t2 = 5.0 leaves beyond it the share the paper's t2 = 30 does (29% of the
/// frames with contacts); no frame there lies below the paper's t1 = 10 (the nearest stable
/// grasp is at least 4.8 per contact), so t1 keeps the paper's ratio, a third of t2.
pub const PER_CONTACT_T1: f32 = 1.7;
pub const PER_CONTACT_T2: f32 = 5.0;

impl QuerySettings {
    /// The settings a query can work with, or the first that is not, as `(field, why)`:
    /// one check for every front end (experience_query's flags, tgrasp-db's).
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        let finite = |v: f32| v.is_finite() && v >= 0.0;
        if !finite(self.alpha) {
            return Err((
                "alpha",
                format!("{}: must be a finite number >= 0", self.alpha),
            ));
        }
        if !finite(self.t1) || !finite(self.t2) {
            return Err((
                "t1/t2",
                format!(
                    "{} / {}: must be finite numbers >= 0 (Eq. 1 distances)",
                    self.t1, self.t2
                ),
            ));
        }
        if self.t1 > self.t2 {
            return Err((
                "t1/t2",
                format!(
                    "t1 {} > t2 {}: close enough (t1) must not lie beyond no similar experience (t2)",
                    self.t1, self.t2
                ),
            ));
        }
        if self.k == 0 || self.best_entries == 0 {
            return Err(("k", "k and best_entries must be at least 1".into()));
        }
        if !(0.0..=180.0).contains(&self.max_approach_tilt_deg) {
            return Err((
                "max-approach-tilt-deg",
                format!("{}: must be 0 to 180 degrees", self.max_approach_tilt_deg),
            ));
        }
        if !(1..=64).contains(&self.threads) {
            return Err(("threads", format!("{}: must be 1 to 64", self.threads)));
        }
        Ok(())
    }
}

impl Default for QuerySettings {
    fn default() -> Self {
        QuerySettings {
            alpha: 100.0,
            // Every stable grasp of the default database (258 on 55 models). The k nearest by
            // Eq. 1 to the stable grasps alone miss the right neighbourhood when the pose error
            // is large (the distance to a stable grasp grows with the error): with k = 10 of
            // the one-grasp database's 55, half the primitive trials of `eval-adjust` found no
            // similar experience; with all of them, 9%. It costs query time: see
            // bench/README.md.
            k: 1024,
            best_entries: 5,
            t1: 10.0,
            t2: 30.0,
            threads: 1,
            scale: DistanceScale::Paper,
            // Side grasps apart from top grasps (90 degrees), tilted side grasps with side
            // grasps (up to 30).
            max_approach_tilt_deg: 45.0,
        }
    }
}

/// What the query decides (the paper's Fig. 2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Decision {
    /// Closer than t1 to a stable grasp: treat as stable.
    CloseEnough,
    /// Adjust the hand by the synthesised adjustment.
    Adjust,
    /// Farther than t2 from all experience: explore the local geometry.
    NoSimilarExperience,
}

/// The grasp as the hand felt it: spread (the selected DOF), tactile contact positions in
/// the hand frame (mm), the tactile cell of each contact (which tells its pad), and where
/// gravity points in the hand frame when the hand knows its pose in the world.
#[derive(Clone, Copy, Debug)]
pub struct ActualGrasp<'a> {
    pub spread: f32,
    pub contacts: &'a [[f32; 3]],
    pub cells: &'a [u8],
    /// Gravity's direction in the hand frame (unit); `None`: compared with every stable
    /// grasp whatever its direction.
    pub down: Option<Vector3<f32>>,
}

/// Gravity's direction in the frame of a hand at `pose` (`[x, y, z, qw, qx, qy, qz]`, world
/// or object frame, z up); `None` when the pose's quaternion is not a rotation (a frame
/// that does not say where the hand is).
pub fn down_in_hand(pose: &[f32; 7]) -> Option<Vector3<f32>> {
    let norm = pose[3..].iter().map(|v| v * v).sum::<f32>().sqrt();
    if !norm.is_finite() || (norm - 1.0).abs() > 1e-2 {
        return None;
    }
    let hand = hand::pose_from_array(pose);
    Some(hand.rotation.inverse_transform_vector(&-Vector3::z()))
}

/// The angle between a hand's approach (its z axis) and gravity, degrees, from gravity's
/// direction in the hand frame: 0 approaching from above, 90 from the side.
pub fn approach_angle_to_gravity_deg(down: &Vector3<f32>) -> f32 {
    (down.z / down.norm().max(f32::EPSILON))
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

/// A hand adjustment <p, o, s> in the hand frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Adjustment {
    pub position_mm: Vector3<f32>,
    pub orientation: UnitQuaternion<f32>,
    pub spread_rad: f32,
}

impl Adjustment {
    pub fn identity() -> Self {
        Adjustment {
            position_mm: Vector3::zeros(),
            orientation: UnitQuaternion::identity(),
            spread_rad: 0.0,
        }
    }
}

/// The answer to one query.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct QueryResult {
    pub decision: Decision,
    /// Distance to the nearest stable grasp.
    pub nearest_stable_distance: f32,
    /// The nearest distance to any experience searched (stable grasps and local entries).
    pub nearest_distance: f32,
    /// The nearest stable grasp (ties: the smaller index).
    pub nearest_stable: Option<usize>,
    /// Stable grasps whose local experience was searched: those approached alike (the
    /// approach rule), and of them the k nearest when k is fewer.
    pub searched_stable: usize,
    /// The stable grasp in whose neighbourhood the grasp is best located.
    pub chosen_stable: Option<usize>,
    /// Sum of the best entries' distances in that neighbourhood.
    pub reference_distance: f32,
    /// Its best local entries, (entry index, distance), nearest first.
    pub best_entries: Vec<(usize, f32)>,
    /// The synthesised adjustment (identity unless the decision is `Adjust`).
    pub adjustment: Adjustment,
}

/// (distance, index) pairs, nearest first.
type Ranked = Vec<(f32, usize)>;

fn sorted_n(mut all: Vec<(f32, usize)>, n: usize) -> Vec<(f32, usize)> {
    all.retain(|(d, _)| d.is_finite());
    all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    all.truncate(n);
    all
}

/// Algorithm 1 over an open database.
#[derive(Clone, Copy)]
pub struct ExperienceQuery<'db> {
    pub data: &'db ArchivedExperienceData,
    pub settings: QuerySettings,
}

impl std::fmt::Debug for ExperienceQuery<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ExperienceQuery")
            .field("stable_grasps", &self.data.stable.len())
            .field("settings", &self.settings)
            .finish()
    }
}

impl<'db> ExperienceQuery<'db> {
    pub fn new(data: &'db ArchivedExperienceData, settings: QuerySettings) -> Self {
        ExperienceQuery { data, settings }
    }

    /// The query for one frame of `contacts` contacts: its thresholds in Eq. 1's units.
    pub(super) fn for_frame(&self, contacts: usize) -> Self {
        let mut query = *self;
        if self.settings.scale == DistanceScale::PerContact {
            let n = contacts as f32;
            query.settings.t1 *= n;
            query.settings.t2 *= n;
        }
        query
    }

    fn stable_spread(&self, i: usize) -> f32 {
        self.data.stable[i].joints[0].to_native()
    }

    fn entry_spread(&self, j: usize) -> f32 {
        self.data.local_joints[j * crate::schema::JOINTS].to_native()
    }

    /// Whether stable grasp `i` was approached alike (the approach rule) with the actual
    /// grasp, whose approach makes `actual_tilt` degrees with gravity when it is known.
    fn approached_alike(&self, i: usize, actual_tilt: Option<f32>) -> bool {
        let max_tilt = self.settings.max_approach_tilt_deg;
        match actual_tilt {
            Some(tilt) if max_tilt < 180.0 => {
                let pose = self.data.stable[i].hand_pose.map(|v| v.to_native());
                down_in_hand(&pose)
                    .is_none_or(|d| (approach_angle_to_gravity_deg(&d) - tilt).abs() <= max_tilt)
            }
            _ => true,
        }
    }

    /// Eq. 1 to stable grasp `i`, by the structure-of-arrays arithmetic (the reference's
    /// result bit for bit, tested), abandoned once past `bar` (None).
    fn stable_distance_within(&self, i: usize, soa: &mut SoaContacts, bar: f32) -> Option<f32> {
        let contacts = self.data.stable_contacts_of(i);
        if contacts.is_empty() {
            return None; // the actual grasp has contacts: infinitely far
        }
        let base = self.settings.alpha * (soa.spread - self.stable_spread(i)).abs();
        soa.distance_within(base, contacts, bar, 0.0)
    }

    /// `candidates`' distances, every one computed, nearest first (ties: smaller index).
    fn ranked(&self, candidates: &[usize], soa: &mut SoaContacts) -> Vec<(f32, usize)> {
        let all = candidates
            .iter()
            .map(|&i| {
                let d = self.stable_distance_within(i, soa, f32::INFINITY);
                (d.unwrap_or(f32::INFINITY), i)
            })
            .collect();
        sorted_n(all, usize::MAX)
    }

    /// The stable grasps to search (ascending index) and the nearest stable grasp: the
    /// approach rule's, and of them the k nearest when k is fewer (then every distance is
    /// needed and computed); otherwise `nearest` finds the nearest of them.
    fn searched_stable(
        &self,
        actual: &ActualGrasp,
        soa: &mut SoaContacts,
        nearest: impl FnOnce(&[usize], &mut SoaContacts) -> Option<(f32, usize)>,
    ) -> (Vec<usize>, Option<(f32, usize)>) {
        let actual_tilt = actual.down.as_ref().map(approach_angle_to_gravity_deg);
        let alike: Vec<usize> = (0..self.data.stable.len())
            .filter(|&i| self.approached_alike(i, actual_tilt))
            .collect();
        if self.settings.k >= alike.len() {
            let nearest = nearest(&alike, soa);
            return (alike, nearest);
        }
        let ranked = self.ranked(&alike, soa);
        let mut searched: Vec<usize> = ranked.iter().take(self.settings.k).map(|r| r.1).collect();
        searched.sort_unstable();
        (searched, ranked.first().copied())
    }

    fn local_range(&self, i: usize) -> std::ops::Range<usize> {
        let s = &self.data.stable[i];
        let start = s.local_start.to_native() as usize;
        start..start + s.local_count.to_native() as usize
    }

    /// The query around the per-neighbourhood search `best_in`: given the stable grasps to
    /// search (ascending index) and the nearest one, it returns for each (in that order) its
    /// best entries, or none when it cannot be chosen. `nearest` finds the nearest of the
    /// candidates it is given. The choice does not depend on the order of the search.
    fn run(
        &self,
        actual: &ActualGrasp,
        nearest: impl FnOnce(&[usize], &mut SoaContacts) -> Option<(f32, usize)>,
        best_in: impl FnOnce(&[usize], Option<usize>, &mut SoaContacts) -> Vec<Ranked>,
    ) -> QueryResult {
        let s = self.settings;
        let no_experience =
            |nearest_stable: Option<(f32, usize)>, searched_stable: usize| QueryResult {
                decision: Decision::NoSimilarExperience,
                nearest_stable_distance: nearest_stable.map_or(f32::INFINITY, |n| n.0),
                nearest_distance: nearest_stable.map_or(f32::INFINITY, |n| n.0),
                nearest_stable: nearest_stable.map(|n| n.1),
                searched_stable,
                chosen_stable: None,
                reference_distance: f32::INFINITY,
                best_entries: Vec::new(),
                adjustment: Adjustment::identity(),
            };
        if actual.contacts.is_empty() {
            return no_experience(None, 0);
        }
        let mut soa = SoaContacts::new(actual);
        let (searched, nearest_grasp) = self.searched_stable(actual, &mut soa, nearest);
        let nearest_stable = nearest_grasp.map_or(f32::INFINITY, |n| n.0);
        // (reference distance, stable grasp, its best entries)
        let mut chosen: Option<(f32, usize, Ranked)> = None;
        let found = best_in(&searched, nearest_grasp.map(|n| n.1), &mut soa);
        for (&i, entries) in searched.iter().zip(found) {
            if entries.is_empty() {
                continue;
            }
            let reference: f32 = entries.iter().map(|e| e.0).sum();
            // A neighbourhood with fewer usable entries (the rest have no contacts) ranks
            // after every full one; among equals, the smaller sum wins, then the smaller
            // index (the order searched).
            let missing = s.best_entries - entries.len();
            let better = chosen
                .as_ref()
                .is_none_or(|(r, _, e)| (missing, reference) < (s.best_entries - e.len(), *r));
            if better {
                chosen = Some((reference, i, entries));
            }
        }
        // The nearest experience: the nearest stable grasp or the chosen neighbourhood's
        // nearest entry (an abandoned neighbourhood's entries are not all known).
        let nearest_entry = chosen.as_ref().map_or(f32::INFINITY, |c| c.2[0].0);
        let nearest = nearest_stable.min(nearest_entry);
        let Some((reference, stable, entries)) = chosen else {
            return no_experience(nearest_grasp, searched.len());
        };
        let decision = if nearest_stable < s.t1 {
            Decision::CloseEnough
        } else if nearest > s.t2 {
            Decision::NoSimilarExperience
        } else {
            Decision::Adjust
        };
        let adjustment = match decision {
            Decision::Adjust => weighted_average(
                &entries
                    .iter()
                    .map(|&(d, j)| (entry_weight(d), self.data.entry_adjustment(j)))
                    .collect::<Vec<_>>(),
            ),
            _ => Adjustment::identity(),
        };
        QueryResult {
            decision,
            nearest_stable_distance: nearest_stable,
            nearest_distance: nearest,
            nearest_stable: nearest_grasp.map(|n| n.1),
            searched_stable: searched.len(),
            chosen_stable: Some(stable),
            reference_distance: reference,
            best_entries: entries.iter().map(|&(d, j)| (j, d)).collect(),
            adjustment,
        }
    }
}
