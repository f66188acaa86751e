//! Why a region gives no patch: the fit's refusals and the local frame's, in one type
//! that both `fit` and `frame` use (so neither leans on the other for it).

/// Why a region gives no patch.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    #[error("{found} points, at least {needed} are needed to fit a quadratic patch: explore more")]
    TooFewPoints { found: usize, needed: usize },
    #[error("the points lie on a line (they spread {spread_mm:.2} mm across it, at least {needed_mm} mm needed): a patch would be made up")]
    Collinear { spread_mm: f64, needed_mm: f64 },
    #[error("no patch: {why}")]
    Degenerate { why: String },
}
