//! Query latency: Algorithm 1 on simulated grasps, reference versus fast path, versus size.

use crate::report::{self, Percentiles};
use anyhow::{Context, Result};
use experience::query::{ActualGrasp, ExperienceQuery, QuerySettings};
use experience::{ExperienceData, ExperienceDb};
use nalgebra::Vector3;
use rand::SeedableRng;
use serde::Serialize;
use sim_world::{PoseError, SimWorld};
use std::path::Path;
use std::time::Instant;
use world::load_object;

/// Every `step`-th stable grasp with its local entries (a smaller database of the same kind).
fn subset(data: &ExperienceData, step: usize) -> ExperienceData {
    let mut out = ExperienceData {
        build_config: data.build_config.clone(),
        models: data.models.clone(),
        ..Default::default()
    };
    out.stable_contact_offsets.push(0);
    out.local_contact_offsets.push(0);
    for (i, s) in data
        .stable
        .iter()
        .enumerate()
        .filter(|(i, _)| i % step == 0)
    {
        let mut s = *s;
        let (a, b) = (
            data.stable_contact_offsets[i] as usize,
            data.stable_contact_offsets[i + 1] as usize,
        );
        out.stable_readings
            .extend_from_slice(&data.stable_readings[i * 96..(i + 1) * 96]);
        out.stable_contacts
            .extend_from_slice(&data.stable_contacts[3 * a..3 * b]);
        out.stable_normals
            .extend_from_slice(&data.stable_normals[3 * a..3 * b]);
        out.stable_pad_bounds
            .extend_from_slice(&data.stable_pad_bounds[i * 24..(i + 1) * 24]);
        out.stable_pad_counts
            .extend_from_slice(&data.stable_pad_counts[i * 4..(i + 1) * 4]);
        out.stable_contact_offsets
            .push((out.stable_contacts.len() / 3) as u32);
        let (start, count) = (s.local_start as usize, s.local_count as usize);
        s.local_start = out.local_entries() as u32;
        out.stable.push(s);
        let span = |len: usize| start * len..(start + count) * len;
        out.local_perturbations
            .extend_from_slice(&data.local_perturbations[span(4)]);
        out.local_adjustments
            .extend_from_slice(&data.local_adjustments[span(8)]);
        out.local_joints
            .extend_from_slice(&data.local_joints[span(7)]);
        out.local_readings
            .extend_from_slice(&data.local_readings[span(96)]);
        out.local_pad_bounds
            .extend_from_slice(&data.local_pad_bounds[span(24)]);
        out.local_pad_counts
            .extend_from_slice(&data.local_pad_counts[span(4)]);
        for j in start..start + count {
            let (a, b) = (
                data.local_contact_offsets[j] as usize,
                data.local_contact_offsets[j + 1] as usize,
            );
            out.local_contacts
                .extend_from_slice(&data.local_contacts[3 * a..3 * b]);
            out.local_normals
                .extend_from_slice(&data.local_normals[3 * a..3 * b]);
            out.local_contact_offsets
                .push((out.local_contacts.len() / 3) as u32);
        }
    }
    experience_build::add_blocks(&mut out);
    out
}

struct Sample {
    spread: f32,
    contacts: Vec<[f32; 3]>,
    cells: Vec<u8>,
    /// Gravity in the hand frame, from the planned hand pose (as the pipeline's frames say).
    down: Vector3<f32>,
}

impl Sample {
    fn actual(&self) -> ActualGrasp<'_> {
        ActualGrasp {
            spread: self.spread,
            contacts: &self.contacts,
            cells: &self.cells,
            down: Some(self.down),
        }
    }
}

/// Actual grasps: each database model in turn, closed with a random pose error.
fn samples(data: &experience::ArchivedExperienceData, n: usize) -> Result<Vec<Sample>> {
    let specs: Vec<String> = (0..data.stable.len()).map(|i| data.model_spec(i)).collect();
    samples_on(&specs, n)
}

/// Real frames for the query benchmark: half on the project's novel evaluation set
/// (configs/evaluation.toml: library shapes and the project's meshes, which no database
/// build sees), half on the database's own models, each closed with a random pose error.
fn evaluation_and_model_samples(
    data: &experience::ArchivedExperienceData,
    n: usize,
) -> Result<Vec<Sample>> {
    let evaluation: Vec<String> = db_tools::evaluation::evaluation_specs(
        Path::new(db_tools::evaluation::EVALUATION_SET),
        Path::new(db_tools::evaluation::EVALUATION_MESHES),
    )?
    .into_iter()
    .map(|o| o.spec)
    .collect();
    let mut out = samples_on(&evaluation, n / 2)?;
    out.extend(samples(data, n - n / 2)?);
    Ok(out)
}

