//! The shape library: the same shapes for the same seed, closed outward meshes of every
//! family that the world accepts as objects, volumes as their formulas say, and parameters
//! outside their ranges refused with the field named.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use shapes::{draw, shape, Family, ShapeError, ShapeParams};
use std::f64::consts::PI;

#[test]
fn the_same_seed_draws_the_same_shapes_and_another_seed_others() {
    for family in Family::ALL {
        let a = draw(family, 4, 7);
        assert_eq!(a, draw(family, 4, 7), "{family}");
        let b = draw(family, 4, 8);
        for (x, y) in a.iter().zip(&b) {
            assert_ne!(x.params.values, y.params.values, "{family}");
        }
        // Each shape of a draw differs from the others.
        assert_ne!(a[0].params.values, a[1].params.values, "{family}");
    }
}

#[test]
fn every_family_gives_closed_outward_meshes_the_world_takes_as_objects() {
    for family in Family::ALL {
        for s in draw(family, 6, 3) {
            if let Some(why) = s.mesh.closed_surface_error() {
                panic!("{}: {why}", s.name);
            }
            let volume = s.mesh.volume_mm3();
            assert!(volume > 1000.0, "{}: {volume} mm^3", s.name);
            let density = s.mass_kg as f64 / (volume * 1e-9);
            assert!(
                (299.0..=1501.0).contains(&density),
                "{}: {density} kg/m^3",
                s.name
            );
            assert!((0.3..=0.8).contains(&s.friction), "{}", s.name);
            let object = world::Object::from_surface_mesh(
                &s.name,
                &s.mesh.vertices,
                &s.mesh.triangles,
                Some(s.mass_kg),
            )
            .unwrap_or_else(|e| panic!("{}: {e}", s.name));
            assert_eq!(object.mass_kg, s.mass_kg);
        }
    }
}

fn volume_of(family: Family, values: &[f32]) -> f64 {
    let params = ShapeParams {
        family,
        values: values.to_vec(),
        seed: 0,
    };
    shape("check", params, 1000.0, 0.5)
        .unwrap()
        .mesh
        .volume_mm3()
}

#[test]
fn volumes_match_their_formulas_within_the_meshing_error() {
    let close = |mesh: f64, exact: f64, what: &str| {
        assert!(
            (mesh - exact).abs() < 0.02 * exact,
            "{what}: mesh {mesh}, exact {exact}"
        );
    };
    // Exponents 1 and 1: an ellipsoid.
    close(
        volume_of(Family::Superquadric, &[30.0, 40.0, 60.0, 1.0, 1.0]),
        4.0 / 3.0 * PI * 30.0 * 40.0 * 60.0,
        "ellipsoid",
    );
    let (r0, r1, h) = (40.0, 20.0, 100.0);
    close(
        volume_of(Family::Frustum, &[r0 as f32, r1 as f32, h as f32]),
        PI * h / 3.0 * (r0 * r0 + r0 * r1 + r1 * r1),
        "frustum",
    );
    close(
        volume_of(Family::Cone, &[30.0, 90.0]),
        PI * 30.0 * 30.0 * 90.0 / 3.0,
        "cone",
    );
    let (major, minor) = (45.0, 15.0);
    close(
        volume_of(Family::Torus, &[major as f32, minor as f32]),
        2.0 * PI * PI * major * minor * minor,
        "torus",
    );
    // The compound shapes: their parts' volumes.
    close(
        volume_of(Family::BoxWithLid, &[60.0, 50.0, 100.0, 5.0, 20.0]),
        60.0 * 50.0 * 100.0 + 70.0 * 60.0 * 20.0,
        "box with lid",
    );
    close(
        volume_of(Family::BoxWithStem, &[60.0, 50.0, 100.0, 20.0, 40.0]),
        60.0 * 50.0 * 100.0 + 20.0 * 20.0 * 40.0,
        "box with stem",
    );
    let (body, neck) = (35.0, 12.0);
    close(
        volume_of(
            Family::Bottle,
            &[body as f32, 120.0, 30.0, neck as f32, 40.0],
        ),
        PI * body * body * 120.0
            + PI * 30.0 / 3.0 * (body * body + body * neck + neck * neck)
            + PI * neck * neck * 40.0,
        "bottle",
    );
    // The handle's torus counted whole (its inner half overlaps the body).
    close(
        volume_of(Family::Mug, &[40.0, 100.0, 20.0, 6.0]),
        PI * 40.0 * 40.0 * 100.0 + 2.0 * PI * PI * 20.0 * 6.0 * 6.0,
        "mug",
    );
    // Low exponents square the superquadric towards its bounding box.
    let boxy = volume_of(Family::Superquadric, &[30.0, 30.0, 30.0, 0.3, 0.3]);
    assert!(
        boxy > 0.8 * 60.0f64.powi(3) && boxy < 60.0f64.powi(3),
        "{boxy}"
    );
}

#[test]
fn a_shape_outside_its_ranges_is_refused_with_the_field_named() {
    let refused = |family, values: &[f32]| {
        ShapeParams {
            family,
            values: values.to_vec(),
            seed: 0,
        }
        .check()
        .unwrap_err()
    };
    let e = refused(Family::Superquadric, &[30.0, 30.0, 60.0, 3.0, 1.0]);
    assert_eq!(
        e,
        ShapeError::OutOfRange {
            family: Family::Superquadric,
            field: "exponent_latitude",
            value: 3.0,
            lo: 0.3,
            hi: 1.5
        }
    );
    assert_eq!(
        e.to_string(),
        "superquadric.exponent_latitude = 3 is outside its range 0.3 to 1.5"
    );
    let e = refused(Family::Cone, &[30.0, f32::NAN]);
    assert!(e.to_string().starts_with("cone.height_mm = NaN"), "{e}");
    let e = refused(Family::Frustum, &[30.0, 30.0]);
    assert!(
        e.to_string()
            .contains("bottom_radius_mm, top_radius_mm, height_mm"),
        "{e}"
    );
    let e = refused(Family::Torus, &[30.0, 20.0]);
    assert!(matches!(e, ShapeError::TorusWithoutHole { .. }), "{e}");
}

#[test]
fn a_shape_written_as_obj_loads_back_with_its_triangles() {
    let s = &draw(Family::Torus, 1, 5)[0];
    let dir = std::env::temp_dir().join(format!("tgrasp-shapes-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{}.obj", s.name));
    std::fs::write(&path, s.mesh.to_obj(&[&s.name])).unwrap();
    let object = world::Object::from_obj_file(&path, 1.0, Some(s.mass_kg)).unwrap();
    assert_eq!(object.mass_kg, s.mass_kg);
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(
        text.lines().filter(|l| l.starts_with("f ")).count(),
        s.mesh.triangles.len()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
