//! `tgrasp-db sweep`: where adjustment pays. The pipeline's trial loop in-process (the same
//! loop, judge and query as the experiment, without the processes) on the five novel objects,
//! with and without adjustment, at each value of one condition: the pose error's magnitude,
//! the fingers' friction or the objects' mass. Writes a JSON of the scores with their 95%
//! intervals and an SVG plot of both lines.

use crate::eval_adjust::{novel_objects, Evaluator, JudgeKind, PhysicsKind, Switch};
use crate::query::QueryFlags;
use anyhow::{anyhow, bail, Context, Result};
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use plotters::prelude::*;
use rand::{Rng, SeedableRng};
use serde::Serialize;
use sim_world::PoseError;
use std::path::{Path, PathBuf};
use trial::{AdjustmentGain, LoopSettings};

/// The condition a sweep varies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SweepOver {
    /// The pose error's magnitude in the table plane, mm (a random direction; theta scaled
    /// alike: 20 deg at 30 mm, a random sign).
    PoseError,
    /// The friction coefficient between the fingers and the object.
    Friction,
    /// Every object's mass, as a multiple of its own.
    Mass,
}

impl SweepOver {
    /// The values swept by default (the ranges).
    fn default_points(self) -> Vec<f32> {
        match self {
            SweepOver::PoseError => vec![0.0, 10.0, 20.0, 30.0, 40.0],
            SweepOver::Friction => vec![0.3, 0.4, 0.5, 0.6, 0.7, 0.8],
            SweepOver::Mass => vec![0.5, 1.0, 1.5, 2.0, 3.0],
        }
    }

    /// The range a value must lie in, and its unit in words.
    fn range(self) -> (f32, f32, &'static str) {
        match self {
            SweepOver::PoseError => (0.0, 100.0, "a pose error of 0 to 100 mm"),
            SweepOver::Friction => (0.05, 2.0, "a friction coefficient of 0.05 to 2"),
            SweepOver::Mass => (0.1, 10.0, "a mass scale of 0.1 to 10"),
        }
    }

    /// Its name on the command line.
    fn name(self) -> &'static str {
        match self {
            SweepOver::PoseError => "pose-error",
            SweepOver::Friction => "friction",
            SweepOver::Mass => "mass",
        }
    }

    fn axis(self) -> &'static str {
        match self {
            SweepOver::PoseError => "pose error, mm (theta 20 deg per 30 mm)",
            SweepOver::Friction => "finger friction coefficient",
            SweepOver::Mass => "object mass, x its own",
        }
    }
}

#[derive(Args, Debug)]
pub struct SweepArgs {
    /// What to vary.
    #[arg(long, value_enum)]
    pub over: SweepOver,
    /// The values to sweep (default: pose error 0,10,20,30,40 mm; friction 0.3 to 0.8 by 0.1;
    /// mass x0.5,1,1.5,2,3).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub points: Option<Vec<f32>>,
    /// Pose errors per object at each value (each run with and without adjustment).
    #[arg(long, default_value_t = 10)]
    pub trials_per_object: usize,
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// The experience database.
    #[arg(long, default_value = "data/experience.rkyv")]
    pub db: PathBuf,
    /// Who judges stability (the pipeline's default: the classifier).
    #[arg(long, value_enum, default_value_t = JudgeKind::Classifier)]
    pub judge: JudgeKind,
    #[arg(long, default_value = config::DEFAULT_STABILITY_MODEL)]
    pub stability_model: PathBuf,
    /// The per-trial cap on adjustments (the experiment's).
    #[arg(long, default_value_t = 5)]
    pub max_adjustments: u32,
    #[command(flatten)]
    pub query: QueryFlags,
    /// Where the JSON goes (default: results/sweep-OVER.json).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Where the plot goes (default: results/sweep-OVER.svg).
    #[arg(long)]
    pub svg: Option<PathBuf>,
}

/// One value of the sweep: both scores with their intervals.
#[derive(Serialize, Debug, Clone)]
struct SweepPoint {
    value: f32,
    trials: usize,
    #[serde(flatten)]
    gain: AdjustmentGain,
}

#[derive(Serialize)]
struct SweepReport<'a> {
    over: SweepOver,
    judge: JudgeKind,
    trials_per_object: usize,
    seed: u64,
    objects: Vec<String>,
    points: &'a [SweepPoint],
}

/// Refuses a sweep value out of range, naming it.
fn check_points(over: SweepOver, points: &[f32]) -> Result<()> {
    let (lo, hi, what) = over.range();
    if points.is_empty() {
        bail!("--points: needs at least one value");
    }
    if let Some(v) = points
        .iter()
        .find(|v| !(v.is_finite() && (lo..=hi).contains(*v)))
    {
        bail!(
            "--points: {v} is out of range for --over {}: {what}",
            over.name()
        );
    }
    Ok(())
}