/// Actual grasps: each object of `specs` in turn, closed with a random pose error.
fn samples_on(specs: &[String], n: usize) -> Result<Vec<Sample>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let dir = world::default_objects_dir();
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let item = load_object(&specs[i % specs.len()], &dir)?;
        let grasp = item.grasp(None)?.to_pose()?;
        let error = PoseError::sample_paper_ranges(&mut rng);
        let sim = SimWorld::of_item(&item, error);
        if let Ok(o) = sim.execute(&grasp.hand_in_object, grasp.spread) {
            out.push(Sample {
                spread: o.joints.spread,
                contacts: o
                    .tactile
                    .contacts
                    .iter()
                    .map(|c| c.position.coords.into())
                    .collect(),
                cells: o.tactile.contacts.iter().map(|c| c.cell as u8).collect(),
                // Objects stand upright in their frame: the hand's tilt to gravity is its
                // tilt in the object frame (the pose error turns about the vertical only).
                down: grasp
                    .hand_in_object
                    .rotation
                    .inverse_transform_vector(&-Vector3::z()),
            });
        }
    }
    Ok(out)
}

#[derive(Serialize)]
struct SizeResult {
    scale: f64,
    stable_grasps: usize,
    local_entries: usize,
    reference: Percentiles,
    /// Per query the fastest of its runs: the query's own cost.
    fast: Percentiles,
    /// Per query the median of its runs: with the machine's noise.
    fast_median_of_runs: Percentiles,
    /// Per query the fastest run on two threads (`QuerySettings::threads`).
    fast_two_threads: Percentiles,
    /// Reference p50 over the fast path's median-run p50 (the reference runs once per query).
    speedup_p50: f64,
    /// Queries whose fast-path result differed in anything from the exhaustive search's
    /// (every query) or the plain reference's (every n-th): must be 0.
    mismatches: usize,
}

#[derive(Serialize)]
struct QueryReport {
    #[serde(flatten)]
    stamp: report::Stamp,
    settings: QuerySettings,
    queries: usize,
    reference_every: usize,
    sizes: Vec<SizeResult>,
}

/// Timed runs per query.
const RUNS_PER_QUERY: usize = 5;

