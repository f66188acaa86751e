//! The shipped configs parse; bad values name the file and the field.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use config::{DbConfig, ExperimentConfig};
use std::path::Path;

fn shipped(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../configs")
        .join(name)
}

#[test]
fn shipped_configs_load() {
    let db = DbConfig::load(&shipped("db.toml")).unwrap();
    assert_eq!(
        db.primitives.models().len(),
        55,
        "14 boxes, 15 cylinders, 15 ellipsoids, 11 spheres"
    );
    assert_eq!(db.grid.len(), 4563);
    let e = ExperimentConfig::load(&shipped("experiment.toml")).unwrap();
    assert_eq!(e.objects.len(), 5);
    assert_eq!(e.trials_per_object, 10);
    assert_eq!((e.pose_error.x_mm, e.pose_error.theta_deg), (30.0, 20.0));
    let meshes = ExperimentConfig::load(&shipped("experiment-meshes.toml")).unwrap();
    assert_eq!((meshes.objects.len(), meshes.trials_per_object), (4, 100));
}

#[test]
fn bad_experiment_configs_name_the_field() {
    let good = std::fs::read_to_string(shipped("experiment.toml")).unwrap();
    let p = Path::new("exp.toml");
    let e = ExperimentConfig::parse(
        &good.replace("trials_per_object = 10", "trials_per_object = 0"),
        p,
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("exp.toml") && e.to_string().contains("trials_per_object"),
        "{e}"
    );
    let e = ExperimentConfig::parse(&good.replace("x_mm = 30.0", "x_mm = -1.0"), p).unwrap_err();
    assert!(e.to_string().contains("pose_error.x_mm"), "{e}");
    let e =
        ExperimentConfig::parse(&good.replace("seed = 7", "seed = 7\nsead = 8"), p).unwrap_err();
    assert!(e.to_string().contains("sead"), "{e}");
    // A planner budget of 0 ended every search before it began: the trial was re-sent and
    // ended `no_report` after 120 s.
    let e = ExperimentConfig::parse(&good.replace("budget_ms = 10000", "budget_ms = 0"), p)
        .unwrap_err();
    assert!(e.to_string().contains("planner.budget_ms = 0"), "{e}");
}

#[test]
fn a_checked_grasp_made_from_a_pose_gives_the_pose_back() {
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
    let pose = world::GraspPose {
        hand_in_object: Isometry3::from_parts(
            Translation3::new(-21.0, -20.5, 218.7),
            UnitQuaternion::from_euler_angles(2.8, -0.4, 1.9),
        ),
        spread: 0.6,
    };
    let checked = config::CheckedGrasp::new("novel:mug", &pose, vec![1.0]);
    let back = checked.grasp.to_pose().unwrap();
    let shift =
        (back.hand_in_object.translation.vector - pose.hand_in_object.translation.vector).norm();
    let turn = back
        .hand_in_object
        .rotation
        .angle_to(&pose.hand_in_object.rotation);
    assert!(shift < 1e-4, "position off by {shift} mm");
    assert!(turn < 1e-5, "orientation off by {turn} rad");
    assert!((back.spread - 0.6).abs() < 1e-6, "spread {}", back.spread);
    // The approach is the hand's z axis.
    let approach = pose.hand_in_object.rotation * Vector3::z();
    assert!((Vector3::from(checked.grasp.approach) - approach).norm() < 1e-6);
}

#[test]
fn checked_grasps_go_round_a_written_config_and_a_stray_one_is_refused() {
    let good = std::fs::read_to_string(shipped("experiment-meshes.toml")).unwrap();
    let p = Path::new("run.toml");
    let mut e = ExperimentConfig::parse(&good, p).unwrap();
    assert!(
        e.planner.dynamic_check,
        "on unless the config says otherwise"
    );
    let checked = config::CheckedGrasp {
        object: e.objects[1].clone(),
        grasp: world::GraspSpec {
            position_mm: [-20.5, 3.0, 210.0],
            approach: [0.0, 0.2, -0.98],
            palm_y: [1.0, 0.0, 0.0],
            spread_deg: 12.5,
        },
        scores: vec![1.0, 0.5, 1.0],
    };
    e.checked_grasps = vec![checked.clone()];
    // As the launcher writes the run's config, and the processes read it.
    let back = ExperimentConfig::parse(&toml::to_string(&e).unwrap(), p).unwrap();
    assert_eq!(back.checked_grasps, vec![checked.clone()]);
    assert_eq!(back, e);
    // One for an object the experiment does not list.
    e.checked_grasps[0].object = "novel:teapot".into();
    let e = ExperimentConfig::parse(&toml::to_string(&e).unwrap(), p).unwrap_err();
    assert!(
        e.to_string().contains("checked_grasps[0].object") && e.to_string().contains("teapot"),
        "{e}"
    );
    // One whose approach is no direction.
    let mut bad = ExperimentConfig::parse(&good, p).unwrap();
    bad.checked_grasps = vec![config::CheckedGrasp {
        grasp: world::GraspSpec {
            approach: [0.0, 0.0, 0.0],
            ..checked.grasp
        },
        ..checked
    }];
    let e = ExperimentConfig::parse(&toml::to_string(&bad).unwrap(), p).unwrap_err();
    assert!(e.to_string().contains("checked_grasps[0].grasp"), "{e}");
}

