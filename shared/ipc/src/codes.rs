//! The numbered codes the pipeline puts on the wire (u32 fields of the messages) and writes
//! into the results by name: why a trial ended below 1, what became of an attempt, where the
//! object moved or fell, which closure a frame was read in, what the experience query
//! decided. Each is declared once, as a list
//! of (variant, number, name); the conversions come from that list.

/// Declares a wire code: the enum with its numbers, `ALL` in order, `from_u32`, `name` and
/// `from_name`, all from one list.
macro_rules! wire_code {
    (
        $(#[$meta:meta])*
        pub enum $name:ident { $( $(#[$vmeta:meta])* $variant:ident = $n:literal => $text:literal, )+ }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        #[repr(u32)]
        pub enum $name { $( $(#[$vmeta])* $variant = $n, )+ }

        impl $name {
            /// Every value, in the order of their numbers.
            pub const ALL: &'static [$name] = &[ $( $name::$variant, )+ ];

            pub fn from_u32(n: u32) -> Option<Self> {
                Self::ALL.iter().copied().find(|v| *v as u32 == n)
            }

            /// The value in words, as the results files write it.
            pub fn name(self) -> &'static str {
                match self { $( $name::$variant => $text, )+ }
            }

            pub fn from_name(name: &str) -> Option<Self> {
                Self::ALL.iter().copied().find(|v| v.name() == name)
            }
        }
    };
}

wire_code! {
    /// How a trial ended, with the reason for a score below 1 in words. One enum for the
    /// whole pipeline: the executor, the runner and the results file use these numbers and
    /// names.
    pub enum FailReason {
        /// Held firmly through the squeeze, lift and shake: score 1.
        None = 0 => "none",
        /// The first guarded move could not start (the hand would start in the object or the
        /// table).
        ApproachBlocked = 1 => "approach_blocked",
        /// An adjusted guarded move could not start.
        AdjustmentBlocked = 2 => "adjustment_blocked",
        /// The hand could not close or read its pads.
        HandError = 3 => "hand_error",
        /// No verdict or answer came after every retry.
        Timeout = 4 => "timeout",
        /// The object fell during the lift.
        DroppedOnLift = 5 => "dropped_on_lift",
        /// The object fell during the shake.
        DroppedOnShake = 6 => "dropped_on_shake",
        /// Held through the shake, but not in force closure (the quasi-static 0.5).
        NotForceClosure = 7 => "not_force_closure",
        /// Held through the shake, but it moved more than the thresholds during the final
        /// closure, the squeeze, the lift or the shake (the dynamic 0.5; `MotionPhase` says
        /// when).
        MovedInHand = 8 => "moved_in_hand",
        /// The executor has no object of that index.
        UnknownObject = 9 => "unknown_object",
        /// The runner heard nothing of the trial within its timeout.
        NoReport = 10 => "no_report",
        /// The grasp planner found no grasp of the object within its budget (score 0).
        NoGraspFound = 11 => "no_grasp_found",
    }
}

wire_code! {
    /// What the grasp planner's command carries: a grasp, or the answer that there is none.
    pub enum PlanOutcome {
        /// `hand_pose` and `spread` are the grasp to make.
        Planned = 0 => "planned",
        /// No grasp found (an object the planner cannot grasp, a budget spent): the trial
        /// ends with `FailReason::NoGraspFound` instead of waiting for a command.
        NoGraspFound = 1 => "no_grasp_found",
    }
}

wire_code! {
    /// What the experience query answers (the paper's Fig. 2 and Algorithm 1).
    pub enum Decision {
        CloseEnough = 0 => "close_enough",
        Adjust = 1 => "adjust",
        /// Farther than t2 from all experience, and no grasp from local geometry either (not
        /// asked: the path is off or the verdict not confident the grasp fails; or nothing
        /// could be planned on what the hand felt): lift as it is.
        NoSimilarExperience = 2 => "no_similar_experience",
        /// Farther than t2 from all experience: explore the local geometry and send what the
        /// pads felt (`ExplorationResult`); the answer to that follows.
        Explore = 3 => "explore",
        /// An adjustment planned on the quadratic patches fitted to the explored points.
        LocalGeometry = 4 => "local_geometry",
    }
}

wire_code! {
    /// What happened to one attempt's frame: the step of the trial loop it led to.
    pub enum AttemptDecision {
        /// The stability verdict said stable: squeeze and lift.
        JudgedStable = 0 => "judged_stable",
        /// Unstable, but closer than t1 to experience: squeeze and lift.
        CloseEnough = 1 => "close_enough",
        /// Unstable: the adjustment was applied (the next attempt follows).
        Adjust = 2 => "adjust",
        /// Unstable, farther than t2 from all experience: squeeze and lift.
        NoSimilarExperience = 3 => "no_similar_experience",
        /// Unstable, but the per-trial cap on adjustments was reached: squeeze and lift.
        CapReached = 4 => "cap_reached",
        /// Unstable, but the trial runs without adjustment: squeeze and lift.
        AdjustmentOff = 5 => "adjustment_off",
        /// The verdict or the answer never came (the trial timed out).
        NoAnswer = 6 => "no_answer",
        /// Unstable, far from experience: explored, and the adjustment planned on the fitted
        /// patches was applied.
        LocalGeometry = 7 => "local_geometry",
        /// Unstable, far from experience, explored, but nothing could be planned on what was
        /// felt: the grasp made again as before, squeezed and lifted.
        NoLocalPlan = 8 => "no_local_plan",
    }
}

impl From<Decision> for AttemptDecision {
    fn from(d: Decision) -> Self {
        match d {
            Decision::CloseEnough => AttemptDecision::CloseEnough,
            Decision::Adjust => AttemptDecision::Adjust,
            Decision::NoSimilarExperience => AttemptDecision::NoSimilarExperience,
            // The loop records the exploration's outcome in place of the request.
            Decision::Explore => AttemptDecision::NoLocalPlan,
            Decision::LocalGeometry => AttemptDecision::LocalGeometry,
        }
    }
}

wire_code! {
    /// Where in the grasp's end the object moved more than the score's thresholds, or fell
    /// (`TrialReport::moved_during`, `TrialReport::dropped_at`).
    pub enum MotionPhase {
        /// It did not.
        Never = 0 => "never",
        /// The final attempt's closure to touch (the object on the table, in the world).
        Closure = 1 => "closure",
        /// The full-torque squeeze (in the hand, as from here on).
        Squeeze = 2 => "squeeze",
        Lift = 3 => "lift",
        Shake = 4 => "shake",
        /// Not measured (the quasi-static world, or a hand without a way to see the object).
        Unknown = 5 => "unknown",
    }
}

wire_code! {
    /// Which closure a tactile frame was read in.
    pub enum ClosurePhase {
        /// Each finger stopped at its first contact: the object felt where it stands. The
        /// frames the stability process and the experience query judge.
        Touch = 0 => "touch",
        /// After the full-torque squeeze.
        Squeeze = 1 => "squeeze",
    }
}
