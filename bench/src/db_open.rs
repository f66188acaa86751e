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
    /// Where the verified open's time goes, against what the memory can do.
    bandwidth: Bandwidth,
}

/// Passes over the whole file (page-cached), GB/s (1e9 bytes), each the fastest of its
/// runs: the verified open is one checksum pass over a fresh map, so its rate lies between
/// the memory's read rate and the rate of faulting the pages in.
#[derive(Serialize)]
struct Bandwidth {
    /// The file's size over the verified open's p50.
    verified_open_gbs: f64,
    /// Summing every word of a map whose pages are already in: the memory's read rate on
    /// one core, the floor of any check that reads every byte.
    read_mapped_gbs: f64,
    /// crc32 (what the open computes) over a map whose pages are already in.
    crc32_mapped_gbs: f64,
    /// Summing every word of a fresh map: the read plus a page fault per 4 KiB page, as the
    /// open pays them.
    read_fresh_map_gbs: f64,
    /// The same with the map populated by the kernel (MAP_POPULATE) before the pass.
    read_populated_map_gbs: f64,
}

/// Sums every 8-byte word (four lanes, so the loop is bound by loads, not by one add chain).
fn sum_words(bytes: &[u8]) -> u64 {
    let mut lanes = [0u64; 4];
    let mut chunks = bytes.chunks_exact(32);
    for c in &mut chunks {
        for (k, lane) in lanes.iter_mut().enumerate() {
            let w = u64::from_le_bytes(c[8 * k..8 * k + 8].try_into().expect("8 bytes"));
            *lane = lane.wrapping_add(w);
        }
    }
    let tail: u64 = chunks.remainder().iter().map(|&b| b as u64).sum();
    lanes.iter().fold(tail, |a, &l| a.wrapping_add(l))
}

#[allow(unsafe_code)]
fn map(path: &Path, populate: bool) -> memmap2::Mmap {
    let file = std::fs::File::open(path).expect("the benchmark's own file opens");
    let mut options = memmap2::MmapOptions::new();
    if populate {
        options.populate();
    }
    // SAFETY: the benchmark's own scratch file, written before and not changed while mapped.
    unsafe { options.map(&file) }.expect("the benchmark's own file maps")
}

fn bandwidth(path: &Path, verified_p50_us: f64) -> Bandwidth {
    let len = std::fs::metadata(path)
        .expect("the benchmark's own file")
        .len() as f64;
    let fastest_gbs = |runs: usize, f: &mut dyn FnMut()| {
        let best = time(runs, f).into_iter().min().expect("runs > 0");
        len / best.as_secs_f64() / 1e9
    };
    let mapped = map(path, true);
    let read_mapped_gbs = fastest_gbs(10, &mut || {
        std::hint::black_box(sum_words(&mapped));
    });
    let crc32_mapped_gbs = fastest_gbs(10, &mut || {
        std::hint::black_box(crc32fast::hash(&mapped));
    });
    drop(mapped);
    let read_fresh_map_gbs = fastest_gbs(10, &mut || {
        std::hint::black_box(sum_words(&map(path, false)));
    });
    let read_populated_map_gbs = fastest_gbs(10, &mut || {
        std::hint::black_box(sum_words(&map(path, true)));
    });
    Bandwidth {
        verified_open_gbs: len / (verified_p50_us * 1e-6) / 1e9,
        read_mapped_gbs,
        crc32_mapped_gbs,
        read_fresh_map_gbs,
        read_populated_map_gbs,
    }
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
            bandwidth: bandwidth(&rkyv_path, checked.p50_us),
        });
        eprintln!(
            "{factor}x: zero-copy open p50 {:.0} us, verified open p50 {:.1} ms, postcard read+decode p50 {:.0} us ({:.0}x)",
            open.p50_us,
            checked.p50_us / 1e3,
            read.p50_us,
            read.p50_us / open.p50_us
        );
        let b = &sizes.last().expect("just pushed").bandwidth;
        eprintln!(
            "{factor}x: GB/s verified open {:.2}, read {:.2}, crc32 {:.2}, fresh-map read {:.2}, populated-map read {:.2}",
            b.verified_open_gbs,
            b.read_mapped_gbs,
            b.crc32_mapped_gbs,
            b.read_fresh_map_gbs,
            b.read_populated_map_gbs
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
    md += "\nWhere the verified open's time goes: passes over the whole file (page-cached), GB/s, \
           fastest of 10, one core.\n\n\
           | size | verified open | read, pages in | crc32, pages in | read, fresh map | read, populated map |\n\
           |---|---|---|---|---|---|\n";
    for s in &report.sizes {
        let b = &s.bandwidth;
        md += &format!(
            "| {}x | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |\n",
            s.scale,
            b.verified_open_gbs,
            b.read_mapped_gbs,
            b.crc32_mapped_gbs,
            b.read_fresh_map_gbs,
            b.read_populated_map_gbs
        );
    }
    report::write(out, "db_open", &report, &md)
}