#[test]
fn pipeline_config_loads_and_orders_processes_by_dependency() {
    let p = config::PipelineConfig::load(&shipped("pipeline.toml")).unwrap();
    assert_eq!(p.processes.len(), 5);
    let order = p.start_order().unwrap();
    assert_eq!(order.last().map(String::as_str), Some("hand_executor"));
    // A restarted executor gets the trial's start again from the runner.
    assert_eq!(
        p.processes["hand_executor"].restart,
        config::Restart::OnFailure {
            max: 5,
            backoff_ms: 200
        }
    );
    assert_eq!(p.stability, config::StabilityJudge::Classifier);
    assert_eq!(
        p.stability_model,
        Path::new(config::DEFAULT_STABILITY_MODEL)
    );
}

#[test]
fn the_stability_judge_defaults_to_the_classifier_and_names_a_bad_choice() {
    let good = std::fs::read_to_string(shipped("pipeline.toml")).unwrap();
    let p = Path::new("pipeline.toml");
    let without = good
        .replace("stability = \"classifier\"\n", "")
        .replace("stability_model = \"models/stability-v2.model\"\n", "");
    let c = config::PipelineConfig::parse(&without, p).unwrap();
    assert_eq!(c.stability, config::StabilityJudge::Classifier);
    assert_eq!(c.stability_model, Path::new("models/stability-v2.model"));
    let analytic = good.replace("stability = \"classifier\"", "stability = \"analytic\"");
    let c = config::PipelineConfig::parse(&analytic, p).unwrap();
    assert_eq!(
        (c.stability, c.stability.to_arg()),
        (config::StabilityJudge::Analytic, "analytic")
    );
    let e = config::PipelineConfig::parse(
        &good.replace("stability = \"classifier\"", "stability = \"oracle\""),
        p,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("pipeline.toml") && e.contains("oracle"), "{e}");
}

#[test]
fn a_dependency_cycle_is_a_typed_error_naming_the_cycle() {
    // Built in code, past `load`'s validation: start_order finds the cycle itself.
    let mut p = config::PipelineConfig::load(&shipped("pipeline.toml")).unwrap();
    p.processes
        .get_mut("stability")
        .unwrap()
        .depends_on
        .push("hand_executor".into());
    let e = p.start_order().unwrap_err();
    assert_eq!(e.cycle, ["hand_executor", "stability", "hand_executor"]);
    let text = e.to_string();
    assert!(
        text.contains("dependency cycle hand_executor -> stability -> hand_executor"),
        "{text}"
    );
}

