//! Training: for every feature set and every point of a small grid of the SVM's C and kernel
//! width, a cross-validation on the training grasps grouped by object (each object model's grasps
//! all in one fold, so the figures are on shapes the fold never saw, as the novel objects
//! will be); the candidate with the best cross-validated balanced accuracy at its threshold
//! wins. The threshold on the SVM's decision is the lowest at which the out-of-fold
//! precision of "stable" reaches the target (the most stable grasps kept at that precision).
//! The final model is fit on every training grasp (the primitives and the library's
//! training shapes) and measured once on the held-out sets: the novel objects and, when the
//! data holds it, the novel evaluation set, per family.
//!
//! The SVM is smartcore's (`SVC`, RBF kernel); its support vectors, weights and bias are
//! exported to `stability::model::RbfSvm`, and the export is checked against smartcore's own
//! decision function on the training rows.

use crate::data::{Sample, SampleSet, StabilityData};
use crate::fit::{all_descriptors, codebook, fit_on, judged};
pub use crate::options::TrainOptions;
use crate::threshold::{threshold_for_precision, unstable_level_for_precision};
use crate::TrainError;
use rand::{Rng, SeedableRng};
use serde::Serialize;
use stability::features::FeatureSet;
use stability::model::{Provenance, ReferenceFrame, StabilityModel};
use stability::EstimateSettings;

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
    /// On the training grasps (the classifier's cross-validation set).
    pub primitives: Figures,
    /// On the novel objects.
    pub novel: Figures,
    /// On the novel evaluation set.
    pub evaluation: Figures,
}

/// Figures per object family, families in name order.
pub type PerFamily = Vec<(String, Figures)>;

/// What `train-stability --json` prints.
#[derive(Clone, Debug, Serialize)]
pub struct TrainReport {
    /// Training grasps (primitives and library shapes).
    pub training_grasps: usize,
    pub primitive_grasps: usize,
    pub library_grasps: usize,
    pub novel_grasps: usize,
    pub evaluation_grasps: usize,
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
    /// The chosen candidate's cross-validated figures on the training grasps.
    pub cv: Figures,
    /// The same per family (primitive kinds, library families).
    pub cv_per_family: PerFamily,
    /// The final model on the held-out novel objects' grasps.
    pub novel: Figures,
    /// "Confidently unstable" on the novel objects: how many, and the share truly unstable.
    pub novel_confidently_unstable: usize,
    pub novel_confidently_unstable_precision: f64,
    /// The same per novel object.
    pub novel_per_object: Vec<(String, Figures)>,
    /// The final model on the held-out evaluation set's grasps (all zero without them).
    pub evaluation: Figures,
    pub evaluation_per_family: PerFamily,
    pub analytic: AnalyticFigures,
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

/// The grasps of every fold but `fold`: what that fold's model is fit on.
fn training_part<'a>(training: &[&'a Sample], fold_of: &[usize], fold: usize) -> Vec<&'a Sample> {
    training
        .iter()
        .zip(fold_of)
        .filter(|(_, k)| **k != fold)
        .map(|(s, _)| *s)
        .collect()
}

/// Every point of the grid (feature set, C, kernel width), cross-validated over the folds:
/// out-of-fold decisions for every training grasp, the thresholds they give, the figures
/// at them. In the grid's order.
fn cross_validate(
    training: &[&Sample],
    truth: &[bool],
    fold_of: &[usize],
    folds: usize,
    options: &TrainOptions,
    progress: &dyn Fn(&str),
) -> Result<Vec<(FeatureSet, Candidate, Vec<f32>)>, TrainError> {
    // The codebook of each fold's training part, learned once per fold.
    let fold_codebooks: Vec<_> = (0..folds)
        .map(|f| {
            codebook(
                &all_descriptors(&training_part(training, fold_of, f)),
                options.words,
                options.seed,
            )
        })
        .collect();
    let mut candidates = Vec::new();
    for &set in &options.feature_sets {
        for &c in &options.c {
            for &w in &options.width_per_feature {
                let t0 = std::time::Instant::now();
                progress(&format!("{} C={c} width={w}/feature", set.name()));
                let mut decisions = vec![0.0f32; training.len()];
                let mut support = 0usize;
                for (f, fold_codebook) in fold_codebooks.iter().enumerate() {
                    let train = training_part(training, fold_of, f);
                    let test: Vec<usize> =
                        (0..training.len()).filter(|i| fold_of[*i] == f).collect();
                    let fitted = fit_on(set, &train, c, w, options, Some(fold_codebook))?;
                    support += fitted.svm.coef.len();
                    let test_samples: Vec<&Sample> = test.iter().map(|&i| training[i]).collect();
                    for (i, d) in test.iter().zip(fitted.decisions(set, &test_samples)) {
                        decisions[*i] = d;
                    }
                }
                let threshold =
                    threshold_for_precision(&decisions, truth, options.target_precision);
                let unstable_at = unstable_level_for_precision(
                    &decisions,
                    truth,
                    options.target_unstable_precision,
                    threshold,
                );
                let below = decisions.iter().filter(|d| **d <= unstable_at).count();
                let k = Candidate {
                    confidently_unstable_at: unstable_at,
                    confidently_unstable_share: below as f64 / decisions.len().max(1) as f64,
                    features: set.name(),
                    c,
                    kernel_width: w,
                    cv_at_zero: Figures::of(truth, &judged(&decisions, 0.0)),
                    threshold,
                    cv: Figures::of(truth, &judged(&decisions, threshold)),
                    mean_support_vectors: support as f64 / folds as f64,
                    seconds: t0.elapsed().as_secs_f64(),
                };
                progress(&format!(
                    "  cv balanced accuracy {:.3}, precision {:.3}, recall {:.3} at threshold {:.3} ({:.0} s)",
                    k.cv.balanced_accuracy, k.cv.precision, k.cv.recall, k.threshold, k.seconds
                ));
                candidates.push((set, k, decisions));
            }
        }
    }
    Ok(candidates)
}

