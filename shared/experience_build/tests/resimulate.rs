//! A database is checked against this build's simulator by simulating a sample of its grasps
//! again: one built here passes, and one whose stored grasps no longer match what the
//! simulator makes (as one built by an older simulator would) is named, grasp and field.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use experience::{ExperienceData, ExperienceDb};
use experience_build::{build, resimulate_sample, sampled_grasps, Progress};
use std::path::{Path, PathBuf};

const TINY_CONFIG: &str = include_str!("../../../tests/data/db-tiny.toml");

fn tiny() -> ExperienceData {
    let config = config::DbConfig::parse(TINY_CONFIG, Path::new("db-tiny.toml")).unwrap();
    build(&config, TINY_CONFIG, 2, &Progress::default()).unwrap()
}

/// Writes `data`, opens it and resimulates a sample of 8 stable grasps (all of the tiny
/// database's), each with one entry.
fn resimulated(
    tag: &str,
    data: &ExperienceData,
) -> (Result<usize, experience_build::Drift>, usize) {
    let path: PathBuf = std::env::temp_dir().join(format!(
        "tgrasp-resimulate-{tag}-{}.rkyv",
        std::process::id()
    ));
    experience::write_database(data, &path).unwrap();
    let db = ExperienceDb::open(&path).unwrap();
    let result = resimulate_sample(db.data(), 8);
    let sampled = sampled_grasps(db.data(), 8).len();
    drop(db);
    std::fs::remove_file(&path).unwrap();
    (result, sampled)
}

#[test]
fn a_database_built_by_this_simulator_matches_it_grasp_for_grasp() {
    let data = tiny();
    let (result, sampled) = resimulated("same", &data);
    // Every stable grasp with one of its entries.
    assert_eq!(sampled, 2 * data.stable.len());
    assert_eq!(result, Ok(sampled));
}

#[test]
fn a_stored_entry_the_simulator_no_longer_makes_is_named_with_what_differs() {
    let mut data = tiny();
    // The entry sampled for the second stable grasp, its proximal F1 closed 0.01 rad further,
    // as a simulator whose closure changed would have stored it.
    let path = std::env::temp_dir().join(format!(
        "tgrasp-resimulate-pick-{}.rkyv",
        std::process::id()
    ));
    experience::write_database(&data, &path).unwrap();
    let db = ExperienceDb::open(&path).unwrap();
    let entry = sampled_grasps(db.data(), 8)
        .iter()
        .filter_map(|s| s.entry)
        .nth(1)
        .unwrap();
    drop(db);
    std::fs::remove_file(&path).unwrap();
    let joints = experience::schema::JOINTS;
    data.local_joints[entry * joints + 1] += 0.01;
    let (result, _) = resimulated("joints", &data);
    let drift = result.unwrap_err();
    assert!(
        drift
            .grasp
            .starts_with(&format!("local entry {entry} of stable grasp 1 (")),
        "{drift}"
    );
    assert!(drift.what.starts_with("its joints were"), "{drift}");

    // A stable grasp's own contact moved half a millimetre.
    let mut data = tiny();
    data.stable_contacts[0] += 0.5;
    let drift = resimulated("contact", &data).0.unwrap_err();
    assert!(drift.grasp.starts_with("stable grasp 0 ("), "{drift}");
    assert!(
        drift.what.contains("contacts moved, by up to 0.500 mm"),
        "{drift}"
    );
}

#[test]
fn a_database_whose_build_config_names_a_grasp_this_build_lacks_is_refused_by_name() {
    let mut data = tiny();
    data.stable[0].grasp = 7;
    let drift = resimulated("candidate", &data).0.unwrap_err();
    assert_eq!(drift.grasp, "stable grasp 0");
    assert!(drift.what.contains("candidate 7"), "{drift}");
}
