//! Is the grasp stable? Judged from the tactile frame alone: no ground truth (object pose,
//! shape, mass) reaches this crate.
//!
//! Two judges behind [`Judge`]: the learned classifier ([`model`], over the frame
//! descriptions of [`features`], trained in simulation by the `stability_train` crate) and
//! the analytic estimate below, kept for comparison.
//!
//! The analytic estimate: every contact pushes along its pad's inward normal (known from the
//! joint values), with the friction cones of the grasp analysis; the object's centre is
//! taken as the contacts' centroid and its size as their spread. The grasp is judged stable
//! when the Ferrari-Canny epsilon of those wrenches reaches `min_epsilon` (a 6-D hull: about
//! 17 ms a frame).

pub mod features;
pub mod file;
pub mod model;

pub use features::FeatureSet;
pub use model::{FrameRecord, ModelError, StabilityModel};

use grasp_quality::{
    contact_wrenches, origin_depth, spread_out, ObjectContact, QualitySettings, Wrench,
};
use hand::{tactile_cells, HandJoints};
use ipc::{MessageError, StabilityVerdict, TactileFrame};
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

/// Parameters of the estimate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimateSettings {
    /// Friction cones and soft contacts as in the grasp analysis.
    pub quality: QualitySettings,
    /// Judged stable at or above this epsilon.
    pub min_epsilon: f64,
    /// Contacts kept per pad (the most spread out), to keep the hull small.
    pub contacts_per_pad: usize,
}

impl Default for EstimateSettings {
    fn default() -> Self {
        EstimateSettings {
            quality: QualitySettings::default(),
            min_epsilon: 0.05,
            contacts_per_pad: 3,
        }
    }
}

/// The analytic stability estimate.
#[derive(Clone, Copy, Debug, Default)]
pub struct StabilityEstimate {
    pub settings: EstimateSettings,
}

impl StabilityEstimate {
    pub fn new(settings: EstimateSettings) -> Self {
        StabilityEstimate { settings }
    }

    /// The estimated epsilon of a frame's contacts (<= 0: cannot hold).
    pub fn epsilon(&self, frame: &TactileFrame) -> f64 {
        let joints = HandJoints::from_recorded(frame.joints);
        let poses = hand::kinematics::link_poses(&joints);
        let cells = tactile_cells();
        let (points, ids) = frame.active_contacts();
        let mut per_pad: [Vec<ObjectContact>; 4] = Default::default();
        for (p, &cell) in points.iter().zip(ids) {
            let c = &cells[cell as usize % cells.len()];
            let pad_normal = poses[c.link.index()].rotation * c.normal;
            per_pad[(cell as usize / hand::CELLS_PER_PAD).min(3)].push(ObjectContact {
                link: c.link,
                position: Point3::from(*p),
                // The object's surface faces the pad.
                normal: -pad_normal,
            });
        }
        let contacts: Vec<ObjectContact> = per_pad
            .into_iter()
            .flat_map(|pad| spread_out(pad, self.settings.contacts_per_pad))
            .collect();
        if contacts.is_empty() {
            return 0.0;
        }
        let centroid = contacts
            .iter()
            .fold(Vector3::zeros(), |a, c| a + c.position.coords)
            / contacts.len() as f32;
        let radius = contacts
            .iter()
            .map(|c| (c.position.coords - centroid).norm())
            .fold(10.0f32, f32::max);
        let wrenches: Vec<Wrench> = contact_wrenches(
            &contacts,
            &Point3::from(centroid),
            radius,
            &self.settings.quality,
        )
        .into_iter()
        .map(|(_, w)| w)
        .collect();
        origin_depth(&wrenches)
    }

    /// The verdict on a frame (it must be valid: a bad frame is not judged).
    pub fn judge(
        &self,
        frame: &TactileFrame,
        now_ns: u64,
    ) -> Result<StabilityVerdict, MessageError> {
        frame.validate()?;
        let epsilon = self.epsilon(frame);
        let stable = epsilon >= self.settings.min_epsilon;
        // No calibration to be confident with: every unstable verdict counts.
        let confident = !stable;
        Ok(StabilityVerdict::on_frame(
            frame,
            now_ns,
            stable,
            confident,
            epsilon as f32,
        ))
    }
}

/// The stability process's judge: the learned classifier or the analytic estimate.
#[derive(Clone, Debug)]
pub enum Judge {
    Classifier(Box<StabilityModel>),
    Analytic(StabilityEstimate),
}

impl Judge {
    /// The verdict on a frame (it must be valid: a bad frame is not judged).
    pub fn judge(
        &self,
        frame: &TactileFrame,
        now_ns: u64,
    ) -> Result<StabilityVerdict, MessageError> {
        match self {
            Judge::Classifier(m) => m.judge(frame, now_ns),
            Judge::Analytic(e) => e.judge(frame, now_ns),
        }
    }
}
