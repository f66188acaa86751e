//! The hand executor's side of the pipeline: a hand for each trial set-up, and the trial
//! loop (`trial::TrialLoop`) run over the messages the process receives. It alone receives
//! the trial's truth (`TrialSetup`: the pose error), and only to make the simulated hand.

use ipc::{
    Adjustment, AdjustmentLimits, ExplorationResult, FailReason, GraspCommand, MessageError,
    StabilityVerdict, TactileFrame, TrialReport, TrialSetup,
};
use trial::{Hand, LoopSettings, Step, TrialLoop, TrialRecord};

/// What the executor sends out. A frame is 1.7 kB; they are few (one per attempt), so the
/// enum stays flat rather than boxing it.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Outgoing {
    Frame(TactileFrame),
    /// What the exploration of the local geometry felt (boxed: 25 kB).
    Exploration(Box<ExplorationResult>),
    Report(TrialReport),
}

/// Makes the hand of a trial (None: an object it does not know).
pub type HandFactory<H> = Box<dyn FnMut(&TrialSetup) -> Option<H>>;

/// Messages the executor refused, by kind: each one logged, none acted on.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Rejections {
    pub setups: u64,
    pub commands: u64,
    pub verdicts: u64,
    /// Adjustments that were malformed or outside the envelope: never applied.
    pub adjustments: u64,
}

impl Rejections {
    pub fn total(&self) -> u64 {
        self.setups + self.commands + self.verdicts + self.adjustments
    }
}

/// The executor: makes a hand for each trial and runs the trial loop on it.
pub struct Executor<H: Hand> {
    make_hand: HandFactory<H>,
    pub settings: LoopSettings,
    /// The largest adjustment the hand will make; anything larger is refused.
    pub limits: AdjustmentLimits,
    trial: Option<TrialLoop<H>>,
    /// The last trial that ended, so that its set-up sent again (the runner re-sends until
    /// it hears the report) does not run it twice.
    finished: Option<(u32, TrialReport)>,
    pub rejected: Rejections,
}

fn refuse(what: &str, e: &MessageError) {
    tracing::warn!("hand_executor: refused a {what}: {e}");
}

impl<H: Hand> std::fmt::Debug for Executor<H> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Executor")
            .field("settings", &self.settings)
            .field("trial", &self.trial.as_ref().map(|t| t.trial()))
            .finish()
    }
}

impl<H: Hand> Executor<H> {
    /// `make_hand` gives the hand for a trial (for the simulation: the world with the trial's
    /// object and pose error), or None for an object it does not know.
    pub fn new(
        make_hand: impl FnMut(&TrialSetup) -> Option<H> + 'static,
        settings: LoopSettings,
    ) -> Self {
        Executor {
            make_hand: Box::new(make_hand),
            settings,
            limits: AdjustmentLimits::HAND,
            trial: None,
            finished: None,
            rejected: Rejections::default(),
        }
    }

    fn out(&mut self, step: Step) -> Vec<Outgoing> {
        match step {
            Step::Wait => Vec::new(),
            Step::Frame(f) => vec![Outgoing::Frame(f)],
            Step::Explored(e) => vec![Outgoing::Exploration(e)],
            Step::Done(record) => {
                self.trial = None;
                let report = record.to_report(ipc::now_ns());
                self.finished = Some((report.header.trial, report));
                vec![Outgoing::Report(report)]
            }
        }
    }

    /// A trial starts (an unfinished one of another trial is abandoned). The same trial's
    /// set-up again (the runner re-sends it until it hears the report) changes nothing while
    /// it runs, and gets the report again once it is over.
    pub fn on_trial_setup(&mut self, setup: &TrialSetup) -> Vec<Outgoing> {
        if let Err(e) = setup.validate() {
            self.rejected.setups += 1;
            refuse("trial set-up", &e);
            return Vec::new();
        }
        let trial = setup.header.trial;
        if self.trial.as_ref().is_some_and(|t| t.trial() == trial) {
            return Vec::new();
        }
        if let Some((_, report)) = self.finished.filter(|(t, _)| *t == trial) {
            return vec![Outgoing::Report(report)];
        }
        let start = setup.start();
        match (self.make_hand)(setup) {
            Some(hand) => {
                self.trial = Some(TrialLoop::new(&start, hand, self.settings));
                Vec::new()
            }
            None => {
                self.trial = None;
                let record = TrialRecord {
                    trial: start.header.trial,
                    object: start.object,
                    adjust: start.adjust != 0,
                    adjustments: 0,
                    reason: FailReason::UnknownObject,
                    hold: None,
                    attempts: Vec::new(),
                };
                let report = record.to_report(ipc::now_ns());
                self.finished = Some((trial, report));
                vec![Outgoing::Report(report)]
            }
        }
    }

    fn step(&mut self, f: impl FnOnce(&mut TrialLoop<H>) -> Step) -> Vec<Outgoing> {
        match self.trial.as_mut() {
            Some(t) => {
                let step = f(t);
                self.out(step)
            }
            None => Vec::new(),
        }
    }

    pub fn on_command(&mut self, command: &GraspCommand) -> Vec<Outgoing> {
        if let Err(e) = command.validate() {
            self.rejected.commands += 1;
            refuse("grasp command", &e);
            return Vec::new();
        }
        self.step(|t| t.on_command(command, ipc::now_ns()))
    }

    pub fn on_verdict(&mut self, verdict: &StabilityVerdict) -> Vec<Outgoing> {
        if let Err(e) = verdict.validate() {
            self.rejected.verdicts += 1;
            refuse("stability verdict", &e);
            return Vec::new();
        }
        self.step(|t| t.on_verdict(verdict))
    }

    /// An answer is applied only when well-formed and within the envelope.
    pub fn on_adjustment(&mut self, answer: &Adjustment) -> Vec<Outgoing> {
        if let Err(e) = answer.validate().and_then(|()| self.limits.check(answer)) {
            self.rejected.adjustments += 1;
            refuse("adjustment", &e);
            return Vec::new();
        }
        self.step(|t| t.on_adjustment(answer, ipc::now_ns()))
    }

    /// Time passed: an overdue verdict or answer gets its frame sent again; after every retry
    /// the trial ends as `timeout`.
    pub fn on_tick(&mut self, now_ns: u64) -> Vec<Outgoing> {
        self.step(|t| t.on_tick(now_ns))
    }
}
