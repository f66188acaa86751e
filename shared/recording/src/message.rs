//! The pipeline's services as a recording sees them: one channel per service, its topic, its
//! message type and schema; a received message of any of them.

use crate::json::{DecodeError, Json};
use ipc::{
    Adjustment, ExplorationResult, GraspCommand, Header, ObjectPoseEstimate, ServiceNames,
    StabilityVerdict, TactileFrame, TrialReport, TrialSetup, TrialStart,
};
use serde_json::Value;

/// One service of the pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Service {
    TrialStart,
    TrialSetup,
    ObjectPose,
    GraspCommand,
    TactileFrame,
    StabilityVerdict,
    Adjustment,
    Exploration,
    TrialReport,
}

impl Service {
    pub const ALL: [Service; 9] = [
        Service::TrialStart,
        Service::TrialSetup,
        Service::ObjectPose,
        Service::GraspCommand,
        Service::TactileFrame,
        Service::StabilityVerdict,
        Service::Adjustment,
        Service::Exploration,
        Service::TrialReport,
    ];

    /// The service's iceoryx2 name in a pipeline.
    pub fn service_name(self, names: &ServiceNames) -> String {
        match self {
            Service::TrialStart => names.trial_start(),
            Service::TrialSetup => names.trial_setup(),
            Service::ObjectPose => names.object_pose(),
            Service::GraspCommand => names.grasp_command(),
            Service::TactileFrame => names.tactile_frame(),
            Service::StabilityVerdict => names.stability_verdict(),
            Service::Adjustment => names.adjustment(),
            Service::Exploration => names.exploration(),
            Service::TrialReport => names.trial_report(),
        }
    }

    /// The service's name without the pipeline's prefix (`tactile_frame`).
    pub fn name(self) -> &'static str {
        match self {
            Service::TrialStart => "trial_start",
            Service::TrialSetup => "trial_setup",
            Service::ObjectPose => "object_pose",
            Service::GraspCommand => "grasp_command",
            Service::TactileFrame => "tactile_frame",
            Service::StabilityVerdict => "stability_verdict",
            Service::Adjustment => "adjustment",
            Service::Exploration => "exploration",
            Service::TrialReport => "trial_report",
        }
    }

    /// The MCAP topic of its channel: `/` and the service's name.
    pub fn topic(self) -> String {
        format!("/{}", self.name())
    }

    pub fn from_topic(topic: &str) -> Option<Service> {
        Service::ALL.into_iter().find(|s| s.topic() == topic)
    }

    /// The schema's name: the message type (`tgrasp.TactileFrame`).
    pub fn schema_name(self) -> &'static str {
        match self {
            Service::TrialStart => "tgrasp.TrialStart",
            Service::TrialSetup => "tgrasp.TrialSetup",
            Service::ObjectPose => "tgrasp.ObjectPoseEstimate",
            Service::GraspCommand => "tgrasp.GraspCommand",
            Service::TactileFrame => "tgrasp.TactileFrame",
            Service::StabilityVerdict => "tgrasp.StabilityVerdict",
            Service::Adjustment => "tgrasp.Adjustment",
            Service::Exploration => "tgrasp.ExplorationResult",
            Service::TrialReport => "tgrasp.TrialReport",
        }
    }

    /// The JSON Schema of its message type.
    pub fn schema(self) -> Value {
        match self {
            Service::TrialStart => TrialStart::schema(),
            Service::TrialSetup => TrialSetup::schema(),
            Service::ObjectPose => ObjectPoseEstimate::schema(),
            Service::GraspCommand => GraspCommand::schema(),
            Service::TactileFrame => TactileFrame::schema(),
            Service::StabilityVerdict => StabilityVerdict::schema(),
            Service::Adjustment => Adjustment::schema(),
            Service::Exploration => ExplorationResult::schema(),
            Service::TrialReport => TrialReport::schema(),
        }
    }
}

/// A message of any of the pipeline's services.
// A frame is 1.7 kB, an exploration 25 kB, a start 32 B: messages move a few at a time,
// boxing would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Message {
    TrialStart(TrialStart),
    TrialSetup(TrialSetup),
    ObjectPose(ObjectPoseEstimate),
    GraspCommand(GraspCommand),
    TactileFrame(TactileFrame),
    StabilityVerdict(StabilityVerdict),
    Adjustment(Adjustment),
    Exploration(ExplorationResult),
    TrialReport(TrialReport),
}

impl Message {
    pub fn service(&self) -> Service {
        match self {
            Message::TrialStart(_) => Service::TrialStart,
            Message::TrialSetup(_) => Service::TrialSetup,
            Message::ObjectPose(_) => Service::ObjectPose,
            Message::GraspCommand(_) => Service::GraspCommand,
            Message::TactileFrame(_) => Service::TactileFrame,
            Message::StabilityVerdict(_) => Service::StabilityVerdict,
            Message::Adjustment(_) => Service::Adjustment,
            Message::Exploration(_) => Service::Exploration,
            Message::TrialReport(_) => Service::TrialReport,
        }
    }

    pub fn header(&self) -> &Header {
        match self {
            Message::TrialStart(m) => &m.header,
            Message::TrialSetup(m) => &m.header,
            Message::ObjectPose(m) => &m.header,
            Message::GraspCommand(m) => &m.header,
            Message::TactileFrame(m) => &m.header,
            Message::StabilityVerdict(m) => &m.header,
            Message::Adjustment(m) => &m.header,
            Message::Exploration(m) => &m.header,
            Message::TrialReport(m) => &m.header,
        }
    }

    pub fn to_json(&self) -> Value {
        match self {
            Message::TrialStart(m) => m.to_json(),
            Message::TrialSetup(m) => m.to_json(),
            Message::ObjectPose(m) => m.to_json(),
            Message::GraspCommand(m) => m.to_json(),
            Message::TactileFrame(m) => m.to_json(),
            Message::StabilityVerdict(m) => m.to_json(),
            Message::Adjustment(m) => m.to_json(),
            Message::Exploration(m) => m.to_json(),
            Message::TrialReport(m) => m.to_json(),
        }
    }

    /// A message of `service` from its JSON form.
    pub fn from_json(service: Service, value: &Value) -> Result<Message, DecodeError> {
        let path = service.schema_name();
        Ok(match service {
            Service::TrialStart => Message::TrialStart(Json::from_json(value, path)?),
            Service::TrialSetup => Message::TrialSetup(Json::from_json(value, path)?),
            Service::ObjectPose => Message::ObjectPose(Json::from_json(value, path)?),
            Service::GraspCommand => Message::GraspCommand(Json::from_json(value, path)?),
            Service::TactileFrame => Message::TactileFrame(Json::from_json(value, path)?),
            Service::StabilityVerdict => Message::StabilityVerdict(Json::from_json(value, path)?),
            Service::Adjustment => Message::Adjustment(Json::from_json(value, path)?),
            Service::Exploration => Message::Exploration(Json::from_json(value, path)?),
            Service::TrialReport => Message::TrialReport(Json::from_json(value, path)?),
        })
    }
}