pub fn run(db_path: &Path, out: &Path, queries: usize, reference_every: usize) -> Result<()> {
    let db =
        ExperienceDb::open(db_path).with_context(|| format!("opening {}", db_path.display()))?;
    let full: ExperienceData = rkyv::deserialize::<ExperienceData, rkyv::rancor::Error>(db.data())?;
    let samples = evaluation_and_model_samples(db.data(), queries)?;
    drop(db);
    let settings = QuerySettings::default();
    let threaded = QuerySettings {
        threads: 2,
        ..settings
    };
    let scratch = std::env::temp_dir().join(format!("tgrasp-bench-query-{}", std::process::id()));
    std::fs::create_dir_all(&scratch)?;
    let mut sizes = Vec::new();
    for (scale, content) in [
        (0.25, subset(&full, 4)),
        (0.5, subset(&full, 2)),
        (1.0, full.clone()),
        (4.0, crate::db_open::scaled(&full, 4)),
    ] {
        let path = scratch.join(format!("x{scale}.rkyv"));
        experience::write_database(&content, &path)?;
        drop(content);
        let db = ExperienceDb::open(&path)?;
        let q = ExperienceQuery::new(db.data(), settings);
        let q2 = ExperienceQuery::new(db.data(), threaded);
        // Every page mapped in, as in the running experience_query process (it prefaults
        // the database at start).
        db.prefault();
        // Each query five times. The fastest run is the query's own cost; the others carry
        // whatever the shared machine's neighbours did meanwhile (bursts of 10-30% here).
        // Both are reported. Then on two threads, beside.
        let fastest_and_median = |q: &ExperienceQuery, actual: &ActualGrasp| {
            let mut times: Vec<std::time::Duration> = (0..RUNS_PER_QUERY)
                .map(|_| {
                    let t = Instant::now();
                    std::hint::black_box(q.query(actual));
                    t.elapsed()
                })
                .collect();
            times.sort();
            (times[0], times[RUNS_PER_QUERY / 2])
        };
        let (mut fast, mut fast_median, mut fast_threaded) = (Vec::new(), Vec::new(), Vec::new());
        for s in &samples {
            let (fastest, median) = fastest_and_median(&q, &s.actual());
            fast.push(fastest);
            fast_median.push(median);
            fast_threaded.push(fastest_and_median(&q2, &s.actual()).0);
        }
        // Every query against the exhaustive search (every distance, no bound), on both
        // cores now that the timing is done: the whole result must be the same.
        let mismatches = std::sync::atomic::AtomicUsize::new(0);
        std::thread::scope(|scope| {
            for half in samples.chunks(samples.len().div_ceil(2).max(1)) {
                let (q, mismatches) = (&q, &mismatches);
                scope.spawn(move || {
                    for s in half {
                        let (f, e) = (q.query(&s.actual()), q.query_exhaustive(&s.actual()));
                        if f != e {
                            mismatches.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                            eprintln!("mismatch: exhaustive {e:?}\n fast {f:?}");
                        }
                    }
                });
            }
        });
        let mismatches = mismatches.into_inner();
        // And the plain loops of Eq. 1 on every n-th, timed.
        let mut reference = Vec::new();
        let mut reference_mismatches = 0;
        for s in samples.iter().step_by(reference_every.max(1)) {
            let t = Instant::now();
            let r = q.query_reference(&s.actual());
            reference.push(t.elapsed());
            reference_mismatches += (r != q.query(&s.actual())) as usize;
        }
        let (r, f) = (report::percentiles(&reference), report::percentiles(&fast));
        let fm = report::percentiles(&fast_median);
        let ft = report::percentiles(&fast_threaded);
        eprintln!(
            "{scale}x: reference p50 {:.0} us, fast p50 {:.0} p99 {:.0} max {:.0} us (median of runs: p50 {:.0} p99 {:.0}; 2 threads p50 {:.0} p99 {:.0}), {mismatches} + {reference_mismatches} mismatches",
            r.p50_us, f.p50_us, f.p99_us, f.max_us, fm.p50_us, fm.p99_us, ft.p50_us, ft.p99_us
        );
        sizes.push(SizeResult {
            scale,
            stable_grasps: db.data().stable.len(),
            local_entries: db.data().entry_count(),
            reference: r,
            fast: f,
            fast_median_of_runs: fm,
            fast_two_threads: ft,
            // The reference runs once per query: compare it with the fast path's median run.
            speedup_p50: r.p50_us / fm.p50_us,
            mismatches: mismatches + reference_mismatches,
        });
    }
    std::fs::remove_dir_all(&scratch)?;
    let report = QueryReport {
        stamp: report::Stamp::now("query"),
        settings,
        queries: samples.len(),
        reference_every,
        sizes,
    };
    let mut md = format!(
        "### Query latency (Algorithm 1, one core)\n\n{}; {} real frames (half on the novel evaluation set, half on the database's models; random pose errors; the hand pose's gravity as the pipeline gives it), each timed {} times: the fastest run, and the median run; every one checked against the exhaustive search, the plain reference timed on every {}th; k = {}, {} best entries\n\n\
         | size | stable grasps | entries | reference p50 / p99 | fast p50 / p99 / max | speed-up (p50, median run) | mismatches | fast p50 / p99, median run | 2 threads p50 / p99 |\n|---|---|---|---|---|---|---|---|---|\n",
        report.stamp.provenance(), report.queries, RUNS_PER_QUERY, reference_every, settings.k, settings.best_entries
    );
    for s in &report.sizes {
        md += &format!(
            "| {}x | {} | {} | {:.0} / {:.0} us | {:.0} / {:.0} / {:.0} us | {:.1}x | {} | {:.0} / {:.0} us | {:.0} / {:.0} us |\n",
            s.scale,
            s.stable_grasps,
            s.local_entries,
            s.reference.p50_us,
            s.reference.p99_us,
            s.fast.p50_us,
            s.fast.p99_us,
            s.fast.max_us,
            s.speedup_p50,
            s.mismatches,
            s.fast_median_of_runs.p50_us,
            s.fast_median_of_runs.p99_us,
            s.fast_two_threads.p50_us,
            s.fast_two_threads.p99_us
        );
    }
    let line = |name: &str, pick: fn(&SizeResult) -> f64| {
        (
            name.to_string(),
            report
                .sizes
                .iter()
                .map(|s| (s.scale, pick(s)))
                .collect::<Vec<_>>(),
        )
    };
    crate::plot::lines(
        &out.join("query.svg"),
        "Query latency versus database size (one core)",
        ("database size (x the default)", "latency (us)"),
        &[
            line("fast p50", |s| s.fast.p50_us),
            line("fast p99", |s| s.fast.p99_us),
            line("reference p50", |s| s.reference.p50_us),
            line("reference p99", |s| s.reference.p99_us),
        ],
    )?;
    md += "\n![query latency versus database size](query.svg)\n";
    report::write(out, "query", &report, &md)
}

