//! Opening the experience database in place versus deserialising it.

use crate::report::{self, Percentiles};
use anyhow::{Context, Result};
use experience::{ExperienceData, ExperienceDb};
use serde::Serialize;
use std::path::Path;
use std::time::{Duration, Instant};

#[derive(Serialize)]
struct SizeResult {
    scale: u32,
    file_mb: f64,
    local_entries: usize,
    /// Memory map + header check + structural validation + root access
    /// (`ExperienceDb::open_unverified`).
    zero_copy_open: Percentiles,
    /// What a service does (`ExperienceDb::open`): the above, plus the checksum over every
    /// byte, the build-config hash and every contact offset.
    verified_open: Percentiles,
    /// verified_open p50 - zero_copy_open p50, ms: the price of serving nothing damaged.
    verify_cost_p50_ms: f64,
    /// Reading the postcard file into memory and deserialising it.
    postcard_read_and_decode: Percentiles,
    /// Deserialising postcard bytes already in memory.
    postcard_decode_only: Percentiles,
    speedup_p50: f64,
}

#[derive(Serialize)]
struct DbOpenReport {
    #[serde(flatten)]
    stamp: report::Stamp,
    database: String,
    sizes: Vec<SizeResult>,
}

/// The same content `factor` times over: stable grasps repeated with their local entries.
pub fn scaled(data: &ExperienceData, factor: u32) -> ExperienceData {
    let mut out = data.clone();
    let entries = data.local_entries() as u32;
    let contacts = (data.local_contacts.len() / 3) as u32;
    let stable_contacts = (data.stable_contacts.len() / 3) as u32;
    for k in 1..factor {
        for s in &data.stable {
            let mut s = *s;
            s.local_start += k * entries;
            out.stable.push(s);
        }
        out.stable_readings.extend_from_slice(&data.stable_readings);
        out.stable_contacts.extend_from_slice(&data.stable_contacts);
        out.stable_normals.extend_from_slice(&data.stable_normals);
        out.stable_pad_bounds
            .extend_from_slice(&data.stable_pad_bounds);
        out.stable_pad_counts
            .extend_from_slice(&data.stable_pad_counts);
        out.stable_contact_offsets.extend(
            data.stable_contact_offsets[1..]
                .iter()
                .map(|o| o + k * stable_contacts),
        );
        out.local_perturbations
            .extend_from_slice(&data.local_perturbations);
        out.local_adjustments
            .extend_from_slice(&data.local_adjustments);
        out.local_joints.extend_from_slice(&data.local_joints);
        out.local_readings.extend_from_slice(&data.local_readings);
        out.local_contacts.extend_from_slice(&data.local_contacts);
        out.local_normals.extend_from_slice(&data.local_normals);
        out.local_pad_bounds
            .extend_from_slice(&data.local_pad_bounds);
        out.local_pad_counts
            .extend_from_slice(&data.local_pad_counts);
        out.local_contact_offsets.extend(
            data.local_contact_offsets[1..]
                .iter()
                .map(|o| o + k * contacts),
        );
    }
    experience_build::add_blocks(&mut out);
    out
}

fn time(n: usize, mut f: impl FnMut()) -> Vec<Duration> {
    f(); // warm the page cache and the allocator
    (0..n)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed()
        })
        .collect()
}

pub fn run(db_path: &Path, out: &Path) -> Result<()> {
    let db = ExperienceDb::open(db_path).with_context(|| {
        format!(
            "opening {} (build it with: cargo run --release -p db_tools --bin tgrasp-db -- build)",
            db_path.display()
        )
    })?;
    let data: ExperienceData = rkyv::deserialize::<ExperienceData, rkyv::rancor::Error>(db.data())?;
    drop(db);
    let scratch = std::env::temp_dir().join(format!("tgrasp-bench-{}", std::process::id()));
    std::fs::create_dir_all(&scratch)?;
    let mut sizes = Vec::new();
    for factor in [1u32, 4] {
        let content = scaled(&data, factor);
        let rkyv_path = scratch.join(format!("x{factor}.rkyv"));
        experience::write_database(&content, &rkyv_path)?;
        let postcard_path = scratch.join(format!("x{factor}.postcard"));
        let encoded = postcard::to_allocvec(&content)?;
        std::fs::write(&postcard_path, &encoded)?;
        drop(content);
        let mut entries = 0;
        let zero_copy = time(200, || {
            let db =
                ExperienceDb::open_unverified(&rkyv_path).expect("the benchmark's own file opens");
            entries = db.data().entry_count();
        });
        let verified = time(if factor == 1 { 30 } else { 10 }, || {
            let db = ExperienceDb::open(&rkyv_path).expect("the benchmark's own file verifies");
            assert_eq!(db.data().entry_count(), entries);
        });
        let decode_runs = if factor == 1 { 7 } else { 3 };
        let read_and_decode = time(decode_runs, || {
            let bytes = std::fs::read(&postcard_path).expect("read");
            let d: ExperienceData = postcard::from_bytes(&bytes).expect("decode");
            assert_eq!(d.local_entries(), entries);
        });
        let decode_only = time(decode_runs, || {
            let d: ExperienceData = postcard::from_bytes(&encoded).expect("decode");
            assert_eq!(d.local_entries(), entries);
        });
        let (open, read, checked) = (
            report::percentiles(&zero_copy),
            report::percentiles(&read_and_decode),
            report::percentiles(&verified),
        );
        sizes.push(SizeResult {
            scale: factor,
            file_mb: std::fs::metadata(&rkyv_path)?.len() as f64 / 1e6,
            local_entries: entries,
            zero_copy_open: open,
            verified_open: checked,
            verify_cost_p50_ms: (checked.p50_us - open.p50_us) / 1e3,
            postcard_read_and_decode: read,
            postcard_decode_only: report::percentiles(&decode_only),
            speedup_p50: read.p50_us / open.p50_us,
        });
        eprintln!(
            "{factor}x: zero-copy open p50 {:.0} us, verified open p50 {:.1} ms, postcard read+decode p50 {:.0} us ({:.0}x)",
            open.p50_us,
            checked.p50_us / 1e3,
            read.p50_us,
            read.p50_us / open.p50_us
        );
    }
    std::fs::remove_dir_all(&scratch)?;
    let report = DbOpenReport {
        stamp: report::Stamp::now("db_open"),
        database: db_path.display().to_string(),
        sizes,
    };
    let mut md = format!(
        "### Database open: zero-copy versus deserialising\n\n{}\n\n\
         | size | file | entries | zero-copy open p50 / p99 / max | verified open (what a service does) p50 / p99 | postcard read + decode p50 | decode only p50 | speed-up (p50) |\n\
         |---|---|---|---|---|---|---|---|\n",
        report.stamp.provenance()
    );
    for s in &report.sizes {
        md += &format!(
            "| {}x | {:.0} MB | {} | {:.0} / {:.0} / {:.0} us | {:.1} / {:.1} ms | {:.0} ms | {:.0} ms | {:.0}x |\n",
            s.scale,
            s.file_mb,
            s.local_entries,
            s.zero_copy_open.p50_us,
            s.zero_copy_open.p99_us,
            s.zero_copy_open.max_us,
            s.verified_open.p50_us / 1e3,
            s.verified_open.p99_us / 1e3,
            s.postcard_read_and_decode.p50_us / 1e3,
            s.postcard_decode_only.p50_us / 1e3,
            s.speedup_p50
        );
    }
    report::write(out, "db_open", &report, &md)
}
