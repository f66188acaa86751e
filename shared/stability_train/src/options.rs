//! What a training tries (`TrainOptions`): the folds, the targets, the feature sets and the
//! SVM's parameters; the fit and the cross-validation both read it.

use stability::features::FeatureSet;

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
