//! Configs and helpers shared by the database tests.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use experience::{build, write_database, ExperienceData, Progress};
use std::path::{Path, PathBuf};

/// Five models, 54 grid points each.
pub const SMALL_CONFIG: &str = r#"
[primitives]
box_width_mm = { from = 60, to = 60, step = 5 }
box_depth_mm = 50.0
box_height_mm = 150.0
cylinder_diameter_mm = { from = 50, to = 60, step = 10 }
cylinder_height_mm = 150.0
ellipsoid_b_mm = { from = 50, to = 50, step = 5 }
ellipsoid_a_mm = 100.0
ellipsoid_c_mm = 40.0
sphere_diameter_mm = { from = 70, to = 70, step = 5 }

[stable_grasps]
candidates = ["side"]
table = false

[grid]
x_mm = { from = -10, to = 10, step = 10 }
y_mm = { from = -10, to = 10, step = 10 }
theta_deg = { from = -10, to = 10, step = 10 }
spread_deg = [0.0, 5.0]
"#;

/// Four models, three grid points each.
pub const TINY_CONFIG: &str = r#"
[primitives]
box_width_mm = { from = 60, to = 60, step = 5 }
box_depth_mm = 50.0
box_height_mm = 150.0
cylinder_diameter_mm = { from = 60, to = 60, step = 5 }
cylinder_height_mm = 150.0
ellipsoid_b_mm = { from = 50, to = 50, step = 5 }
ellipsoid_a_mm = 100.0
ellipsoid_c_mm = 40.0
sphere_diameter_mm = { from = 70, to = 70, step = 5 }

[stable_grasps]
candidates = ["side"]
table = false

[grid]
x_mm = { from = -10, to = 10, step = 10 }
y_mm = { from = 0, to = 0, step = 5 }
theta_deg = { from = 0, to = 0, step = 5 }
spread_deg = [0.0]
"#;

pub fn build_data(config_text: &str, threads: usize) -> ExperienceData {
    let config = config::DbConfig::parse(config_text, Path::new("test.toml")).unwrap();
    build(&config, config_text, threads, &Progress::default()).unwrap()
}

pub fn build_to(config_text: &str, path: &Path, threads: usize) {
    write_database(&build_data(config_text, threads), path).unwrap();
}

pub fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tgrasp-exp-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Four models, a coarse grid over the paper's whole range (250 entries each): pads come
/// and go across it, which exercises the query's block bounds.
pub const WIDE_CONFIG: &str = r#"
[primitives]
box_width_mm = { from = 60, to = 60, step = 5 }
box_depth_mm = 50.0
box_height_mm = 150.0
cylinder_diameter_mm = { from = 60, to = 60, step = 5 }
cylinder_height_mm = 150.0
ellipsoid_b_mm = { from = 50, to = 50, step = 5 }
ellipsoid_a_mm = 100.0
ellipsoid_c_mm = 40.0
sphere_diameter_mm = { from = 70, to = 70, step = 5 }

[stable_grasps]
candidates = ["side"]
table = false

[grid]
x_mm = { from = -30, to = 30, step = 15 }
y_mm = { from = -30, to = 30, step = 15 }
theta_deg = { from = -20, to = 20, step = 10 }
spread_deg = [0.0, 5.0]
"#;
