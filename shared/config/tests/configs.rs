//! The shipped configs parse; bad values name the file and the field.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use config::{DbConfig, ExperimentConfig};
use std::path::Path;

fn shipped(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../configs")
        .join(name)
}

#[test]
fn shipped_configs_load() {
    let db = DbConfig::load(&shipped("db.toml")).unwrap();
    assert_eq!(db.primitives.models().len(), 56);
    assert_eq!(db.grid.len(), 4563);
    let e = ExperimentConfig::load(&shipped("experiment.toml")).unwrap();
    assert_eq!(e.objects.len(), 5);
    assert_eq!(e.trials_per_object, 10);
    assert_eq!((e.pose_error.x_mm, e.pose_error.theta_deg), (30.0, 20.0));
}

#[test]
fn bad_experiment_configs_name_the_field() {
    let good = std::fs::read_to_string(shipped("experiment.toml")).unwrap();
    let p = Path::new("exp.toml");
    let e = ExperimentConfig::parse(
        &good.replace("trials_per_object = 10", "trials_per_object = 0"),
        p,
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("exp.toml") && e.to_string().contains("trials_per_object"),
        "{e}"
    );
    let e = ExperimentConfig::parse(&good.replace("x_mm = 30.0", "x_mm = -1.0"), p).unwrap_err();
    assert!(e.to_string().contains("pose_error.x_mm"), "{e}");
    let e =
        ExperimentConfig::parse(&good.replace("seed = 7", "seed = 7\nsead = 8"), p).unwrap_err();
    assert!(e.to_string().contains("sead"), "{e}");
}
