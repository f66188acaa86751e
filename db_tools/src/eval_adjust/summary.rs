//! The figures over a set of trials: scores, decisions, residuals, force closure, times.

use ipc::AttemptDecision;
use serde::Serialize;
use std::collections::BTreeMap;
use trial::Breakdown;

use super::Trial;

#[derive(Serialize, Default, Debug)]
pub struct Summary {
    pub trials: usize,
    pub blocked: usize,
    pub first_decisions: BTreeMap<String, usize>,
    pub median_residual_before_mm: f32,
    pub median_residual_before_deg: f32,
    pub median_residual_after_one_mm: f32,
    pub median_residual_after_one_deg: f32,
    pub adjusted_trials: usize,
    pub force_closure_before: f32,
    pub force_closure_after_one: f32,
    /// Truly unstable first grasps (the simulated truth, whoever judged).
    pub unstable_at_start: usize,
    pub unstable_reaching_force_closure_within_cap: f32,
    /// Of the unstable starts that did not reach force closure: how their loop ended.
    pub unstable_failures: BTreeMap<String, usize>,
    /// Attempts (with adjustment) the judge called unstable, and the share of them that
    /// found no similar experience (farther than t2 from all of it: lifted as it was, or
    /// explored).
    pub unstable_verdicts: usize,
    pub no_similar_experience_share: f32,
    /// Trials whose first grasp the judge called unstable, and the share of them that ended
    /// held (score above 0) within the cap of adjustments.
    pub unstable_first_verdicts: usize,
    pub unstable_first_held_within_cap: f32,
    pub mean_adjustments: f32,
    pub score: f32,
    pub score_without_adjustment: f32,
    pub breakdown: Breakdown,
    pub breakdown_without_adjustment: Breakdown,
    pub query_p50_us: f64,
    pub query_max_us: f64,
    /// Trials whose adjusted run took the local-geometry path (explored, then planned or not).
    pub local_geometry_trials: usize,
    /// ... of which a grasp was planned on the patches and applied.
    pub local_geometry_planned: usize,
    /// Of the trials that took the path: the share whose final grasp is in force closure
    /// (the simulated truth), and the same trials' share without adjustment (doing nothing).
    pub local_geometry_final_force_closure: f32,
    pub local_geometry_final_force_closure_doing_nothing: f32,
    /// Scores of the trials that took the path, with and without adjustment.
    pub local_geometry_score: f32,
    pub local_geometry_score_doing_nothing: f32,
    /// Fitting and planning time per exploration, ms (median).
    pub local_geometry_p50_ms: f64,
}

fn median(mut v: Vec<f32>) -> f32 {
    if v.is_empty() {
        return f32::NAN;
    }
    v.sort_by(f32::total_cmp);
    v[v.len() / 2]
}

fn mean(v: impl Iterator<Item = f32>) -> f32 {
    trial::mean(v).unwrap_or(f32::NAN)
}

fn frac(n: usize, d: usize) -> f32 {
    if d == 0 {
        f32::NAN
    } else {
        n as f32 / d as f32
    }
}

