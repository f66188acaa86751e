//! The two questions the trial loop asks about a tactile frame. Over iceoryx2 the stability
//! and experience-query processes answer them; in-process any closure of the right shape
//! does (`|frame| estimate.judge(frame, now)`).

use ipc::{Adjustment, ExplorationResult, StabilityVerdict, TactileFrame};

/// "Is the grasp that produced this frame stable?"
pub trait Judge {
    fn judge(&mut self, frame: &TactileFrame) -> StabilityVerdict;
}

/// "This grasp is unstable: how should the hand move?" (Algorithm 1, or local geometry.)
pub trait Advisor {
    /// The answer to `verdict`, unstable, on `frame` (whether it is confident of that
    /// decides if exploring is worth it).
    fn advise(&mut self, frame: &TactileFrame, verdict: &StabilityVerdict) -> Adjustment;

    /// "Far from all experience, the hand explored and felt this: how should it move?"
    /// (the local-geometry path). An advisor without one answers "no similar experience".
    fn explored(&mut self, exploration: &ExplorationResult) -> Adjustment {
        Adjustment::no_local_plan(exploration)
    }
}

impl<F: FnMut(&TactileFrame) -> StabilityVerdict> Judge for F {
    fn judge(&mut self, frame: &TactileFrame) -> StabilityVerdict {
        self(frame)
    }
}

impl<F: FnMut(&TactileFrame, &StabilityVerdict) -> Adjustment> Advisor for F {
    fn advise(&mut self, frame: &TactileFrame, verdict: &StabilityVerdict) -> Adjustment {
        self(frame, verdict)
    }
}
