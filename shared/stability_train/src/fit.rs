//! One model fit: the codebook of contact descriptions (k-means), the features standardised,
//! smartcore's SVM (RBF kernel) exported to `stability::model::RbfSvm`, and its decisions.

use crate::data::Sample;
use crate::options::TrainOptions;
use crate::TrainError;
use rand::{Rng, SeedableRng};
use smartcore::linalg::basic::matrix::DenseMatrix;
use smartcore::svm::svc::{SVCParameters, SVC};
use smartcore::svm::Kernels;
use stability::features::{self, FeatureSet, DESCRIPTOR_LEN};
use stability::model::RbfSvm;

/// k-means (k-means++ seeding, Lloyd's iterations) on the contact descriptions.
pub fn codebook(
    descriptors: &[[f32; DESCRIPTOR_LEN]],
    words: usize,
    seed: u64,
) -> Vec<[f32; DESCRIPTOR_LEN]> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    if descriptors.is_empty() || words == 0 {
        return vec![[0.0; DESCRIPTOR_LEN]; words.max(1)];
    }
    // At most 20 000 descriptions: the codebook does not need more.
    let points: Vec<[f32; DESCRIPTOR_LEN]> = if descriptors.len() > 20_000 {
        (0..20_000)
            .map(|_| descriptors[rng.random_range(0..descriptors.len())])
            .collect()
    } else {
        descriptors.to_vec()
    };
    let dist = |a: &[f32; DESCRIPTOR_LEN], b: &[f32; DESCRIPTOR_LEN]| -> f32 {
        a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
    };
    let mut centres = vec![points[rng.random_range(0..points.len())]];
    let mut nearest: Vec<f32> = points.iter().map(|p| dist(p, &centres[0])).collect();
    while centres.len() < words {
        let total: f32 = nearest.iter().sum();
        let next = if total <= 0.0 {
            points[rng.random_range(0..points.len())]
        } else {
            let mut pick = rng.random_range(0.0..total);
            let mut chosen = points.len() - 1;
            for (i, d) in nearest.iter().enumerate() {
                if pick < *d {
                    chosen = i;
                    break;
                }
                pick -= d;
            }
            points[chosen]
        };
        for (n, p) in nearest.iter_mut().zip(&points) {
            *n = n.min(dist(p, &next));
        }
        centres.push(next);
    }
    for _ in 0..25 {
        let mut sums = vec![[0.0f32; DESCRIPTOR_LEN]; words];
        let mut counts = vec![0usize; words];
        for p in &points {
            let k = features::nearest_word(&centres, p);
            counts[k] += 1;
            for (s, v) in sums[k].iter_mut().zip(p) {
                *s += v;
            }
        }
        for k in 0..words {
            if counts[k] > 0 {
                for (c, s) in centres[k].iter_mut().zip(&sums[k]) {
                    *c = s / counts[k] as f32;
                }
            }
        }
    }
    centres
}

pub(crate) fn all_descriptors(samples: &[&Sample]) -> Vec<[f32; DESCRIPTOR_LEN]> {
    samples
        .iter()
        .flat_map(|s| features::contact_descriptors(&s.frame.to_frame()))
        .collect()
}

fn describe_all(
    set: FeatureSet,
    samples: &[&Sample],
    codebook: &[[f32; DESCRIPTOR_LEN]],
) -> Vec<Vec<f32>> {
    samples
        .iter()
        .map(|s| {
            let mut x = Vec::new();
            features::describe(set, &s.frame.to_frame(), codebook, &mut x);
            x
        })
        .collect()
}

/// Mean and scale (standard deviation, 1 where it is 0) per feature.
fn standardisation(rows: &[Vec<f32>]) -> (Vec<f32>, Vec<f32>) {
    let dim = rows.first().map_or(0, |r| r.len());
    let n = rows.len().max(1) as f64;
    let mut mean = vec![0.0f64; dim];
    for r in rows {
        for (m, v) in mean.iter_mut().zip(r) {
            *m += *v as f64 / n;
        }
    }
    let mut var = vec![0.0f64; dim];
    for r in rows {
        for ((s, v), m) in var.iter_mut().zip(r).zip(&mean) {
            *s += (*v as f64 - m).powi(2) / n;
        }
    }
    let scale = var
        .iter()
        .map(|v| {
            if v.sqrt() > 1e-6 {
                v.sqrt() as f32
            } else {
                1.0
            }
        })
        .collect();
    (mean.into_iter().map(|m| m as f32).collect(), scale)
}

fn standardise(rows: &mut [Vec<f32>], mean: &[f32], scale: &[f32]) {
    for r in rows {
        for ((v, m), s) in r.iter_mut().zip(mean).zip(scale) {
            *v = (*v - m) / s;
        }
    }
}

