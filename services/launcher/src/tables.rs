//! The experiment's tables from its results: Table I (Markdown and JSON), Fig. 7 (SVG) and
//! the breakdown of how trials ended (Markdown and JSON).

use crate::experiment::TrialResult;
use anyhow::Result;
use config::ExperimentConfig;
use serde::Serialize;
use std::path::Path;
use trial::{AdjustmentGain, Breakdown, Ending};

/// An object's short name in the tables.
fn short_name(spec: &str) -> String {
    spec.trim_start_matches("novel:").to_string()
}

fn of_object(
    results: &[TrialResult],
    object: usize,
    adjust: bool,
) -> impl Iterator<Item = &TrialResult> {
    results
        .iter()
        .filter(move |r| r.plan.object == object as u32 && r.plan.adjust == adjust)
}

#[derive(Serialize)]
struct Row {
    object: String,
    grasps: usize,
    lift_up: usize,
    #[serde(flatten)]
    gain: AdjustmentGain,
    /// Trials (with adjustment) that took the local-geometry path: far from all experience,
    /// the hand explored (and adjusted when a grasp could be planned on the patches).
    local_geometry: usize,
    /// ... of which the planned grasp was applied.
    local_geometry_planned: usize,
}

/// Table I (Markdown and JSON) and Fig. 7 (SVG).
pub fn write_table1(results: &[TrialResult], config: &ExperimentConfig, out: &Path) -> Result<()> {
    let rows: Vec<Row> = config
        .objects
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let with: Vec<&TrialResult> = of_object(results, i, true).collect();
            let without: Vec<&TrialResult> = of_object(results, i, false).collect();
            // Mean score per grasp, as the paper's Table I gives it.
            let scores = |rs: &[&TrialResult]| rs.iter().map(|r| r.score).collect::<Vec<_>>();
            let adjustments: Vec<f32> = with.iter().map(|r| r.adjustments as f32).collect();
            Row {
                object: short_name(name),
                grasps: with.len(),
                lift_up: with.iter().filter(|r| r.outcome.lifted).count(),
                gain: AdjustmentGain::of(&scores(&with), &scores(&without), &adjustments),
                local_geometry: with
                    .iter()
                    .filter(|r| r.attempts.iter().any(|a| a.local_geometry.is_some()))
                    .count(),
                local_geometry_planned: with
                    .iter()
                    .filter(|r| r.attempts.iter().any(|a| a.decision == "local_geometry"))
                    .count(),
            }
        })
        .collect();
    std::fs::write(
        out.join("table1.json"),
        serde_json::to_string_pretty(&rows)? + "\n",
    )?;
    let mut md = String::from("| Object | # of grasps | Avg. # adj. | Lift-up | Score (95% CI) | Score without adjustment (95% CI) | Local geometry (planned) |\n|---|---|---|---|---|---|---|\n");
    for r in &rows {
        md += &format!(
            "| {} | {} | {:.1} | {} | {} | {} ({}) |\n",
            r.object,
            r.grasps,
            r.gain.adjustments_mean,
            r.lift_up,
            r.gain.markdown_cells(),
            r.local_geometry,
            r.local_geometry_planned
        );
    }
    std::fs::write(out.join("table1.md"), md)?;
    std::fs::write(out.join("fig7.svg"), fig7(&rows))?;
    Ok(())
}

