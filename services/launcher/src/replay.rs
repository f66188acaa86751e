//! `tgrasp replay`: republishes a recording's tactile frames, one at a time, into stability
//! and experience_query, and takes their verdicts and adjustments; with `--check`, compares
//! each with the recorded one (the decision and every number; not the times) and exits 1 at
//! any difference, naming the first. A recording of today's experiment replayed on
//! tomorrow's build is a regression test of the frame path.
//!
//! The two processes are started from the pipeline config (as `experiment` starts them, on a
//! prefix of their own) unless `--prefix` names a running pipeline.

use crate::stdout::say;
use anyhow::{bail, Context, Result};
use config::PipelineConfig;
use ipc::{Adjustment, Header, Sender, StabilityVerdict, TactileFrame, Tap};
use recording::json::Json;
use recording::Message;
use serde_json::Value;
use std::collections::{BTreeMap, VecDeque};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

#[derive(clap::Args, Debug)]
pub struct ReplayArgs {
    /// The recording (`tgrasp record`, `tgrasp experiment --record`).
    recording: PathBuf,
    /// Replay into this running pipeline instead of starting stability and
    /// experience_query.
    #[arg(long)]
    prefix: Option<String>,
    /// Compare every verdict and adjustment with the recorded one: exit 1 at a difference.
    #[arg(long)]
    check: bool,
    /// The pipeline config the two processes are started from.
    #[arg(long, default_value = "configs/pipeline.toml")]
    pipeline: PathBuf,
    /// Seconds to wait for a verdict or an adjustment (a millisecond to a day).
    #[arg(long, value_name = "S", default_value = "10", value_parser = config::parse_seconds)]
    timeout_s: Duration,
}

/// The processes replay feeds.
const REPLAYED: [&str; 2] = ["stability", "experience_query"];

/// The fields compared: what the process decided, not when.
const VERDICT_FIELDS: [&str; 2] = ["stable", "score"];
const ADJUSTMENT_FIELDS: [&str; 8] = [
    "decision",
    "nearest_stable_distance",
    "nearest_experience_distance",
    "position",
    "orientation",
    "spread",
    "patch_count",
    "patch_residual_mm",
];

type Key = (u32, u32, u32);

fn key(h: &Header) -> Key {
    (h.trial, h.attempt, h.seq)
}

fn describe(k: Key) -> String {
    format!("(trial {}, attempt {}, seq {})", k.0, k.1, k.2)
}

/// What the recording holds for the frame path.
struct Recorded {
    frames: Vec<TactileFrame>,
    /// Per frame key, in recorded order, with the message's index on its topic.
    verdicts: BTreeMap<Key, VecDeque<(usize, StabilityVerdict)>>,
    adjustments: BTreeMap<Key, VecDeque<(usize, Adjustment)>>,
}

fn load(path: &Path) -> Result<Recorded> {
    let rec = recording::read_recording(path)?;
    if !rec.finished {
        eprintln!(
            "tgrasp: {} was not finished (its recorder was killed): replaying its {} messages written whole",
            path.display(),
            rec.messages.len()
        );
    }
    let mut out = Recorded {
        frames: Vec::new(),
        verdicts: BTreeMap::new(),
        adjustments: BTreeMap::new(),
    };
    let (mut nv, mut na) = (0, 0);
    for m in rec.pipeline_messages() {
        match m.with_context(|| path.display().to_string())? {
            Message::TactileFrame(f) => out.frames.push(f),
            Message::StabilityVerdict(v) => {
                out.verdicts
                    .entry(key(&v.header))
                    .or_default()
                    .push_back((nv, v));
                nv += 1;
            }
            Message::Adjustment(a) => {
                out.adjustments
                    .entry(key(&a.header))
                    .or_default()
                    .push_back((na, a));
                na += 1;
            }
            _ => {}
        }
    }
    Ok(out)
}

