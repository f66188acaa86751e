//! Messages: validation, and a real round trip through iceoryx2 shared memory.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use iceoryx2::node::NodeBuilder;
use iceoryx2::service::service_name::ServiceName;
use ipc::{Adjustment, Decision, Header, MessageError, ServiceNames, TactileFrame};

fn frame() -> TactileFrame {
    let mut f = TactileFrame::empty(Header {
        trial: 3,
        attempt: 1,
        seq: 7,
        _reserved: 0,
        sent_ns: 42,
    });
    f.joints = [0.1, 1.2, 1.2, 1.3, 0.4, 0.4, 0.43];
    f.readings[5] = 0.8;
    f.readings[80] = 1.0;
    f.contact_count = 2;
    f.contacts[0] = [10.0, 20.0, 60.0];
    f.contacts[1] = [0.0, 5.5, -0.5];
    f.contact_cells[0] = 5;
    f.contact_cells[1] = 80;
    f
}

#[test]
fn good_frames_pass_and_bad_values_are_named() {
    assert_eq!(frame().validate(), Ok(()));
    let mut f = frame();
    f.contact_count = 97;
    assert!(matches!(
        f.validate(),
        Err(MessageError::OutOfRange {
            field: "contact_count",
            ..
        })
    ));
    let mut f = frame();
    f.joints[2] = f32::NAN;
    let e = f.validate().unwrap_err();
    assert_eq!(
        e.to_string(),
        "TactileFrame.joints = NaN is not a finite number"
    );
    let mut f = frame();
    f.readings[3] = 1.5;
    assert!(matches!(
        f.validate(),
        Err(MessageError::OutOfRange {
            field: "readings",
            ..
        })
    ));
    let mut f = frame();
    f.contact_cells[1] = 200;
    assert!(matches!(
        f.validate(),
        Err(MessageError::OutOfRange {
            field: "contact_cells",
            ..
        })
    ));
    // A NaN beyond the active contacts is not looked at; inside them it is.
    let mut f = frame();
    f.contacts[50] = [f32::NAN; 3];
    assert_eq!(f.validate(), Ok(()));
    f.contacts[1][2] = f32::INFINITY;
    assert!(f.validate().is_err());
    let mut f = frame();
    f.hand_pose[3] = 2.0;
    assert!(matches!(
        f.validate(),
        Err(MessageError::OutOfRange {
            field: "hand_pose",
            ..
        })
    ));
    let mut a = Adjustment {
        nearest_stable_distance: 12.0,
        nearest_experience_distance: 12.0,
        ..Adjustment::moving(
            Header::default(),
            Decision::Adjust,
            [1.0, 2.0, 3.0],
            [1.0, 0.0, 0.0, 0.0],
            0.0,
        )
    };
    assert_eq!(a.validate(), Ok(()));
    a.decision = 9;
    assert!(a.validate().is_err());
}

#[test]
fn service_prefixes_are_checked() {
    let names = ServiceNames::new("test-123.a_b").unwrap();
    assert_eq!(names.tactile_frame(), "test-123.a_b/tactile_frame");
    assert!(ServiceNames::new("").is_err());
    assert!(ServiceNames::new("a/b").is_err());
    // A flag is not a prefix: a prefix starts with a letter or a digit.
    for flag in ["--help", "-x", ".hidden", "_a"] {
        assert!(ServiceNames::new(flag).is_err(), "{flag}");
    }
}

#[test]
fn a_hosts_share_keeps_the_service_names_and_has_files_of_its_own() {
    let robot = ServiceNames::new("tgrasp@robot").unwrap();
    assert_eq!(robot.tactile_frame(), "tgrasp/tactile_frame");
    for bad in ["tgrasp@", "@robot", "tgrasp@ro/bot", "tgrasp@-x", "a@b@c"] {
        assert!(ServiceNames::new(bad).is_err(), "{bad}");
    }
    assert_eq!(ipc::file_prefix("tgrasp@robot"), "iox2_12-tgrasp@robot_");
    // No plain prefix's files and no other host's start like this host's, nor the reverse.
    let plains = ["tgrasp", "tgrasp.robot", "tgrasp.robot_x", "tgrasp_robot"];
    let hosts = [
        "tgrasp@robot",
        "tgrasp@robot_x",
        "tgrasp@r",
        "tgrasp.robot@x",
        "tgrasp@robot.x",
    ];
    for a in plains.iter().chain(&hosts) {
        for b in plains.iter().chain(&hosts) {
            let (fa, fb) = (ipc::file_prefix(a), ipc::file_prefix(b));
            assert!(
                a == b || !fa.starts_with(&fb),
                "{a} {fa} starts with {b} {fb}"
            );
        }
        assert!(ipc::pipeline_config(a).is_ok(), "{a}");
    }
}

