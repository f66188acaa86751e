//! Fixed-length descriptions of one tactile frame for the classifier: the joint values and
//! the contacts, from the frame alone (nothing of the object is known here).
//!
//! Three descriptions, compared by `tgrasp-db train-stability` (README, "Stability from
//! touch"):
//! - **geometric** ([`geometric`], [`GEOMETRIC_LEN`] values): per pad (the three fingertips
//!   and the palm) the share of its cells in contact, their mean reading, the contacts'
//!   centroid and spread, and the pad's normal from the joints; per pair of pads whether both
//!   touch, how far their normals oppose, how far apart they are and how squarely they face
//!   each other; the contacts' overall count, spread and centroid.
//! - **relative** ([`relative`], the same [`GEOMETRIC_LEN`] values): the geometric
//!   description with its lengths divided by the hand's aperture (the widest span between
//!   the fingertip pads, from the joints) and each pad's reading as its share of the whole
//!   frame's (the fingers' force balance), so that a small box and a large one grasped alike
//!   are described alike.
//! - **bag of words** ([`bag_of_words`]): every contact described locally (its position, its
//!   pad's normal, its reading, its pad), each description assigned to the nearest word of a
//!   codebook learned by k-means on the training contacts, and the frame described by the
//!   joints and its histogram of words (the paper's reference [11], Dang and Allen).
//!
//! Lengths in the hand frame are divided by fixed scales so every value is of order one
//! before the model's standardisation.

use hand::{tactile_cells, HandJoints, CELLS_PER_PAD, RECORDED_JOINTS};
use ipc::TactileFrame;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Pads with cells: F1, F2, F3 fingertips, palm (the cell order of the frame).
pub const PADS: usize = 4;
/// Values per pad in the geometric description.
const PER_PAD: usize = 9;
/// Values per pair of pads.
const PER_PAIR: usize = 4;
/// Pairs of pads.
const PAIRS: usize = PADS * (PADS - 1) / 2;
/// Length of the geometric description.
pub const GEOMETRIC_LEN: usize = RECORDED_JOINTS + PADS * PER_PAD + PAIRS * PER_PAIR + 6;
/// Length of one contact's local description (the words' space).
pub const DESCRIPTOR_LEN: usize = 11;

/// Positions are divided by this (mm): the hand spans about 200 mm.
const POSITION_MM: f32 = 100.0;
/// Spreads are divided by this (mm): a pad is about 40 mm long.
const SPREAD_MM: f32 = 20.0;

/// Which description of the frame a model uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FeatureSet {
    /// Per-pad counts, centroids, spreads and normals, pairwise opposition.
    Geometric,
    /// Joints and a histogram over a learned codebook of contact descriptions.
    BagOfWords,
    /// Both, one after the other.
    Combined,
    /// The geometric description in the hand's aperture and the force balance.
    Relative,
}

impl FeatureSet {
    pub const ALL: [FeatureSet; 4] = [
        FeatureSet::Geometric,
        FeatureSet::BagOfWords,
        FeatureSet::Combined,
        FeatureSet::Relative,
    ];

    pub fn name(self) -> &'static str {
        match self {
            FeatureSet::Geometric => "geometric",
            FeatureSet::BagOfWords => "bag_of_words",
            FeatureSet::Combined => "combined",
            FeatureSet::Relative => "relative",
        }
    }

    /// Whether it needs a codebook.
    pub fn uses_codebook(self) -> bool {
        matches!(self, FeatureSet::BagOfWords | FeatureSet::Combined)
    }

    /// The length of the description with a codebook of `words` words.
    pub fn len(self, words: usize) -> usize {
        match self {
            FeatureSet::Geometric | FeatureSet::Relative => GEOMETRIC_LEN,
            FeatureSet::BagOfWords => RECORDED_JOINTS + words + 1,
            FeatureSet::Combined => GEOMETRIC_LEN + words,
        }
    }
}

/// The pad (0..4) a cell belongs to.
fn pad_of(cell: u8) -> usize {
    (cell as usize / CELLS_PER_PAD).min(PADS - 1)
}