/// The first field of `fields` on which two messages differ, in words.
fn difference(recorded: &Value, replayed: &Value, fields: &[&str]) -> Option<String> {
    fields.iter().find_map(|f| {
        (recorded[f] != replayed[f])
            .then(|| format!("{f} recorded {}, replayed {}", recorded[f], replayed[f]))
    })
}

/// Replies gathered from the two processes, by frame key.
struct Replies {
    verdicts: Tap<StabilityVerdict>,
    adjustments: Tap<Adjustment>,
    got_verdicts: BTreeMap<Key, VecDeque<StabilityVerdict>>,
    got_adjustments: BTreeMap<Key, VecDeque<Adjustment>>,
}

impl Replies {
    fn take(&mut self) -> Result<()> {
        for v in self.verdicts.drain()? {
            self.got_verdicts
                .entry(key(&v.header))
                .or_default()
                .push_back(v);
        }
        for a in self.adjustments.drain()? {
            self.got_adjustments
                .entry(key(&a.header))
                .or_default()
                .push_back(a);
        }
        Ok(())
    }

    /// Waits for the reply `pick` takes (None at the timeout).
    fn wait<T>(
        &mut self,
        timeout: Duration,
        pick: impl Fn(&mut Self) -> Option<T>,
    ) -> Result<Option<T>> {
        let until = Instant::now() + timeout;
        loop {
            self.take()?;
            if let Some(t) = pick(self) {
                return Ok(Some(t));
            }
            if Instant::now() >= until {
                return Ok(None);
            }
            std::thread::sleep(Duration::from_micros(200));
        }
    }
}

/// What a replay found.
#[derive(Debug, Default)]
struct Outcome {
    frames: usize,
    verdicts: usize,
    adjustments: usize,
    /// Replies with nothing recorded to compare them with (a recording cut short before
    /// the pipeline answered): not differences, and said apart.
    unrecorded: usize,
    differences: Vec<String>,
}

fn run_replay(recorded: &mut Recorded, prefix: &str, timeout: Duration) -> Result<Outcome> {
    let (node, names) = ipc::open_node(prefix)?;
    let frames: Sender<TactileFrame> = Sender::open(&node, &names.tactile_frame())?;
    let mut replies = Replies {
        verdicts: Tap::open(&node, &names.stability_verdict())?,
        adjustments: Tap::open(&node, &names.adjustment())?,
        got_verdicts: BTreeMap::new(),
        got_adjustments: BTreeMap::new(),
    };
    let mut out = Outcome::default();
    for frame in recorded.frames.clone() {
        let k = key(&frame.header);
        let mut f = frame;
        f.header.sent_ns = ipc::now_ns();
        frames.send(f)?;
        out.frames += 1;
        let recorded_verdict = recorded.verdicts.get_mut(&k).and_then(VecDeque::pop_front);
        let verdict = replies.wait(timeout, |r| {
            r.got_verdicts.get_mut(&k).and_then(VecDeque::pop_front)
        })?;
        // A pipeline that does not answer is not a difference of the recording: said at
        // once, not after every frame's timeout.
        let Some(verdict) = verdict else {
            bail!(
                "no verdict on frame {} within {timeout:?} ({} frames answered before it): is the pipeline's stability process running on prefix {prefix}?",
                describe(k),
                out.verdicts
            );
        };
        out.verdicts += 1;
        match recorded_verdict {
            None => out.unrecorded += 1,
            Some((index, want)) => {
                if let Some(d) = difference(&want.to_json(), &verdict.to_json(), &VERDICT_FIELDS) {
                    out.differences.push(format!(
                        "/stability_verdict message {index} (frame {}): {d}",
                        describe(k)
                    ));
                }
            }
        }
        let recorded_adjustment = recorded
            .adjustments
            .get_mut(&k)
            .and_then(VecDeque::pop_front);
        // Only an unstable verdict is answered.
        if verdict.stable != 0 {
            if let Some((index, _)) = recorded_adjustment {
                out.differences.push(format!(
                    "/adjustment message {index} (frame {}): recorded, but the replayed verdict is stable",
                    describe(k)
                ));
            }
            continue;
        }
        let adjustment = replies.wait(timeout, |r| {
            r.got_adjustments.get_mut(&k).and_then(VecDeque::pop_front)
        })?;
        let Some(adjustment) = adjustment else {
            bail!(
                "no adjustment for frame {} within {timeout:?}: is the pipeline's experience_query running on prefix {prefix}?",
                describe(k)
            );
        };
        out.adjustments += 1;
        match recorded_adjustment {
            None => out.unrecorded += 1,
            Some((index, want)) => {
                if let Some(d) =
                    difference(&want.to_json(), &adjustment.to_json(), &ADJUSTMENT_FIELDS)
                {
                    out.differences.push(format!(
                        "/adjustment message {index} (frame {}): {d}",
                        describe(k)
                    ));
                }
            }
        }
    }
    Ok(out)
}

