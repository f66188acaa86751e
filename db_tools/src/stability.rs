//! `tgrasp-db stability-data` and `tgrasp-db train-stability`: the stability classifier's
//! training data from the dynamic world, and the model trained on it (crate
//! `stability_train`).

use crate::evaluation::{drawn_shapes, evaluation_specs, EVALUATION_MESHES, EVALUATION_SET};
use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use stability_train::data::{ObjectDraws, PlanObject, SampleSet};
use stability_train::{DataPlan, StabilityData, TrainOptions};
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct DataArgs {
    /// Where the data set goes.
    #[arg(long, default_value = "data/stability-train.bin")]
    pub out: PathBuf,
    /// Grasps on the primitives (training and cross-validation).
    #[arg(long, default_value_t = DataPlan::default().primitives)]
    pub primitives: usize,
    /// Grasps on the five novel objects (held out).
    #[arg(long, default_value_t = DataPlan::default().novel)]
    pub novel: usize,
    #[arg(long, default_value_t = DataPlan::default().seed)]
    pub seed: u64,
    /// Rounds of primitive grasps: the first with --seed (then the novel objects), each
    /// further one with the next seed, primitives only.
    #[arg(long, default_value_t = DataPlan::default().rounds)]
    pub rounds: usize,
    /// Grasps on the shape library's training shapes (trained on beside the primitives):
    /// `--library-shapes` of every family, drawn with `--library-seed`.
    #[arg(long, default_value_t = 0)]
    pub library: usize,
    /// Shapes of each library family for `--library`, written to data/library/.
    #[arg(long, default_value_t = LIBRARY_SHAPES)]
    pub library_shapes: usize,
    /// The library's seed for the training shapes (never the evaluation set's).
    #[arg(long, default_value_t = LIBRARY_SEED)]
    pub library_seed: u64,
    /// Grasps on the novel evaluation set of configs/evaluation.toml (held out, reported
    /// per family by train-stability).
    #[arg(long, default_value_t = 0)]
    pub evaluation: usize,
    /// The database config whose primitives and grid are drawn from.
    #[arg(long, default_value = "configs/db.toml")]
    pub db_config: PathBuf,
    /// Threads (default: every core).
    #[arg(long)]
    pub threads: Option<usize>,
}

#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Where the model goes.
    #[arg(long, default_value = "data/stability.model")]
    pub out: PathBuf,
    /// The data set (generated first, with the defaults of `stability-data`, when missing).
    #[arg(long, default_value = "data/stability-train.bin")]
    pub data: PathBuf,
    /// The precision of "stable" the threshold is chosen for, on the cross-validation.
    #[arg(long, default_value_t = 0.92)]
    pub target_precision: f64,
    /// Feature sets to compare (geometric, bag_of_words, combined, relative).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "geometric,bag_of_words,combined,relative"
    )]
    pub features: Vec<String>,
    /// The SVM's C values to cross-validate.
    #[arg(long, value_delimiter = ',', default_value = "1,10,100")]
    pub c: Vec<f64>,
    /// Kernel widths to cross-validate, as multiples of the feature count.
    #[arg(long, value_delimiter = ',', default_value = "0.5,2,8")]
    pub widths: Vec<f64>,
    /// Train on the primitives alone, leaving out the data's library shapes (for comparison;
    /// the held-out sets stay as they are).
    #[arg(long)]
    pub primitives_only: bool,
    /// Also write the report as JSON here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Generates the data set into `out` with a progress bar.
pub fn generate(args: &DataArgs) -> Result<StabilityData> {
    let db_config = config::DbConfig::load(&args.db_config)?;
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let plan = DataPlan {
        primitives: args.primitives,
        novel: args.novel,
        library: library_draws(args)?,
        evaluation: ObjectDraws {
            objects: if args.evaluation > 0 {
                plan_objects(evaluation_specs(
                    Path::new(EVALUATION_SET),
                    Path::new(EVALUATION_MESHES),
                )?)
            } else {
                Vec::new()
            },
            draws: args.evaluation,
        },
        seed: args.seed,
        rounds: args.rounds,
        threads,
    };
    let bar = ProgressBar::new(plan.draws() as u64);
    bar.set_style(ProgressStyle::with_template(
        "stability data [{elapsed_precise}] {wide_bar} {pos}/{len} grasps ({per_sec}, ETA {eta})",
    )?);
    let data = stability_train::data::generate(&db_config, &plan, &|done, _| {
        bar.set_position(done as u64)
    })?;
    bar.finish_and_clear();
    data.save(&args.out)?;
    let stable = |set: SampleSet| {
        let of: Vec<_> = data.samples.iter().filter(|s| s.set == set).collect();
        (of.iter().filter(|s| s.stable()).count(), of.len())
    };
    let ((ts, tn), (ns, nn), (es, en)) = (
        stable(SampleSet::Training),
        stable(SampleSet::Novel),
        stable(SampleSet::Evaluation),
    );
    eprintln!(
        "tgrasp-db: wrote {}: {tn} training grasps ({ts} stable), {nn} novel ({ns} stable), \
         {en} of the evaluation set ({es} stable), {} blocked",
        args.out.display(),
        data.blocked
    );
    Ok(data)
}

