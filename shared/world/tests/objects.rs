//! Objects: SPEC parsing and its errors, the novel-object files, OBJ meshes, mass properties.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::io::Write;
use world::{load_object, SpecError};

fn objects_dir() -> std::path::PathBuf {
    world::default_objects_dir()
}

fn error_of(spec: &str) -> String {
    load_object(spec, &objects_dir())
        .expect_err(spec)
        .to_string()
}

#[test]
fn primitive_specs_parse_with_their_dimensions() {
    let c = load_object("cylinder:diameter=60,height=150", &objects_dir()).unwrap();
    assert_eq!(c.spec, "cylinder:diameter=60,height=150");
    // A solid cylinder at 0.5 g/cm^3: pi 30^2 150 mm^3 = 424 cm^3 -> 212 g; centre of mass at
    // half height; the farthest surface point is a rim: sqrt(30^2 + 75^2) = 80.8 mm.
    let o = &c.object;
    assert!((o.mass_kg - 0.2121).abs() < 0.002, "mass {}", o.mass_kg);
    assert!((o.centre_of_mass.z - 75.0).abs() < 0.1 && o.centre_of_mass.x.abs() < 0.1);
    assert!(
        (o.max_radius_mm - 80.78).abs() < 0.5,
        "max radius {}",
        o.max_radius_mm
    );
    assert!((o.aabb_max.z - 150.0).abs() < 1e-3 && o.aabb_min.z.abs() < 1e-3);
    assert_eq!(c.grasps[0].0, "side");
    for spec in [
        "box:width=60,depth=90,height=150",
        "sphere:diameter=70",
        "ellipsoid:a=100,b=50,c=50",
    ] {
        let item = load_object(spec, &objects_dir()).unwrap();
        assert!(
            item.object.aabb_min.z.abs() < 0.3,
            "{spec} rests on the table"
        );
    }
}

#[test]
fn bad_specs_name_what_is_wrong() {
    assert!(error_of("cube:side=3").contains("unknown object kind \"cube\""));
    assert!(error_of("cylinder:diameter=60").contains("missing height="));
    assert!(error_of("cylinder:diameter=abc,height=10").contains("diameter=abc is not a number"));
    assert!(error_of("cylinder:diameter=-5,height=10").contains("positive"));
    assert!(error_of("sphere:diameter=50,colour=red").contains("unknown field \"colour\""));
    assert!(error_of("sphere:diameter=50,diameter=60").contains("given twice"));
    assert!(error_of("box:width=1,depth=2").contains("missing height="));
    let e = error_of("novel:teapot");
    assert!(
        e.contains("teapot") && e.contains("mug") && e.contains("canteen"),
        "{e}"
    );
    assert!(error_of("mesh:/no/such/file.obj").contains("does not exist"));
    let err = load_object("cylinder:diameter=60,height=150", &objects_dir())
        .unwrap()
        .grasp(Some("side_across"))
        .map(|_| ())
        .unwrap_err();
    assert!(matches!(err, SpecError::UnknownGrasp { .. }));
    // The cylinder's own grasps are named: across a box's depth is not one of them.
    let e = err.to_string();
    assert!(
        e.contains("side, side_spread") && e.contains("top_spread"),
        "{e}"
    );
}

#[test]
fn novel_objects_load_with_their_default_grasps() {
    for name in world::NOVEL_OBJECTS {
        let item = load_object(&format!("novel:{name}"), &objects_dir()).unwrap();
        assert_eq!(item.grasps[0].0, "default");
        assert!(item.on_table);
        assert!(item.object.mass_kg > 0.1 && item.object.mass_kg < 1.0);
        assert!(
            item.object.aabb_min.z.abs() < 0.5,
            "{name} rests on the table"
        );
    }
    // The mug's handle sticks out on +x.
    let mug = load_object("novel:mug", &objects_dir()).unwrap();
    assert!(mug.object.aabb_max.x > 60.0 && mug.object.aabb_min.x > -42.0);
}

