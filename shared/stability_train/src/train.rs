//! Training: for every feature set and every point of a small grid of the SVM's C and kernel
//! width, a cross-validation on the primitives grouped by object (each object model's grasps
//! all in one fold, so the figures are on shapes the fold never saw, as the novel objects
//! will be); the candidate with the best cross-validated balanced accuracy at its threshold
//! wins. The threshold on the SVM's decision is the lowest at which the out-of-fold
//! precision of "stable" reaches the target (the most stable grasps kept at that precision).
//! The final model is fit on every primitive grasp and measured once on the novel objects.
//!
//! The SVM is smartcore's (`SVC`, RBF kernel); its support vectors, weights and bias are
//! exported to `stability::model::RbfSvm`, and the export is checked against smartcore's own
//! decision function on the training rows.

use crate::data::{Sample, StabilityData};
use crate::TrainError;
use rand::{Rng, SeedableRng};
use serde::Serialize;
use smartcore::linalg::basic::matrix::DenseMatrix;
use smartcore::svm::svc::{SVCParameters, SVC};
use smartcore::svm::Kernels;
use stability::features::{self, FeatureSet, DESCRIPTOR_LEN};
use stability::model::{Provenance, RbfSvm, ReferenceFrame, StabilityModel};
use stability::EstimateSettings;

/// What to try.
#[derive(Clone, Debug)]
pub struct TrainOptions {
    pub folds: usize,
    /// The precision of "stable" the threshold is chosen for (on the cross-validation).
    pub target_precision: f64,
    /// The share of truly unstable grasps below the "confidently unstable" level (on the
    /// cross-validation): only then is letting go of the object to explore worth it.
    pub target_unstable_precision: f64,
    /// Words of the bag-of-words codebook.
    pub words: usize,
    pub feature_sets: Vec<FeatureSet>,
    /// The SVM's C.
    pub c: Vec<f64>,
    /// Kernel widths as multiples of the feature count (standardised features: two random
    /// frames lie about 2 x count apart, squared).
    pub width_per_feature: Vec<f64>,
    /// Epochs of smartcore's LaSVM solver.
    pub epochs: usize,
    pub seed: u64,
    /// Reference frames kept in the model (the first of the novel set).
    pub reference_frames: usize,
}

impl Default for TrainOptions {
    fn default() -> Self {
        TrainOptions {
            folds: 5,
            // The target on the novel objects is 0.90; 0.92 on the primitives leaves a margin
            // for the step to shapes the primitives are not (0.95 halved the recall there).
            target_precision: 0.92,
            // A grasp that would have held, let go of to explore, may fall (the canteen, tipped
            // by the closure): one in twenty at most.
            target_unstable_precision: 0.95,
            words: 32,
            feature_sets: FeatureSet::ALL.to_vec(),
            c: vec![1.0, 10.0, 100.0],
            width_per_feature: vec![0.5, 2.0, 8.0],
            epochs: 2,
            seed: 1,
            reference_frames: 16,
        }
    }
}

/// Binary figures of "stable".
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Figures {
    pub samples: usize,
    /// Grasps that scored 1.
    pub stable: usize,
    pub accuracy: f64,
    pub balanced_accuracy: f64,
    /// Of those judged stable, the share that scored 1.
    pub precision: f64,
    /// Of those that scored 1, the share judged stable.
    pub recall: f64,
    pub true_positives: usize,
    pub false_positives: usize,
    pub true_negatives: usize,
    pub false_negatives: usize,
}

impl Figures {
    pub fn of(truth: &[bool], judged: &[bool]) -> Figures {
        let mut f = Figures {
            samples: truth.len(),
            ..Default::default()
        };
        for (&t, &j) in truth.iter().zip(judged) {
            match (t, j) {
                (true, true) => f.true_positives += 1,
                (false, true) => f.false_positives += 1,
                (false, false) => f.true_negatives += 1,
                (true, false) => f.false_negatives += 1,
            }
        }
        let ratio = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
        let (tp, fp, tn, fneg) = (
            f.true_positives,
            f.false_positives,
            f.true_negatives,
            f.false_negatives,
        );
        f.stable = tp + fneg;
        f.accuracy = ratio(tp + tn, f.samples);
        f.precision = ratio(tp, tp + fp);
        f.recall = ratio(tp, tp + fneg);
        f.balanced_accuracy = (f.recall + ratio(tn, tn + fp)) / 2.0;
        f
    }
}

/// One point of the search, cross-validated.
#[derive(Clone, Debug, Serialize)]
pub struct Candidate {
    pub features: &'static str,
    pub c: f64,
    pub kernel_width: f64,
    /// At the SVM's own boundary (decision 0).
    pub cv_at_zero: Figures,
    /// At the threshold chosen for the target precision.
    pub threshold: f32,
    pub cv: Figures,
    /// Judged confidently unstable at or below this decision (the target precision of
    /// "unstable"), and the share of the cross-validation's grasps that are.
    pub confidently_unstable_at: f32,
    pub confidently_unstable_share: f64,
    pub mean_support_vectors: f64,
    pub seconds: f64,
}

