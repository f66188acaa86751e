//! Perception's logic. As in the paper's experiment, the objects stand at a predefined known
//! location, and perception reports that nominal pose: it does not know the injected pose
//! error: it is not in the `TrialStart` perception receives, only in the hand executor's
//! `TrialSetup`. A vision system would replace this
//! struct behind the same message.

use ipc::{Header, ObjectPoseEstimate, TrialStart};

/// Reports every object at the same nominal pose (world frame, `[x, y, z, qw, qx, qy, qz]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Perception {
    pub nominal_pose: [f32; 7],
}

impl Default for Perception {
    /// The world origin: where the simulated world puts every object before its error.
    fn default() -> Self {
        Perception {
            nominal_pose: [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        }
    }
}

impl Perception {
    pub fn on_trial_start(&self, start: &TrialStart, now_ns: u64) -> ObjectPoseEstimate {
        ObjectPoseEstimate {
            header: Header {
                sent_ns: now_ns,
                ..start.header
            },
            object: start.object,
            _reserved: 0,
            pose: self.nominal_pose,
            _pad: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reports_the_nominal_pose_for_the_trial_and_object() {
        let start = TrialStart {
            header: Header {
                trial: 5,
                attempt: 0,
                seq: 0,
                _reserved: 0,
                sent_ns: 1,
            },
            object: 3,
            adjust: 1,
        };
        let p = Perception::default().on_trial_start(&start, 9);
        assert_eq!(p.pose, [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
        assert_eq!((p.header.trial, p.object, p.header.sent_ns), (5, 3, 9));
    }
}