/// Figures per family of `samples`, judged stable at `threshold` on `decisions`.
fn per_family(samples: &[&Sample], decisions: &[f32], threshold: f32) -> PerFamily {
    let mut families: Vec<&str> = samples.iter().map(|s| s.family.as_str()).collect();
    families.sort_unstable();
    families.dedup();
    families
        .into_iter()
        .map(|family| {
            let (t, j): (Vec<bool>, Vec<bool>) = samples
                .iter()
                .zip(decisions)
                .filter(|(s, _)| s.family == family)
                .map(|(s, d)| (s.stable(), *d >= threshold))
                .unzip();
            (family.to_string(), Figures::of(&t, &j))
        })
        .collect()
}

/// Trains the classifier on `data`'s training grasps and measures it on its held-out ones;
/// `progress(message)` at every candidate.
pub fn train(
    data: &StabilityData,
    options: &TrainOptions,
    progress: &dyn Fn(&str),
) -> Result<(StabilityModel, TrainReport), TrainError> {
    let of_set =
        |set: SampleSet| -> Vec<&Sample> { data.samples.iter().filter(|s| s.set == set).collect() };
    let (training, novel, evaluation) = (
        of_set(SampleSet::Training),
        of_set(SampleSet::Novel),
        of_set(SampleSet::Evaluation),
    );
    let primitive_grasps = training
        .iter()
        .filter(|s| !s.object.starts_with("mesh:"))
        .count();
    let truth: Vec<bool> = training.iter().map(|s| s.stable()).collect();
    let folds = options.folds.max(2);
    let fold_of = folds_by_object(&training, folds, options.seed);
    let candidates = cross_validate(&training, &truth, &fold_of, folds, options, progress)?;
    let (set, best, best_decisions) = candidates
        .iter()
        .max_by(|a, b| {
            a.1.cv
                .balanced_accuracy
                .total_cmp(&b.1.cv.balanced_accuracy)
        })
        .cloned()
        .ok_or(TrainError::Fit("no candidate to choose from".into()))?;
    progress(&format!(
        "final: {} C={} width={}/feature",
        best.features, best.c, best.kernel_width
    ));
    let fitted = fit_on(set, &training, best.c, best.kernel_width, options, None)?;
    let novel_decisions = fitted.decisions(set, &novel);
    let evaluation_decisions = fitted.decisions(set, &evaluation);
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
    // Half judged stable, half not: the reference pins the threshold as well. From the novel
    // objects, or the evaluation set when the data has no novel object.
    let half = options.reference_frames / 2;
    let (held, held_decisions) = if novel.is_empty() {
        (&evaluation, &evaluation_decisions)
    } else {
        (&novel, &novel_decisions)
    };
    let pick = |stable: bool| {
        held.iter()
            .zip(held_decisions)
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
            samples: training.len(),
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
    let evaluation_truth: Vec<bool> = evaluation.iter().map(|s| s.stable()).collect();
    let report = TrainReport {
        training_grasps: training.len(),
        primitive_grasps,
        library_grasps: training.len() - primitive_grasps,
        novel_grasps: novel.len(),
        evaluation_grasps: evaluation.len(),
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
        cv_per_family: per_family(&training, &best_decisions, best.threshold),
        novel: Figures::of(&novel_truth, &judged(&novel_decisions, best.threshold)),
        novel_confidently_unstable: sure.len(),
        novel_confidently_unstable_precision: sure.iter().filter(|t| !**t).count() as f64
            / sure.len().max(1) as f64,
        novel_per_object,
        evaluation: Figures::of(
            &evaluation_truth,
            &judged(&evaluation_decisions, best.threshold),
        ),
        evaluation_per_family: per_family(&evaluation, &evaluation_decisions, best.threshold),
        analytic: AnalyticFigures {
            min_epsilon,
            primitives: analytic(&training),
            novel: analytic(&novel),
            evaluation: analytic(&evaluation),
        },
        candidates: candidates.into_iter().map(|(_, c, _)| c).collect(),
    };
    Ok((model, report))
}