#[test]
fn bad_pipeline_configs_give_one_clear_error_each() {
    let good = std::fs::read_to_string(shipped("pipeline.toml")).unwrap();
    let p = Path::new("pipeline.toml");
    let err = |text: String| {
        config::PipelineConfig::parse(&text, p)
            .unwrap_err()
            .to_string()
    };
    let e = err(good.replace("stop_grace_s = 3.0", "stop_grace_s = 3.0\nstop_grace = 1"));
    assert!(
        e.contains("stop_grace") && e.contains("pipeline.toml"),
        "{e}"
    );
    let e = err(good.replace("\"grasp_planner\"]", "\"planner\"]"));
    assert!(
        e.contains("depends_on") && e.contains("\"planner\"") && e.contains("no such process"),
        "{e}"
    );
    let e = err(good.replace(
        "binary = \"stability\"",
        "binary = \"stability\"\ndepends_on = [\"hand_executor\"]",
    ));
    assert!(
        e.contains("dependency cycle") && e.contains("hand_executor -> stability -> hand_executor"),
        "{e}"
    );
    let e = err(good.replace(
        "max = 5, backoff_ms = 200 }\n\n[processes.stability]",
        "max = 0, backoff_ms = 200 }\n\n[processes.stability]",
    ));
    assert!(e.contains("restart.max"), "{e}");
    let e = err(good.replace("ready_timeout_s = 30.0", "ready_timeout_s = -1.0"));
    assert!(e.contains("ready_timeout_s"), "{e}");
    let e = err(good.replacen("policy = \"on-failure\"", "policy = \"sometimes\"", 1));
    assert!(e.contains("unknown restart policy \"sometimes\""), "{e}");
    // Unknown keys inside the inline tables are refused too, naming the key.
    let e = err(good.replacen("backoff_ms = 200 }", "backoff_ms = 200, colour = 1 }", 1));
    assert!(e.contains("colour") && e.contains("pipeline.toml"), "{e}");
    let e = err(good.replacen(
        "idle = { strategy = \"block\" }",
        "idle = { strategy = \"block\", spin = 5 }",
        1,
    ));
    assert!(e.contains("spin") && e.contains("pipeline.toml"), "{e}");
    let e = err(good.replacen(
        "idle = { strategy = \"block\" }",
        "idle = { strategy = \"block\", spin_us = 5 }",
        1,
    ));
    assert!(e.contains("takes no spin_us"), "{e}");
    // Values that parse but would panic a Duration or overflow a back-off are out of range.
    for (from, to, field) in [
        ("stop_grace_s = 3.0", "stop_grace_s = 1e300", "stop_grace_s"),
        (
            "ready_timeout_s = 30.0",
            "ready_timeout_s = 1e300",
            "ready_timeout_s",
        ),
        (
            "ready_timeout_s = 30.0",
            "ready_timeout_s = nan",
            "ready_timeout_s",
        ),
        ("max = 5", "max = 4000000000", "restart.max"),
        (
            "backoff_ms = 200",
            "backoff_ms = 18446744073709551615",
            "restart.backoff_ms",
        ),
    ] {
        let e = err(good.replacen(from, to, 1));
        assert!(
            e.contains(field) && e.contains("pipeline.toml"),
            "{from} -> {to}: {e}"
        );
        assert!(!e.contains('\n'), "one line: {e}");
    }
    let with_idle = |idle: &str| {
        good.replace(
            "idle = { strategy = \"block\" }\nbinary = \"stability\"",
            &format!("idle = {idle}\nbinary = \"stability\""),
        )
    };
    let e = err(with_idle("{ strategy = \"spin-then-block\", spin_us = 0 }"));
    assert!(
        e.contains("processes.stability.idle.spin_us") && e.contains("= 0"),
        "{e}"
    );
    let e = err(with_idle("{ strategy = \"sleepy\" }"));
    assert!(e.contains("sleepy"), "{e}");
}

#[test]
fn idle_strategies_parse_per_process_and_default_to_block() {
    let good = std::fs::read_to_string(shipped("pipeline.toml")).unwrap();
    let text = good.replace(
        "idle = { strategy = \"block\" }\nbinary = \"stability\"",
        "idle = { strategy = \"spin-then-block\", spin_us = 250 }\nbinary = \"stability\"",
    );
    let c = config::PipelineConfig::parse(&text, Path::new("pipeline.toml")).unwrap();
    assert_eq!(
        c.processes["stability"].idle,
        config::Idle::SpinThenBlock { spin_us: 250 }
    );
    assert_eq!(
        c.processes["stability"].idle.to_arg(),
        "spin-then-block:250"
    );
    let plain = "prefix = \"p\"\nready_timeout_s = 1.0\nstop_grace_s = 1.0\n\
                 [processes.a]\nbinary = \"a\"\nrestart = { policy = \"never\" }\n";
    let c = config::PipelineConfig::parse(plain, Path::new("p.toml")).unwrap();
    assert_eq!(c.processes["a"].idle, config::Idle::Block);
    assert_eq!(config::Idle::BusyPoll.to_arg(), "busy-poll");
}

