//! Grasp analysis: the hull against brute force and closed forms, force closure of simple
//! contact sets, and the lift / shake checks.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use grasp_quality::hull::{hyperplane, origin_depth, Wrench, DIM};
use grasp_quality::{analyse_grasp, contact_wrenches, ObjectContact, QualitySettings};
use hand::{Finger, LinkId};
use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The hull joggles its input by up to 1e-5 of the largest coordinate (here about 1), so a
/// facet distance moves by at most about sqrt(6) * 1e-5.
const JOGGLE_ERROR: f64 = 3e-5;

fn unit(i: usize, s: f64) -> Wrench {
    let mut w = Wrench::zeros();
    w[i] = s;
    w
}

#[test]
fn cross_polytope_depth_is_one_over_sqrt_six() {
    let points: Vec<Wrench> = (0..6).flat_map(|i| [unit(i, 1.0), unit(i, -1.0)]).collect();
    let depth = origin_depth(&points);
    assert!(
        (depth - 1.0 / 6f64.sqrt()).abs() < JOGGLE_ERROR,
        "depth {depth}"
    );
}

#[test]
fn cube_depth_is_one_and_shifted_cube_is_negative() {
    let mut cube = Vec::new();
    for bits in 0..64u32 {
        cube.push(Wrench::from_fn(
            |i, _| if bits >> i & 1 == 1 { 1.0 } else { -1.0 },
        ));
    }
    let d = origin_depth(&cube);
    assert!(
        (d - 1.0).abs() < JOGGLE_ERROR,
        "cube depth {d} brute {}",
        origin_depth_brute_force(&cube)
    );
    let shifted: Vec<Wrench> = cube.iter().map(|p| p + unit(2, 1.5)).collect();
    assert!(
        (origin_depth(&shifted) + 0.5).abs() < JOGGLE_ERROR,
        "{}",
        origin_depth(&shifted)
    );
}

fn random_contacts(rng: &mut ChaCha8Rng, n: usize) -> Vec<ObjectContact> {
    // Contacts on a sphere of radius 40 around the origin, pushing towards its centre.
    (0..n)
        .map(|i| {
            let d = Vector3::new(
                rng.random_range(-1.0..1.0f32),
                rng.random_range(-1.0..1.0f32),
                rng.random_range(-1.0..1.0f32),
            )
            .normalize();
            ObjectContact {
                link: LinkId::ALL[i % 7],
                position: Point3::from(d * 40.0),
                normal: d,
            }
        })
        .collect()
}

#[test]
fn incremental_hull_matches_brute_force_on_contact_wrenches() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let settings = QualitySettings {
        cone_edges: 4,
        torsional_radius_mm: 0.0,
        ..QualitySettings::default()
    };
    let mut worst: f64 = 0.0;
    for _ in 0..12 {
        let contacts = random_contacts(&mut rng, 4);
        let points: Vec<Wrench> = contact_wrenches(&contacts, &Point3::origin(), 40.0, &settings)
            .into_iter()
            .map(|(_, w)| w)
            .collect();
        let fast = origin_depth(&points);
        let exact = origin_depth_brute_force(&points);
        worst = worst.max((fast - exact).abs());
        assert!(
            (fast - exact).abs() < JOGGLE_ERROR,
            "incremental {fast} vs brute force {exact}"
        );
    }
    eprintln!("largest difference, incremental vs brute force: {worst:e}");
}

fn face_contact(link: LinkId, x: f32, y: f32, z: f32, normal: [f32; 3]) -> ObjectContact {
    ObjectContact {
        link,
        position: Point3::new(x, y, z),
        normal: Vector3::from(normal),
    }
}

/// A 60 mm box centred at the origin, pinched on its +-x faces by two fingertips.
fn box_pinch() -> [ObjectContact; 2] {
    [
        face_contact(LinkId::Distal(Finger::F1), 30.0, 0.0, 0.0, [1.0, 0.0, 0.0]),
        face_contact(
            LinkId::Distal(Finger::F3),
            -30.0,
            0.0,
            0.0,
            [-1.0, 0.0, 0.0],
        ),
    ]
}

#[test]
fn opposed_pinch_on_a_box_is_force_closure_and_one_finger_is_not() {
    // A 60 mm box centred at the origin, pinched on its +-x faces by two fingertips.
    let settings = QualitySettings::default();
    let pinch = box_pinch();
    let down = Vector3::new(0.0, 0.0, -1.0);
    let a = analyse_grasp(&pinch, &Point3::origin(), 52.0, 0.2, &down, &settings);
    assert!(
        a.force_closure && a.epsilon > 0.0,
        "pinch epsilon {}",
        a.epsilon
    );
    let touch = &pinch[..1];
    let b = analyse_grasp(touch, &Point3::origin(), 52.0, 0.2, &down, &settings);
    assert!(
        !b.force_closure && b.epsilon <= 0.0,
        "single touch epsilon {}",
        b.epsilon
    );
    assert!(!b.lift_ok);
}

