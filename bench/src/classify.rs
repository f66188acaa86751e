//! Classification time per frame on one core: the learned classifier (features, standardise,
//! SVM decision, verdict) beside the analytic estimate (Ferrari-Canny epsilon, a 6-D hull),
//! on frames of the novel objects under pose errors in the experiment's ranges (the
//! quasi-static closure: what the frames look like is what matters here, not how they held).

use crate::report::{self, Percentiles};
use anyhow::{bail, Result};
use ipc::{Header, TactileFrame};
use rand::SeedableRng;
use serde::Serialize;
use stability::{StabilityEstimate, StabilityModel};
use std::path::Path;
use std::time::Instant;

#[derive(Serialize)]
struct ClassifyReport {
    #[serde(flatten)]
    stamp: report::Stamp,
    model: String,
    features: &'static str,
    support_vectors: usize,
    feature_count: usize,
    frames: usize,
    classifier_rounds: usize,
    /// The classifier's `judge` per frame.
    classifier: Percentiles,
    /// The analytic estimate's `judge` per frame.
    analytic: Percentiles,
    /// Analytic over classifier, at p50.
    ratio_p50: f64,
    /// Frames on which the two agree.
    agreement: f64,
    target_p99_us: f64,
}

fn frames(count: usize) -> Result<Vec<TactileFrame>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let dir = world::default_objects_dir();
    let mut out = Vec::new();
    for k in 0..count * 4 {
        if out.len() >= count {
            break;
        }
        let name = world::NOVEL_OBJECTS[k % world::NOVEL_OBJECTS.len()];
        let item = world::load_object(&format!("novel:{name}"), &dir)?;
        let g = item.grasp(None)?.to_pose()?;
        let error = sim_world::PoseError::sample_paper_ranges(&mut rng);
        let sim = sim_world::SimWorld::of_item(&item, error);
        if let Ok(o) = sim.execute(&g.hand_in_object, g.spread) {
            out.push(sim_hand::tactile_frame(Header::default(), &o));
        }
    }
    if out.is_empty() {
        bail!("no grasp closed");
    }
    Ok(out)
}

pub fn run(model_path: &Path, out: &Path, rounds: usize) -> Result<()> {
    let model = StabilityModel::load(model_path)?;
    let estimate = StabilityEstimate::default();
    let frames = frames(50)?;
    // Warm-up: caches and the branch predictor, as a running process has them.
    for f in &frames {
        std::hint::black_box(model.judge(f, 0)?);
    }
    let mut classifier = Vec::with_capacity(rounds * frames.len());
    for _ in 0..rounds {
        for f in &frames {
            let t0 = Instant::now();
            std::hint::black_box(model.judge(std::hint::black_box(f), 0)?);
            classifier.push(t0.elapsed());
        }
    }
    let mut analytic = Vec::with_capacity(frames.len());
    let mut agree = 0;
    for f in &frames {
        let t0 = Instant::now();
        let a = std::hint::black_box(estimate.judge(f, 0)?);
        analytic.push(t0.elapsed());
        agree += (a.stable == model.judge(f, 0)?.stable) as usize;
    }
    let (c, a) = (
        report::percentiles(&classifier),
        report::percentiles(&analytic),
    );
    let report = ClassifyReport {
        stamp: report::Stamp::now("classify"),
        model: model_path.display().to_string(),
        features: model.features.name(),
        support_vectors: model.svm.coef.len(),
        feature_count: model.svm.dim,
        frames: frames.len(),
        classifier_rounds: rounds,
        classifier: c,
        analytic: a,
        ratio_p50: a.p50_us / c.p50_us.max(1e-9),
        agreement: agree as f64 / frames.len() as f64,
        target_p99_us: 50.0,
    };
    let md = format!(
        "### Stability classification per frame, one core ({}; {} frames of the novel objects)\n\n\
| judge | p50 (us) | p99 (us) | p99.9 (us) | max (us) |\n|---|---|---|---|---|\n\
| classifier ({}, {} features, {} support vectors; {} rounds) | {} | {} | {} | {} |\n\
| analytic estimate (Ferrari-Canny epsilon) | {} | {} | {} | {} |\n\n\
Analytic / classifier at p50: {:.0}x; they agree on {:.0}% of these frames. Target: classifier p99 under 50 us.\n",
        report.stamp.provenance(),
        frames.len(),
        report.features,
        report.feature_count,
        report.support_vectors,
        rounds,
        report::fmt_us(c.p50_us),
        report::fmt_us(c.p99_us),
        report::fmt_us(c.p999_us),
        report::fmt_us(c.max_us),
        report::fmt_us(a.p50_us),
        report::fmt_us(a.p99_us),
        report::fmt_us(a.p999_us),
        report::fmt_us(a.max_us),
        report.ratio_p50,
        report.agreement * 100.0,
    );
    report::write(out, "classify", &report, &md)
}
