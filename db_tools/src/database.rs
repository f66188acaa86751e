//! `build`, `inspect` and `verify`: making and checking the experience database file.

use anyhow::{Context, Result};
use clap::Args;
use experience::ExperienceDb;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::path::PathBuf;
use std::time::{Duration, Instant};

#[derive(Args, Debug)]
pub struct BuildArgs {
    /// The build config: primitives, candidate grasps, perturbation grid.
    #[arg(long, default_value = "configs/db.toml")]
    pub config: PathBuf,
    /// Where to write the database (atomically: a temporary file renamed into place).
    #[arg(long, default_value = "data/experience.rkyv")]
    pub out: PathBuf,
    /// Worker threads (default: every core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar (for logs and tests).
    #[arg(long)]
    pub quiet: bool,
}

pub fn build(args: &BuildArgs) -> Result<()> {
    let config = config::DbConfig::load(&args.config)?;
    let text = std::fs::read_to_string(&args.config)
        .with_context(|| format!("reading {}", args.config.display()))?;
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    anyhow::ensure!(threads >= 1, "--threads must be at least 1");
    let started = Instant::now();
    let bar = (!args.quiet).then(|| {
        let bar = ProgressBar::new(1);
        bar.set_style(
            ProgressStyle::with_template(
                "{msg} [{elapsed_precise}] {wide_bar} {pos}/{len} grasps ({per_sec}, ETA {eta})",
            )
            .expect("a valid template"),
        );
        bar.set_message("building");
        bar
    });
    let data = experience_build::build_reporting(
        &config,
        &text,
        threads,
        Duration::from_millis(100),
        |done, total| {
            if let Some(bar) = &bar {
                bar.set_length(total.max(1) as u64);
                bar.set_position(done as u64);
            }
        },
    )?;
    if let Some(bar) = bar {
        bar.finish_and_clear();
    }
    let header = experience::write_database(&data, &args.out)?;
    eprintln!(
        "wrote {}: {} models, {} stable grasps, {} local entries, {:.1} MB in {:.1} s on {threads} threads",
        args.out.display(),
        header.models,
        header.stable_grasps,
        header.local_entries,
        (header.payload_len + experience::file::HEADER_LEN as u64) as f64 / 1e6,
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

#[derive(Args, Debug)]
pub struct InspectArgs {
    /// The database file.
    pub path: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct Summary {
    path: String,
    format_version: u32,
    file_bytes: u64,
    models: usize,
    models_by_kind: [usize; 4],
    stable_grasps: usize,
    /// Stable grasps on the boxes, cylinders, ellipsoids and spheres.
    stable_grasps_by_model_kind: [usize; 4],
    /// The fewest stable grasps on any one model.
    stable_grasps_per_model_min: usize,
    /// Stable grasps per candidate grasp name of the build config, in its order.
    stable_grasps_by_grasp: Vec<(String, usize)>,
    local_entries: usize,
    local_entries_per_stable_grasp: f64,
    contacts_per_entry_min: usize,
    contacts_per_entry_mean: f64,
    contacts_per_entry_max: usize,
    entries_without_contacts: usize,
    build_config: String,
}

pub fn inspect(args: &InspectArgs) -> Result<()> {
    let db = ExperienceDb::open(&args.path)?;
    let d = db.data();
    let n = d.entry_count();
    let counts: Vec<usize> = (0..n).map(|j| d.entry_contact_count(j)).collect();
    let mut by_kind = [0usize; 4];
    for m in d.models.iter() {
        if let Some(k) = by_kind.get_mut(m.kind.to_native() as usize) {
            *k += 1;
        }
    }
    let mut per_model = vec![0usize; d.models.len()];
    let mut stable_by_kind = [0usize; 4];
    let names = config::DbConfig::parse(&d.build_config, &args.path)
        .map(|c| c.stable_grasps.candidates)
        .unwrap_or_default();
    let mut by_grasp: Vec<(String, usize)> = names.iter().map(|n| (n.clone(), 0)).collect();
    for s in d.stable.iter() {
        let m = s.model.to_native() as usize;
        if let Some(count) = per_model.get_mut(m) {
            *count += 1;
        }
        if let Some(k) = d
            .models
            .get(m)
            .and_then(|model| stable_by_kind.get_mut(model.kind.to_native() as usize))
        {
            *k += 1;
        }
        let g = s.grasp.to_native() as usize;
        match by_grasp.get_mut(g) {
            Some((_, count)) => *count += 1,
            None => by_grasp.push((format!("grasp {g}"), 1)),
        }
    }
    let summary = Summary {
        path: args.path.display().to_string(),
        format_version: db.header().format_version,
        file_bytes: db.file_len(),
        models: d.models.len(),
        models_by_kind: by_kind,
        stable_grasps: d.stable.len(),
        stable_grasps_by_model_kind: stable_by_kind,
        stable_grasps_per_model_min: per_model.iter().copied().min().unwrap_or(0),
        stable_grasps_by_grasp: by_grasp,
        local_entries: n,
        local_entries_per_stable_grasp: n as f64 / d.stable.len().max(1) as f64,
        contacts_per_entry_min: counts.iter().copied().min().unwrap_or(0),
        contacts_per_entry_mean: counts.iter().sum::<usize>() as f64 / n.max(1) as f64,
        contacts_per_entry_max: counts.iter().copied().max().unwrap_or(0),
        entries_without_contacts: counts.iter().filter(|&&c| c == 0).count(),
        build_config: d.build_config.to_string(),
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        let s = &summary;
        println!("database        {}", s.path);
        println!("format version  {}", s.format_version);
        println!("file size       {:.1} MB", s.file_bytes as f64 / 1e6);
        println!(
            "models          {} (boxes {}, cylinders {}, ellipsoids {}, spheres {})",
            s.models,
            s.models_by_kind[0],
            s.models_by_kind[1],
            s.models_by_kind[2],
            s.models_by_kind[3]
        );
        println!(
            "stable grasps   {} (boxes {}, cylinders {}, ellipsoids {}, spheres {}; at least {} a model)",
            s.stable_grasps,
            s.stable_grasps_by_model_kind[0],
            s.stable_grasps_by_model_kind[1],
            s.stable_grasps_by_model_kind[2],
            s.stable_grasps_by_model_kind[3],
            s.stable_grasps_per_model_min
        );
        let by_grasp: Vec<String> = s
            .stable_grasps_by_grasp
            .iter()
            .map(|(name, count)| format!("{name} {count}"))
            .collect();
        println!("  by grasp      {}", by_grasp.join(", "));
        println!(
            "local entries   {} ({} per stable grasp)",
            s.local_entries, s.local_entries_per_stable_grasp
        );
        println!(
            "contacts/entry  min {}, mean {:.1}, max {} ({} entries without contact)",
            s.contacts_per_entry_min,
            s.contacts_per_entry_mean,
            s.contacts_per_entry_max,
            s.entries_without_contacts
        );
        println!("build config:\n{}", s.build_config);
    }
    Ok(())
}

#[derive(Args, Debug)]
pub struct VerifyArgs {
    /// The database file.
    pub path: PathBuf,
    /// Also simulate this many of its stable grasps again, each with one of its local
    /// entries, and compare them with what the file holds: a database built by an older
    /// simulator passes the structure and checksum checks but not this one (0: skip).
    #[arg(long, value_name = "N", default_value_t = experience_build::RESIMULATED_STABLE_GRASPS)]
    pub resimulate: usize,
}

pub fn verify(args: &VerifyArgs) -> Result<()> {
    let db = ExperienceDb::open(&args.path)?;
    db.verify()?;
    println!(
        "{}: ok ({} stable grasps, {} local entries, checksum {:#010x})",
        args.path.display(),
        db.header().stable_grasps,
        db.header().local_entries,
        db.header().checksum
    );
    if args.resimulate > 0 {
        let started = std::time::Instant::now();
        let grasps = experience_build::resimulate_sample(db.data(), args.resimulate).with_context(
            || {
                format!(
                    "{}: not what this build's simulator makes (rebuild it: tgrasp-db build --out {})",
                    args.path.display(),
                    args.path.display()
                )
            },
        )?;
        println!(
            "{}: {grasps} sampled grasps simulated again, each as stored ({:.0} ms)",
            args.path.display(),
            started.elapsed().as_secs_f64() * 1e3
        );
    }
    Ok(())
}
