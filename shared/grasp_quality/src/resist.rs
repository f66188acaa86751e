//! Can the contacts resist an external wrench under force limits? A linear program over
//! the friction-cone edge magnitudes (each edge carries a unit normal force):
//! `sum_i lambda_i w_i = -w_ext`, `lambda >= 0`, `sum_{i in group g} lambda_i <= limit_g`,
//! minimising the total normal force. Solved with microlp (pure Rust simplex).

use crate::hull::Wrench;
use microlp::{ComparisonOp, OptimizationDirection, Problem, SolveOutcome};

/// What the LP found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ResistOutcome {
    /// Smallest total normal force that balances the wrench, N; None when no forces within
    /// the limits can.
    pub total_force_n: Option<f64>,
}

/// `groups[i]` is the force-limit group of `wrenches[i]`, `limits[g]` that group's limit.
pub fn resist_wrench(
    wrenches: &[Wrench],
    groups: &[usize],
    limits: &[f64],
    external: &Wrench,
) -> ResistOutcome {
    if wrenches.is_empty() {
        return ResistOutcome {
            total_force_n: (external.norm() == 0.0).then_some(0.0),
        };
    }
    let mut problem = Problem::new(OptimizationDirection::Minimize);
    let vars: Vec<_> = wrenches
        .iter()
        .map(|_| problem.add_var(1.0, (0.0, f64::INFINITY)))
        .collect();
    for row in 0..6 {
        let terms: Vec<_> = vars
            .iter()
            .zip(wrenches)
            .filter(|(_, w)| w[row] != 0.0)
            .map(|(&v, w)| (v, w[row]))
            .collect();
        problem.add_constraint(terms, ComparisonOp::Eq, -external[row]);
    }
    for (g, &limit) in limits.iter().enumerate() {
        let terms: Vec<_> = vars
            .iter()
            .zip(groups)
            .filter(|(_, &grp)| grp == g)
            .map(|(&v, _)| (v, 1.0))
            .collect();
        if !terms.is_empty() {
            problem.add_constraint(terms, ComparisonOp::Le, limit);
        }
    }
    let total_force_n = match problem.solve() {
        Ok(SolveOutcome::Solution(solution)) => Some(solution.objective()),
        _ => None,
    };
    ResistOutcome { total_force_n }
}