/// Fits the SVM and exports it.
fn fit(
    rows: &[Vec<f32>],
    labels: &[bool],
    c: f64,
    width: f64,
    epochs: usize,
) -> Result<RbfSvm, TrainError> {
    let stable = labels.iter().filter(|l| **l).count();
    if stable == 0 || stable == labels.len() {
        return Err(TrainError::OneClass {
            stable,
            unstable: labels.len() - stable,
        });
    }
    let dim = rows.first().map_or(0, |r| r.len());
    // smartcore 0.7.0's solver reads at most as many values of a row as there are rows.
    if rows.len() < dim {
        return Err(TrainError::Fit(format!(
            "{} grasps for {dim} features: needs at least as many grasps as features",
            rows.len()
        )));
    }
    let x64: Vec<Vec<f64>> = rows
        .iter()
        .map(|r| r.iter().map(|v| *v as f64).collect())
        .collect();
    let x = DenseMatrix::from_2d_vec(&x64).map_err(|e| TrainError::Fit(e.to_string()))?;
    let y: Vec<i32> = labels.iter().map(|&l| if l { 1 } else { -1 }).collect();
    let params = SVCParameters::default()
        .with_c(c)
        .with_epoch(epochs)
        .with_kernel(Kernels::rbf().with_gamma(1.0 / width));
    let svc = SVC::fit(&x, &y, &params).map_err(|e| TrainError::Fit(e.to_string()))?;
    // The fitted model's support vectors, weights and bias are reached through its serde
    // form (smartcore has no getters for them).
    let value = serde_json::to_value(&svc).map_err(|e| TrainError::Fit(e.to_string()))?;
    let vectors: Vec<Vec<f64>> = serde_json::from_value(value["instances"].clone())
        .map_err(|e| TrainError::Fit(format!("support vectors: {e}")))?;
    let weights: Vec<f64> = serde_json::from_value(value["w"].clone())
        .map_err(|e| TrainError::Fit(format!("weights: {e}")))?;
    let b: f64 = serde_json::from_value(value["b"].clone())
        .map_err(|e| TrainError::Fit(format!("bias: {e}")))?;
    // smartcore predicts its larger class (1, stable) where the decision is above 0.
    let classes: (i32, i32) = serde_json::from_value(value["classes"].clone())
        .map_err(|e| TrainError::Fit(format!("classes: {e}")))?;
    if classes != (-1, 1) || vectors.len() != weights.len() {
        return Err(TrainError::Fit(format!(
            "unexpected model: classes {classes:?}, {} vectors, {} weights",
            vectors.len(),
            weights.len()
        )));
    }
    if let Some(v) = vectors.iter().find(|v| v.len() != dim) {
        return Err(TrainError::Fit(format!(
            "a support vector of {} values, features {dim}",
            v.len()
        )));
    }
    let svm = RbfSvm {
        dim,
        support: vectors.iter().flatten().map(|v| *v as f32).collect(),
        coef: weights.iter().map(|w| *w as f32).collect(),
        rho: -b as f32,
        kernel_width: width as f32,
    };
    // The export decides as smartcore does, up to the export's f32 rounding, which grows
    // with the weights it sums (a C of 100 gives weights of 100: a fixed tolerance refused
    // such fits on 1900 grasps).
    let theirs = svc
        .decision_function(&x)
        .map_err(|e| TrainError::Fit(e.to_string()))?;
    let rounding = 1e-6 * weights.iter().map(|w| w.abs()).sum::<f64>();
    for (k, (r, t)) in rows.iter().zip(&theirs).enumerate().step_by(17) {
        let ours = svm.decision(r) as f64;
        if (ours - t).abs() > 1e-3 * (1.0 + t.abs()) + rounding {
            return Err(TrainError::Fit(format!(
                "exported decision {ours} differs from smartcore's {t} on row {k}"
            )));
        }
    }
    Ok(svm)
}

/// Codebook, standardisation and SVM fit on `train`, decisions on `test`.
pub(crate) struct Fitted {
    pub(crate) codebook: Vec<[f32; DESCRIPTOR_LEN]>,
    pub(crate) mean: Vec<f32>,
    pub(crate) scale: Vec<f32>,
    pub(crate) svm: RbfSvm,
}

pub(crate) fn fit_on(
    set: FeatureSet,
    train: &[&Sample],
    c: f64,
    width_per_feature: f64,
    options: &TrainOptions,
    codebook: Option<&[[f32; DESCRIPTOR_LEN]]>,
) -> Result<Fitted, TrainError> {
    let codebook = match (set.uses_codebook(), codebook) {
        (false, _) => Vec::new(),
        (true, Some(c)) => c.to_vec(),
        (true, None) => self::codebook(&all_descriptors(train), options.words, options.seed),
    };
    let mut rows = describe_all(set, train, &codebook);
    let (mean, scale) = standardisation(&rows);
    standardise(&mut rows, &mean, &scale);
    let labels: Vec<bool> = train.iter().map(|s| s.stable()).collect();
    let width = width_per_feature * mean.len() as f64;
    let svm = fit(&rows, &labels, c, width, options.epochs)?;
    Ok(Fitted {
        codebook,
        mean,
        scale,
        svm,
    })
}

impl Fitted {
    pub(crate) fn decisions(&self, set: FeatureSet, samples: &[&Sample]) -> Vec<f32> {
        let mut rows = describe_all(set, samples, &self.codebook);
        standardise(&mut rows, &self.mean, &self.scale);
        rows.iter().map(|r| self.svm.decision(r)).collect()
    }
}

pub(crate) fn judged(decisions: &[f32], threshold: f32) -> Vec<bool> {
    decisions.iter().map(|d| *d >= threshold).collect()
}