/// The outward normal of each pad in the hand frame, from the joints (the pads are flat).
pub fn pad_normals(joints: &HandJoints) -> [Vector3<f32>; PADS] {
    let poses = hand::kinematics::link_poses(joints);
    let cells = tactile_cells();
    std::array::from_fn(|pad| {
        let c = &cells[pad * CELLS_PER_PAD];
        poses[c.link.index()].rotation * c.normal
    })
}

/// What each pad feels: its contacts' sum of positions, sum of squared positions' norms,
/// count and sum of readings.
#[derive(Clone, Copy, Default)]
struct PadSums {
    count: usize,
    sum: Vector3<f32>,
    sum_sq: f32,
    readings: f32,
}

impl PadSums {
    fn centroid(&self) -> Vector3<f32> {
        if self.count == 0 {
            Vector3::zeros()
        } else {
            self.sum / self.count as f32
        }
    }

    /// Root-mean-square distance of the contacts from their centroid, mm.
    fn spread(&self) -> f32 {
        if self.count == 0 {
            return 0.0;
        }
        let c = self.centroid();
        (self.sum_sq / self.count as f32 - c.norm_squared())
            .max(0.0)
            .sqrt()
    }
}

/// How the geometric descriptions measure: lengths divided by fixed scales or by the
/// hand's aperture, readings as they are or as shares of the frame's.
#[derive(Clone, Copy)]
struct Measure {
    /// Positions and distances are divided by this, mm.
    position_mm: f32,
    /// Spreads are divided by this, mm.
    spread_mm: f32,
    /// Each pad's reading as its share of the frame's total (else its mean reading).
    reading_shares: bool,
}

/// The smallest aperture divided by (mm): a hand closed on nothing still spans about this.
const MIN_APERTURE_MM: f32 = 20.0;

/// The hand's aperture: the widest span between the three fingertip pads' centres, mm.
pub fn aperture_mm(joints: &HandJoints) -> f32 {
    let poses = hand::kinematics::link_poses(joints);
    let cells = tactile_cells();
    let centre = |pad: usize| {
        let of = &cells[pad * CELLS_PER_PAD..(pad + 1) * CELLS_PER_PAD];
        let sum: Vector3<f32> = of
            .iter()
            .map(|c| (poses[c.link.index()] * c.centre).coords)
            .sum();
        sum / of.len() as f32
    };
    let tips = [centre(0), centre(1), centre(2)];
    let mut widest: f32 = 0.0;
    for i in 0..3 {
        for j in i + 1..3 {
            widest = widest.max((tips[i] - tips[j]).norm());
        }
    }
    widest.max(MIN_APERTURE_MM)
}

/// The geometric description of a frame (see the module's documentation).
pub fn geometric(frame: &TactileFrame, out: &mut Vec<f32>) {
    let measure = Measure {
        position_mm: POSITION_MM,
        spread_mm: SPREAD_MM,
        reading_shares: false,
    };
    describe_pads(frame, measure, out);
}

/// The relative description of a frame: the geometric one in the hand's aperture, with the
/// force balance (see the module's documentation).
pub fn relative(frame: &TactileFrame, out: &mut Vec<f32>) {
    let aperture = aperture_mm(&HandJoints::from_recorded(frame.joints));
    let measure = Measure {
        position_mm: aperture,
        spread_mm: aperture / (POSITION_MM / SPREAD_MM),
        reading_shares: true,
    };
    describe_pads(frame, measure, out);
}

