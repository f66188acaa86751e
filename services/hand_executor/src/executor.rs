//! The hand executor's side of the pipeline: a hand for each trial set-up, and the trial
//! loop (`trial::TrialLoop`) run over the messages the process receives. It alone receives
//! the trial's truth (`TrialSetup`: the pose error), and only to make the simulated hand.

use ipc::{
    Adjustment, ExplorationResult, FailReason, GraspCommand, StabilityVerdict, TactileFrame,
    TrialReport, TrialSetup, TrialStart,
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

/// The executor: makes a hand for each trial and runs the trial loop on it.
pub struct Executor<H: Hand> {
    make_hand: HandFactory<H>,
    pub settings: LoopSettings,
    trial: Option<TrialLoop<H>>,
}

impl<H: Hand> std::fmt::Debug for Executor<H> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Executor")
            .field("settings", &self.settings)
            .field("trial", &self.trial.as_ref().map(|t| t.trial()))
            .finish()
    }
}

/// The part of a set-up that the trial loop (and every other process) may see.
pub fn trial_start(setup: &TrialSetup) -> TrialStart {
    TrialStart {
        header: setup.header,
        object: setup.object,
        adjust: setup.adjust,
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
            trial: None,
        }
    }

    fn out(&mut self, step: Step) -> Vec<Outgoing> {
        match step {
            Step::Wait => Vec::new(),
            Step::Frame(f) => vec![Outgoing::Frame(f)],
            Step::Explored(e) => vec![Outgoing::Exploration(e)],
            Step::Done(record) => {
                self.trial = None;
                vec![Outgoing::Report(record.to_report(ipc::now_ns()))]
            }
        }
    }

    /// A trial starts (an unfinished one is abandoned).
    pub fn on_trial_setup(&mut self, setup: &TrialSetup) -> Vec<Outgoing> {
        let start = trial_start(setup);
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
                vec![Outgoing::Report(record.to_report(ipc::now_ns()))]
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
        self.step(|t| t.on_command(command, ipc::now_ns()))
    }

    pub fn on_verdict(&mut self, verdict: &StabilityVerdict) -> Vec<Outgoing> {
        self.step(|t| t.on_verdict(verdict))
    }

    pub fn on_adjustment(&mut self, answer: &Adjustment) -> Vec<Outgoing> {
        self.step(|t| t.on_adjustment(answer, ipc::now_ns()))
    }

    /// Time passed: an overdue verdict or answer gets its frame sent again; after every retry
    /// the trial ends as `timeout`.
    pub fn on_tick(&mut self, now_ns: u64) -> Vec<Outgoing> {
        self.step(|t| t.on_tick(now_ns))
    }
}
