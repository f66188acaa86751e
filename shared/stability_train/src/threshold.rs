//! The decision levels: the lowest threshold at which "stable" reaches its target precision,
//! and the highest level below which "unstable" reaches its own.

/// The decisions sorted (`descending` or not), and at the last of each run of equal ones:
/// that decision, the grasps up to it, and how many of them are stable. A level between
/// two equal decisions would split grasps the classifier cannot tell apart.
fn running_counts(decisions: &[f32], truth: &[bool], descending: bool) -> Vec<(f32, usize, usize)> {
    let mut order: Vec<usize> = (0..decisions.len()).collect();
    order.sort_by(|&a, &b| {
        let ascending = decisions[a].total_cmp(&decisions[b]);
        if descending {
            ascending.reverse()
        } else {
            ascending
        }
    });
    let mut stable = 0usize;
    let mut out = Vec::new();
    for (k, &i) in order.iter().enumerate() {
        stable += truth[i] as usize;
        if order
            .get(k + 1)
            .is_some_and(|&j| decisions[j] == decisions[i])
        {
            continue;
        }
        out.push((decisions[i], k + 1, stable));
    }
    out
}

/// Grasps a level must have on its side, so that one lucky grasp does not set it.
const MIN_GRASPS_FOR_A_LEVEL: usize = 10;

/// The lowest threshold at which the precision of "stable" reaches `target` (the highest
/// precision's when none does).
pub(crate) fn threshold_for_precision(decisions: &[f32], truth: &[bool], target: f64) -> f32 {
    let mut best_reaching: Option<f32> = None;
    let mut best_precision = (f64::NEG_INFINITY, f32::INFINITY);
    for (d, judged, stable) in running_counts(decisions, truth, true) {
        if judged < MIN_GRASPS_FOR_A_LEVEL {
            continue;
        }
        let precision = stable as f64 / judged as f64;
        if precision >= target {
            best_reaching = Some(d);
        }
        if precision > best_precision.0 {
            best_precision = (precision, d);
        }
    }
    best_reaching.unwrap_or(best_precision.1)
}

/// The highest decision at or below which the share of truly unstable grasps reaches
/// `target` (ten grasps at least; the lowest decision when no such level exists, so that
/// almost nothing is "confidently unstable"), never above `threshold`.
pub(crate) fn unstable_level_for_precision(
    decisions: &[f32],
    truth: &[bool],
    target: f64,
    threshold: f32,
) -> f32 {
    let counts = running_counts(decisions, truth, false);
    let mut level = counts.first().map_or(f32::NEG_INFINITY, |c| c.0);
    for (d, judged, stable) in counts {
        if judged >= MIN_GRASPS_FOR_A_LEVEL && (judged - stable) as f64 / judged as f64 >= target {
            level = d;
        }
    }
    level.min(threshold)
}

#[cfg(test)]
mod tests {
    use super::unstable_level_for_precision;

    #[test]
    fn the_confidently_unstable_level_is_the_highest_reaching_the_target() {
        // Twenty unstable grasps at -3.0 to -1.1, then alternating from -1.0, stable first.
        let mut decisions: Vec<f32> = (0..20).map(|k| -3.0 + 0.1 * k as f32).collect();
        let mut truth = vec![false; 20];
        for k in 0..10 {
            decisions.push(-1.0 + 0.1 * k as f32);
            truth.push(k % 2 == 0);
        }
        // At -0.9: 21 of 22 unstable (0.955); at -0.7: 22 of 24 (0.917).
        let level = unstable_level_for_precision(&decisions, &truth, 0.95, 1.0);
        assert!((level + 0.9).abs() < 1e-6, "{level}");
        // Never above the threshold of "stable".
        assert_eq!(
            unstable_level_for_precision(&decisions, &truth, 0.95, -2.0),
            -2.0
        );
        // No level reaches it: only the lowest decision.
        let all_stable = vec![true; decisions.len()];
        assert_eq!(
            unstable_level_for_precision(&decisions, &all_stable, 0.95, 1.0),
            -3.0
        );
    }
}