/// Starts stability and experience_query from the pipeline config on a prefix of their own.
fn start_processes(pipeline: &Path) -> Result<(String, Vec<crate::supervisor::Running>, Duration)> {
    let config = PipelineConfig::load(pipeline)?;
    let prefix = format!("{}_replay_{}", config.prefix, std::process::id());
    crate::supervisor::build_missing_binaries(&config)?;
    let options = crate::supervisor::RunOptions {
        experiment: PathBuf::from("configs/experiment.toml"),
        record: None,
        host: None,
    };
    let timeout = Duration::from_secs_f64(config.ready_timeout_s);
    let grace = Duration::from_secs_f64(config.stop_grace_s);
    let mut running = Vec::new();
    for name in REPLAYED {
        let process = config
            .processes
            .get(name)
            .with_context(|| format!("{}: no process {name} to replay into", pipeline.display()))?;
        let exe = crate::supervisor::find_binary(&process.binary)?;
        match crate::supervisor::start(name, &exe, &config, &options, &prefix, timeout) {
            Ok(child) => running.push(crate::supervisor::Running {
                name: name.to_string(),
                child,
                restarts: 0,
            }),
            Err(e) => {
                crate::supervisor::stop_all(&mut running, grace);
                let _ = ipc::remove_pipeline_files(Path::new("/dev/shm"), &prefix);
                return Err(e);
            }
        }
    }
    Ok((prefix, running, grace))
}

pub fn replay(args: &ReplayArgs) -> Result<()> {
    let mut recorded = load(&args.recording)?;
    if recorded.frames.is_empty() {
        bail!("{}: no tactile frames to replay", args.recording.display());
    }
    let timeout = args.timeout_s;
    let outcome = match &args.prefix {
        Some(prefix) => {
            let alive = ipc::live_nodes(prefix)?;
            if alive == 0 {
                bail!("no pipeline runs on prefix {prefix} (no live iceoryx2 node): start one with `tgrasp run`, or leave out --prefix to start stability and experience_query for the replay");
            }
            run_replay(&mut recorded, prefix, timeout)?
        }
        None => {
            let (prefix, mut running, grace) = start_processes(&args.pipeline)?;
            let outcome = run_replay(&mut recorded, &prefix, timeout);
            crate::supervisor::stop_all(&mut running, grace);
            ipc::remove_pipeline_files(Path::new("/dev/shm"), &prefix)?;
            outcome?
        }
    };
    eprintln!(
        "tgrasp: replayed {} frames of {}: {} verdicts, {} adjustments",
        outcome.frames,
        args.recording.display(),
        outcome.verdicts,
        outcome.adjustments
    );
    if outcome.unrecorded > 0 {
        eprintln!(
            "tgrasp: {} replies have no recorded counterpart (the recording ends before the pipeline answered them): not compared",
            outcome.unrecorded
        );
    }
    if args.check {
        if let Some(first) = outcome.differences.first() {
            bail!(
                "replay differs from the recording ({} differences); first: {first}",
                outcome.differences.len()
            );
        }
        say!(
            "replay matches the recording: {} verdicts, {} adjustments",
            outcome.verdicts,
            outcome.adjustments
        );
    }
    Ok(())
}
