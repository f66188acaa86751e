//! Patches fitted to points drawn from known quadratics: coefficients and curvatures within
//! stated tolerances under 0.5 mm of noise, outliers rejected, and no patch made up from too
//! few or collinear points.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use local_geometry::{fit_patch, fit_patch_in_frame, fit_patches, ContactPoint, FitError};
use local_geometry::{FitSettings, PatchMesh, Quadratic, RegionSettings};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Gaussian noise by Box-Muller.
fn gaussian(rng: &mut ChaCha8Rng, sigma: f64) -> f64 {
    let (a, b): (f64, f64) = (rng.random_range(1e-12..1.0), rng.random_range(0.0..1.0));
    sigma * (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
}

/// `n` points of `q` over [-half, half]^2 in `frame` (hand frame), `noise` mm along the
/// normal, the pads facing the surface (against +z).
fn sample(
    q: &Quadratic,
    frame: &Isometry3<f64>,
    n: usize,
    half: f64,
    noise: f64,
    seed: u64,
) -> Vec<ContactPoint> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let normal = (frame.rotation * -Vector3::z()).cast::<f32>();
    (0..n)
        .map(|_| {
            let (u, v) = (rng.random_range(-half..half), rng.random_range(-half..half));
            let z = q.height(u, v) + gaussian(&mut rng, noise);
            ContactPoint {
                position: (frame * Point3::new(u, v, z)).cast::<f32>(),
                pad_normal: normal,
                pad: 0,
            }
        })
        .collect()
}

fn some_frame() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(12.0, -40.0, 75.0),
        UnitQuaternion::from_euler_angles(0.4, -0.3, 1.1),
    )
}

/// Tolerances under 0.5 mm of noise, 200 points over 40 x 40 mm: 2e-3 /mm on the quadratic
/// terms, 0.05 on the slopes, 0.3 mm on the offset.
fn assert_close(got: [f64; 6], want: [f64; 6]) {
    let tolerance = [2e-3, 2e-3, 2e-3, 0.05, 0.05, 0.3];
    for k in 0..6 {
        assert!(
            (got[k] - want[k]).abs() <= tolerance[k],
            "coefficient {k}: got {:?}, want {:?}",
            got,
            want
        );
    }
}

#[test]
fn noisy_points_of_known_quadratics_give_their_coefficients() {
    let frame = some_frame();
    for (seed, coefficients) in [
        [0.02, -0.01, 0.03, 0.1, -0.2, 1.0],
        [-0.0167, 0.0, 0.0, 0.0, 0.0, 0.0], // a 60 mm cylinder's side, seen from outside
        [0.0, 0.0, 0.0, 0.05, 0.02, -0.5],  // a tilted plane
        [-0.01, 0.004, -0.012, -0.1, 0.15, 2.0],
    ]
    .into_iter()
    .enumerate()
    {
        let q = Quadratic { coefficients };
        let points = sample(&q, &frame, 200, 20.0, 0.5, seed as u64);
        let patch = fit_patch_in_frame(&points, &frame, &FitSettings::default()).unwrap();
        assert_close(patch.quadratic.coefficients, coefficients);
        // The residual is the noise's (0.5 mm), not more.
        assert!(
            (0.35..0.65).contains(&patch.residual_mm),
            "residual {}",
            patch.residual_mm
        );
        // Gaussian noise puts about 0.3% of points past 3 sigma: at most a few dropped.
        assert!(
            patch.inliers >= 196,
            "{} of {} kept",
            patch.inliers,
            patch.points
        );
    }
}

#[test]
fn a_frame_of_its_own_finds_the_same_surface() {
    // Without the true frame (PCA picks its own axes), the invariants are the same: the
    // principal curvatures within 2e-3 /mm, and the patch passes through the true surface.
    let frame = some_frame();
    for (seed, coefficients, kappa) in [
        (
            1,
            [-1.0 / 60.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            (-1.0 / 30.0, 0.0),
        ),
        (2, [-0.01, 0.0, -0.01, 0.0, 0.0, 0.0], (-0.02, -0.02)),
        (3, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], (0.0, 0.0)),
    ] {
        let q = Quadratic { coefficients };
        let points = sample(&q, &frame, 200, 20.0, 0.5, seed);
        let patch = fit_patch(&points, &FitSettings::default()).unwrap();
        let (k1, k2) = patch.principal_curvatures();
        assert!(
            (k1 - kappa.0).abs() < 2e-3 && (k2 - kappa.1).abs() < 2e-3,
            "curvatures {k1} {k2}, want {kappa:?}"
        );
        // The patch's centre lies on the true surface, within the noise.
        let [u0, u1, v0, v1] = patch.region;
        let centre = frame.inverse() * patch.point((u0 + u1) / 2.0, (v0 + v1) / 2.0);
        let height = q.height(centre.x, centre.y);
        assert!((centre.z - height).abs() < 0.3, "{} vs {height}", centre.z);
        // Its normal points out of the object: against the pads.
        let z = patch.frame.rotation * Vector3::z();
        assert!(z.dot(&(frame.rotation * Vector3::z())) > 0.9);
    }
}