/// The analytic estimate on the same grasps.
#[derive(Clone, Debug, Serialize)]
pub struct AnalyticFigures {
    pub min_epsilon: f64,
    /// On the primitives (the classifier's cross-validation set).
    pub primitives: Figures,
    /// On the novel objects.
    pub novel: Figures,
}

/// What `train-stability --json` prints.
#[derive(Clone, Debug, Serialize)]
pub struct TrainReport {
    pub primitive_grasps: usize,
    pub novel_grasps: usize,
    pub target_precision: f64,
    pub folds: usize,
    pub candidates: Vec<Candidate>,
    pub features: &'static str,
    pub c: f64,
    pub kernel_width: f64,
    pub threshold: f32,
    pub confidently_unstable_at: f32,
    pub target_unstable_precision: f64,
    pub support_vectors: usize,
    /// The chosen candidate's cross-validated figures on the primitives.
    pub cv: Figures,
    /// The final model on the held-out novel objects' grasps.
    pub novel: Figures,
    /// "Confidently unstable" on the novel objects: how many, and the share truly unstable.
    pub novel_confidently_unstable: usize,
    pub novel_confidently_unstable_precision: f64,
    /// The same per novel object.
    pub novel_per_object: Vec<(String, Figures)>,
    pub analytic: AnalyticFigures,
}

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

