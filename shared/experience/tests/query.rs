//! The query: Eq. 1 on hand-computed examples, the fast path against the reference, the
//! rotation average, and the decisions of Fig. 2.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

mod common;

use experience::query::{
    approach_angle_to_gravity_deg, down_in_hand, grasp_distance, weighted_average, ActualGrasp,
    Decision, DistanceScale, ExperienceQuery, QuerySettings, PER_CONTACT_T1, PER_CONTACT_T2,
};
use experience::ExperienceDb;
use nalgebra::{UnitQuaternion, Vector3};
use rand::SeedableRng;
use sim_world::PoseError;
use std::sync::OnceLock;

/// Archived f32s from plain ones, through a tiny archive.
fn archived(values: &[f32]) -> rkyv::util::AlignedVec {
    rkyv::to_bytes::<rkyv::rancor::Error>(&values.to_vec()).unwrap()
}

fn distance(alpha: f32, a: &[[f32; 3]], sa: f32, b: &[f32], sb: f32) -> f32 {
    let bytes = archived(b);
    let b =
        rkyv::access::<rkyv::vec::ArchivedVec<rkyv::Archived<f32>>, rkyv::rancor::Error>(&bytes)
            .unwrap();
    grasp_distance(
        alpha,
        &ActualGrasp {
            spread: sa,
            contacts: a,
            cells: &[],
            down: None,
        },
        sb,
        b,
    )
}

#[test]
fn eq1_on_hand_computed_examples() {
    // a = {(0,0,0), (10,0,0)}, b = {(0,3,0)}, spreads 0.01 rad apart, alpha 100:
    // 100 * 0.01 = 1; a -> b: 3 + sqrt(109) = 13.4403; b -> a: 3.
    // D = 1 + 13.4403 / 2 + 3 / 2 = 9.2202.
    let d = distance(
        100.0,
        &[[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]],
        0.01,
        &[0.0, 3.0, 0.0],
        0.0,
    );
    assert!((d - 9.2202).abs() < 1e-3, "{d}");
    // Identical sets, same spread: 0. Swapping the sides changes nothing (the sum is symmetric).
    let s = [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]];
    assert_eq!(
        distance(100.0, &s, 0.2, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], 0.2),
        0.0
    );
    let d1 = distance(
        100.0,
        &[[0.0, 0.0, 0.0]],
        0.0,
        &[0.0, 0.0, 4.0, 3.0, 0.0, 0.0],
        0.0,
    );
    // a -> b: 3; b -> a: 4 + 3. D = 1.5 + 3.5 = 5.
    assert!((d1 - 5.0).abs() < 1e-5, "{d1}");
    let d2 = distance(
        100.0,
        &[[0.0, 0.0, 4.0], [3.0, 0.0, 0.0]],
        0.0,
        &[0.0, 0.0, 0.0],
        0.0,
    );
    assert!((d1 - d2).abs() < 1e-6);
    // No contacts on one side: infinitely far; on neither: the spread term alone.
    assert_eq!(
        distance(100.0, &[], 0.0, &[1.0, 1.0, 1.0], 0.0),
        f32::INFINITY
    );
    assert_eq!(
        distance(100.0, &[[1.0, 1.0, 1.0]], 0.0, &[], 0.0),
        f32::INFINITY
    );
    assert!((distance(100.0, &[], 0.05, &[], 0.0) - 5.0).abs() < 1e-5);
}

fn adj(q: UnitQuaternion<f32>, p: [f32; 3], s: f32) -> [f32; 8] {
    let c = q.quaternion();
    [p[0], p[1], p[2], c.w, c.i, c.j, c.k, s]
}

#[test]
fn rotation_average_of_equal_rotations_is_that_rotation() {
    let q = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1);
    // Also with the opposite sign on one of them: q and -q are the same rotation.
    let mut flipped = adj(q, [1.0, 2.0, 3.0], 0.1);
    for v in &mut flipped[3..7] {
        *v = -*v;
    }
    let a = weighted_average(&[
        (1.0, adj(q, [1.0, 2.0, 3.0], 0.1)),
        (3.0, flipped),
        (0.5, adj(q, [1.0, 2.0, 3.0], 0.1)),
    ]);
    assert!(a.orientation.angle_to(&q) < 1e-5);
    assert!((a.position_mm - Vector3::new(1.0, 2.0, 3.0)).norm() < 1e-5);
    assert!((a.spread_rad - 0.1).abs() < 1e-6);
}

