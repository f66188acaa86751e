//! The learned stability classifier: a support vector machine with an RBF kernel over one
//! of the frame descriptions of [`crate::features`], trained by `tgrasp-db train-stability`
//! (crate `stability_train`) and kept in a model file (header and checksum as in
//! [`crate::file`], then the model in postcard).
//!
//! The decision is evaluated here, not by the training crate: a weighted sum of the kernel
//! against each support vector, in f32, a few microseconds per frame. A frame is judged
//! stable when the decision reaches the threshold chosen in training for the precision of
//! "stable" (a false "stable" drops the object; a false "unstable" costs one adjustment).

use crate::features::{self, FeatureSet, DESCRIPTOR_LEN};
use crate::file::{self, FileError, FileKind};
use ipc::{Header, MessageError, StabilityVerdict, TactileFrame, CELLS};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The model file: "TGSTABMD", version 1.
pub const MODEL_FILE: FileKind = FileKind {
    magic: *b"TGSTABMD",
    version: 2,
    what: "stability model",
};

/// A model file that cannot be used, and why.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error(transparent)]
    File(#[from] FileError),
    #[error("{path}: damaged stability model: {why}")]
    Decode { path: PathBuf, why: String },
    #[error("{path}: inconsistent stability model: {why}; retrain it (tgrasp-db train-stability)")]
    Inconsistent { path: PathBuf, why: String },
    #[error("{path}: cannot encode the model: {why}")]
    Encode { path: PathBuf, why: String },
}

/// One frame as a compact record: what the classifier reads of a `TactileFrame`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameRecord {
    pub joints: [f32; hand::RECORDED_JOINTS],
    /// The 96 readings.
    pub readings: Vec<f32>,
    /// Active cell centres, hand frame, mm.
    pub contacts: Vec<[f32; 3]>,
    /// The cell of each contact.
    pub cells: Vec<u8>,
}

impl FrameRecord {
    pub fn of(frame: &TactileFrame) -> Self {
        let (points, cells) = frame.active_contacts();
        FrameRecord {
            joints: frame.joints,
            readings: frame.readings.to_vec(),
            contacts: points.to_vec(),
            cells: cells.to_vec(),
        }
    }

    /// The frame (header and hand pose zero: the classifier does not read them).
    pub fn to_frame(&self) -> TactileFrame {
        let mut f = TactileFrame::empty(Header::default());
        f.joints = self.joints;
        for (r, &v) in f.readings.iter_mut().zip(&self.readings) {
            *r = v;
        }
        let n = self.contacts.len().min(self.cells.len()).min(CELLS);
        f.contact_count = n as u32;
        f.contacts[..n].copy_from_slice(&self.contacts[..n]);
        f.contact_cells[..n].copy_from_slice(&self.cells[..n]);
        f
    }
}

/// An RBF support vector machine's decision function:
/// `sum_i coef_i * exp(-|x - sv_i|^2 / kernel_width) - rho`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RbfSvm {
    pub dim: usize,
    /// Support vectors, row after row (`dim` values each), standardised features.
    pub support: Vec<f32>,
    /// Each support vector's weight (its label's sign included).
    pub coef: Vec<f32>,
    pub rho: f32,
    /// The kernel's width (linfa's Gaussian `eps`).
    pub kernel_width: f32,
}

impl RbfSvm {
    pub fn decision(&self, x: &[f32]) -> f32 {
        let inv = 1.0 / self.kernel_width;
        let mut sum = 0.0f32;
        for (sv, &c) in self.support.chunks_exact(self.dim).zip(&self.coef) {
            sum += c * (-squared_distance(sv, x) * inv).exp();
        }
        sum - self.rho
    }
}

/// In eight running sums: one sum would be a chain of dependent additions, which the
/// compiler may not reorder; eight independent ones vectorise (a frame in 8 to 12 us at p50
/// rather than 25).
fn squared_distance(a: &[f32], b: &[f32]) -> f32 {
    const LANES: usize = 8;
    let mut lanes = [0.0f32; LANES];
    let (a_rest, b_rest) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let tail: f32 = a_rest
        .remainder()
        .iter()
        .zip(b_rest.remainder())
        .map(|(p, q)| (p - q) * (p - q))
        .sum();
    for (pa, pb) in a_rest.zip(b_rest) {
        for k in 0..LANES {
            let d = pa[k] - pb[k];
            lanes[k] += d * d;
        }
    }
    lanes.iter().sum::<f32>() + tail
}

/// A frame kept with the model and the decision the training run computed for it: the model
/// must give the same on any machine that loads it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReferenceFrame {
    pub frame: FrameRecord,
    pub decision: f32,
}

/// How the model was made, for `inspect` and the README.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// The training data set's checksum and sample count.
    pub data_crc: u32,
    pub samples: usize,
    /// The SVM's C and kernel width as chosen by cross-validation.
    pub c: f64,
    pub kernel_width: f64,
    /// The precision of "stable" the threshold was chosen for, on the cross-validation.
    pub target_precision: f64,
    /// The share of truly unstable grasps the "confidently unstable" level was chosen for.
    pub target_unstable_precision: f64,
}

