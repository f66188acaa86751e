//! Forward kinematics against values worked out by hand from the GraspIt! BH8-280 numbers
//! in `shared/reference/barrett-bh8-280.md`, and the tactile layout against its counts.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use hand::kinematics::{fingertip, link_poses};
use hand::{tactile_cells, Finger, HandJoints, LinkId, CELL_COUNT};
use nalgebra::Point3;

const DEG: f32 = std::f32::consts::PI / 180.0;

fn close(a: Point3<f32>, b: Point3<f32>) {
    assert!((a - b).norm() < 1e-3, "got {a:?}, expected {b:?}");
}

#[test]
fn f3_fingertip_open_hand() {
    // F3 knuckle (0.8, -50, -3.05); the open finger points along -y, in the palm plane (no
    // proximal offset, as GraspIt! runs it); the distal link is bent 42.46 deg and reaches
    // 59 mm; the distal joint sits 0.2 mm along F3's axis (-x).
    let j = HandJoints::open(0.0);
    let a = 0.0f32;
    let b = 42.46 * DEG;
    let expected = Point3::new(
        0.8 - 0.2,
        -50.0 - 70.0 * a.cos() - 59.0 * b.cos(),
        -3.05 + 70.0 * a.sin() + 59.0 * b.sin(),
    );
    close(fingertip(Finger::F3, &j), expected);
}

#[test]
fn f1_fingertip_spread_90_half_closed() {
    // Spread 90 deg swings F1's knuckle 50 mm out along +x from its spread axis at
    // (25, 0, -3.32): knuckle (75, 0, -3.32), outward +x, joint axis -y, offsets +0.8 (proximal)
    // and -0.2 (distal) along that axis (GraspIt!'s -0.8 / +0.2, mirrored for F1 so that F1 and
    // F2 are mirror images). Proximal 90 deg from +x towards +z;
    // distal 30 deg -> 90 + 30 + 42.46 = 162.46 deg.
    let j = HandJoints {
        spread: 90.0 * DEG,
        proximal: [90.0 * DEG, 0.0, 0.0],
        distal: [30.0 * DEG, 0.0, 0.0],
    };
    let p = 90.0 * DEG;
    let d = 162.46 * DEG;
    let expected = Point3::new(
        75.0 + 70.0 * p.cos() + 59.0 * d.cos(),
        -0.8 + 0.2,
        -3.32 + 70.0 * p.sin() + 59.0 * d.sin(),
    );
    close(fingertip(Finger::F1, &j), expected);
}

#[test]
fn f2_fingertip_spread_0_closing() {
    // F2 at spread 0: knuckle (-25, 50, -3.32), outward +y, joint axis +x (offset -0.8, then
    // +0.2). Proximal 45 deg; coupled distal 15 deg -> 45 + 15 + 42.46 = 102.46 deg.
    let j = HandJoints {
        spread: 0.0,
        proximal: [0.0, 45.0 * DEG, 0.0],
        distal: [0.0, 15.0 * DEG, 0.0],
    };
    let p = 45.0 * DEG;
    let d = 102.46 * DEG;
    let expected = Point3::new(
        -25.0 - 0.8 + 0.2,
        50.0 + 70.0 * p.cos() + 59.0 * d.cos(),
        -3.32 + 70.0 * p.sin() + 59.0 * d.sin(),
    );
    close(fingertip(Finger::F2, &j), expected);
}

#[test]
fn f1_and_f2_mirror_each_other_at_every_spread() {
    for spread_deg in [0.0f32, 30.0, 60.0, 90.0, 180.0] {
        let j = HandJoints {
            spread: spread_deg * DEG,
            proximal: [50.0 * DEG, 50.0 * DEG, 0.0],
            distal: [20.0 * DEG, 20.0 * DEG, 0.0],
        };
        let a = fingertip(Finger::F1, &j);
        let b = fingertip(Finger::F2, &j);
        assert!((a.x + b.x).abs() < 1e-3, "spread {spread_deg}: {a:?} {b:?}");
        assert!(
            (a.y - b.y).abs() < 1e-3 && (a.z - b.z).abs() < 1e-3,
            "{a:?} {b:?}"
        );
    }
}

#[test]
fn seven_recorded_joints_round_trip_and_limits_are_checked() {
    let j = HandJoints {
        spread: 0.1,
        proximal: [0.2, 0.3, 0.4],
        distal: [0.05, 0.06, 0.07],
    };
    let r = j.recorded();
    assert_eq!(r, [0.1, 0.2, 0.3, 0.4, 0.05, 0.06, 0.07]);
    assert_eq!(HandJoints::from_recorded(r), j);
    assert!(j.validate().is_ok());
    let bad = HandJoints {
        proximal: [0.2, 2.6, 0.4],
        ..j
    };
    let err = bad.validate().unwrap_err().to_string();
    assert!(err.contains("f2_proximal") && err.contains("2.6"), "{err}");
    let nan = HandJoints {
        spread: f32::NAN,
        ..j
    };
    assert!(nan.validate().is_err());
}

#[test]
fn tactile_layout_has_96_cells_24_per_pad_with_graspit_extents() {
    let cells = tactile_cells();
    assert_eq!(cells.len(), CELL_COUNT);
    for (i, c) in cells.iter().enumerate() {
        assert_eq!(c.index, i);
    }
    let count = |l: LinkId| cells.iter().filter(|c| c.link == l).count();
    assert_eq!(count(LinkId::Palm), 24);
    for f in Finger::ALL {
        assert_eq!(count(LinkId::Distal(f)), 24);
        assert_eq!(count(LinkId::Proximal(f)), 0);
    }
    let palm: Vec<_> = cells.iter().filter(|c| c.link == LinkId::Palm).collect();
    let max_x = palm
        .iter()
        .map(|c| c.centre.x + c.half_extents.x)
        .fold(f32::MIN, f32::max);
    let max_y = palm
        .iter()
        .map(|c| c.centre.y + c.half_extents.y)
        .fold(f32::MIN, f32::max);
    assert!(
        (max_x - 38.0).abs() < 1e-4 && (max_y - 21.5).abs() < 1e-4,
        "{max_x} {max_y}"
    );
    let tip: Vec<_> = cells
        .iter()
        .filter(|c| c.link == LinkId::Distal(Finger::F1))
        .collect();
    let x0 = tip
        .iter()
        .map(|c| c.centre.x - c.half_extents.x)
        .fold(f32::MAX, f32::min);
    let x1 = tip
        .iter()
        .map(|c| c.centre.x + c.half_extents.x)
        .fold(f32::MIN, f32::max);
    assert!(
        (x0 - 19.5).abs() < 1e-4 && (x1 - 57.5).abs() < 1e-4,
        "{x0} {x1}"
    );
    // Cells move with their link.
    let j = HandJoints::open(0.0);
    let poses = link_poses(&j);
    let c = tip[0];
    let at = c.pose_in_hand(&poses[c.link.index()]).translation.vector;
    assert!((at - (poses[c.link.index()] * c.centre).coords).norm() < 1e-4);
}