#[test]
fn rotation_average_of_two_rotations_lies_on_the_geodesic() {
    let q1 = UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3);
    let q2 = UnitQuaternion::from_euler_angles(-0.4, 0.5, 1.2);
    let total = q1.angle_to(&q2);
    for w in [0.1f32, 0.3, 0.5, 0.8] {
        let a = weighted_average(&[
            (1.0 - w, adj(q1, [0.0; 3], 0.0)),
            (w, adj(q2, [0.0; 3], 0.0)),
        ]);
        let (to1, to2) = (a.orientation.angle_to(&q1), a.orientation.angle_to(&q2));
        assert!(
            (to1 + to2 - total).abs() < 1e-4,
            "w {w}: {to1} + {to2} != {total}"
        );
        // Equal weights meet in the middle; more weight pulls towards q2.
        if w == 0.5 {
            assert!((to1 - to2).abs() < 1e-4);
        }
        assert_eq!(to1 < to2, w < 0.5, "w {w}");
    }
}

struct Fixture {
    db: ExperienceDb,
}

fn open_built(config: &str, name: &str) -> Fixture {
    let dir = common::temp_dir("query");
    let path = dir.join(name);
    common::build_to(config, &path, 2);
    let db = ExperienceDb::open(&path).unwrap();
    // The map keeps the data alive; the file can go.
    std::fs::remove_file(&path).unwrap();
    let _ = std::fs::remove_dir(&dir);
    Fixture { db }
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| open_built(common::SMALL_CONFIG, "small.rkyv"))
}

fn wide_fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| open_built(common::WIDE_CONFIG, "wide.rkyv"))
}

/// Exactly what stable grasp `i` felt: (spread, contacts, cells).
fn felt_as_stable_grasp(
    d: &experience::ArchivedExperienceData,
    i: usize,
) -> (f32, Vec<[f32; 3]>, Vec<u8>) {
    let contacts: Vec<[f32; 3]> = d
        .stable_contacts_of(i)
        .chunks(3)
        .map(|c| [c[0].to_native(), c[1].to_native(), c[2].to_native()])
        .collect();
    let cells = vec![0u8; contacts.len()];
    (d.stable[i].joints[0].to_native(), contacts, cells)
}

/// A closed grasp on a model of the database with a pose error: (spread, contacts, cells).
fn feel(
    db: &ExperienceDb,
    stable: usize,
    error: PoseError,
) -> Option<(f32, Vec<[f32; 3]>, Vec<u8>)> {
    let felt = experience_build::replay_grasp(&db.data().model_spec(stable), error)?;
    Some((felt.joints[0], felt.contacts, felt.cells))
}

/// `feel` on the database's `i`-th model (cyclically), with a random pose error over the
/// paper's ranges.
fn feel_random(
    f: &Fixture,
    rng: &mut rand_chacha::ChaCha8Rng,
    i: usize,
) -> Option<(f32, Vec<[f32; 3]>, Vec<u8>)> {
    let error = PoseError::sample_paper_ranges(rng);
    feel(&f.db, i % f.db.data().stable.len(), error)
}

#[test]
fn fast_path_equals_reference_on_random_queries() {
    for f in [fixture(), wide_fixture()] {
        fast_equals_reference(f);
    }
}