/// The trained classifier.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StabilityModel {
    pub features: FeatureSet,
    /// The words of the bag of words (empty for the geometric description).
    pub codebook: Vec<[f32; DESCRIPTOR_LEN]>,
    /// Standardisation: (x - mean) / scale, per feature.
    pub mean: Vec<f32>,
    pub scale: Vec<f32>,
    pub svm: RbfSvm,
    /// Judged stable when the decision reaches this.
    pub threshold: f32,
    /// Judged confidently unstable at or below this decision (at most `threshold`): on the
    /// cross-validation, the grasps there were truly unstable in the target share.
    pub confidently_unstable_at: f32,
    pub provenance: Provenance,
    pub reference: Vec<ReferenceFrame>,
}

impl StabilityModel {
    /// The feature vector of a frame, standardised.
    pub fn features(&self, frame: &TactileFrame) -> Vec<f32> {
        let mut x = Vec::with_capacity(self.mean.len());
        features::describe(self.features, frame, &self.codebook, &mut x);
        for ((v, m), s) in x.iter_mut().zip(&self.mean).zip(&self.scale) {
            *v = (*v - m) / s;
        }
        x
    }

    /// The SVM's decision on a frame (stable at or above `threshold`).
    pub fn decision(&self, frame: &TactileFrame) -> f32 {
        self.svm.decision(&self.features(frame))
    }

    /// The verdict on a frame (it must be valid: a bad frame is not judged). The verdict's
    /// score is the margin over the threshold; confidently unstable at or below
    /// `confidently_unstable_at`.
    // The analytic estimate's signature too (`StabilityEstimate::judge`): `Judge` dispatches
    // to either; the verdict itself is built once, by `StabilityVerdict::on_frame`.
    pub fn judge(
        &self,
        frame: &TactileFrame,
        now_ns: u64,
    ) -> Result<StabilityVerdict, MessageError> {
        frame.validate()?;
        let decision = self.decision(frame);
        let margin = decision - self.threshold;
        let confident = margin < 0.0 && decision <= self.confidently_unstable_at;
        Ok(StabilityVerdict::on_frame(
            frame,
            now_ns,
            margin >= 0.0,
            confident,
            margin,
        ))
    }

    /// What is wrong with the model's shapes, if anything.
    fn inconsistency(&self) -> Option<String> {
        let words = self.codebook.len();
        let dim = self.features.len(words);
        if self.features.uses_codebook() && words == 0 {
            return Some(format!("{} needs a codebook", self.features.name()));
        }
        if self.mean.len() != dim || self.scale.len() != dim || self.svm.dim != dim {
            return Some(format!(
                "{} features with {words} words are {dim} values; mean {}, scale {}, svm {}",
                self.features.name(),
                self.mean.len(),
                self.scale.len(),
                self.svm.dim
            ));
        }
        if self.svm.support.len() != self.svm.coef.len() * dim {
            return Some(format!(
                "{} support values for {} weights of {dim}",
                self.svm.support.len(),
                self.svm.coef.len()
            ));
        }
        let finite = |v: &[f32]| v.iter().all(|x| x.is_finite());
        if !(finite(&self.mean)
            && finite(&self.svm.support)
            && finite(&self.svm.coef)
            && self.scale.iter().all(|s| s.is_finite() && *s > 0.0)
            && self.svm.kernel_width.is_finite()
            && self.svm.kernel_width > 0.0
            && self.svm.rho.is_finite()
            && self.threshold.is_finite()
            && self.confidently_unstable_at.is_finite())
        {
            return Some("a number that is not finite or a scale not positive".into());
        }
        None
    }

    /// Writes the model file atomically.
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        let payload = postcard::to_allocvec(self).map_err(|e| ModelError::Encode {
            path: path.to_path_buf(),
            why: e.to_string(),
        })?;
        file::write(path, &MODEL_FILE, &payload)?;
        Ok(())
    }

    /// Reads a model file: header, checksum, decoding, shapes, and the reference frames'
    /// decisions, each refused with a one-line error naming the file.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        let payload = file::read(path, &MODEL_FILE)?;
        let model: StabilityModel =
            postcard::from_bytes(&payload).map_err(|e| ModelError::Decode {
                path: path.to_path_buf(),
                why: e.to_string(),
            })?;
        let inconsistent = |why: String| ModelError::Inconsistent {
            path: path.to_path_buf(),
            why,
        };
        if let Some(why) = model.inconsistency() {
            return Err(inconsistent(why));
        }
        for (k, r) in model.reference.iter().enumerate() {
            let d = model.decision(&r.frame.to_frame());
            if (d - r.decision).abs() > 1e-3 * (1.0 + r.decision.abs()) {
                return Err(inconsistent(format!(
                    "reference frame {k}: decision {d}, the training run's {}",
                    r.decision
                )));
            }
        }
        Ok(model)
    }
}