#[test]
fn out_of_range_values_are_errors_naming_file_field_and_value() {
    let exp = std::fs::read_to_string(shipped("experiment.toml")).unwrap();
    let p = Path::new("exp.toml");
    for (from, to, field) in [
        ("x_mm = 30.0", "x_mm = 3e38", "pose_error.x_mm"),
        (
            "theta_deg = 20.0",
            "theta_deg = 1e9",
            "pose_error.theta_deg",
        ),
        (
            "max_adjustments = 5",
            "max_adjustments = 8",
            "max_adjustments",
        ),
        (
            "trials_per_object = 10",
            "trials_per_object = 100000000",
            "trials_per_object",
        ),
        // The score's thresholds and the closure to touch.
        (
            "held_max_displacement_mm = 5.0",
            "held_max_displacement_mm = -5.0",
            "score.held_max_displacement_mm = -5",
        ),
        (
            "held_max_rotation_deg = 5.0",
            "held_max_rotation_deg = 500.0",
            "score.held_max_rotation_deg = 500",
        ),
        (
            "[dynamics]",
            "[dynamics]\ntouch_proximal_torque_nm = 0.0",
            "dynamics.touch_proximal_torque_nm = 0",
        ),
    ] {
        let e = ExperimentConfig::parse(&exp.replacen(from, to, 1), p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("exp.toml") && e.contains(field) && !e.contains('\n'),
            "{to}: {e}"
        );
    }
    let db = std::fs::read_to_string(shipped("db.toml")).unwrap();
    let p = Path::new("db.toml");
    for (from, to, field) in [
        (
            "friction = 0.5",
            "friction = -0.5",
            "world.quality.friction",
        ),
        (
            "friction = 0.5",
            "friction = 1e30",
            "world.quality.friction",
        ),
        (
            "box_height_mm = 150.0",
            "box_height_mm = 1e30",
            "primitives.box_height_mm",
        ),
        (
            "spread_deg = [-5.0, 0.0, 5.0]",
            "spread_deg = [-5.0, 1e9]",
            "grid.spread_deg",
        ),
        (
            "x_mm = { from = -30, to = 30, step = 5 }",
            "x_mm = { from = -3e30, to = 30, step = 5 }",
            "grid.x_mm",
        ),
        (
            "table = false",
            "table = false\n[stable_grasps.distinct]\nposition_mm = 15.0\nturn_deg = 400.0\nspread_deg = 15.0",
            "stable_grasps.distinct.turn_deg",
        ),
        (
            "candidates = [\"side\",",
            "candidates = [\"sidewise\",",
            "stable_grasps.candidates",
        ),
    ] {
        let e = DbConfig::parse(&db.replacen(from, to, 1), p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("db.toml") && e.contains(field) && !e.contains('\n'),
            "{to}: {e}"
        );
    }
    let e = DbConfig::parse(&db.replacen("friction = 0.5", "friction = -0.5", 1), p)
        .unwrap_err()
        .to_string();
    assert!(e.contains("-0.5"), "{e}");
}

mod mutated {
    use super::shipped;
    use proptest::prelude::*;
    use std::path::Path;

    /// A shipped config with one number replaced by an arbitrary one, a key renamed, or a
    /// line dropped: it parses and validates, or it is one error line naming the file.
    fn mutate(text: &str, line: usize, how: u8, number: f64) -> String {
        let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
        let i = line % lines.len();
        match how % 4 {
            0 => {
                if let Some(eq) = lines[i].find('=') {
                    lines[i] = format!("{} = {number:e}", &lines[i][..eq].trim_end());
                }
            }
            1 => {
                if let Some(eq) = lines[i].find('=') {
                    lines[i] = format!("{}x{}", &lines[i][..eq].trim_end(), &lines[i][eq..]);
                }
            }
            2 => {
                lines.remove(i);
            }
            _ => {
                lines[i] = lines[i].replace(|c: char| c.is_ascii_digit(), "9");
            }
        }
        lines.join("\n")
    }