/// The library's training shapes, written under data/library/, when `--library` asks.
fn library_draws(args: &DataArgs) -> Result<ObjectDraws> {
    if args.library == 0 {
        return Ok(ObjectDraws::default());
    }
    let evaluation_seed = config::EvaluationSet::load(Path::new(EVALUATION_SET))?.seed;
    anyhow::ensure!(
        args.library_seed != evaluation_seed,
        "--library-seed {}: the evaluation set's seed ({EVALUATION_SET}); training never \
         draws with it",
        args.library_seed
    );
    anyhow::ensure!(
        args.library_shapes > 0,
        "--library-shapes 0: --library {} needs shapes to grasp",
        args.library
    );
    let families: Vec<_> = shapes::Family::ALL
        .into_iter()
        .map(|f| (f, args.library_shapes))
        .collect();
    let what = format!(
        "a training shape of stability-data (--library-seed {})",
        args.library_seed
    );
    let objects = drawn_shapes(
        &families,
        args.library_seed,
        Path::new(LIBRARY_MESHES),
        &what,
    )?;
    Ok(ObjectDraws {
        objects: plan_objects(objects),
        draws: args.library,
    })
}

/// Where the library's training shapes are written.
const LIBRARY_MESHES: &str = "data/library";
/// Shapes of each family, and the seed they are drawn with, by default.
const LIBRARY_SHAPES: usize = 8;
const LIBRARY_SEED: u64 = 11;

fn plan_objects(objects: Vec<crate::evaluation::EvaluationObject>) -> Vec<PlanObject> {
    objects
        .into_iter()
        .map(|o| PlanObject {
            spec: o.spec,
            family: o.family,
        })
        .collect()
}

pub fn stability_data(args: &DataArgs) -> Result<()> {
    generate(args).map(|_| ())
}

/// The data set at `path`, generated with the default plan when missing.
fn data_at(path: &Path) -> Result<StabilityData> {
    if path.is_file() {
        return Ok(StabilityData::load(path)?);
    }
    eprintln!(
        "tgrasp-db: {} is missing: generating it (tgrasp-db stability-data)",
        path.display()
    );
    let plan = DataPlan::default();
    generate(&DataArgs {
        out: path.to_path_buf(),
        primitives: plan.primitives,
        novel: plan.novel,
        seed: plan.seed,
        rounds: plan.rounds,
        library: 0,
        library_shapes: LIBRARY_SHAPES,
        library_seed: LIBRARY_SEED,
        evaluation: 0,
        db_config: PathBuf::from("configs/db.toml"),
        threads: None,
    })
}

pub fn train_stability(args: &TrainArgs) -> Result<()> {
    let mut data = data_at(&args.data)?;
    if args.primitives_only {
        // The library's shapes are the only meshes trained on.
        data.samples
            .retain(|s| !(s.training() && s.object.starts_with("mesh:")));
    }
    let feature_sets = args
        .features
        .iter()
        .map(|name| {
            stability::FeatureSet::ALL
                .into_iter()
                .find(|s| s.name() == name)
                .with_context(|| {
                    format!(
                        "--features: {name:?} is not geometric, bag_of_words, combined or relative"
                    )
                })
        })
        .collect::<Result<Vec<_>>>()?;
    anyhow::ensure!(
        !feature_sets.is_empty() && !args.c.is_empty() && !args.widths.is_empty(),
        "--features, --c and --widths need at least one value each"
    );
    let options = TrainOptions {
        target_precision: args.target_precision,
        feature_sets,
        c: args.c.clone(),
        width_per_feature: args.widths.clone(),
        ..Default::default()
    };
    let bar = ProgressBar::new_spinner();
    bar.set_style(ProgressStyle::with_template(
        "train-stability [{elapsed_precise}] {msg}",
    )?);
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    let (model, report) = stability_train::train(&data, &options, &|m| {
        bar.suspend(|| eprintln!("train-stability: {m}"));
        bar.set_message(m.to_string())
    })?;
    bar.finish_and_clear();
    model.save(&args.out)?;
    // Read back as the pipeline will: header, checksum, reference frames.
    stability::StabilityModel::load(&args.out)?;
    let json = serde_json::to_string_pretty(&report)?;
    if let Some(path) = &args.report {
        std::fs::write(path, &json).with_context(|| format!("writing {}", path.display()))?;
    }
    if args.json {
        println!("{json}");
    } else {
        println!("| set | grasps | accuracy | balanced accuracy | precision of stable | recall of stable |\n|---|---|---|---|---|---|");
        let mut rows = vec![
            (
                "classifier, cross-validated (training)".to_string(),
                &report.cv,
            ),
            ("classifier, novel objects".to_string(), &report.novel),
            ("classifier, evaluation set".to_string(), &report.evaluation),
        ];
        rows.extend(
            report
                .evaluation_per_family
                .iter()
                .map(|(family, f)| (format!("classifier, evaluation set: {family}"), f)),
        );
        rows.extend([
            (
                "analytic, training".to_string(),
                &report.analytic.primitives,
            ),
            (
                "analytic, novel objects".to_string(),
                &report.analytic.novel,
            ),
            (
                "analytic, evaluation set".to_string(),
                &report.analytic.evaluation,
            ),
        ]);
        // A set the data holds no grasp of (no `--evaluation` draws) has no figures, not
        // zeros.
        for (name, f) in rows.into_iter().filter(|(_, f)| f.samples > 0) {
            println!(
                "| {name} | {} | {:.3} | {:.3} | {:.3} | {:.3} |",
                f.samples, f.accuracy, f.balanced_accuracy, f.precision, f.recall
            );
        }
        println!(
            "\n{}: {} features, C {}, kernel width {:.1}, threshold {:.3}, {} support vectors",
            args.out.display(),
            report.features,
            report.c,
            report.kernel_width,
            report.threshold,
            report.support_vectors
        );
    }
    Ok(())
}