/// Fig. 7: bars per object, with (blue) and without (red) adjustment, with their 95%
/// intervals as error bars.
fn fig7(rows: &[Row]) -> String {
    let (w, h, pad) = (120.0 * rows.len() as f32 + 80.0, 320.0f32, 40.0f32);
    let top = 1.0f32;
    let y = |v: f32| h - pad - (h - 2.0 * pad) * v / top;
    let mut svg = format!("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<text x=\"{pad}\" y=\"20\">Mean score per object: with adjustment (blue), without (red), 95% intervals</text>\n<line x1=\"{pad}\" y1=\"{0}\" x2=\"{1}\" y2=\"{0}\" stroke=\"black\"/>\n", h - pad, w - 20.0);
    for (i, r) in rows.iter().enumerate() {
        let x = pad + 20.0 + 120.0 * i as f32;
        for (k, (v, [lo, hi], colour)) in [
            (r.gain.score, r.gain.score_ci95, "#2b6cb0"),
            (
                r.gain.score_without_adjustment,
                r.gain.score_without_adjustment_ci95,
                "#c53030",
            ),
        ]
        .into_iter()
        .enumerate()
        {
            let bx = x + 40.0 * k as f32;
            let mid = bx + 17.0;
            svg += &format!("<rect x=\"{bx}\" y=\"{:.1}\" width=\"34\" height=\"{:.1}\" fill=\"{colour}\"/>\n<text x=\"{:.1}\" y=\"{:.1}\">{v:.2}</text>\n", y(v), h - pad - y(v), bx + 4.0, y(hi) - 4.0);
            svg += &format!("<path d=\"M{:.1} {:.1} H{:.1} M{mid:.1} {:.1} V{:.1} M{:.1} {:.1} H{:.1}\" stroke=\"black\" fill=\"none\"/>\n", mid - 5.0, y(hi), mid + 5.0, y(hi), y(lo), mid - 5.0, y(lo), mid + 5.0);
        }
        svg += &format!(
            "<text x=\"{x}\" y=\"{:.1}\">{}</text>\n",
            h - pad + 16.0,
            r.object
        );
    }
    svg + "</svg>\n"
}

#[derive(Serialize)]
struct BreakdownRow {
    object: String,
    adjustment: bool,
    #[serde(flatten)]
    breakdown: Breakdown,
}

fn cell(b: &Breakdown, e: Ending) -> String {
    let c = b.count(e);
    match e {
        _ if c.trials == 0 => "0".into(),
        Ending::JudgedStableHeld | Ending::JudgedStableFailed => c.trials.to_string(),
        _ => format!("{} ({} held)", c.trials, c.held),
    }
}

fn share(v: Option<f32>) -> String {
    v.map_or("-".into(), |v| format!("{v:.2}"))
}

/// The breakdown: per object (and all), with and without adjustment, how the trials ended,
/// and the stability verdict's precision and recall against the final outcome.
pub fn write_breakdown(
    results: &[TrialResult],
    config: &ExperimentConfig,
    out: &Path,
) -> Result<()> {
    let mut rows = Vec::new();
    for adjust in [true, false] {
        for (i, name) in config.objects.iter().enumerate() {
            let traces: Vec<_> = of_object(results, i, adjust).map(|r| r.trace()).collect();
            rows.push(BreakdownRow {
                object: short_name(name),
                adjustment: adjust,
                breakdown: Breakdown::of(&traces),
            });
        }
        let traces: Vec<_> = results
            .iter()
            .filter(|r| r.plan.adjust == adjust)
            .map(|r| r.trace())
            .collect();
        rows.push(BreakdownRow {
            object: "all".into(),
            adjustment: adjust,
            breakdown: Breakdown::of(&traces),
        });
    }
    std::fs::write(
        out.join("breakdown.json"),
        serde_json::to_string_pretty(&rows)? + "\n",
    )?;
    let mut md = String::from("| Object | Adjustment | Trials | Score |");
    for e in Ending::ALL {
        md += &format!(" {} |", e.heading());
    }
    md += " Verdict precision | Verdict recall | Moved during (closure / squeeze / lift / shake) | Dropped at (lift / shake) |\n|---|---|---|---|";
    md += &"---|".repeat(Ending::ALL.len() + 4);
    md += "\n";
    for r in &rows {
        let b = &r.breakdown;
        md += &format!(
            "| {} | {} | {} | {:.2} |",
            r.object,
            if r.adjustment { "with" } else { "without" },
            b.trials,
            b.mean_score
        );
        for e in Ending::ALL {
            md += &format!(" {} |", cell(b, e));
        }
        let count =
            |m: &std::collections::BTreeMap<String, usize>, k: &str| m.get(k).copied().unwrap_or(0);
        md += &format!(
            " {} | {} | {} / {} / {} / {} | {} / {} |\n",
            share(b.verdict_precision),
            share(b.verdict_recall),
            count(&b.moved_during, "closure"),
            count(&b.moved_during, "squeeze"),
            count(&b.moved_during, "lift"),
            count(&b.moved_during, "shake"),
            count(&b.dropped_at, "lift"),
            count(&b.dropped_at, "shake"),
        );
    }
    std::fs::write(out.join("breakdown.md"), md)?;
    Ok(())
}
