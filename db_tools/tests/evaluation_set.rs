//! The committed evaluation set: at least 30 library shapes of every family beside the
//! project's meshes, the same files on every run, each one an object the world takes; a bad
//! set refused naming the field.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use db_tools::evaluation::{evaluation_specs, EVALUATION_SET};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

#[test]
fn the_evaluation_set_holds_thirty_library_shapes_of_every_family_written_the_same_each_run() {
    let dir = std::env::temp_dir().join(format!("tgrasp-evaluation-{}", std::process::id()));
    let set = repo().join(EVALUATION_SET);
    let first = evaluation_specs(&set, &dir).unwrap();
    let texts: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| std::fs::read_to_string(e.unwrap().path()).unwrap())
        .collect();
    let again = evaluation_specs(&set, &dir).unwrap();
    assert_eq!(
        first.iter().map(|o| &o.spec).collect::<Vec<_>>(),
        again.iter().map(|o| &o.spec).collect::<Vec<_>>()
    );
    let library: Vec<_> = first
        .iter()
        .filter(|o| shapes::Family::from_name(&o.family).is_some())
        .collect();
    assert!(library.len() >= 30, "{} library shapes", library.len());
    let families: BTreeSet<&str> = library.iter().map(|o| o.family.as_str()).collect();
    assert_eq!(families.len(), shapes::Family::ALL.len(), "{families:?}");
    assert!(
        first.len() > library.len(),
        "the project's meshes are in the set too"
    );
    // Every mesh written once, the same bytes on the second run.
    let mut texts_again: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| std::fs::read_to_string(e.unwrap().path()).unwrap())
        .collect();
    let mut texts = texts;
    texts.sort();
    texts_again.sort();
    assert_eq!(texts.len(), library.len());
    assert_eq!(texts, texts_again);
    // Each is an object with a default grasp and the mass of its density range.
    let objects = world::default_objects_dir();
    for o in &library {
        let item = world::load_object(&o.spec, &objects).unwrap();
        assert!(item.grasp(None).is_ok(), "{}", o.spec);
        assert!(
            (0.005..5.0).contains(&item.object.mass_kg),
            "{}: {} kg",
            o.spec,
            item.object.mass_kg
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_set_naming_an_unknown_family_or_no_shapes_is_refused_naming_the_field() {
    let dir = std::env::temp_dir().join(format!("tgrasp-evaluation-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (text, field) in [
        ("seed = 1\n[families]\nblob = 3\n", "families.blob"),
        ("seed = 1\n[families]\nmug = 0\n", "families.mug"),
        ("seed = 1\n[families]\n", "families"),
    ] {
        let path = dir.join("set.toml");
        std::fs::write(&path, text).unwrap();
        let e = evaluation_specs(&path, &dir.join("meshes")).unwrap_err();
        let e = format!("{e:#}");
        assert!(e.contains("set.toml") && e.contains(field), "{text}: {e}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
