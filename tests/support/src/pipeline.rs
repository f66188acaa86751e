//! A test pipeline's files and the runner's side of it, for the tests that start the real
//! processes (the hand executor's and the launcher's): one way to set up, start and check a
//! trial, so that both test the processes against the same in-process trial.

use ipc::{Header, Receiver, Sender, TrialReport, TrialSetup, TrialStart};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The small 2-D database's config (tests/data/db-small-2d.toml): quick to build.
pub const SMALL_DB_CONFIG: &str = include_str!("../../data/db-small-2d.toml");

/// The object of the scratch experiment (`Scratch::new`).
pub const CYLINDER: &str = "cylinder:diameter=60,height=150";

/// A test pipeline's files in a folder of the temp dir named after its prefix: the small
/// database and an experiment config of one cylinder trial, at most 2 adjustments.
#[derive(Debug)]
pub struct ScratchFiles {
    pub dir: PathBuf,
    /// `dir/db.rkyv`, built from `SMALL_DB_CONFIG`.
    pub db: PathBuf,
    /// `dir/experiment.toml`.
    pub experiment: PathBuf,
}

impl ScratchFiles {
    pub fn new(prefix: &str) -> Self {
        let dir = std::env::temp_dir().join(prefix);
        std::fs::create_dir_all(&dir).expect("scratch folder");
        let db = dir.join("db.rkyv");
        let config =
            config::DbConfig::parse(SMALL_DB_CONFIG, Path::new("db.toml")).expect("db config");
        experience::write_database(
            &experience_build::build(
                &config,
                SMALL_DB_CONFIG,
                2,
                &experience_build::Progress::default(),
            )
            .expect("database"),
            &db,
        )
        .expect("writing the database");
        let experiment = dir.join("experiment.toml");
        std::fs::write(
            &experiment,
            format!(
                "objects = [\"{CYLINDER}\"]\ntrials_per_object = 1\nseed = 1\nmax_adjustments = 2\n[pose_error]\nx_mm = 30.0\ny_mm = 30.0\ntheta_deg = 20.0\n"
            ),
        )
        .expect("writing the experiment");
        ScratchFiles {
            dir,
            db,
            experiment,
        }
    }
}

/// Checks `report`, of trial `trial` on the scratch experiment's cylinder with adjustment
/// and pose error `pose_error`, against the same trial run in-process on the database `db`.
pub fn assert_matches_in_process(
    report: &TrialReport,
    db: &Path,
    pose_error: [f32; 3],
    trial: u32,
) {
    let want = crate::expected_trial(true, db, CYLINDER, pose_error, true, 2, trial);
    assert_eq!(
        trial::TrialTrace::of_report(report).without_timings(),
        want.trace().without_timings()
    );
}

/// The runner's side of a test pipeline: it sets up and starts trials (the pose error to
/// the executor alone, as the launcher does) and collects reports.
#[derive(Debug)]
pub struct Runner {
    pub setups: Sender<TrialSetup>,
    pub starts: Sender<TrialStart>,
    pub reports: Receiver<TrialReport>,
    _node: iceoryx2::node::Node<ipc::Transport>,
}

impl Runner {
    pub fn new(prefix: &str) -> Self {
        let (node, names) = ipc::open_node(prefix).expect("node");
        Runner {
            setups: Sender::open(&node, &names.trial_setup()).expect("trial_setup"),
            starts: Sender::open(&node, &names.trial_start()).expect("trial_start"),
            reports: Receiver::open(&node, &names.trial_report()).expect("trial_report"),
            _node: node,
        }
    }

    /// Starts a trial with adjustment on the experiment's first object.
    pub fn start(&self, trial: u32, pose_error: [f32; 3]) {
        let header = Header {
            trial,
            attempt: 0,
            seq: 0,
            _reserved: 0,
            sent_ns: ipc::now_ns(),
        };
        self.setups
            .send(TrialSetup {
                header,
                object: 0,
                adjust: 1,
                pose_error,
                _reserved: 0,
            })
            .expect("sending the set-up");
        self.starts
            .send(TrialStart {
                header,
                object: 0,
                adjust: 1,
            })
            .expect("sending the start");
    }

    /// The report of trial `trial`, polled for at most `timeout`.
    pub fn report(&self, trial: u32, timeout: Duration) -> TrialReport {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(r) = self
                .reports
                .drain()
                .expect("draining reports")
                .into_iter()
                .find(|r| r.header.trial == trial)
            {
                return r;
            }
            assert!(Instant::now() < deadline, "no report for trial {trial}");
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}
