//! Hostile mesh files: random OBJ text, degenerate, flat and huge meshes. Loading never
//! panics; what loads has a solid for the physics engine (its convex pieces are never
//! empty); what cannot stand for a solid is refused naming the file and why.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use proptest::prelude::*;
use std::path::PathBuf;
use world::Object;

fn scratch(tag: &str) -> PathBuf {
    let thread =
        format!("{:?}", std::thread::current().id()).replace(|c: char| !c.is_ascii_digit(), "");
    std::env::temp_dir().join(format!(
        "tgrasp-mesh-{}-{tag}-{thread}.obj",
        std::process::id()
    ))
}

fn load(tag: &str, text: &str, scale: f32) -> Result<Object, String> {
    let path = scratch(tag);
    std::fs::write(&path, text).unwrap();
    let result = Object::from_obj_file(&path, scale, None).map_err(|e| e.to_string());
    std::fs::remove_file(&path).unwrap();
    if let Err(e) = &result {
        assert!(e.contains(&format!("-{tag}-")), "names the file: {e}");
    }
    result
}

const CUBE: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n\
f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n";

#[test]
fn degenerate_flat_and_huge_meshes_are_refused_with_why() {
    // Every triangle's corners on one line: the mesh that once panicked parry.
    let e = load(
        "degenerate",
        "v 0 0 0\nv 1 1 1\nv 2 2 2\nf 1 2 3\nf 3 2 1\n",
        50.0,
    )
    .unwrap_err();
    assert!(e.contains("all 2 triangles are degenerate"), "{e}");
    let e = load("triangle", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", 100.0).unwrap_err();
    assert!(e.contains("is flat"), "{e}");
    let e = load("km-cube", CUBE, 1e6).unwrap_err();
    assert!(
        e.contains("larger than 2000 mm") && e.contains("scale"),
        "{e}"
    );
    let e = load("dangling", "v 0 0 0\nv 1 0 0\nf 1 2 3\n", 1.0).unwrap_err();
    assert!(!e.is_empty());
    // A 100 mm cube loads, and the physics engine gets pieces of it.
    let cube = load("cube", CUBE, 100.0).unwrap();
    assert!(!cube.dynamic_parts().is_empty());
    assert!((cube.max_radius_mm - 3f32.sqrt() * 50.0).abs() < 1.0);
}

/// OBJ text of random vertices (finite, huge, NaN) and faces (in range or not).
fn obj_text() -> impl Strategy<Value = String> {
    let coordinate = prop_oneof![
        8 => -2.0f32..2.0,
        1 => Just(0.0f32),
        1 => prop::num::f32::ANY,
    ];
    let vertex = prop::array::uniform3(coordinate);
    let face = prop::array::uniform3(-3i64..12);
    (
        prop::collection::vec(vertex, 0..10),
        prop::collection::vec(face, 0..16),
        prop::collection::vec("[ -~]{0,12}", 0..3),
    )
        .prop_map(|(vertices, faces, junk)| {
            let mut text = String::new();
            for v in vertices {
                text += &format!("v {} {} {}\n", v[0], v[1], v[2]);
            }
            for f in faces {
                text += &format!("f {} {} {}\n", f[0], f[1], f[2]);
            }
            for j in junk {
                text += &j;
                text += "\n";
            }
            text
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(10_000))]
    #[test]
    fn random_obj_text_never_panics(text in obj_text(), scale in prop_oneof![Just(100.0f32), Just(1e7f32), 0.001f32..1000.0]) {
        if let Ok(object) = load("random", &text, scale) {
            prop_assert!(object.max_radius_mm.is_finite());
        }
    }
}

proptest! {
    // The convex decomposition costs milliseconds: fewer cases, on meshes that loaded.
    #![proptest_config(ProptestConfig::with_cases(300))]
    #[test]
    fn a_loaded_random_mesh_always_has_pieces_for_the_physics_engine(text in obj_text()) {
        if let Ok(object) = load("random-physics", &text, 100.0) {
            prop_assert!(!object.dynamic_parts().is_empty());
        }
    }
}