fn all_descriptors(samples: &[&Sample]) -> Vec<[f32; DESCRIPTOR_LEN]> {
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

/// The decisions sorted (`descending` or not), and at the last of each run of equal ones:
/// that decision, the grasps up to it, and how many of them are stable. A level between
/// two equal decisions would split grasps the classifier cannot tell apart.
fn running_counts(decisions: &[f32], truth: &[bool], descending: bool) -> Vec<(f32, usize, usize)> {
    let mut order: Vec<usize> = (0..decisions.len()).collect();
    order.sort_by(|&a, &b| {
        let ascending = decisions[a].total_cmp(&decisions[b]);
        if descending {
            ascending.reverse()
        } else {
            ascending
        }
    });
    let mut stable = 0usize;
    let mut out = Vec::new();
    for (k, &i) in order.iter().enumerate() {
        stable += truth[i] as usize;
        if order
            .get(k + 1)
            .is_some_and(|&j| decisions[j] == decisions[i])
        {
            continue;
        }
        out.push((decisions[i], k + 1, stable));
    }
    out
}

/// Grasps a level must have on its side, so that one lucky grasp does not set it.
const MIN_GRASPS_FOR_A_LEVEL: usize = 10;

/// The lowest threshold at which the precision of "stable" reaches `target` (the highest
/// precision's when none does).
fn threshold_for_precision(decisions: &[f32], truth: &[bool], target: f64) -> f32 {
    let mut best_reaching: Option<f32> = None;
    let mut best_precision = (f64::NEG_INFINITY, f32::INFINITY);
    for (d, judged, stable) in running_counts(decisions, truth, true) {
        if judged < MIN_GRASPS_FOR_A_LEVEL {
            continue;
        }
        let precision = stable as f64 / judged as f64;
        if precision >= target {
            best_reaching = Some(d);
        }
        if precision > best_precision.0 {
            best_precision = (precision, d);
        }
    }
    best_reaching.unwrap_or(best_precision.1)
}

/// The highest decision at or below which the share of truly unstable grasps reaches
/// `target` (ten grasps at least; the lowest decision when no such level exists, so that
/// almost nothing is "confidently unstable"), never above `threshold`.
fn unstable_level_for_precision(
    decisions: &[f32],
    truth: &[bool],
    target: f64,
    threshold: f32,
) -> f32 {
    let counts = running_counts(decisions, truth, false);
    let mut level = counts.first().map_or(f32::NEG_INFINITY, |c| c.0);
    for (d, judged, stable) in counts {
        if judged >= MIN_GRASPS_FOR_A_LEVEL && (judged - stable) as f64 / judged as f64 >= target {
            level = d;
        }
    }
    level.min(threshold)
}

/// The folds: every object model in one fold, models dealt out at random.
fn folds_by_object(samples: &[&Sample], folds: usize, seed: u64) -> Vec<usize> {
    let mut objects: Vec<&str> = samples.iter().map(|s| s.object.as_str()).collect();
    objects.sort_unstable();
    objects.dedup();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    for i in (1..objects.len()).rev() {
        objects.swap(i, rng.random_range(0..=i));
    }
    samples
        .iter()
        .map(|s| objects.iter().position(|o| *o == s.object).unwrap_or(0) % folds)
        .collect()
}

/// Codebook, standardisation and SVM fit on `train`, decisions on `test`.
struct Fitted {
    codebook: Vec<[f32; DESCRIPTOR_LEN]>,
    mean: Vec<f32>,
    scale: Vec<f32>,
    svm: RbfSvm,
}

fn fit_on(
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
    fn decisions(&self, set: FeatureSet, samples: &[&Sample]) -> Vec<f32> {
        let mut rows = describe_all(set, samples, &self.codebook);
        standardise(&mut rows, &self.mean, &self.scale);
        rows.iter().map(|r| self.svm.decision(r)).collect()
    }
}

fn judged(decisions: &[f32], threshold: f32) -> Vec<bool> {
    decisions.iter().map(|d| *d >= threshold).collect()
}

/// Trains the classifier on `data`'s primitive grasps and measures it on its novel ones;
/// `progress(message)` at every candidate.
pub fn train(
    data: &StabilityData,
    options: &TrainOptions,
    progress: &dyn Fn(&str),
) -> Result<(StabilityModel, TrainReport), TrainError> {
    let primitives: Vec<&Sample> = data.samples.iter().filter(|s| !s.novel).collect();
    let novel: Vec<&Sample> = data.samples.iter().filter(|s| s.novel).collect();
    let truth: Vec<bool> = primitives.iter().map(|s| s.stable()).collect();
    let folds = options.folds.max(2);
    let fold_of = folds_by_object(&primitives, folds, options.seed);
    // The codebook of each fold's training part, learned once per fold.
    let mut fold_codebooks = Vec::with_capacity(folds);
    for f in 0..folds {
        let train: Vec<&Sample> = primitives
            .iter()
            .zip(&fold_of)
            .filter(|(_, k)| **k != f)
            .map(|(s, _)| *s)
            .collect();
        fold_codebooks.push(codebook(
            &all_descriptors(&train),
            options.words,
            options.seed,
        ));
    }
    let mut candidates = Vec::new();
    for &set in &options.feature_sets {
        for &c in &options.c {
            for &w in &options.width_per_feature {
                let t0 = std::time::Instant::now();
                progress(&format!("{} C={c} width={w}/feature", set.name()));
                let mut decisions = vec![0.0f32; primitives.len()];
                let mut support = 0usize;
                for (f, fold_codebook) in fold_codebooks.iter().enumerate() {
                    let train: Vec<&Sample> = primitives
                        .iter()
                        .zip(&fold_of)
                        .filter(|(_, k)| **k != f)
                        .map(|(s, _)| *s)
                        .collect();
                    let test: Vec<usize> =
                        (0..primitives.len()).filter(|i| fold_of[*i] == f).collect();
                    let fitted = fit_on(set, &train, c, w, options, Some(fold_codebook))?;
                    support += fitted.svm.coef.len();
                    let test_samples: Vec<&Sample> = test.iter().map(|&i| primitives[i]).collect();
                    for (i, d) in test.iter().zip(fitted.decisions(set, &test_samples)) {
                        decisions[*i] = d;
                    }
                }
                let threshold =
                    threshold_for_precision(&decisions, &truth, options.target_precision);
                let unstable_at = unstable_level_for_precision(
                    &decisions,
                    &truth,
                    options.target_unstable_precision,
                    threshold,
                );
                let below = decisions.iter().filter(|d| **d <= unstable_at).count();
                candidates.push(Candidate {
                    confidently_unstable_at: unstable_at,
                    confidently_unstable_share: below as f64 / decisions.len().max(1) as f64,
                    features: set.name(),
                    c,
                    kernel_width: w,
                    cv_at_zero: Figures::of(&truth, &judged(&decisions, 0.0)),
                    threshold,
                    cv: Figures::of(&truth, &judged(&decisions, threshold)),
                    mean_support_vectors: support as f64 / folds as f64,
                    seconds: t0.elapsed().as_secs_f64(),
                });
                if let Some(k) = candidates.last() {
                    progress(&format!(
                        "  cv balanced accuracy {:.3}, precision {:.3}, recall {:.3} at threshold {:.3} ({:.0} s)",
                        k.cv.balanced_accuracy, k.cv.precision, k.cv.recall, k.threshold, k.seconds
                    ));
                }
            }
        }
    }
    let best = candidates
        .iter()
        .max_by(|a, b| a.cv.balanced_accuracy.total_cmp(&b.cv.balanced_accuracy))
        .cloned()
        .ok_or(TrainError::Fit("no candidate to choose from".into()))?;
    let set = FeatureSet::ALL
        .into_iter()
        .find(|s| s.name() == best.features)
        .unwrap_or(FeatureSet::Geometric);
    progress(&format!(
        "final: {} C={} width={}/feature",
        best.features, best.c, best.kernel_width
    ));
    let fitted = fit_on(set, &primitives, best.c, best.kernel_width, options, None)?;
    let novel_decisions = fitted.decisions(set, &novel);
    let novel_truth: Vec<bool> = novel.iter().map(|s| s.stable()).collect();
    let mut novel_per_object = Vec::new();
    for name in world::NOVEL_OBJECTS {
        let spec = format!("novel:{name}");
        let idx: Vec<usize> = (0..novel.len())
            .filter(|&i| novel[i].object == spec)
            .collect();
        let t: Vec<bool> = idx.iter().map(|&i| novel_truth[i]).collect();
        let j: Vec<bool> = idx
            .iter()
            .map(|&i| novel_decisions[i] >= best.threshold)
            .collect();
        novel_per_object.push((name.to_string(), Figures::of(&t, &j)));
    }
    let min_epsilon = EstimateSettings::default().min_epsilon;
    let analytic = |samples: &[&Sample]| {
        let t: Vec<bool> = samples.iter().map(|s| s.stable()).collect();
        let j: Vec<bool> = samples
            .iter()
            .map(|s| s.analytic_epsilon as f64 >= min_epsilon)
            .collect();
        Figures::of(&t, &j)
    };
    // Half judged stable, half not: the reference pins the threshold as well.
    let half = options.reference_frames / 2;
    let pick = |stable: bool| {
        novel
            .iter()
            .zip(&novel_decisions)
            .filter(move |(_, d)| (**d >= best.threshold) == stable)
            .take(half)
            .map(|(s, d)| ReferenceFrame {
                frame: s.frame.clone(),
                decision: *d,
            })
    };
    let reference = pick(true).chain(pick(false)).collect();
    let model = StabilityModel {
        features: set,
        codebook: fitted.codebook,
        mean: fitted.mean,
        scale: fitted.scale,
        threshold: best.threshold,
        confidently_unstable_at: best.confidently_unstable_at,
        provenance: Provenance {
            data_crc: data.crc(),
            samples: primitives.len(),
            c: best.c,
            kernel_width: best.kernel_width * fitted.svm.dim as f64,
            target_precision: options.target_precision,
            target_unstable_precision: options.target_unstable_precision,
        },
        svm: fitted.svm,
        reference,
    };
    // The truth of the novel grasps judged confidently unstable.
    let sure: Vec<bool> = novel_truth
        .iter()
        .zip(&novel_decisions)
        .filter(|(_, d)| **d <= best.confidently_unstable_at)
        .map(|(t, _)| *t)
        .collect();
    let report = TrainReport {
        primitive_grasps: primitives.len(),
        novel_grasps: novel.len(),
        target_precision: options.target_precision,
        folds,
        features: best.features,
        c: best.c,
        kernel_width: model.svm.kernel_width as f64,
        threshold: best.threshold,
        confidently_unstable_at: best.confidently_unstable_at,
        target_unstable_precision: options.target_unstable_precision,
        support_vectors: model.svm.coef.len(),
        cv: best.cv,
        novel: Figures::of(&novel_truth, &judged(&novel_decisions, best.threshold)),
        novel_confidently_unstable: sure.len(),
        novel_confidently_unstable_precision: sure.iter().filter(|t| !**t).count() as f64
            / sure.len().max(1) as f64,
        novel_per_object,
        analytic: AnalyticFigures {
            min_epsilon,
            primitives: analytic(&primitives),
            novel: analytic(&novel),
        },
        candidates,
    };
    Ok((model, report))
}

#[cfg(test)]
mod tests {
    use super::unstable_level_for_precision;

    #[test]
    fn the_confidently_unstable_level_is_the_highest_reaching_the_target() {
        // Twenty unstable grasps at -3.0 to -1.1, then alternating from -1.0, stable first.
        let mut decisions: Vec<f32> = (0..20).map(|k| -3.0 + 0.1 * k as f32).collect();
        let mut truth = vec![false; 20];
        for k in 0..10 {
            decisions.push(-1.0 + 0.1 * k as f32);
            truth.push(k % 2 == 0);
        }
        // At -0.9: 21 of 22 unstable (0.955); at -0.7: 22 of 24 (0.917).
        let level = unstable_level_for_precision(&decisions, &truth, 0.95, 1.0);
        assert!((level + 0.9).abs() < 1e-6, "{level}");
        // Never above the threshold of "stable".
        assert_eq!(
            unstable_level_for_precision(&decisions, &truth, 0.95, -2.0),
            -2.0
        );
        // No level reaches it: only the lowest decision.
        let all_stable = vec![true; decisions.len()];
        assert_eq!(
            unstable_level_for_precision(&decisions, &all_stable, 0.95, 1.0),
            -3.0
        );
    }
}