#[test]
fn ten_percent_outliers_are_rejected() {
    let frame = some_frame();
    let coefficients = [0.02, -0.01, 0.03, 0.1, -0.2, 1.0];
    let q = Quadratic { coefficients };
    let mut points = sample(&q, &frame, 180, 20.0, 0.5, 7);
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let outliers: Vec<ContactPoint> = (0..20)
        .map(|_| {
            let (u, v) = (rng.random_range(-20.0..20.0), rng.random_range(-20.0..20.0));
            let off = rng.random_range(4.0..15.0) * if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            ContactPoint {
                position: (frame * Point3::new(u, v, q.height(u, v) + off)).cast::<f32>(),
                pad_normal: (frame.rotation * -Vector3::z()).cast::<f32>(),
                pad: 1,
            }
        })
        .collect();
    points.extend(outliers);
    let patch = fit_patch_in_frame(&points, &frame, &FitSettings::default()).unwrap();
    let rejected: Vec<usize> = (0..points.len())
        .filter(|&i| !patch.inlier_mask[i])
        .collect();
    assert_eq!(
        rejected,
        (180..200).collect::<Vec<_>>(),
        "exactly the outliers"
    );
    assert_close(patch.quadratic.coefficients, coefficients);
    assert_eq!(patch.pads, [0], "only the inliers' pad");
}

#[test]
fn too_few_or_collinear_points_give_a_clear_error_not_a_patch() {
    let frame = some_frame();
    let q = Quadratic {
        coefficients: [0.01, 0.0, 0.01, 0.0, 0.0, 0.0],
    };
    let few = sample(&q, &frame, 5, 20.0, 0.5, 1);
    let e = fit_patch(&few, &FitSettings::default()).unwrap_err();
    assert_eq!(
        e,
        FitError::TooFewPoints {
            found: 5,
            needed: 8
        }
    );
    assert!(e.to_string().contains("explore more"), "{e}");
    // Thirty points along one line (the palm's row on a cylinder's side).
    let line: Vec<ContactPoint> = (0..30)
        .map(|k| ContactPoint {
            position: Point3::new(-30.0 + 2.0 * k as f32, 5.0, 0.0),
            pad_normal: Vector3::z(),
            pad: 3,
        })
        .collect();
    let e = fit_patch(&line, &FitSettings::default()).unwrap_err();
    assert!(
        matches!(e, FitError::Collinear { spread_mm, .. } if spread_mm < 0.01),
        "{e}"
    );
}

#[test]
fn regions_split_by_distance_and_pad_direction_and_each_gets_a_patch() {
    // A cylinder's two sides, felt by opposite pads 60 mm apart, and a stray pair of points.
    let left = Isometry3::from_parts(
        Translation3::new(-30.0, 0.0, 60.0),
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -std::f64::consts::FRAC_PI_2),
    );
    let right = Isometry3::from_parts(
        Translation3::new(30.0, 0.0, 60.0),
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2),
    );
    let q = Quadratic {
        coefficients: [0.0, 0.0, -1.0 / 60.0, 0.0, 0.0, 0.0],
    };
    let mut points = sample(&q, &left, 60, 10.0, 0.2, 3);
    points.extend(sample(&q, &right, 50, 10.0, 0.2, 4));
    points.extend(sample(&q, &right, 2, 1.0, 0.2, 5).into_iter().map(|mut p| {
        p.position.z += 80.0;
        p
    }));
    let (patches, failures) =
        fit_patches(&points, &RegionSettings::default(), &FitSettings::default());
    assert_eq!(patches.len(), 2, "{failures:?}");
    assert_eq!((patches[0].points, patches[1].points), (60, 50));
    for p in &patches {
        let (k1, _) = p.principal_curvatures();
        assert!((k1 + 1.0 / 30.0).abs() < 3e-3, "{k1}");
    }
    // A mesh over each: vertices on the patch, covering the region and the margin.
    let mesh = PatchMesh::of(&patches[0], 5.0, 10);
    assert_eq!((mesh.vertices.len(), mesh.triangles.len()), (121, 200));
    let local = patches[0].frame.inverse();
    for v in &mesh.vertices {
        let l = local * v.cast::<f64>();
        assert!((l.z - patches[0].quadratic.height(l.x, l.y)).abs() < 1e-3);
    }
}
