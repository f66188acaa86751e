//! eval-adjust's evaluation in-process (`db_tools::eval_adjust`): the pipeline's trial loop
//! with and without adjustment on the small database, and the summary against the trials it
//! sums up.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use db_tools::eval_adjust::{summarise, Evaluator, JudgeKind, PhysicsKind, Switch, Trial};
use db_tools::query::QueryFlags;
use experience::query::QuerySettings;
use sim_world::PoseError;
use std::path::Path;
use test_support::pipeline::{ScratchFiles, CYLINDER};
use trial::LoopSettings;

fn evaluator(db: &Path, max_adjustments: u32) -> Evaluator {
    let q = QuerySettings::default();
    let flags = QueryFlags {
        alpha: q.alpha,
        k: q.k,
        t1: None,
        t2: None,
        distance_scale: db_tools::query::Scale::Paper,
        max_approach_tilt_deg: q.max_approach_tilt_deg,
    };
    let settings = LoopSettings {
        max_adjustments,
        ..LoopSettings::default()
    };
    // The oracle judges (no model file), in the quasi-static world (quick, no physics).
    let no_model = Path::new("no-model-needed");
    Evaluator::new(
        db,
        &flags,
        Switch::Off,
        JudgeKind::Oracle,
        no_model,
        PhysicsKind::QuasiStatic,
        settings,
    )
    .unwrap()
}

/// Pose errors on and between the small database's grid (+-10 mm, +-10 deg).
fn pose_errors() -> Vec<PoseError> {
    let error = |x_mm, y_mm, theta_deg| PoseError {
        x_mm,
        y_mm,
        theta_deg,
    };
    vec![
        error(0.0, 0.0, 0.0),
        error(10.0, 0.0, 0.0),
        error(0.0, -10.0, 10.0),
        error(-10.0, 10.0, -10.0),
        error(5.0, 5.0, 5.0),
        error(20.0, -15.0, 10.0),
    ]
}

#[test]
fn the_evaluation_runs_each_pose_error_both_ways_and_its_summary_counts_what_the_trials_did() {
    let files = ScratchFiles::new(&ipc::testing::unique_prefix("eval_adjust"));
    let item = world::load_object(CYLINDER, &world::default_objects_dir()).unwrap();
    let evaluator = evaluator(&files.db, 2);
    let trials: Vec<Trial> = pose_errors()
        .into_iter()
        .enumerate()
        .map(|(n, e)| evaluator.trial(&item, e, n as u32).unwrap())
        .collect();
    for t in &trials {
        assert!(t.adjustments <= 2, "{t:?}");
        for s in [t.score, t.score_without_adjustment] {
            assert!([0.0, 0.5, 1.0].contains(&s), "score {s}");
        }
        // Every adjustment is an answer of the query.
        assert!(t.query_us.len() as u32 >= t.adjustments, "{t:?}");
    }
    // No pose error: the grasp the database holds, stable, nothing to adjust.
    let exact = &trials[0];
    assert!(exact.stable_before, "{exact:?}");
    assert_eq!(exact.adjustments, 0);
    assert!(exact.residual_before.0 < 1e-3 && exact.residual_before.1 < 1e-3);
    assert_eq!(exact.score, exact.score_without_adjustment);

    // On the database's grid, off its stable grasp: judged unstable, one adjustment that
    // undoes the pose error (the residual from 11 mm / 14 deg to nothing), and the grasp
    // that was dropped without it holds.
    let on_grid = &trials[3];
    assert_eq!(
        on_grid.first_decision.as_deref(),
        Some("adjust"),
        "{on_grid:?}"
    );
    assert!(!on_grid.stable_before);
    assert!(on_grid.residual_before.0 > 10.0, "{on_grid:?}");
    let (mm, deg) = on_grid.residual_after_one.unwrap();
    assert!(
        mm < 0.1 && deg < 0.1,
        "residual after one adjustment {mm} mm, {deg} deg"
    );
    assert_eq!((on_grid.adjustments, on_grid.score), (1, 1.0));
    assert!(on_grid.score_without_adjustment < on_grid.score);

    let summary = summarise(&trials.iter().collect::<Vec<_>>());
    let n = trials.len() as f32;
    let mean = |f: fn(&Trial) -> f32| trials.iter().map(f).sum::<f32>() / n;
    assert_eq!(summary.trials, trials.len());
    assert!((summary.score - mean(|t| t.score)).abs() < 1e-6);
    assert!((summary.score_without_adjustment - mean(|t| t.score_without_adjustment)).abs() < 1e-6);
    assert!((summary.mean_adjustments - mean(|t| t.adjustments as f32)).abs() < 1e-6);
    let unstable = trials.iter().filter(|t| !t.stable_before).count();
    assert_eq!(summary.unstable_at_start, unstable);
    std::fs::remove_dir_all(&files.dir).unwrap();
}

#[test]
fn with_no_adjustment_allowed_both_runs_of_a_trial_are_the_same_run() {
    let files = ScratchFiles::new(&ipc::testing::unique_prefix("eval_adjust_cap0"));
    let item = world::load_object(CYLINDER, &world::default_objects_dir()).unwrap();
    let evaluator = evaluator(&files.db, 0);
    for (n, e) in pose_errors().into_iter().enumerate() {
        let t = evaluator.trial(&item, e, n as u32).unwrap();
        assert_eq!(t.adjustments, 0, "{t:?}");
        assert_eq!(t.score, t.score_without_adjustment, "{t:?}");
    }
    std::fs::remove_dir_all(&files.dir).unwrap();
}
