//! What one trial's physics costs on one core: the dynamic world (rapier: settling, guarded
//! approach, closure, lift, shake) beside the quasi-static one (kinematic closure and the
//! analysis), for the experiment's own trials (the five novel objects, pose errors drawn as
//! `configs/experiment.toml` draws them).

use crate::report::{self, Percentiles};
use anyhow::Result;
use rand::SeedableRng;
use serde::Serialize;
use sim_world::dynamics::{DynamicWorld, DynamicsSettings, ScoreThresholds};
use sim_world::{PoseError, SimWorld, WorldSettings};
use std::path::Path;
use std::time::{Duration, Instant};
use world::load_object;

#[derive(Serialize)]
struct PhysicsReport {
    #[serde(flatten)]
    stamp: report::Stamp,
    trials: usize,
    /// A whole dynamic trial: world set-up and settling, approach, closure, lift and shake.
    dynamic_trial: Percentiles,
    /// Its parts.
    dynamic_closure: Percentiles,
    dynamic_lift_and_shake: Percentiles,
    /// Simulated time per trial, s, and steps (dt 2 ms).
    simulated_s_mean: f64,
    steps_mean: f64,
    /// Wall time per physics step, us (mean over every trial).
    step_us_mean: f64,
    /// The quasi-static trial: kinematic approach and closure, tactile reading, analysis.
    quasi_static_trial: Percentiles,
    /// Dynamic over quasi-static, at p50.
    ratio_p50: f64,
}

pub fn run(out: &Path, trials_per_object: usize) -> Result<()> {
    let dir = world::default_objects_dir();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let (mut dynamic, mut closure, mut lift) = (Vec::new(), Vec::new(), Vec::new());
    let mut quasi = Vec::new();
    let (mut simulated, mut steps) = (0.0f64, 0u64);
    let mut stepping = Duration::ZERO;
    for name in world::NOVEL_OBJECTS {
        let item = load_object(&format!("novel:{name}"), &dir)?;
        let grasp = item.grasp(None)?.to_pose()?;
        for _ in 0..trials_per_object {
            let error = PoseError::sample_paper_ranges(&mut rng);
            let t0 = Instant::now();
            let mut w = DynamicWorld::new(
                item.object.clone(),
                error,
                item.on_table,
                WorldSettings::default(),
                DynamicsSettings::default(),
            );
            let moved = w.guarded_move(&grasp.hand_in_object, grasp.spread, 120.0);
            let t1 = Instant::now();
            let closed = moved.is_ok().then(|| w.close_to_touch());
            let t2 = Instant::now();
            if closed.is_some() {
                w.squeeze_lift_and_shake(&ScoreThresholds::default());
            }
            let t3 = Instant::now();
            dynamic.push(t3 - t0);
            closure.push(t2 - t1);
            lift.push(t3 - t2);
            let (s, n) = w.elapsed();
            simulated += s as f64;
            steps += n;
            stepping += t3 - t0;

            let t0 = Instant::now();
            let sim = SimWorld::of_item(&item, error);
            if let Ok(o) = sim.execute(&grasp.hand_in_object, grasp.spread) {
                std::hint::black_box(sim.analyse(&o));
            }
            quasi.push(t0.elapsed());
        }
    }
    let n = dynamic.len();
    let dyn_p = report::percentiles(&dynamic);
    let qs_p = report::percentiles(&quasi);
    let report = PhysicsReport {
        stamp: report::Stamp::now("physics"),
        trials: n,
        dynamic_trial: dyn_p,
        dynamic_closure: report::percentiles(&closure),
        dynamic_lift_and_shake: report::percentiles(&lift),
        simulated_s_mean: simulated / n.max(1) as f64,
        steps_mean: steps as f64 / n.max(1) as f64,
        step_us_mean: stepping.as_secs_f64() * 1e6 / steps.max(1) as f64,
        quasi_static_trial: qs_p,
        ratio_p50: dyn_p.p50_us / qs_p.p50_us.max(1e-9),
    };
    let ms = |us: f64| format!("{:.0}", us / 1e3);
    let md = format!(
        "### Physics per trial, one core ({}; {} trials: the five novel objects, pose errors as the experiment draws them)\n\n\
| | p50 | p99 | max |\n|---|---|---|---|\n\
| dynamic trial (set-up, approach, closure, lift, shake) | {} ms | {} ms | {} ms |\n\
| of which closure | {} ms | {} ms | {} ms |\n\
| of which lift and shake | {} ms | {} ms | {} ms |\n\
| quasi-static trial (closure, reading, analysis) | {} ms | {} ms | {} ms |\n\n\
Dynamic / quasi-static at p50: {:.1}x. A dynamic trial simulates {:.1} s in {:.0} steps of 2 ms, {:.0} us per step.\n",
        report.stamp.provenance(),
        n,
        ms(dyn_p.p50_us), ms(dyn_p.p99_us), ms(dyn_p.max_us),
        ms(report.dynamic_closure.p50_us), ms(report.dynamic_closure.p99_us), ms(report.dynamic_closure.max_us),
        ms(report.dynamic_lift_and_shake.p50_us), ms(report.dynamic_lift_and_shake.p99_us), ms(report.dynamic_lift_and_shake.max_us),
        ms(qs_p.p50_us), ms(qs_p.p99_us), ms(qs_p.max_us),
        report.ratio_p50,
        report.simulated_s_mean,
        report.steps_mean,
        report.step_us_mean,
    );
    report::write(out, "physics", &report, &md)
}
