//! `tgrasp record` and the launcher's watcher: every message of a pipeline's services, counted
//! (for `tgrasp status`) and, when asked, recorded into an MCAP file (`recording`).

use crate::stdout::say;
use crate::RunOptions;
use anyhow::{Context, Result};
use recording::{Recorder, RecordingWriter, SceneBuilder, Service};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// How often the watcher takes what arrived: well before 16 messages of one service queue up
/// (a trial sends a few); faster while recording, so that frames in bursts are not lost.
const POLL_RECORDING: Duration = Duration::from_millis(5);
const POLL_COUNTING: Duration = Duration::from_millis(20);
/// When the job is done: quiet this long means nothing more is on its way.
const QUIET: Duration = Duration::from_millis(100);
const QUIET_MAX: Duration = Duration::from_secs(2);

#[derive(clap::Args, Debug)]
pub struct RecordArgs {
    /// The prefix of the running pipeline (its `prefix` in the pipeline config).
    #[arg(long, default_value = "tgrasp")]
    prefix: String,
    /// The MCAP file to write.
    #[arg(long)]
    out: PathBuf,
    /// The experiment whose objects the 3-D channel draws (trials name them by index).
    #[arg(long, default_value = "configs/experiment.toml")]
    experiment: PathBuf,
    /// Folder with the novel-object files (default: the shipped configs/objects).
    #[arg(long)]
    objects_dir: Option<PathBuf>,
}

/// The experiment's objects, for the scene; none (a warning) when the file cannot be read.
fn scene_for(experiment: &Path, objects_dir: Option<&Path>) -> SceneBuilder {
    let dir = objects_dir.map_or_else(world::default_objects_dir, Path::to_path_buf);
    let objects = config::ExperimentConfig::load(experiment)
        .map_err(|e| e.to_string())
        .and_then(|c| {
            c.objects
                .iter()
                .map(|spec| world::load_object(spec, &dir).map(|o| o.object))
                .collect::<Result<Vec<_>, _>>()
                .map_err(|e| e.to_string())
        });
    match objects {
        Ok(objects) => SceneBuilder::new(objects),
        Err(e) => {
            eprintln!("tgrasp: the 3-D channel shows the hand alone: {e}");
            SceneBuilder::new(Vec::new())
        }
    }
}

/// `path`, or when a file is there already (an earlier recording: a resumed experiment,
/// a second run), the first free `stem-N.ext` beside it, said on stderr. A recording is
/// never overwritten.
pub fn unused_path(path: &Path) -> PathBuf {
    if !path.exists() {
        return path.to_path_buf();
    }
    let stem = path
        .file_stem()
        .map_or("recording".into(), |s| s.to_string_lossy().into_owned());
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    let free = (2u32..)
        .map(|n| path.with_file_name(format!("{stem}-{n}{ext}")))
        .find(|p| !p.exists())
        .unwrap_or_else(|| path.to_path_buf());
    eprintln!(
        "tgrasp: {} holds an earlier recording (kept): recording into {}",
        path.display(),
        free.display()
    );
    free
}

fn writer(out: &Path, prefix: &str, scene: SceneBuilder) -> Result<RecordingWriter> {
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    Ok(RecordingWriter::create(out, prefix, scene)?)
}

fn print_counts(out: &Path, counts: &BTreeMap<String, u64>) {
    let list: Vec<String> = counts.iter().map(|(t, n)| format!("{t} {n}")).collect();
    eprintln!("tgrasp: recorded {}: {}", out.display(), list.join(", "));
}

/// `tgrasp record`: until SIGINT or SIGTERM, then finishes the file. Prints `ready` on stdout
/// once subscribed, and `flushed N` after each flush (N messages written so far).
pub fn record(args: &RecordArgs) -> Result<()> {
    let stop = Arc::new(AtomicBool::new(false));
    signal_hook::flag::register(signal_hook::consts::SIGTERM, Arc::clone(&stop))?;
    signal_hook::flag::register(signal_hook::consts::SIGINT, Arc::clone(&stop))?;
    let scene = scene_for(&args.experiment, args.objects_dir.as_deref());
    let out = unused_path(&args.out);
    let writer = writer(&out, &args.prefix, scene)?;
    let mut recorder = Recorder::new(&args.prefix, Some(writer))?;
    eprintln!(
        "tgrasp: recording pipeline {} into {} (SIGINT or SIGTERM stops)",
        args.prefix,
        out.display()
    );
    say!("ready");
    while !stop.load(Ordering::Relaxed) {
        if recorder.poll()? {
            let total: u64 = recorder.counts().values().sum();
            say!("flushed {total}");
        }
        std::thread::sleep(POLL_RECORDING);
    }
    let counts = recorder.finish()?;
    print_counts(&out, &counts);
    Ok(())
}