pub fn summarise(trials: &[&Trial]) -> Summary {
    let mut s = Summary {
        trials: trials.len(),
        ..Default::default()
    };
    for t in trials {
        let key = t.first_decision.clone().unwrap_or_else(|| "blocked".into());
        *s.first_decisions.entry(key).or_default() += 1;
    }
    let ok: Vec<&&Trial> = trials
        .iter()
        .filter(|t| t.first_decision.is_some())
        .collect();
    s.blocked = trials.len() - ok.len();
    s.median_residual_before_mm = median(ok.iter().map(|t| t.residual_before.0).collect());
    s.median_residual_before_deg = median(ok.iter().map(|t| t.residual_before.1).collect());
    let after: Vec<(f32, f32)> = ok.iter().filter_map(|t| t.residual_after_one).collect();
    s.adjusted_trials = after.len();
    s.median_residual_after_one_mm = median(after.iter().map(|r| r.0).collect());
    s.median_residual_after_one_deg = median(after.iter().map(|r| r.1).collect());
    s.force_closure_before = frac(
        ok.iter().filter(|t| t.force_closure_before).count(),
        ok.len(),
    );
    s.force_closure_after_one = frac(
        ok.iter()
            .filter(|t| t.force_closure_after_one.unwrap_or(t.force_closure_before))
            .count(),
        ok.len(),
    );
    let unstable: Vec<&&&Trial> = ok.iter().filter(|t| !t.stable_before).collect();
    s.unstable_at_start = unstable.len();
    s.unstable_reaching_force_closure_within_cap = frac(
        unstable
            .iter()
            .filter(|t| t.force_closure_within_cap)
            .count(),
        unstable.len(),
    );
    for t in unstable.iter().filter(|t| !t.force_closure_within_cap) {
        let why = trial::Ending::of(&t.trace).heading().to_string();
        *s.unstable_failures.entry(why).or_default() += 1;
    }
    let far = [
        AttemptDecision::NoSimilarExperience,
        AttemptDecision::LocalGeometry,
        AttemptDecision::NoLocalPlan,
    ];
    let unstable_attempts = trials
        .iter()
        .flat_map(|t| &t.trace.attempts)
        .filter(|a| a.stable == Some(false));
    let (mut verdicts, mut far_off) = (0, 0);
    for a in unstable_attempts {
        verdicts += 1;
        if AttemptDecision::from_name(&a.decision).is_some_and(|d| far.contains(&d)) {
            far_off += 1;
        }
    }
    s.unstable_verdicts = verdicts;
    s.no_similar_experience_share = frac(far_off, verdicts);
    let unstable_first: Vec<&&Trial> = trials
        .iter()
        .filter(|t| {
            t.trace
                .attempts
                .first()
                .is_some_and(|a| a.stable == Some(false))
        })
        .collect();
    s.unstable_first_verdicts = unstable_first.len();
    s.unstable_first_held_within_cap = frac(
        unstable_first.iter().filter(|t| t.score > 0.0).count(),
        unstable_first.len(),
    );
    s.mean_adjustments = mean(trials.iter().map(|t| t.adjustments as f32));
    s.score = mean(trials.iter().map(|t| t.score));
    s.score_without_adjustment = mean(trials.iter().map(|t| t.score_without_adjustment));
    s.breakdown = Breakdown::of(trials.iter().map(|t| &t.trace));
    s.breakdown_without_adjustment =
        Breakdown::of(trials.iter().map(|t| &t.trace_without_adjustment));
    let mut q: Vec<f64> = trials
        .iter()
        .flat_map(|t| t.query_us.iter().copied())
        .collect();
    q.sort_by(f64::total_cmp);
    s.query_p50_us = q.get(q.len() / 2).copied().unwrap_or(f64::NAN);
    let took = |t: &&&Trial| t.trace.attempts.iter().any(|a| a.local_geometry.is_some());
    let local: Vec<&&Trial> = trials.iter().filter(took).collect();
    s.local_geometry_trials = local.len();
    s.local_geometry_planned = local
        .iter()
        .filter(|t| {
            t.trace.attempts.iter().any(|a| {
                AttemptDecision::from_name(&a.decision) == Some(AttemptDecision::LocalGeometry)
            })
        })
        .count();
    let fc = |t: &trial::TrialTrace| t.outcome.force_closure == Some(true);
    s.local_geometry_final_force_closure =
        frac(local.iter().filter(|t| fc(&t.trace)).count(), local.len());
    s.local_geometry_final_force_closure_doing_nothing = frac(
        local
            .iter()
            .filter(|t| fc(&t.trace_without_adjustment))
            .count(),
        local.len(),
    );
    s.local_geometry_score = mean(local.iter().map(|t| t.score));
    s.local_geometry_score_doing_nothing = mean(local.iter().map(|t| t.score_without_adjustment));
    let mut lm: Vec<f64> = trials
        .iter()
        .flat_map(|t| t.local_geometry_ms.iter().copied())
        .collect();
    lm.sort_by(f64::total_cmp);
    s.local_geometry_p50_ms = lm.get(lm.len() / 2).copied().unwrap_or(f64::NAN);
    s.query_max_us = q.last().copied().unwrap_or(f64::NAN);
    s
}
