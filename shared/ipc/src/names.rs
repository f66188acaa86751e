//! Service names. Every name carries a configurable prefix, so that several pipelines (and
//! tests running in parallel) never share a service.

/// A service prefix that cannot name a pipeline's services and files.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("service prefix {prefix:?} must be a name (a letter or digit, then letters, digits, '_', '-' or '.'), or name@host with a host name of the same kind")]
pub struct PrefixError {
    pub prefix: String,
}

/// The services of one pipeline.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceNames {
    prefix: String,
}

/// A plain name: letters, digits, `_`, `-`, `.`, starting with a letter or a digit (so that
/// no flag, `--help` say, is taken for one).
fn is_plain_name(name: &str) -> bool {
    name.starts_with(|c: char| c.is_ascii_alphanumeric())
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
}

/// A prefix split into the pipeline's name and, for one host's share of a pipeline spread
/// over several (`name@host`, what `tgrasp run --host` gives its processes), the host.
pub fn split_host(prefix: &str) -> (&str, Option<&str>) {
    match prefix.split_once('@') {
        Some((pipeline, host)) => (pipeline, Some(host)),
        None => (prefix, None),
    }
}

impl ServiceNames {
    /// `prefix` is a plain name, or `name@host`: one host's share of a pipeline spread over
    /// several. Its services carry the pipeline's name alone, the same on every host, so
    /// that the bridge between hosts relays them as they are; its shared-memory files are
    /// the host's own (`file_prefix`), so that two hosts can even share one machine.
    pub fn new(prefix: &str) -> Result<Self, PrefixError> {
        let (pipeline, host) = split_host(prefix);
        if !is_plain_name(pipeline) || !host.is_none_or(is_plain_name) {
            return Err(PrefixError {
                prefix: prefix.to_string(),
            });
        }
        Ok(ServiceNames {
            prefix: pipeline.to_string(),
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

    /// Every service of the pipeline.
    pub fn all(&self) -> [String; 9] {
        [
            self.trial_start(),
            self.trial_setup(),
            self.object_pose(),
            self.grasp_command(),
            self.tactile_frame(),
            self.stability_verdict(),
            self.adjustment(),
            self.exploration(),
            self.trial_report(),
        ]
    }
}
