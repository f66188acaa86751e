//! A pipeline spread over hosts: `[hosts.NAME]` tables in `configs/pipeline.toml` say how each
//! host's bridge reaches the others (zenoh endpoints, TLS), each process's `host` says where
//! it runs, and `tgrasp run --host NAME` starts that host's share: its processes and its
//! bridge (`services/bridge`), under the prefix `<prefix>@NAME` (same service names on every
//! host, shared-memory files of the host's own).

use crate::pipeline::{Idle, PipelineConfig, ProcessConfig, Restart};
use crate::ConfigError;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The process name and binary of a host's bridge in its share of the pipeline.
pub const BRIDGE_PROCESS: &str = "bridge";
pub const BRIDGE_BINARY: &str = "tgrasp-bridge";

/// The zenoh transports a bridge may use: never UDP multicast or anything that scouts.
const TRANSPORTS: [&str; 3] = ["tcp", "tls", "quic"];

/// How one host's bridge reaches the others.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HostConfig {
    /// zenoh endpoints this host's bridge listens on, e.g. "tcp/0.0.0.0:7447".
    #[serde(default)]
    pub listen: Vec<String>,
    /// zenoh endpoints of other hosts' bridges it connects to, e.g. "tcp/server.lab:7447".
    /// Scouting is off: a bridge meets only the endpoints named here.
    #[serde(default)]
    pub connect: Vec<String>,
    /// zenoh's TLS, for "tls/..." endpoints: the certificate authority both sides trust, and
    /// this host's certificate and key (sent both ways: mutual TLS).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tls: Option<TlsConfig>,
}

/// PEM files of a host's TLS.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TlsConfig {
    pub root_ca: PathBuf,
    pub certificate: PathBuf,
    pub private_key: PathBuf,
}

impl HostConfig {
    /// The bridge's command line for these endpoints (besides `--prefix` and `--idle`).
    pub fn bridge_args(&self) -> Vec<String> {
        let mut args = Vec::new();
        for e in &self.listen {
            args.extend(["--listen".to_string(), e.clone()]);
        }
        for e in &self.connect {
            args.extend(["--connect".to_string(), e.clone()]);
        }
        if let Some(tls) = &self.tls {
            for (flag, file) in [
                ("--tls-root-ca", &tls.root_ca),
                ("--tls-certificate", &tls.certificate),
                ("--tls-private-key", &tls.private_key),
            ] {
                args.extend([flag.to_string(), file.display().to_string()]);
            }
        }
        args
    }
}

/// Whether `endpoint` is `<transport>/<address>` with a transport a bridge may use.
pub fn check_endpoint(endpoint: &str) -> Result<(), String> {
    match endpoint.split_once('/') {
        Some((transport, address)) if TRANSPORTS.contains(&transport) && !address.is_empty() => {
            Ok(())
        }
        _ => Err(format!(
            "an endpoint is <transport>/<address>:<port>, the transport one of {}",
            TRANSPORTS.join(", ")
        )),
    }
}

impl PipelineConfig {
    /// The hosts' part of `validate`: with `[hosts]`, every process names one of them and
    /// every host can reach or be reached; without, no process names a host.
    pub(crate) fn validate_hosts(&self, path: &Path) -> Result<(), ConfigError> {
        let invalid = |field: String, value: String, why: &str| ConfigError::Invalid {
            path: path.to_path_buf(),
            field,
            value,
            why: why.to_string(),
        };
        for (name, p) in &self.processes {
            match (&p.host, self.hosts.is_empty()) {
                (Some(h), true) => {
                    return Err(invalid(
                        format!("processes.{name}.host"),
                        format!("{h:?}"),
                        "no [hosts] table names it: add [hosts.<name>] with its endpoints",
                    ))
                }
                (Some(h), false) if !self.hosts.contains_key(h) => {
                    return Err(invalid(
                        format!("processes.{name}.host"),
                        format!("{h:?}"),
                        "no such host in [hosts]",
                    ))
                }
                (None, false) => {
                    return Err(invalid(
                        format!("processes.{name}.host"),
                        "(missing)".into(),
                        "with [hosts], every process names the host it runs on",
                    ))
                }
                _ => {}
            }
        }
        for (host, h) in &self.hosts {
            if !is_plain_name(host) || host == BRIDGE_PROCESS {
                return Err(invalid(
                    format!("hosts.{host}"),
                    format!("{host:?}"),
                    "a host is a name of letters, digits, '_', '-' or '.' (and not \"bridge\")",
                ));
            }
            if h.listen.is_empty() && h.connect.is_empty() {
                return Err(invalid(
                    format!("hosts.{host}"),
                    "{}".into(),
                    "needs listen or connect endpoints: a bridge without either meets no one",
                ));
            }
            for (key, endpoints) in [("listen", &h.listen), ("connect", &h.connect)] {
                for e in endpoints {
                    check_endpoint(e)
                        .map_err(|why| invalid(format!("hosts.{host}.{key}"), e.clone(), &why))?;
                    if e.starts_with("tls/") && h.tls.is_none() {
                        return Err(invalid(
                            format!("hosts.{host}.{key}"),
                            e.clone(),
                            "a tls endpoint needs hosts.<host>.tls (root_ca, certificate, private_key)",
                        ));
                    }
                }
            }
        }
        if self.processes.contains_key(BRIDGE_PROCESS) && !self.hosts.is_empty() {
            return Err(invalid(
                format!("processes.{BRIDGE_PROCESS}"),
                "(a process)".into(),
                "the name is the launcher's for each host's bridge",
            ));
        }
        Ok(())
    }

    /// Host `host`'s share of the pipeline: its processes (their dependencies on other
    /// hosts' processes dropped: those start elsewhere, and the executor's resends cover a
    /// late one), its bridge started first, the prefix `<prefix>@<host>`. `None` when the
    /// config has no such host.
    pub fn for_host(&self, host: &str) -> Option<PipelineConfig> {
        let endpoints = self.hosts.get(host)?;
        let mut processes: std::collections::BTreeMap<String, ProcessConfig> = self
            .processes
            .iter()
            .filter(|(_, p)| p.host.as_deref() == Some(host))
            .map(|(n, p)| (n.clone(), p.clone()))
            .collect();
        let local: Vec<String> = processes.keys().cloned().collect();
        for p in processes.values_mut() {
            p.depends_on.retain(|d| local.contains(d));
            p.depends_on.push(BRIDGE_PROCESS.to_string());
            p.host = None;
        }
        processes.insert(
            BRIDGE_PROCESS.to_string(),
            ProcessConfig {
                binary: BRIDGE_BINARY.to_string(),
                args: endpoints.bridge_args(),
                depends_on: Vec::new(),
                restart: Restart::OnFailure {
                    max: 5,
                    backoff_ms: 200,
                },
                idle: Idle::Block,
                reads_experiment: false,
                host: None,
            },
        );
        Some(PipelineConfig {
            prefix: format!("{}@{host}", self.prefix),
            hosts: Default::default(),
            processes,
            ..self.clone()
        })
    }
}

/// A host name follows the rule of a prefix (`ipc::ServiceNames`).
fn is_plain_name(name: &str) -> bool {
    name.starts_with(|c: char| c.is_ascii_alphanumeric())
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
}