/// Fast path only, per query: time, decision and what the bounds pruned (to see where the
/// time goes); or, with `tightness`, how close each level's bounds come to the distances.
pub fn profile(
    db_path: &Path,
    queries: usize,
    check: bool,
    threads: usize,
    novel: bool,
    evaluation: bool,
    tightness: bool,
) -> Result<()> {
    let db = ExperienceDb::open(db_path)?;
    let samples = if novel {
        let specs = world::NOVEL_OBJECTS.map(|o| format!("novel:{o}"));
        samples_on(&specs, queries)?
    } else if evaluation {
        evaluation_and_model_samples(db.data(), queries)?
    } else {
        samples(db.data(), queries)?
    };
    let settings = QuerySettings {
        threads,
        ..QuerySettings::default()
    };
    let q = ExperienceQuery::new(db.data(), settings);
    if tightness {
        print_tightness(&q, &samples);
        return Ok(());
    }
    let mut rows = Vec::new();
    // The first pass maps the pages in; the second is measured.
    for s in samples.iter().chain(&samples) {
        let actual = s.actual();
        let mut stats = experience::query::QueryStats::default();
        let r = q.query_with_stats(&actual, &mut stats);
        if check {
            let reference = q.query_exhaustive(&actual);
            if reference != r {
                anyhow::bail!(
                    "fast path differs: reference {:?} {:?}, fast {:?} {:?}",
                    reference.chosen_stable,
                    reference.best_entries,
                    r.chosen_stable,
                    r.best_entries
                );
            }
        }
        // The fastest of five runs: this machine is shared and noisy.
        let us = (0..5)
            .map(|_| {
                let t = Instant::now();
                std::hint::black_box(q.query(&actual));
                t.elapsed().as_secs_f64() * 1e6
            })
            .fold(f64::INFINITY, f64::min);
        rows.push((us, r.decision, stats, s.contacts.len()));
    }
    let mut rows = rows.split_off(samples.len());
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    let slowest = rows.len().saturating_sub(4);
    for (us, d, st, n) in rows
        .iter()
        .step_by((rows.len() / 10).max(1))
        .chain(&rows[slowest..])
    {
        println!("{us:8.0} us {d:?} contacts {n} {st:?}");
    }
    let at = |q: f64| rows[((rows.len() - 1) as f64 * q).round() as usize].0;
    let sum = |f: &dyn Fn(&experience::query::QueryStats) -> u64| {
        rows.iter().map(|r| f(&r.2)).sum::<u64>() / rows.len() as u64
    };
    println!(
        "p50 {:.0} us, p99 {:.0} us, max {:.0} us; mean groups pruned {} / {}, blocks pruned {} / {}, entries {}, exact {}",
        at(0.5),
        at(0.99),
        at(1.0),
        sum(&|s| s.groups_pruned),
        sum(&|s| s.groups),
        sum(&|s| s.blocks_pruned),
        sum(&|s| s.blocks),
        sum(&|s| s.entries),
        sum(&|s| s.exact)
    );
    println!(
        "neighbourhoods pruned {}, abandoned {}",
        sum(&|s| s.neighbourhoods_pruned),
        sum(&|s| s.abandoned)
    );
    Ok(())
}

/// Per level of bounds, over the queries: the median of bound / nearest distance inside
/// the record, and the records an ideal search must open (bound within the bar it ends
/// with: the best entries' mean distance, or t2 when there are none) against those of them
/// holding nothing within that bar (opened in vain: a tighter bound would skip them).
fn print_tightness(q: &ExperienceQuery, samples: &[Sample]) {
    use experience::query::BoundLevel;
    let levels = [
        BoundLevel::Neighbourhood,
        BoundLevel::Group,
        BoundLevel::Block,
        BoundLevel::Entry,
    ];
    // Per level: ratios, opened, opened in vain.
    let mut totals: Vec<(Vec<f32>, usize, usize)> = vec![(Vec::new(), 0, 0); levels.len()];
    for s in samples {
        let actual = s.actual();
        let result = q.query(&actual);
        let mean_best = result.reference_distance / result.best_entries.len().max(1) as f32;
        let bar = mean_best.min(q.settings.t2);
        for t in q.bound_tightness(&actual) {
            let at = levels.iter().position(|&l| l == t.level).unwrap_or(0);
            let total = &mut totals[at];
            if t.nearest.is_finite() && t.nearest > 0.0 {
                total.0.push(t.bound / t.nearest);
            }
            if t.bound <= bar {
                total.1 += 1;
                total.2 += (t.nearest > bar) as usize;
            }
        }
    }
    println!("| level | median bound / nearest distance | opened a query | of them in vain |");
    println!("|---|---|---|---|");
    for (level, (mut ratios, opened, vain)) in levels.iter().zip(totals) {
        ratios.sort_by(f32::total_cmp);
        let median = ratios.get(ratios.len() / 2).copied().unwrap_or(f32::NAN);
        let per_query = |n: usize| n as f64 / samples.len().max(1) as f64;
        println!(
            "| {level:?} | {median:.2} | {:.0} | {:.0} |",
            per_query(opened),
            per_query(vain)
        );
    }
}
