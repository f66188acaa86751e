//! What every benchmark result carries: the machine, the commit, the date, and percentiles.

use serde::Serialize;
use std::path::Path;
use std::time::Duration;

#[derive(Serialize, Debug, Clone)]
pub struct Machine {
    pub cpu: String,
    pub cores: usize,
    pub os: String,
}

fn machine() -> Machine {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".to_string());
    Machine {
        cpu,
        cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
        os: std::env::consts::OS.to_string(),
    }
}

/// The commit the benchmark ran on (with `+dirty` when the tree has changes).
fn commit() -> String {
    let run = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let head = run(&["rev-parse", "--short=12", "HEAD"]).unwrap_or_else(|| "unknown".to_string());
    // The results and the README the benchmarks write themselves do not count.
    let dirty = run(&[
        "status",
        "--porcelain",
        "--untracked-files=no",
        "--",
        ".",
        ":!bench/results",
        ":!bench/README.md",
    ])
    .is_some_and(|s| !s.is_empty());
    if dirty {
        format!("{head}+dirty")
    } else {
        head
    }
}

fn date() -> String {
    std::process::Command::new("date")
        .args(["-u", "+%Y-%m-%dT%H:%M:%SZ"])
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default()
}

/// Percentiles of a set of timings, in microseconds, read from an HDR histogram (three
/// significant digits, so every figure is within 0.1% of the recorded value).
#[derive(Serialize, Debug, Clone, Copy)]
pub struct Percentiles {
    pub samples: usize,
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    pub mean_us: f64,
}

/// An HDR histogram of timings in nanoseconds (1 ns to an hour).
pub fn histogram(samples: &[Duration]) -> hdrhistogram::Histogram<u64> {
    let mut h = hdrhistogram::Histogram::<u64>::new_with_bounds(1, 3_600_000_000_000, 3)
        .expect("valid histogram bounds");
    for d in samples {
        h.saturating_record((d.as_nanos() as u64).max(1));
    }
    h
}

pub fn percentiles(samples: &[Duration]) -> Percentiles {
    let h = histogram(samples);
    let us = |ns: u64| ns as f64 / 1e3;
    Percentiles {
        samples: samples.len(),
        p50_us: us(h.value_at_quantile(0.5)),
        p99_us: us(h.value_at_quantile(0.99)),
        p999_us: us(h.value_at_quantile(0.999)),
        max_us: us(h.max()),
        mean_us: h.mean() / 1e3,
    }
}

/// The latency at each quantile of `QUANTILES`, in microseconds (for distribution plots).
pub fn distribution(samples: &[Duration]) -> Vec<(f64, f64)> {
    let h = histogram(samples);
    QUANTILES
        .iter()
        .map(|&q| (q, h.value_at_quantile(q) as f64 / 1e3))
        .collect()
}

/// Quantiles a distribution plot shows, spaced as the usual HDR percentile plots are.
pub const QUANTILES: [f64; 9] = [0.0, 0.5, 0.75, 0.9, 0.99, 0.999, 0.9999, 0.99999, 1.0];

/// Time a process's main thread has been on the CPU (see `pipeline_process::cpu_time`).
pub fn cpu_of(pid: u32) -> Duration {
    pipeline_process::cpu_time(pid).unwrap_or_default()
}

/// Percentile cells `p50 / p99 / p99.9 / max` for a Markdown table, in microseconds.
pub fn cells(p: &Percentiles) -> String {
    format!(
        "{} / {} / {} / {}",
        fmt_us(p.p50_us),
        fmt_us(p.p99_us),
        fmt_us(p.p999_us),
        fmt_us(p.max_us)
    )
}

/// A microsecond figure with sensible precision.
pub fn fmt_us(us: f64) -> String {
    if us < 10.0 {
        format!("{us:.2}")
    } else if us < 100.0 {
        format!("{us:.1}")
    } else {
        format!("{us:.0}")
    }
}

/// What every report starts with: which part, on what machine, at which commit, when.
/// Flattened into each report's JSON.
#[derive(Serialize, Debug, Clone)]
pub struct Stamp {
    pub part: &'static str,
    pub machine: Machine,
    pub commit: String,
    pub date: String,
}

impl Stamp {
    pub fn now(part: &'static str) -> Self {
        Stamp {
            part,
            machine: machine(),
            commit: commit(),
            date: date(),
        }
    }

    /// The header line of every Markdown table: commit, date, machine.
    pub fn provenance(&self) -> String {
        let m = &self.machine;
        format!(
            "commit `{}`, {}, {} ({} cores)",
            self.commit, self.date, m.cpu, m.cores
        )
    }
}

pub fn write(out: &Path, part: &str, json: &impl Serialize, markdown: &str) -> anyhow::Result<()> {
    std::fs::create_dir_all(out)?;
    std::fs::write(
        out.join(format!("{part}.json")),
        serde_json::to_string_pretty(json)? + "\n",
    )?;
    std::fs::write(out.join(format!("{part}.md")), markdown)?;
    eprintln!("wrote {0}/{part}.json and {0}/{part}.md", out.display());
    update_readme(out, part, markdown)
}

/// The bench README beside the results folder shows the latest tables: the part's section
/// between `<!-- part -->` and `<!-- /part -->` is replaced (when the README has one), its
/// figure links pointing into the results folder.
fn update_readme(out: &Path, part: &str, markdown: &str) -> anyhow::Result<()> {
    let Some(folder) = out.file_name().and_then(|f| f.to_str()) else {
        return Ok(());
    };
    let readme = out.join("..").join("README.md");
    let Ok(text) = std::fs::read_to_string(&readme) else {
        return Ok(());
    };
    let (open, close) = (format!("<!-- {part} -->\n"), format!("<!-- /{part} -->"));
    let (Some(a), Some(b)) = (text.find(&open), text.find(&close)) else {
        return Ok(());
    };
    if b < a {
        return Ok(());
    }
    let body = markdown.replace("](", &format!("]({folder}/"));
    let updated = format!("{}{open}{body}{}", &text[..a], &text[b..]);
    std::fs::write(&readme, updated)?;
    eprintln!("updated the {part} section of {}", readme.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn percentiles_come_from_the_histogram_within_its_precision() {
        let samples: Vec<Duration> = (1..=1000).map(Duration::from_micros).collect();
        let p = percentiles(&samples);
        assert_eq!(p.samples, 1000);
        for (got, want) in [
            (p.p50_us, 500.0),
            (p.p99_us, 990.0),
            (p.p999_us, 999.0),
            (p.max_us, 1000.0),
        ] {
            assert!((got - want).abs() <= want * 2e-3, "{got} vs {want}");
        }
        assert!((p.mean_us - 500.5).abs() < 1.0, "{}", p.mean_us);
    }

    #[test]
    fn a_run_replaces_only_its_own_readme_section() {
        let dir = std::env::temp_dir().join(format!("tgrasp-bench-readme-{}", std::process::id()));
        let out = dir.join("results");
        std::fs::create_dir_all(&out).unwrap();
        let readme = dir.join("README.md");
        std::fs::write(
            &readme,
            "intro\n<!-- hop -->\nold\n<!-- /hop -->\nmiddle\n<!-- sweep -->\nkeep\n<!-- /sweep -->\n",
        )
        .unwrap();
        update_readme(&out, "hop", "new table\n![plot](hop.svg)\n").unwrap();
        let text = std::fs::read_to_string(&readme).unwrap();
        assert_eq!(
            text,
            "intro\n<!-- hop -->\nnew table\n![plot](results/hop.svg)\n<!-- /hop -->\nmiddle\n<!-- sweep -->\nkeep\n<!-- /sweep -->\n"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
