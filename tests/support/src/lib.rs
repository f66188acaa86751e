//! The pipeline's trial with every process's logic called in-process: the simulated hand,
//! the stability estimate and the experience query service, on the shared trial loop. Tests
//! of the real processes compare what came over iceoryx2 with this.
//!
//! A dev-dependency of the tests that need it (`test_support`), with what several test
//! crates share: a test pipeline's files and runner (`pipeline`), the launcher's tests'
//! commands and config (`launcher`), running a command-line tool (`cli`).

pub mod cli;
pub mod launcher;
pub mod pipeline;

use std::path::Path;
use std::sync::Arc;

/// What the experiment's processes would report for one trial: `spec` with the pose error
/// `[x mm, y mm, theta rad]` (as on the wire), the database at `db`, default settings, in the
/// dynamic world (as an experiment file that names no `physics` has it) or the quasi-static one.
#[allow(clippy::too_many_arguments)]
pub fn expected_trial(
    dynamic: bool,
    db: &Path,
    spec: &str,
    pose_error: [f32; 3],
    adjust: bool,
    max_adjustments: u32,
    trial: u32,
) -> trial::TrialRecord {
    let item = world::load_object(spec, &world::default_objects_dir()).expect("object");
    let setup = ipc::TrialSetup {
        header: ipc::Header {
            trial,
            ..ipc::Header::default()
        },
        object: 0,
        adjust: adjust as u32,
        pose_error,
        _reserved: 0,
    };
    let (object, error) = (Arc::clone(&item.object), sim_hand::pose_error_of(&setup));
    let settings = sim_world::WorldSettings::default();
    let hand = if dynamic {
        sim_hand::SimHand::dynamic(
            object,
            error,
            item.on_table,
            settings,
            Default::default(),
            Default::default(),
        )
    } else {
        sim_hand::SimHand::new(object, error, item.on_table, settings)
    };
    let grasp = item.grasp(None).expect("grasp").to_pose().expect("pose");
    let (t, r) = (
        grasp.hand_in_object.translation.vector,
        grasp.hand_in_object.rotation.quaternion(),
    );
    let command = ipc::GraspCommand::planned(
        setup.header,
        [t.x, t.y, t.z, r.w, r.i, r.j, r.k],
        grasp.spread,
    );
    let settings = trial::LoopSettings {
        max_adjustments,
        ..trial::LoopSettings::default()
    };
    let advisor = advice::ExperienceAdvisor::new(
        experience::ExperienceDb::open(db).expect("database"),
        experience::query::QuerySettings::default(),
    );
    let estimate = stability::StabilityEstimate::default();
    trial::run_in_process(
        trial::TrialLoop::new(&setup.start(), hand, settings),
        &command,
        &mut |f: &ipc::TactileFrame| estimate.judge(f, 0).expect("a valid frame"),
        &mut &advisor,
    )
}