pub fn run(args: &SweepArgs) -> Result<()> {
    let points = args
        .points
        .clone()
        .unwrap_or_else(|| args.over.default_points());
    check_points(args.over, &points)?;
    if args.trials_per_object == 0 {
        bail!("--trials-per-object: 0 trials measure nothing");
    }
    let settings = LoopSettings {
        max_adjustments: args.max_adjustments,
        ..LoopSettings::default()
    };
    let mut evaluator = Evaluator::new(
        &args.db,
        &args.query,
        Switch::On,
        args.judge,
        &args.stability_model,
        PhysicsKind::Dynamic,
        settings,
    )?;
    let items = novel_objects()?;
    let per_point = args.trials_per_object * items.len();
    let bar = ProgressBar::new((per_point * points.len()) as u64);
    bar.set_style(ProgressStyle::with_template(
        "sweep [{elapsed_precise}] {wide_bar} {pos}/{len} pose errors (ETA {eta})",
    )?);
    let mut report = Vec::new();
    for &value in &points {
        // The same pose errors at every value (but the magnitude swept), so the lines differ
        // by the condition alone.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(args.seed);
        evaluator.dynamics = Default::default();
        evaluator.mass_scale = 1.0;
        match args.over {
            SweepOver::Friction => evaluator.dynamics.hand_friction = value,
            SweepOver::Mass => evaluator.mass_scale = value,
            SweepOver::PoseError => {}
        }
        let mut trials = Vec::with_capacity(per_point);
        for t in 0..per_point {
            let error = match args.over {
                SweepOver::PoseError => {
                    let angle: f32 = rng.random_range(0.0..std::f32::consts::TAU);
                    let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
                    PoseError {
                        x_mm: value * angle.cos(),
                        y_mm: value * angle.sin(),
                        theta_deg: sign * value * 20.0 / 30.0,
                    }
                }
                _ => PoseError::sample_paper_ranges(&mut rng),
            };
            let item = &items[t % items.len()];
            trials.push(
                evaluator
                    .trial(item, error, t as u32)
                    .with_context(|| format!("{} at {value}", item.spec))?,
            );
            bar.inc(1);
        }
        let of =
            |f: fn(&crate::eval_adjust::Trial) -> f32| trials.iter().map(f).collect::<Vec<_>>();
        report.push(SweepPoint {
            value,
            trials: trials.len(),
            gain: AdjustmentGain::of(
                &of(|t| t.score),
                &of(|t| t.score_without_adjustment),
                &of(|t| t.adjustments as f32),
            ),
        });
    }
    bar.finish_and_clear();
    let default = |ext: &str| PathBuf::from(format!("results/sweep-{}.{ext}", args.over.name()));
    let json_path = args.json.clone().unwrap_or_else(|| default("json"));
    let svg_path = args.svg.clone().unwrap_or_else(|| default("svg"));
    for path in [&json_path, &svg_path] {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
    }
    let out = SweepReport {
        over: args.over,
        judge: args.judge,
        trials_per_object: args.trials_per_object,
        seed: args.seed,
        objects: items.iter().map(|i| i.spec.clone()).collect(),
        points: &report,
    };
    std::fs::write(&json_path, serde_json::to_string_pretty(&out)? + "\n")
        .with_context(|| format!("writing {}", json_path.display()))?;
    plot(&svg_path, args.over, &report)?;
    println!(
        "| {} | trials | score (95% CI) | without adjustment (95% CI) | adj. per grasp |",
        args.over.axis()
    );
    println!("|---|---|---|---|---|");
    for p in &report {
        println!(
            "| {} | {} | {} | {:.2} |",
            p.value,
            p.trials,
            p.gain.markdown_cells(),
            p.gain.adjustments_mean
        );
    }
    eprintln!(
        "sweep: wrote {} and {}",
        json_path.display(),
        svg_path.display()
    );
    Ok(())
}

/// One line's score at a point, with its interval.
type ScoreOf = fn(&SweepPoint) -> (f32, [f32; 2]);

/// Both scores against the swept value, each with its 95% interval as error bars.
fn plot(path: &Path, over: SweepOver, points: &[SweepPoint]) -> Result<()> {
    let err = |e: &dyn std::fmt::Display| anyhow!("drawing {}: {e}", path.display());
    let (x0, x1) = points
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), p| {
            (a.min(p.value), b.max(p.value))
        });
    let margin = ((x1 - x0) * 0.08).max(0.05);
    let root = SVGBackend::new(path, (720, 440)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Score with adjustment (blue) and without (red), 95% Wilson intervals",
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d((x0 - margin)..(x1 + margin), 0f32..1.05f32)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc(over.axis())
        .y_desc("mean score")
        .draw()
        .map_err(|e| err(&e))?;
    let lines: [(RGBColor, ScoreOf); 2] = [
        (RGBColor(0x2b, 0x6c, 0xb0), |p| {
            (p.gain.score, p.gain.score_ci95)
        }),
        (RGBColor(0xc5, 0x30, 0x30), |p| {
            (
                p.gain.score_without_adjustment,
                p.gain.score_without_adjustment_ci95,
            )
        }),
    ];
    for (k, (colour, of)) in lines.into_iter().enumerate() {
        // The two lines' bars side by side, not on top of each other.
        let dx = margin * 0.15 * if k == 0 { -1.0 } else { 1.0 };
        chart
            .draw_series(LineSeries::new(
                points.iter().map(|p| (p.value + dx, of(p).0)),
                colour.stroke_width(2),
            ))
            .map_err(|e| err(&e))?;
        chart
            .draw_series(points.iter().map(|p| {
                let (_, [lo, hi]) = of(p);
                PathElement::new(vec![(p.value + dx, lo), (p.value + dx, hi)], colour)
            }))
            .map_err(|e| err(&e))?;
        chart
            .draw_series(
                points
                    .iter()
                    .map(|p| Circle::new((p.value + dx, of(p).0), 3, colour.filled())),
            )
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sweep_values_out_of_range_are_refused_by_name() {
        let e = check_points(SweepOver::Friction, &[0.5, 9.0]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "--points: 9 is out of range for --over friction: a friction coefficient of 0.05 to 2"
        );
        assert!(check_points(SweepOver::PoseError, &[-1.0]).is_err());
        assert!(check_points(SweepOver::Mass, &[]).is_err());
        for over in [SweepOver::PoseError, SweepOver::Friction, SweepOver::Mass] {
            assert!(check_points(over, &over.default_points()).is_ok());
        }
    }
}
