//! Service names. Every name carries a configurable prefix, so that several pipelines (and
//! tests running in parallel) never share a service.

/// The services of one pipeline.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceNames {
    prefix: String,
}

impl ServiceNames {
    /// `prefix` must be a plain name: letters, digits, `_`, `-`, `.`.
    pub fn new(prefix: &str) -> Result<Self, String> {
        if prefix.is_empty()
            || !prefix
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
        {
            return Err(format!(
                "service prefix {prefix:?} must be non-empty letters, digits, '_', '-' or '.'"
            ));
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
    pub fn trial_report(&self) -> String {
        self.name("trial_report")
    }
}