fn fast_equals_reference(f: &Fixture) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut compared = 0;
    let mut adjusted = 0;
    for settings in [
        QuerySettings::default(),
        QuerySettings {
            k: 2,
            t2: 1000.0,
            ..QuerySettings::default()
        },
        QuerySettings {
            k: 3,
            best_entries: 3,
            ..QuerySettings::default()
        },
        // Searched on several threads: the same result, whoever searched what.
        QuerySettings {
            threads: 2,
            ..QuerySettings::default()
        },
        QuerySettings {
            k: 3,
            best_entries: 3,
            threads: 3,
            ..QuerySettings::default()
        },
        // Thresholds per contact of the frame: the pruning bound moves with them.
        QuerySettings {
            scale: DistanceScale::PerContact,
            t1: PER_CONTACT_T1,
            t2: PER_CONTACT_T2,
            ..QuerySettings::default()
        },
    ] {
        let q = ExperienceQuery::new(f.db.data(), settings);
        for i in 0..60 {
            // Beyond the small grid too: partial contacts, pads that come and go.
            let Some((spread, contacts, cells)) = feel_random(f, &mut rng, i) else {
                continue;
            };
            let actual = ActualGrasp {
                spread,
                contacts: &contacts,
                cells: &cells,
                down: None,
            };
            let (r, fast) = (q.query_reference(&actual), q.query(&actual));
            // The exhaustive search with the fast arithmetic is the reference, bit for bit.
            assert_eq!(q.query_exhaustive(&actual), r, "query {i}");
            assert_eq!(r.decision, fast.decision);
            assert_eq!(r.nearest_stable, fast.nearest_stable);
            assert_eq!(r.nearest_stable_distance, fast.nearest_stable_distance);
            assert_eq!(r.searched_stable, fast.searched_stable);
            assert_eq!(r.chosen_stable, fast.chosen_stable);
            assert_eq!(r.best_entries, fast.best_entries, "query {i}");
            assert!((r.adjustment.position_mm - fast.adjustment.position_mm).norm() < 1e-4);
            assert!(
                r.adjustment
                    .orientation
                    .angle_to(&fast.adjustment.orientation)
                    < 1e-4
            );
            assert!((r.adjustment.spread_rad - fast.adjustment.spread_rad).abs() < 1e-4);
            compared += 1;
            adjusted += (r.decision == Decision::Adjust) as usize;
        }
    }
    assert!(
        compared >= 60 && adjusted >= 10,
        "{compared} queries, {adjusted} adjustments"
    );
}

/// Frames no closure on a primitive gives: none of the bounds may assume what real frames
/// look like. No contacts; one finger only; 70 contacts, packed 0.3 mm apart (the count term's
/// separation small) and with exact duplicates (separation 0).
#[test]
fn fast_path_equals_reference_on_adversarial_frames() {
    let f = wide_fixture();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
    let q = ExperienceQuery::new(f.db.data(), QuerySettings::default());
    let same = |spread: f32, contacts: &[[f32; 3]], cells: &[u8]| {
        let actual = ActualGrasp {
            spread,
            contacts,
            cells,
            down: None,
        };
        let (r, fast) = (q.query_reference(&actual), q.query(&actual));
        assert_eq!(fast, r, "{} contacts", contacts.len());
        assert_eq!(q.query_exhaustive(&actual), r);
        r
    };
    let none = same(0.0, &[], &[]);
    assert_eq!(none.decision, Decision::NoSimilarExperience);
    assert_eq!(none.nearest_distance, f32::INFINITY);
    let (mut one_finger, mut packed, mut duplicated) = (0, 0, 0);
    for i in 0..30 {
        let Some((spread, contacts, cells)) = feel_random(f, &mut rng, i) else {
            continue;
        };
        // F1's pad only (cells 0..24).
        let (tip, tip_cells): (Vec<[f32; 3]>, Vec<u8>) = contacts
            .iter()
            .zip(&cells)
            .filter(|(_, &c)| c < 24)
            .map(|(p, &c)| (*p, c))
            .unzip();
        if !tip.is_empty() {
            same(spread, &tip, &tip_cells);
            one_finger += 1;
        }
        if contacts.is_empty() {
            continue;
        }
        // 70 contacts around the felt ones, 0.3 mm apart.
        let many: Vec<[f32; 3]> = (0..70)
            .map(|k| {
                let c = contacts[k % contacts.len()];
                let step = 0.3 * (k / contacts.len()) as f32;
                [c[0] + step, c[1], c[2] - step]
            })
            .collect();
        let many_cells: Vec<u8> = (0..70).map(|k| cells[k % cells.len()]).collect();
        same(spread, &many, &many_cells);
        packed += 1;
        // The felt contacts twice over: two contacts at one point.
        let twice: Vec<[f32; 3]> = contacts.iter().chain(&contacts).copied().collect();
        let twice_cells: Vec<u8> = cells.iter().chain(&cells).copied().collect();
        same(spread + 0.01, &twice, &twice_cells);
        duplicated += 1;
    }
    assert!(
        one_finger >= 10 && packed >= 20 && duplicated >= 20,
        "{one_finger} one-finger, {packed} packed, {duplicated} duplicated frames"
    );
}

