//! The experience-query logic driven in-process, without iceoryx2.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use experience::query::QuerySettings;
use experience::ExperienceDb;
use experience_query::{ExperienceQueryService, Rejected};
use ipc::{Header, StabilityVerdict, TactileFrame};
use std::path::Path;

const CONFIG: &str = include_str!("../../../tests/data/db-small-2d.toml");

fn service() -> ExperienceQueryService {
    service_with(QuerySettings::default())
}

fn service_with(settings: QuerySettings) -> ExperienceQueryService {
    let config = config::DbConfig::parse(CONFIG, Path::new("test.toml")).unwrap();
    let data = experience_build::build(&config, CONFIG, 2, &experience_build::Progress::default())
        .unwrap();
    // One file per call: the tests of this binary run in parallel.
    static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let path = std::env::temp_dir().join(format!("tgrasp-eq-{}-{n}.rkyv", std::process::id()));
    experience::write_database(&data, &path).unwrap();
    let db = ExperienceDb::open(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    ExperienceQueryService::new(db, settings)
}

/// The frame the hand feels on the cylinder with a pose error (on the small grid).
fn frame_on_cylinder(header: Header, error: sim_world::PoseError) -> TactileFrame {
    let item = world::load_object(
        "cylinder:diameter=60,height=150",
        &world::default_objects_dir(),
    )
    .unwrap();
    let grasp = item.grasp(None).unwrap().to_pose().unwrap();
    let sim = sim_world::SimWorld::of_item(&item, error);
    let o = sim.execute(&grasp.hand_in_object, grasp.spread).unwrap();
    sim_hand::tactile_frame(header, &o)
}

fn header(trial: u32, attempt: u32, seq: u32) -> Header {
    Header {
        trial,
        attempt,
        seq,
        _reserved: 0,
        sent_ns: 1000,
    }
}

fn verdict(h: Header, stable: bool) -> StabilityVerdict {
    StabilityVerdict {
        header: h,
        stable: stable as u32,
        confidently_unstable: !stable as u32,
        _pad: 0,
        score: 0.0,
        frame_sent_ns: h.sent_ns,
        frame_received_ns: h.sent_ns,
    }
}

#[test]
fn an_unstable_frame_on_the_grid_gets_the_adjustment_that_undoes_it() {
    let mut s = service();
    let h = header(1, 0, 0);
    let error = sim_world::PoseError {
        x_mm: 10.0,
        y_mm: -10.0,
        theta_deg: 10.0,
    };
    s.on_frame(&frame_on_cylinder(h, error)).unwrap();
    let adj = s
        .on_verdict(&verdict(h, false), 2000)
        .unwrap()
        .expect("an answer");
    assert_eq!(adj.decision(), Some(ipc::Decision::Adjust));
    assert_eq!(
        (adj.header.trial, adj.header.attempt, adj.header.seq),
        (1, 0, 0)
    );
    assert_eq!((adj.header.sent_ns, adj.frame_sent_ns), (2000, 1000));
    assert!(
        adj.nearest_experience_distance < 1e-3,
        "{}",
        adj.nearest_experience_distance
    );
    assert_eq!(adj.validate(), Ok(()));
    // A stable verdict needs no answer.
    assert_eq!(s.on_verdict(&verdict(h, true), 2000), Ok(None));
    assert_eq!(s.counters.answered, 1);
}

#[test]
fn far_from_experience_the_hand_explores_only_on_a_confident_unstable_verdict() {
    // t2 = 0: every grasp is farther than t2 from all experience.
    let far = QuerySettings {
        t1: 0.0,
        t2: 0.0,
        ..QuerySettings::default()
    };
    let mut s = service_with(far);
    let h = header(4, 0, 0);
    let error = sim_world::PoseError {
        x_mm: 7.0,
        y_mm: -3.0,
        theta_deg: 4.0,
    };
    s.on_frame(&frame_on_cylinder(h, error)).unwrap();
    let answer = |confident: bool, s: &mut ExperienceQueryService| {
        let v = StabilityVerdict {
            confidently_unstable: confident as u32,
            ..verdict(h, false)
        };
        s.on_verdict(&v, 2000)
            .unwrap()
            .expect("an answer")
            .decision()
    };
    assert_eq!(answer(true, &mut s), Some(ipc::Decision::Explore));
    // Just unstable: exploring would let go of an object the grasp may yet hold.
    assert_eq!(
        answer(false, &mut s),
        Some(ipc::Decision::NoSimilarExperience)
    );
    // Without the path, never explore.
    let mut s = service_with(far).with_local_geometry(None);
    s.on_frame(&frame_on_cylinder(h, error)).unwrap();
    assert_eq!(
        answer(true, &mut s),
        Some(ipc::Decision::NoSimilarExperience)
    );
}

#[test]
fn bad_stale_and_unmatched_messages_are_rejected_and_counted() {
    let mut s = service();
    let good = frame_on_cylinder(header(2, 1, 3), sim_world::PoseError::default());
    s.on_frame(&good).unwrap();
    let mut bad = good;
    bad.joints[0] = f32::NAN;
    assert!(matches!(s.on_frame(&bad), Err(Rejected::Invalid(_))));
    let mut old = good;
    old.header = header(2, 0, 9);
    assert!(matches!(s.on_frame(&old), Err(Rejected::Stale { .. })));
    assert!(matches!(
        s.on_verdict(&verdict(header(2, 1, 4), false), 0),
        Err(Rejected::NoFrame { .. })
    ));
    assert_eq!(s.counters.rejected, 3);
    // A stable verdict is not answered, whichever frame it judged.
    assert_eq!(s.on_verdict(&verdict(header(2, 1, 4), true), 0), Ok(None));
    assert_eq!(s.counters.rejected, 3);
    // The good frame is still the one answered.
    let adj = s
        .on_verdict(&verdict(header(2, 1, 3), false), 0)
        .unwrap()
        .unwrap();
    assert_eq!(adj.decision(), Some(ipc::Decision::CloseEnough));
}

#[test]
fn a_frame_from_the_future_does_not_wedge_the_service() {
    let mut s = service();
    let error = sim_world::PoseError {
        x_mm: 10.0,
        y_mm: -10.0,
        theta_deg: 10.0,
    };
    // A valid frame with an absurd trial number, then the real trials go on: each is
    // answered as if the rogue frame had never come.
    let rogue = frame_on_cylinder(header(u32::MAX, 0, 0), error);
    s.on_frame(&rogue).unwrap();
    for trial in 1..=6 {
        let h = header(trial, 0, 0);
        s.on_frame(&frame_on_cylinder(h, error)).unwrap();
        let adj = s.on_verdict(&verdict(h, false), 0).unwrap().unwrap();
        assert_eq!(adj.header.trial, trial);
        assert_eq!(adj.decision(), Some(ipc::Decision::Adjust));
    }
    assert_eq!(s.counters.rejected, 0);
    assert_eq!(s.counters.answered, 6);
}

#[test]
fn an_answer_outside_the_database_envelope_is_withheld_and_counted() {
    let s = service();
    let limits = s.limits();
    // The small grid's envelope: shifts of up to 10 mm and turns of up to 10 deg.
    assert!(
        limits.position_mm > 5.0 && limits.position_mm < 60.0,
        "{limits:?}"
    );
    assert!(
        limits.rotation_rad > 0.05 && limits.rotation_rad < 0.5,
        "{limits:?}"
    );
    // The same service held to a far tighter envelope withholds the answer it gives freely.
    let mut tight = experience_query::ExperienceQueryService::with_limits(
        service_db(),
        QuerySettings::default(),
        ipc::AdjustmentLimits {
            position_mm: 0.5,
            ..limits
        },
    );
    let h = header(1, 0, 0);
    let error = sim_world::PoseError {
        x_mm: 10.0,
        y_mm: -10.0,
        theta_deg: 10.0,
    };
    tight.on_frame(&frame_on_cylinder(h, error)).unwrap();
    let e = tight.on_verdict(&verdict(h, false), 0).unwrap_err();
    assert!(matches!(e, Rejected::Unsafe(_)), "{e}");
    assert!(e.to_string().contains("Adjustment.position"), "{e}");
    assert_eq!((tight.counters.withheld, tight.counters.answered), (1, 0));
}

fn service_db() -> ExperienceDb {
    let config = config::DbConfig::parse(CONFIG, Path::new("test.toml")).unwrap();
    let data = experience_build::build(&config, CONFIG, 2, &experience_build::Progress::default())
        .unwrap();
    static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let path = std::env::temp_dir().join(format!("tgrasp-eqdb-{}-{n}.rkyv", std::process::id()));
    experience::write_database(&data, &path).unwrap();
    let db = ExperienceDb::open(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    db
}