#[test]
fn a_tactile_frame_crosses_shared_memory_unchanged() {
    let prefix = format!("tgrasp_roundtrip_{}", std::process::id());
    let names = ServiceNames::new(&prefix).unwrap();
    let config = ipc::pipeline_config(&prefix).unwrap();
    let name = ServiceName::new(&names.tactile_frame()).unwrap();
    let sender = NodeBuilder::new()
        .config(&config)
        .create::<ipc::Transport>()
        .unwrap();
    let receiver = NodeBuilder::new()
        .config(&config)
        .create::<ipc::Transport>()
        .unwrap();
    let tx_service = sender
        .service_builder(&name)
        .publish_subscribe::<TactileFrame>()
        .open_or_create()
        .unwrap();
    let rx_service = receiver
        .service_builder(&name)
        .publish_subscribe::<TactileFrame>()
        .open_or_create()
        .unwrap();
    let publisher = tx_service.publisher_builder().create().unwrap();
    let subscriber = rx_service.subscriber_builder().create().unwrap();
    let sent = frame();
    publisher
        .loan_uninit()
        .unwrap()
        .write_payload(sent)
        .send()
        .unwrap();
    let sample = subscriber.receive().unwrap().expect("the frame arrives");
    let got: TactileFrame = *sample;
    assert_eq!(got, sent);
    assert_eq!(got.validate(), Ok(()));
    assert_eq!(got.active_contacts().0, &sent.contacts[..2]);
    assert!(subscriber.receive().unwrap().is_none(), "exactly one frame");
    let shm = std::path::Path::new("/dev/shm");
    assert!(
        !ipc::leftover_files(shm, &prefix).is_empty(),
        "the service lives in /dev/shm"
    );
    drop((
        sample, subscriber, publisher, rx_service, tx_service, receiver, sender,
    ));
    // The services went with their last port; iceoryx2 keeps only its node-management file,
    // which the pipeline removes when it stops.
    let left = ipc::leftover_files(shm, &prefix);
    assert!(
        left.iter().all(|f| f.ends_with("global_mgmt")),
        "left in /dev/shm: {left:?}"
    );
    ipc::remove_pipeline_files(shm, &prefix).unwrap();
    assert!(ipc::leftover_files(shm, &prefix).is_empty());
}

#[test]
fn fail_reasons_and_decisions_keep_their_documented_numbers_and_names() {
    use ipc::{AttemptDecision, FailReason};
    // The numbers are on the wire and in old results files: pinned.
    for (n, name) in [
        (0, "none"),
        (1, "approach_blocked"),
        (2, "adjustment_blocked"),
        (4, "timeout"),
        (5, "dropped_on_lift"),
        (6, "dropped_on_shake"),
        (7, "not_force_closure"),
        (10, "no_report"),
        (11, "no_grasp_found"),
    ] {
        let r = FailReason::from_u32(n).unwrap();
        assert_eq!((r as u32, r.name()), (n, name));
        assert_eq!(FailReason::from_name(name), Some(r));
    }
    assert_eq!(FailReason::from_u32(12), None);
    for (n, name) in [
        (0, "judged_stable"),
        (1, "close_enough"),
        (2, "adjust"),
        (3, "no_similar_experience"),
        (4, "cap_reached"),
    ] {
        let d = AttemptDecision::from_u32(n).unwrap();
        assert_eq!((d as u32, d.name()), (n, name));
        assert_eq!(AttemptDecision::from_name(name), Some(d));
    }
    assert_eq!(
        AttemptDecision::from(ipc::Decision::NoSimilarExperience),
        AttemptDecision::NoSimilarExperience
    );
    assert_eq!(AttemptDecision::from_u32(99), None);
}