#[test]
fn decisions_follow_the_thresholds() {
    let f = fixture();
    let q = ExperienceQuery::new(f.db.data(), QuerySettings::default());
    // Exactly a stable grasp's contacts: distance 0 < t1, close enough.
    let d = f.db.data();
    let (spread, stable, cells) = felt_as_stable_grasp(d, 0);
    let r = q.query(&ActualGrasp {
        spread,
        contacts: &stable,
        cells: &cells,
        down: None,
    });
    assert_eq!(r.decision, Decision::CloseEnough);
    assert_eq!(r.nearest_stable_distance, 0.0);
    // On the grid, off the stable grasp: adjust, and the adjustment undoes the perturbation.
    let (spread, contacts, cells) = feel(
        &f.db,
        0,
        PoseError {
            x_mm: 10.0,
            y_mm: -10.0,
            theta_deg: 10.0,
        },
    )
    .unwrap();
    let r = q.query(&ActualGrasp {
        spread,
        contacts: &contacts,
        cells: &cells,
        down: None,
    });
    assert_eq!(r.decision, Decision::Adjust, "{r:?}");
    assert!(r.best_entries[0].1 < 1e-3);
    assert!(r.nearest_stable_distance > 10.0);
    // Contacts where no grasp has any: no similar experience; no contacts at all: the same.
    let far = [[500.0, 500.0, 500.0]];
    let r = q.query(&ActualGrasp {
        spread: 0.0,
        contacts: &far,
        cells: &[0],
        down: None,
    });
    assert_eq!(r.decision, Decision::NoSimilarExperience);
    assert!(r.nearest_distance > 30.0);
    let r = q.query(&ActualGrasp {
        spread: 0.0,
        contacts: &[],
        cells: &[],
        down: None,
    });
    assert_eq!(r.decision, Decision::NoSimilarExperience);
}

/// A database written by hand: one stable grasp whose local entries are `entries`
/// (spread, contacts with their cells), blocks added as the builder does.
/// A contact with its tactile cell.
type CellContact = ([f32; 3], u8);

