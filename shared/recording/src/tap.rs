//! Watching every service of a running pipeline: one subscriber per service (no listener, so
//! no sender ever wakes the watcher), polled.

use crate::message::{Message, Service};
use ipc::{
    Adjustment, ExplorationResult, GraspCommand, ObjectPoseEstimate, StabilityVerdict,
    TactileFrame, Tap, TransportError, TrialReport, TrialSetup, TrialStart,
};

/// Subscribers to all of a pipeline's services.
#[derive(Debug)]
pub struct PipelineTap {
    trial_start: Tap<TrialStart>,
    trial_setup: Tap<TrialSetup>,
    object_pose: Tap<ObjectPoseEstimate>,
    grasp_command: Tap<GraspCommand>,
    tactile_frame: Tap<TactileFrame>,
    stability_verdict: Tap<StabilityVerdict>,
    adjustment: Tap<Adjustment>,
    exploration: Tap<ExplorationResult>,
    trial_report: Tap<TrialReport>,
    _node: iceoryx2::node::Node<ipc::Transport>,
}

impl PipelineTap {
    /// Subscribes to every service of the pipeline `prefix` (creating those that do not exist
    /// yet, as any process of the pipeline would). Messages published from now on are seen.
    pub fn open(prefix: &str) -> Result<Self, TransportError> {
        let (node, names) = ipc::open_node(prefix)?;
        Ok(PipelineTap {
            trial_start: Tap::open(&node, &names.trial_start())?,
            trial_setup: Tap::open(&node, &names.trial_setup())?,
            object_pose: Tap::open(&node, &names.object_pose())?,
            grasp_command: Tap::open(&node, &names.grasp_command())?,
            tactile_frame: Tap::open(&node, &names.tactile_frame())?,
            stability_verdict: Tap::open(&node, &names.stability_verdict())?,
            adjustment: Tap::open(&node, &names.adjustment())?,
            exploration: Tap::open(&node, &names.exploration())?,
            trial_report: Tap::open(&node, &names.trial_report())?,
            _node: node,
        })
    }

    /// Everything that arrived since the last poll, service by service in the pipeline's
    /// order (set-up and start before the frames they lead to), each service's in order.
    pub fn poll(&self) -> Result<Vec<Message>, TransportError> {
        let mut out = Vec::new();
        for service in Service::ALL {
            match service {
                Service::TrialStart => out.extend(
                    self.trial_start
                        .drain()?
                        .into_iter()
                        .map(Message::TrialStart),
                ),
                Service::TrialSetup => out.extend(
                    self.trial_setup
                        .drain()?
                        .into_iter()
                        .map(Message::TrialSetup),
                ),
                Service::ObjectPose => out.extend(
                    self.object_pose
                        .drain()?
                        .into_iter()
                        .map(Message::ObjectPose),
                ),
                Service::GraspCommand => out.extend(
                    self.grasp_command
                        .drain()?
                        .into_iter()
                        .map(Message::GraspCommand),
                ),
                Service::TactileFrame => out.extend(
                    self.tactile_frame
                        .drain()?
                        .into_iter()
                        .map(Message::TactileFrame),
                ),
                Service::StabilityVerdict => out.extend(
                    self.stability_verdict
                        .drain()?
                        .into_iter()
                        .map(Message::StabilityVerdict),
                ),
                Service::Adjustment => out.extend(
                    self.adjustment
                        .drain()?
                        .into_iter()
                        .map(Message::Adjustment),
                ),
                Service::Exploration => out.extend(
                    self.exploration
                        .drain()?
                        .into_iter()
                        .map(Message::Exploration),
                ),
                Service::TrialReport => out.extend(
                    self.trial_report
                        .drain()?
                        .into_iter()
                        .map(Message::TrialReport),
                ),
            }
        }
        Ok(out)
    }
}