#[test]
fn bad_novel_files_name_the_file_and_field() {
    let dir = tempdir("novel");
    std::fs::write(
        dir.join("blob.toml"),
        "description = \"x\"\n[[parts]]\nshape = \"cylinder\"\ndiameter_mm = 50.0\nheight = 10.0\ncentre_mm = [0.0, 0.0, 5.0]\n[grasps.default]\nposition_mm = [0.0, -25.0, 5.0]\napproach = [0.0, 1.0, 0.0]\npalm_y = [1.0, 0.0, 0.0]\n",
    )
    .unwrap();
    let e = load_object("novel:blob", &dir).unwrap_err().to_string();
    assert!(e.contains("blob.toml") && e.contains("height"), "{e}");
    std::fs::write(
        dir.join("flat.toml"),
        "description = \"x\"\n[[parts]]\nshape = \"sphere\"\ndiameter_mm = 50.0\ncentre_mm = [0.0, 0.0, 25.0]\n[grasps.default]\nposition_mm = [0.0, -25.0, 25.0]\napproach = [0.0, 1.0, 0.0]\npalm_y = [0.0, 2.0, 0.0]\n",
    )
    .unwrap();
    let e = load_object("novel:flat", &dir).unwrap_err().to_string();
    assert!(e.contains("flat.toml") && e.contains("palm_y"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

fn tempdir(tag: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("tgrasp-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn obj_meshes_load_scaled_with_their_mass() {
    // A 0.06 m cube in metres, scale 1000: a 60 mm cube standing on the table.
    let dir = tempdir("mesh");
    let path = dir.join("cube.obj");
    let mut f = std::fs::File::create(&path).unwrap();
    for x in [0.0, 0.06] {
        for y in [0.0, 0.06] {
            for z in [0.0, 0.06] {
                writeln!(f, "v {x} {y} {z}").unwrap();
            }
        }
    }
    // Faces with outward winding (vertex index = 1 + 4x + 2y + z).
    for face in [
        [1, 2, 4, 3],
        [5, 7, 8, 6],
        [1, 5, 6, 2],
        [3, 4, 8, 7],
        [1, 3, 7, 5],
        [2, 6, 8, 4],
    ] {
        writeln!(f, "f {} {} {} {}", face[0], face[1], face[2], face[3]).unwrap();
    }
    drop(f);
    let item = load_object(
        &format!("mesh:{},scale=1000", path.display()),
        &objects_dir(),
    )
    .unwrap();
    let o = &item.object;
    assert!((o.aabb_max.x - 30.0).abs() < 1e-3 && (o.aabb_min.x + 30.0).abs() < 1e-3);
    assert!(o.aabb_min.z.abs() < 1e-3 && (o.aabb_max.z - 60.0).abs() < 1e-3);
    assert!(
        (o.mass_kg - 0.108).abs() < 0.005,
        "60 mm cube at 0.5 g/cm^3, got {}",
        o.mass_kg
    );
    assert!(item.grasp(None).unwrap().to_pose().is_ok());
    let bad = dir.join("empty.obj");
    std::fs::write(&bad, "# nothing\n").unwrap();
    let e = load_object(&format!("mesh:{}", bad.display()), &objects_dir())
        .unwrap_err()
        .to_string();
    assert!(e.contains("empty.obj"), "{e}");
    assert!(error_of(&format!("mesh:{},scale=-1", path.display())).contains("scale"));
    // Given a mass, the mesh weighs that; its shape and grasp are the same.
    let heavy = load_object(
        &format!("mesh:{},scale=1000,mass_g=250", path.display()),
        &objects_dir(),
    )
    .unwrap();
    assert_eq!(heavy.object.mass_kg, 0.25);
    assert_eq!(heavy.object.aabb_max, o.aabb_max);
    assert!(error_of(&format!("mesh:{},mass_g=0", path.display())).contains("mass_g=0"));
    assert!(error_of(&format!("mesh:{},weight=3", path.display())).contains("weight"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_shipped_mesh_object_has_its_mass_and_size() {
    let item = load_object("novel:hex_can", &objects_dir()).unwrap();
    let o = &item.object;
    assert_eq!(o.mass_kg, 0.3);
    // 70 mm across the corners (y), 60.6 mm across the flats (x), 120 mm high.
    assert!((o.aabb_max.y - 35.0).abs() < 1e-3, "{:?}", o.aabb_max);
    assert!((o.aabb_max.x - 30.31).abs() < 1e-2, "{:?}", o.aabb_max);
    assert!((o.aabb_max.z - 120.0).abs() < 1e-3);
}