/// The launcher's watcher of a running pipeline, on a thread of its own (iceoryx2 ports
/// stay on the thread that made them).
pub(crate) struct Watcher {
    stop: Arc<AtomicBool>,
    counts: Arc<Mutex<BTreeMap<String, u64>>>,
    thread: std::thread::JoinHandle<Result<()>>,
}

impl Watcher {
    /// Returns once every service is subscribed to: the job's first message is seen.
    pub fn start(prefix: &str, options: &RunOptions) -> Result<Watcher> {
        let stop = Arc::new(AtomicBool::new(false));
        let counts = Arc::new(Mutex::new(BTreeMap::new()));
        let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<()>>();
        let (prefix, options) = (prefix.to_string(), options.clone());
        let (stop2, counts2) = (Arc::clone(&stop), Arc::clone(&counts));
        let thread = std::thread::spawn(move || -> Result<()> {
            let made = (|| -> Result<Recorder> {
                let writer = match &options.record {
                    Some(out) => Some(writer(out, &prefix, scene_for(&options.experiment, None))?),
                    None => None,
                };
                Ok(Recorder::new(&prefix, writer)?)
            })();
            let mut recorder = match made {
                Ok(r) => {
                    let _ = ready_tx.send(Ok(()));
                    r
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    return Ok(());
                }
            };
            let every = if options.record.is_some() {
                POLL_RECORDING
            } else {
                POLL_COUNTING
            };
            let publish = |recorder: &Recorder| {
                let view: BTreeMap<String, u64> = recorder
                    .counts()
                    .iter()
                    .map(|(s, n)| (s.name().to_string(), *n))
                    .collect();
                if let Ok(mut c) = counts2.lock() {
                    *c = view;
                }
            };
            while !stop2.load(Ordering::Relaxed) {
                recorder.poll()?;
                publish(&recorder);
                std::thread::sleep(every);
            }
            // An answer may still be on its way after the job's last message (the query of a
            // trial without adjustment races its report): take what comes until the
            // pipeline has been quiet for QUIET, for at most QUIET_MAX.
            let total = |r: &Recorder| r.counts().values().sum::<u64>();
            let (since, mut seen, mut quiet_from) =
                (Instant::now(), total(&recorder), Instant::now());
            while quiet_from.elapsed() < QUIET && since.elapsed() < QUIET_MAX {
                std::thread::sleep(POLL_RECORDING);
                recorder.poll()?;
                if total(&recorder) != seen {
                    seen = total(&recorder);
                    quiet_from = Instant::now();
                }
            }
            publish(&recorder);
            let written = recorder.finish()?;
            if let Some(out) = &options.record {
                print_counts(out, &written);
            }
            Ok(())
        });
        ready_rx
            .recv()
            .context("the watcher thread ended before it began")??;
        Ok(Watcher {
            stop,
            counts,
            thread,
        })
    }

    /// Messages seen per service (`tactile_frame`, ...) so far.
    pub fn counts(&self) -> BTreeMap<String, u64> {
        let mut view: BTreeMap<String, u64> = Service::ALL
            .iter()
            .map(|s| (s.name().to_string(), 0))
            .collect();
        if let Ok(c) = self.counts.lock() {
            view.extend(c.iter().map(|(k, v)| (k.clone(), *v)));
        }
        view
    }

    /// Takes what is still queued and finishes the recording.
    pub fn stop(self) -> Result<()> {
        self.stop.store(true, Ordering::Relaxed);
        match self.thread.join() {
            Ok(result) => result.context("recording"),
            Err(_) => anyhow::bail!("the watcher thread panicked"),
        }
    }
}
