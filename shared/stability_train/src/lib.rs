//! Trains the stability classifier of `stability::model` from simulated grasps.
//!
//! - `data`: grasps run in the dynamic world, each kept as the pipeline's tactile frame with
//!   the outcome of its lift and shake; the data set file.
//! - `options`: what a training tries.
//! - `fit`: the codebook, the descriptors, the standardisation and one SVM fit.
//! - `threshold`: the decision threshold for the precision of "stable" and the "confidently
//!   unstable" level.
//! - `train`: cross-validation over feature sets and the SVM's hyper-parameters, the final
//!   model, and its figures on the held-out novel objects beside the analytic estimate's.

pub mod data;
pub mod fit;
pub mod options;
pub mod threshold;
pub mod train;

pub use data::{DataPlan, Sample, StabilityData, DEFAULT_DATA};
pub use train::{train, Figures, TrainOptions, TrainReport};

use std::path::PathBuf;

/// What went wrong making the data or the model.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    File(#[from] stability::file::FileError),
    #[error(transparent)]
    Model(#[from] stability::ModelError),
    #[error("{path}: damaged stability data set: {why}")]
    Decode { path: PathBuf, why: String },
    #[error("{path}: cannot encode: {why}")]
    Encode { path: PathBuf, why: String },
    #[error(transparent)]
    Object(#[from] world::SpecError),
    #[error(transparent)]
    Grasp(#[from] world::grasp::GraspError),
    #[error("the database config has no primitive models or no grid points")]
    NoGrasps,
    #[error("a data worker panicked")]
    WorkerPanicked,
    #[error("the training set needs grasps of both outcomes: {stable} stable, {unstable} not")]
    OneClass { stable: usize, unstable: usize },
    #[error("the SVM failed to fit: {0}")]
    Fit(String),
}
