//! Service names. Every name carries a configurable prefix, so that several pipelines (and
//! tests running in parallel) never share a service.

/// A service prefix that cannot name a pipeline's services and files.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("service prefix {prefix:?} must start with a letter or digit, then letters, digits, '_', '-' or '.'")]
pub struct PrefixError {
    pub prefix: String,
}

/// The services of one pipeline.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceNames {
    prefix: String,
}

impl ServiceNames {
    /// `prefix` must be a plain name: letters, digits, `_`, `-`, `.`, starting with a letter
    /// or a digit (so that no flag, `--help` say, is taken for a prefix).
    pub fn new(prefix: &str) -> Result<Self, PrefixError> {
        if !prefix.starts_with(|c: char| c.is_ascii_alphanumeric())
            || !prefix
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
        {
            return Err(PrefixError {
                prefix: prefix.to_string(),
            });
        }
        Ok(ServiceNames {
            prefix: prefix.to_string(),
        })
    }

    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    fn name(&self, what: &str) -> String {
        format!("{}/{what}", self.prefix)
    }

    pub fn trial_start(&self) -> String {
        self.name("trial_start")
    }
    /// The trial's set-up with the simulated world's truth: for the hand executor alone.
    pub fn trial_setup(&self) -> String {
        self.name("trial_setup")
    }
    pub fn object_pose(&self) -> String {
        self.name("object_pose")
    }
    pub fn grasp_command(&self) -> String {
        self.name("grasp_command")
    }
    pub fn tactile_frame(&self) -> String {
        self.name("tactile_frame")
    }
    pub fn stability_verdict(&self) -> String {
        self.name("stability_verdict")
    }
    pub fn adjustment(&self) -> String {
        self.name("adjustment")
    }
    /// What the hand felt while exploring the local geometry (executor to experience query).
    pub fn exploration(&self) -> String {
        self.name("exploration")
    }
    pub fn trial_report(&self) -> String {
        self.name("trial_report")
    }
}