fn describe_pads(frame: &TactileFrame, measure: Measure, out: &mut Vec<f32>) {
    let joints = HandJoints::from_recorded(frame.joints);
    let normals = pad_normals(&joints);
    let (points, cells) = frame.active_contacts();
    let mut pads = [PadSums::default(); PADS];
    let mut all = PadSums::default();
    for (p, &cell) in points.iter().zip(cells) {
        let v = Vector3::from(*p);
        let reading = frame.readings[cell as usize % frame.readings.len()];
        for s in [&mut pads[pad_of(cell)], &mut all] {
            s.count += 1;
            s.sum += v;
            s.sum_sq += v.norm_squared();
            s.readings += reading;
        }
    }
    out.extend_from_slice(&frame.joints);
    for (s, n) in pads.iter().zip(&normals) {
        let c = s.centroid() / measure.position_mm;
        out.extend_from_slice(&[
            s.count as f32 / CELLS_PER_PAD as f32,
            if s.count == 0 {
                0.0
            } else if measure.reading_shares {
                s.readings / all.readings.max(f32::EPSILON)
            } else {
                s.readings / s.count as f32
            },
            c.x,
            c.y,
            c.z,
            s.spread() / measure.spread_mm,
            n.x,
            n.y,
            n.z,
        ]);
    }
    for i in 0..PADS {
        for j in i + 1..PADS {
            let (a, b) = (&pads[i], &pads[j]);
            if a.count == 0 || b.count == 0 {
                out.extend_from_slice(&[0.0; PER_PAIR]);
                continue;
            }
            let between = b.centroid() - a.centroid();
            let distance = between.norm();
            let u = if distance > 1e-3 {
                between / distance
            } else {
                Vector3::zeros()
            };
            // Both pads facing each other along the line between them: a squeeze.
            let squeeze = u.dot(&normals[i]) * (-u).dot(&normals[j]);
            out.extend_from_slice(&[
                1.0,
                -normals[i].dot(&normals[j]),
                distance / measure.position_mm,
                squeeze,
            ]);
        }
    }
    let c = all.centroid() / measure.position_mm;
    out.extend_from_slice(&[
        all.count as f32 / frame.readings.len() as f32,
        pads.iter().filter(|s| s.count > 0).count() as f32 / PADS as f32,
        all.spread() / (2.0 * measure.spread_mm),
        c.x,
        c.y,
        c.z,
    ]);
}

/// The local description of every contact of a frame, in contact order.
pub fn contact_descriptors(frame: &TactileFrame) -> Vec<[f32; DESCRIPTOR_LEN]> {
    let normals = pad_normals(&HandJoints::from_recorded(frame.joints));
    let (points, cells) = frame.active_contacts();
    points
        .iter()
        .zip(cells)
        .map(|(p, &cell)| {
            let pad = pad_of(cell);
            let n = normals[pad];
            let mut d = [0.0; DESCRIPTOR_LEN];
            d[0] = p[0] / (POSITION_MM / 2.0);
            d[1] = p[1] / (POSITION_MM / 2.0);
            d[2] = p[2] / (POSITION_MM / 2.0);
            d[3] = n.x;
            d[4] = n.y;
            d[5] = n.z;
            d[6] = frame.readings[cell as usize % frame.readings.len()];
            // The pad, weighted so that words do not mix pads.
            d[7 + pad] = 2.0;
            d
        })
        .collect()
}

/// The nearest word of a codebook.
pub fn nearest_word(codebook: &[[f32; DESCRIPTOR_LEN]], d: &[f32; DESCRIPTOR_LEN]) -> usize {
    let mut best = (0, f32::INFINITY);
    for (k, w) in codebook.iter().enumerate() {
        let dist: f32 = w.iter().zip(d).map(|(a, b)| (a - b) * (a - b)).sum();
        if dist < best.1 {
            best = (k, dist);
        }
    }
    best.0
}

/// The bag-of-words description: joints, the histogram of words (counts / 8), the number
/// of contacts (/ 96).
pub fn bag_of_words(frame: &TactileFrame, codebook: &[[f32; DESCRIPTOR_LEN]], out: &mut Vec<f32>) {
    out.extend_from_slice(&frame.joints);
    histogram(frame, codebook, out);
    out.push(frame.active_contacts().0.len() as f32 / frame.readings.len() as f32);
}

fn histogram(frame: &TactileFrame, codebook: &[[f32; DESCRIPTOR_LEN]], out: &mut Vec<f32>) {
    let start = out.len();
    out.resize(start + codebook.len(), 0.0);
    for d in contact_descriptors(frame) {
        out[start + nearest_word(codebook, &d)] += 1.0 / 8.0;
    }
}

/// The description of a frame in a feature set (`codebook` unused by the geometric one).
pub fn describe(
    set: FeatureSet,
    frame: &TactileFrame,
    codebook: &[[f32; DESCRIPTOR_LEN]],
    out: &mut Vec<f32>,
) {
    out.clear();
    match set {
        FeatureSet::Geometric => geometric(frame, out),
        FeatureSet::Relative => relative(frame, out),
        FeatureSet::BagOfWords => bag_of_words(frame, codebook, out),
        FeatureSet::Combined => {
            geometric(frame, out);
            histogram(frame, codebook, out);
        }
    }
}
