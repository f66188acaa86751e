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
}

#[test]
fn pipeline_config_loads_and_orders_processes_by_dependency() {
    let p = config::PipelineConfig::load(&shipped("pipeline.toml")).unwrap();
    assert_eq!(p.processes.len(), 5);
    let order = p.start_order().unwrap();
    assert_eq!(order.last().map(String::as_str), Some("hand_executor"));
    assert_eq!(p.processes["hand_executor"].restart, config::Restart::Never);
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
        .replace("stability_model = \"models/stability-v1.model\"\n", "");
    let c = config::PipelineConfig::parse(&without, p).unwrap();
    assert_eq!(c.stability, config::StabilityJudge::Classifier);
    assert_eq!(c.stability_model, Path::new("models/stability-v1.model"));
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
    let e = err(good.replace("policy = \"never\"", "policy = \"sometimes\""));
    assert!(e.contains("sometimes") || e.contains("policy"), "{e}");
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
