//! The relative description measures in the hand's aperture and the fingers' force balance:
//! the geometric one rescaled, and blind to how hard the whole hand presses.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use hand::{HandJoints, RECORDED_JOINTS};
use stability::features::{self, aperture_mm, GEOMETRIC_LEN};
use stability::FrameRecord;

/// Values per pad in the geometric description: count, reading, centroid (3), spread,
/// normal (3).
const PER_PAD: usize = 9;

/// A frame touching the F1 and F3 fingertips and the palm, every reading times `press`.
fn frame(press: f32) -> FrameRecord {
    let mut readings = vec![0.0; 96];
    let mut contacts = Vec::new();
    let mut cells = Vec::new();
    for (k, cell) in [2u8, 5, 8, 50, 53, 75, 80].iter().enumerate() {
        readings[*cell as usize] = press * (0.1 + 0.1 * k as f32);
        contacts.push([
            k as f32 * 7.0 - 20.0,
            30.0 - k as f32 * 3.0,
            90.0 + k as f32,
        ]);
        cells.push(*cell);
    }
    FrameRecord {
        joints: [0.2, 1.0, 0.9, 0.9, 0.33, 0.36, 0.3],
        readings,
        contacts,
        cells,
    }
}

fn describe(f: &FrameRecord, relative: bool) -> Vec<f32> {
    let mut out = Vec::new();
    if relative {
        features::relative(&f.to_frame(), &mut out);
    } else {
        features::geometric(&f.to_frame(), &mut out);
    }
    out
}

#[test]
fn relative_lengths_are_the_geometric_ones_in_the_aperture() {
    let f = frame(1.0);
    let aperture = aperture_mm(&HandJoints::from_recorded(f.joints));
    assert!(
        (40.0..250.0).contains(&aperture),
        "a half-closed hand spans {aperture} mm"
    );
    let (g, r) = (describe(&f, false), describe(&f, true));
    assert_eq!((g.len(), r.len()), (GEOMETRIC_LEN, GEOMETRIC_LEN));
    for pad in 0..4 {
        for axis in 0..3 {
            let i = RECORDED_JOINTS + pad * PER_PAD + 2 + axis;
            // Geometric divides by 100 mm, relative by the aperture.
            assert!(
                (g[i] * 100.0 - r[i] * aperture).abs() < 1e-3,
                "pad {pad} axis {axis}: {} mm vs {} mm",
                g[i] * 100.0,
                r[i] * aperture
            );
        }
    }
}

#[test]
fn the_force_balance_sums_to_one_and_ignores_how_hard_the_hand_presses() {
    let reading = |v: &[f32], pad: usize| v[RECORDED_JOINTS + pad * PER_PAD + 1];
    let (soft, hard) = (describe(&frame(1.0), true), describe(&frame(2.0), true));
    let total: f32 = (0..4).map(|p| reading(&soft, p)).sum();
    assert!((total - 1.0).abs() < 1e-5, "shares sum to {total}");
    assert_eq!(reading(&soft, 1), 0.0, "F2 feels nothing");
    for pad in 0..4 {
        assert!((reading(&soft, pad) - reading(&hard, pad)).abs() < 1e-6);
    }
    // The geometric description's mean readings double with the press.
    let (g_soft, g_hard) = (describe(&frame(1.0), false), describe(&frame(2.0), false));
    assert!((reading(&g_hard, 0) - 2.0 * reading(&g_soft, 0)).abs() < 1e-5);
}