fn synthetic(entries: &[(f32, Vec<CellContact>)]) -> ExperienceDb {
    use experience::schema::{pad_bounds, ExperienceData, ModelRecord, StableGraspRecord};
    let mut d = ExperienceData {
        models: vec![ModelRecord {
            kind: 1,
            dims_mm: [60.0, 150.0, 0.0],
        }],
        ..Default::default()
    };
    d.stable.push(StableGraspRecord {
        model: 0,
        grasp: 0,
        hand_pose: [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        joints: [0.0; 7],
        epsilon: 0.1,
        local_start: 0,
        local_count: entries.len() as u32,
    });
    d.stable_readings = vec![0; 96];
    d.stable_contact_offsets = vec![0, 1];
    d.stable_contacts = vec![0.0, 0.0, 0.0];
    d.stable_normals = vec![0, 0, 127];
    let (boxes, counts) = pad_bounds(&[[0.0; 3]], &[0]);
    d.stable_pad_bounds = boxes.to_vec();
    d.stable_pad_counts = counts.to_vec();
    d.local_contact_offsets.push(0);
    for (spread, contacts) in entries {
        let points: Vec<[f32; 3]> = contacts.iter().map(|c| c.0).collect();
        let cells: Vec<u8> = contacts.iter().map(|c| c.1).collect();
        d.local_perturbations.extend_from_slice(&[0.0; 4]);
        d.local_adjustments
            .extend_from_slice(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
        d.local_joints
            .extend_from_slice(&[*spread, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        d.local_readings.extend_from_slice(&[0; 96]);
        d.local_contacts.extend(points.iter().flatten());
        d.local_normals
            .extend(std::iter::repeat_n(0i8, points.len() * 3));
        d.local_contact_offsets
            .push((d.local_contacts.len() / 3) as u32);
        let (boxes, counts) = pad_bounds(&points, &cells);
        d.local_pad_bounds.extend_from_slice(&boxes);
        d.local_pad_counts.extend_from_slice(&counts);
    }
    experience_build::add_blocks(&mut d);
    let path = common::temp_dir("synthetic").join("db.rkyv");
    experience::write_database(&d, &path).unwrap();
    let db = ExperienceDb::open(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    db
}

#[test]
fn block_bounds_hold_when_entries_touch_different_pads() {
    // One block: an entry touching only F1's pad (cells 0..24), one touching only the palm
    // (cells 72..96), one without contacts. Its fewest contacts per pad are all zero.
    let f1 = vec![([10.0, 20.0, 60.0], 3u8), ([12.0, 20.0, 62.0], 4)];
    let palm = vec![([0.0, 5.0, 0.0], 80u8), ([11.0, 5.0, 0.0], 81)];
    let db = synthetic(&[
        (0.0, f1.clone()),
        (0.0, palm.clone()),
        (0.0, vec![]),
        (0.0, palm.clone()),
    ]);
    let q = ExperienceQuery::new(db.data(), QuerySettings::default());
    for (contacts, want) in [(&palm, 1usize), (&f1, 0)] {
        let points: Vec<[f32; 3]> = contacts.iter().map(|c| c.0).collect();
        let cells: Vec<u8> = contacts.iter().map(|c| c.1).collect();
        let actual = ActualGrasp {
            spread: 0.0,
            contacts: &points,
            cells: &cells,
            down: None,
        };
        let (r, fast) = (q.query_reference(&actual), q.query(&actual));
        assert_eq!(r.best_entries, fast.best_entries);
        assert_eq!(fast.best_entries[0], (want, 0.0));
    }
}

#[test]
fn per_contact_thresholds_move_the_decision_and_nothing_else() {
    // A frame a little off the database's grid: its nearest experience lies at some Eq. 1
    // distance d over n contacts. With t2 just under d the paper's scale finds no similar
    // experience; per contact, t2 just over d / n adjusts, exactly as the paper's scale with
    // t2 just over d does: the same ranking, neighbourhood, best entries and adjustment.
    let f = fixture();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut checked = 0;
    for i in 0..40 {
        let Some((spread, contacts, cells)) = feel_random(f, &mut rng, i) else {
            continue;
        };
        let actual = ActualGrasp {
            spread,
            contacts: &contacts,
            cells: &cells,
            down: None,
        };
        let open = QuerySettings {
            t1: 0.0,
            t2: 1e6,
            ..QuerySettings::default()
        };
        let base = ExperienceQuery::new(f.db.data(), open).query(&actual);
        if base.decision != Decision::Adjust || base.nearest_distance < 1.0 {
            continue;
        }
        // The nearest experience within reach: lower t2 under it until nothing is left
        // (the chosen neighbourhood, by its best entries' sum, need not hold the nearest).
        let mut d = base.nearest_distance;
        loop {
            let under = QuerySettings {
                t1: 0.0,
                t2: 0.99 * d,
                ..QuerySettings::default()
            };
            let r = ExperienceQuery::new(f.db.data(), under).query(&actual);
            if r.decision != Decision::Adjust {
                break;
            }
            d = r.nearest_distance;
        }
        let n = contacts.len() as f32;
        let paper = QuerySettings {
            t1: 0.0,
            t2: 0.99 * d,
            ..QuerySettings::default()
        };
        let per_contact = QuerySettings {
            t1: 0.0,
            t2: 1.01 * d / n,
            scale: DistanceScale::PerContact,
            ..QuerySettings::default()
        };
        let by_paper = ExperienceQuery::new(f.db.data(), paper).query(&actual);
        let by_contact = ExperienceQuery::new(f.db.data(), per_contact).query(&actual);
        assert_eq!(
            by_paper.decision,
            Decision::NoSimilarExperience,
            "query {i}"
        );
        assert_eq!(by_contact.decision, Decision::Adjust, "query {i}");
        let same = QuerySettings {
            t1: 0.0,
            t2: 1.01 * d,
            ..QuerySettings::default()
        };
        let by_sum = ExperienceQuery::new(f.db.data(), same).query(&actual);
        assert_eq!(by_contact.nearest_stable, by_sum.nearest_stable);
        assert_eq!(by_contact.chosen_stable, by_sum.chosen_stable);
        assert_eq!(by_contact.best_entries, by_sum.best_entries);
        assert_eq!(
            by_contact.adjustment.position_mm,
            by_sum.adjustment.position_mm
        );
        checked += 1;
    }
    assert!(checked >= 5, "{checked} frames checked");
}

#[test]
fn experience_approached_from_another_side_of_gravity_is_not_compared() {
    let f = fixture();
    let d = f.db.data();
    let (spread, stable, cells) = felt_as_stable_grasp(d, 0);
    let down_of = |i: usize| down_in_hand(&d.stable[i].hand_pose.map(|v| v.to_native())).unwrap();
    let own = down_of(0);
    assert!((own.norm() - 1.0).abs() < 1e-5);
    // The fixture's grasps are side grasps: approached square to gravity.
    assert!((approach_angle_to_gravity_deg(&own) - 90.0).abs() < 1.0);
    // The hand tilted by `deg` (the approach towards gravity), or rolled about its approach.
    let tilted = |deg: f32| {
        let axis = nalgebra::Unit::new_normalize(own.cross(&Vector3::z()));
        UnitQuaternion::from_axis_angle(&axis, deg.to_radians()) * own
    };
    let rolled =
        |deg: f32| UnitQuaternion::from_axis_angle(&Vector3::z_axis(), deg.to_radians()) * own;
    let ask = |down: Option<Vector3<f32>>, max_deg: f32| {
        let q = ExperienceQuery::new(
            d,
            QuerySettings {
                max_approach_tilt_deg: max_deg,
                ..QuerySettings::default()
            },
        );
        let actual = ActualGrasp {
            spread,
            contacts: &stable,
            cells: &cells,
            down,
        };
        let (fast, reference) = (q.query(&actual), q.query_reference(&actual));
        assert_eq!(fast, reference, "down {down:?}, max {max_deg}");
        fast
    };
    // Approached as the stable grasp was, tilted 30 deg, rolled thumb-down, or not known:
    // its own contacts are close enough.
    for down in [Some(own), Some(tilted(30.0)), Some(rolled(180.0)), None] {
        let r = ask(down, 45.0);
        assert_eq!(r.decision, Decision::CloseEnough, "{down:?}");
        assert_eq!(r.nearest_stable_distance, 0.0);
    }
    // Approached from above (a top grasp's frame): no side grasp is compared.
    let above = tilted(90.0);
    assert!(
        approach_angle_to_gravity_deg(&above).min(180.0 - approach_angle_to_gravity_deg(&above))
            < 1.0
    );
    let alike = (0..d.stable.len())
        .filter(|&i| {
            (approach_angle_to_gravity_deg(&down_of(i)) - approach_angle_to_gravity_deg(&above))
                .abs()
                <= 45.0
        })
        .count();
    let r = ask(Some(above), 45.0);
    assert_eq!(r.searched_stable, alike, "{r:?}");
    assert_eq!(alike, 0);
    assert_eq!(r.decision, Decision::NoSimilarExperience);
    assert_eq!(r.nearest_distance, f32::INFINITY);
    assert_eq!(ask(None, 45.0).searched_stable, d.stable.len());
    // ...unless the filter is opened wider than the tilt, or off.
    for max in [100.0, 180.0] {
        let r = ask(Some(above), max);
        assert_eq!(r.decision, Decision::CloseEnough, "max {max}");
    }
    // A frame whose hand pose is no rotation says nothing about gravity.
    assert_eq!(down_in_hand(&[0.0; 7]), None);
    let bad = QuerySettings {
        max_approach_tilt_deg: 200.0,
        ..QuerySettings::default()
    };
    let (field, why) = bad.validate().unwrap_err();
    assert_eq!(field, "max-approach-tilt-deg");
    assert!(why.contains("200"), "{why}");
}
