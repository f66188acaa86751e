//! The trial loop with its two questions answered in-process: the same state machine the
//! hand executor drives over iceoryx2, with the judge and the advisor called directly
//! instead of over the wire.

use crate::advice::{Advisor, Judge};
use crate::hand::Hand;
use crate::record::TrialRecord;
use crate::trial_loop::{Step, TrialLoop};
use ipc::GraspCommand;

/// Runs a trial to its end: the command's guarded move and closure, then verdicts and
/// answers until the loop lifts and scores. The advisor is asked only about frames judged
/// unstable while adjustment can still go on, as the experience query process is.
pub fn run_in_process<H: Hand>(
    mut trial: TrialLoop<H>,
    command: &GraspCommand,
    judge: &mut dyn Judge,
    advisor: &mut dyn Advisor,
) -> TrialRecord {
    let mut step = trial.on_command(command, 0);
    loop {
        match step {
            Step::Done(record) => return record,
            Step::Frame(frame) => {
                let verdict = judge.judge(&frame);
                step = trial.on_verdict(&verdict);
                if step == Step::Wait {
                    step = trial.on_adjustment(&advisor.advise(&frame, &verdict), 0);
                }
                if step == Step::Wait {
                    // The answer was not for this frame (or not valid): the loop cannot go
                    // on in-process, where nothing is sent again. End it as over IPC after
                    // every retry.
                    step = trial.give_up();
                }
            }
            Step::Explored(exploration) => {
                step = trial.on_adjustment(&advisor.explored(&exploration), 0);
                if step == Step::Wait {
                    step = trial.give_up();
                }
            }
            Step::Wait => step = trial.give_up(),
        }
    }
}