    fn check(e: String, name: &str) -> Result<(), TestCaseError> {
        prop_assert!(e.contains(name), "error does not name the file: {}", e);
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(10_000))]
        #[test]
        fn mutated_configs_parse_or_give_a_clear_error(
            line in any::<usize>(), how in any::<u8>(), which in 0u8..3,
            number in prop_oneof![any::<f64>(), -1e3f64..1e3, Just(f64::NAN), Just(1e300)],
        ) {
            let (file, name) = match which {
                0 => ("pipeline.toml", "p.toml"),
                1 => ("experiment.toml", "e.toml"),
                _ => ("db.toml", "d.toml"),
            };
            let text = mutate(&std::fs::read_to_string(shipped(file)).unwrap(), line, how, number);
            let p = Path::new(name);
            let result = match which {
                0 => config::PipelineConfig::parse(&text, p).map(|c| {
                    // What the launcher does with it must not panic either.
                    let _ = std::time::Duration::from_secs_f64(c.ready_timeout_s);
                    let _ = std::time::Duration::from_secs_f64(c.stop_grace_s);
                }),
                1 => config::ExperimentConfig::parse(&text, p).map(|_| ()),
                _ => config::DbConfig::parse(&text, p).map(|c| {
                    let _ = (c.primitives.models().len(), c.grid.len());
                }),
            };
            if let Err(e) = result {
                check(e.to_string(), name)?;
            }
        }
    }
}

#[test]
fn a_hosts_share_is_its_processes_and_a_bridge_under_its_own_prefix() {
    let p = shipped("pipeline.toml");
    let c = config::PipelineConfig::load(&p).unwrap();
    let robot = c.for_host("robot").unwrap();
    assert_eq!(robot.prefix, "tgrasp@robot");
    assert_eq!(
        robot.processes.keys().collect::<Vec<_>>(),
        ["bridge", "grasp_planner", "hand_executor", "perception"]
    );
    // The executor waits for the local processes and the bridge, not the server's.
    assert_eq!(
        robot.processes["hand_executor"].depends_on,
        ["perception", "grasp_planner", "bridge"]
    );
    assert_eq!(robot.start_order().unwrap()[0], "bridge");
    assert_eq!(
        robot.processes["bridge"].args,
        ["--connect", "tcp/127.0.0.1:7447"]
    );
    let server = c.for_host("server").unwrap();
    assert_eq!(
        server.processes.keys().collect::<Vec<_>>(),
        ["bridge", "experience_query", "stability"]
    );
    assert_eq!(
        server.processes["bridge"].args,
        ["--listen", "tcp/127.0.0.1:7447"]
    );
    assert!(c.for_host("lab").is_none());
}

#[test]
fn bad_host_tables_name_the_field_and_the_value() {
    let good = std::fs::read_to_string(shipped("pipeline.toml")).unwrap();
    let err = |text: String| {
        config::PipelineConfig::parse(&text, Path::new("pipeline.toml"))
            .unwrap_err()
            .to_string()
    };
    let cases = [
        (
            good.replacen("host = \"server\"\n", "host = \"serv\"\n", 1),
            [
                "processes.experience_query.host",
                "\"serv\"",
                "no such host",
            ],
        ),
        (
            good.replacen("host = \"robot\"\n", "", 1),
            ["processes.perception.host", "(missing)", "every process"],
        ),
        (
            good.replace(
                "connect = [\"tcp/127.0.0.1:7447\"]",
                "connect = [\"udp/224.0.0.224:7446\"]",
            ),
            [
                "hosts.robot.connect",
                "udp/224.0.0.224:7446",
                "tcp, tls, quic",
            ],
        ),
        (
            good.replace(
                "listen = [\"tcp/127.0.0.1:7447\"]",
                "listen = [\"tls/127.0.0.1:7447\"]",
            ),
            [
                "hosts.server.listen",
                "tls/127.0.0.1:7447",
                "needs hosts.<host>.tls",
            ],
        ),
        (
            good.replace("connect = [\"tcp/127.0.0.1:7447\"]", "connect = []"),
            ["hosts.robot", "{}", "meets no one"],
        ),
        (
            good.replace(
                "listen = [\"tcp/127.0.0.1:7447\"]",
                "listen = [\"tcp/127.0.0.1:7447\"]\nscouting = true",
            ),
            ["scouting", "pipeline.toml", "unknown field"],
        ),
    ];
    for (text, words) in cases {
        let e = err(text);
        for w in words {
            assert!(e.contains(w), "{w:?} not in: {e}");
        }
    }
    // Without [hosts], no process may name one.
    let one_host = good
        .replace("[hosts.server]", "[unused.server]")
        .replace("[hosts.robot]", "[unused.robot]");
    assert!(err(one_host).contains("unknown field `unused`"));
    let no_hosts = good.split("[hosts.server]").next().unwrap().to_string()
        + &good[good.find("[processes").unwrap()..];
    let e = err(no_hosts);
    assert!(e.contains(".host") && e.contains("no [hosts] table"), "{e}");
}