#[test]
fn pinch_wrenches_brute_force() {
    let settings = QualitySettings::default();
    let pinch = box_pinch();
    assert_hull_matches_brute_force(&pinch, 52.0, &settings);
}

#[test]
fn hull_matches_brute_force_on_a_degenerate_patch_contact() {
    // A palm line contact (two points, one normal) against one fingertip: every contact's
    // cone edges lie on a 2-flat and the two palm contacts share a normal, the kind of
    // degeneracy every real grasp has.
    let settings = QualitySettings::default();
    let contacts = [
        face_contact(LinkId::Palm, -30.0, 0.0, -30.0, [0.0, 0.0, -1.0]),
        face_contact(LinkId::Palm, 30.0, 0.0, -30.0, [0.0, 0.0, -1.0]),
        face_contact(
            LinkId::Distal(Finger::F3),
            0.0,
            -5.0,
            30.0,
            [0.0, -0.2, 0.98],
        ),
    ];
    assert_hull_matches_brute_force(&contacts, 45.0, &settings);
}

/// The hull's depth of the origin in the contacts' wrenches (about the origin, torques over
/// `radius_mm`) equals the brute-force reference's.
fn assert_hull_matches_brute_force(
    contacts: &[ObjectContact],
    radius_mm: f32,
    settings: &QualitySettings,
) {
    let points: Vec<Wrench> = contact_wrenches(contacts, &Point3::origin(), radius_mm, settings)
        .into_iter()
        .map(|(_, w)| w)
        .collect();
    let exact = origin_depth_brute_force(&points);
    let fast = origin_depth(&points);
    assert!(
        (exact - fast).abs() < JOGGLE_ERROR,
        "brute {exact} fast {fast}"
    );
}

/// The reference: `origin_depth` by brute-force enumeration of every six-point
/// hyperplane that has all points on one side (exact for full-dimensional hulls).
fn origin_depth_brute_force(points: &[Wrench]) -> f64 {
    let n = points.len();
    let mut best = f64::INFINITY;
    let mut found = false;
    let scale = points.iter().map(|p| p.amax()).fold(0.0, f64::max);
    let tolerance = 1e-9 * scale;
    let mut idx = [0usize; DIM];
    fn next(idx: &mut [usize; DIM], n: usize) -> bool {
        let mut i = DIM;
        while i > 0 {
            i -= 1;
            if idx[i] < n - DIM + i {
                idx[i] += 1;
                for j in i + 1..DIM {
                    idx[j] = idx[j - 1] + 1;
                }
                return true;
            }
        }
        false
    }
    for (i, v) in idx.iter_mut().enumerate() {
        *v = i;
    }
    loop {
        let vertices = idx.map(|i| i as u32);
        if let Some((normal, offset)) = hyperplane(points, &vertices) {
            let (mut above, mut below) = (false, false);
            for p in points {
                let s = normal.dot(p) - offset;
                above |= s > tolerance;
                below |= s < -tolerance;
            }
            if !(above && below) {
                found = true;
                // Orient the normal outward: all points on the non-positive side.
                let depth = if above { -offset } else { offset };
                best = best.min(depth);
            }
        }
        if !next(&mut idx, n) {
            break;
        }
    }
    if found {
        best
    } else {
        0.0
    }
}

#[test]
fn the_early_out_analysis_agrees_with_the_full_one() {
    use grasp_quality::analyse_grasp_if_holds;
    let settings = QualitySettings::default();
    let [f1, f3] = box_pinch();
    let pinch = [
        f1,
        f3,
        face_contact(LinkId::Palm, 0.0, -30.0, 0.0, [0.0, -1.0, 0.0]),
    ];
    // Gravity along the pinch's line, the weight held by friction, light and heavy.
    let down = Vector3::new(0.0, 0.0, -1.0);
    let mut held = 0;
    for (contacts, mass) in [(&pinch[..], 0.2), (&pinch[..], 5.0), (&pinch[..1], 0.2)] {
        let full = analyse_grasp(contacts, &Point3::origin(), 52.0, mass, &down, &settings);
        let quick =
            analyse_grasp_if_holds(contacts, &Point3::origin(), 52.0, mass, &down, &settings);
        let holds = full.force_closure && full.lift_ok && full.shake_ok;
        assert_eq!(quick.is_some(), holds, "mass {mass}: {full:?}");
        if let Some(q) = quick {
            assert_eq!(q, full);
            held += 1;
        }
    }
    assert_eq!(
        held, 1,
        "the light pinch holds, the heavy one and the single touch do not"
    );
}
