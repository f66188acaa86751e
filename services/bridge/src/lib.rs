//! The bridge between the hosts of a pipeline spread over several (`tgrasp run --host`):
//! iceoryx2's own link (`iceoryx2-link`, a tunnel over its zenoh carrier) relays every
//! service of the pipeline to the other hosts' bridges and mirrors theirs here, so the
//! processes on either side use their services as if all ran on one machine.
//!
//! Safe by default: zenoh's scouting (multicast and gossip) is off, so a bridge meets only the
//! endpoints it is given; TLS is zenoh's own (mutual, from configured PEM files); and each
//! bridge announces its pipeline, host and message layout, so that a peer of another
//! pipeline or another layout is refused by name instead of exchanging bytes that mean
//! something else.

pub mod peers;

use iceoryx2::node::{Node, NodeBuilder};
use iceoryx2::service::service_name::ServiceName;
use iceoryx2_integrations_zenoh_link_carrier::ZenohCarrier;
use iceoryx2_link::Link;
use iceoryx2_link_tunnel::Tunnel;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use zenoh::Wait;

pub use peers::{Identity, PeerEvent};

/// Why the bridge cannot start or go on.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    #[error("prefix {0:?}: a bridge runs for one host of a pipeline: --prefix <pipeline>@<host>")]
    NoHost(String),
    #[error("{0}")]
    Prefix(#[from] ipc::PrefixError),
    #[error("endpoint {endpoint:?}: {why}")]
    Endpoint { endpoint: String, why: String },
    #[error("TLS file {path}: {why}")]
    Tls { path: PathBuf, why: String },
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error("iceoryx2: {0}")]
    Iceoryx(String),
    #[error("{0}")]
    Config(#[from] ipc::PipelineConfigError),
    #[error(transparent)]
    Refused(#[from] Box<peers::Refusal>),
}

/// How this bridge reaches the others.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Endpoints {
    pub listen: Vec<String>,
    pub connect: Vec<String>,
    pub tls: Option<TlsFiles>,
}

/// PEM files of zenoh's TLS.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TlsFiles {
    pub root_ca: PathBuf,
    pub certificate: PathBuf,
    pub private_key: PathBuf,
}

fn json(value: &impl serde::Serialize) -> String {
    serde_json::to_string(value).expect("strings and booleans serialise")
}

/// The zenoh configuration of a bridge: a peer that neither scouts nor gossips, listening
/// and connecting exactly where it is told, over TLS when given.
pub fn zenoh_config(endpoints: &Endpoints) -> Result<zenoh::Config, BridgeError> {
    for e in endpoints.listen.iter().chain(&endpoints.connect) {
        config::hosts::check_endpoint(e).map_err(|why| BridgeError::Endpoint {
            endpoint: e.clone(),
            why,
        })?;
    }
    let mut settings: Vec<(&str, String)> = vec![
        ("mode", json(&"peer")),
        ("scouting/multicast/enabled", json(&false)),
        ("scouting/gossip/enabled", json(&false)),
        ("listen/endpoints", json(&endpoints.listen)),
        ("connect/endpoints", json(&endpoints.connect)),
        // A bridge that starts before its peer keeps trying to reach it.
        ("connect/exit_on_failure", json(&false)),
    ];
    if let Some(tls) = &endpoints.tls {
        let file = |path: &PathBuf| -> Result<String, BridgeError> {
            std::fs::metadata(path).map_err(|e| BridgeError::Tls {
                path: path.clone(),
                why: e.to_string(),
            })?;
            Ok(json(&path.display().to_string()))
        };
        let (ca, cert, key) = (
            file(&tls.root_ca)?,
            file(&tls.certificate)?,
            file(&tls.private_key)?,
        );
        settings.extend([
            ("transport/link/tls/root_ca_certificate", ca),
            ("transport/link/tls/listen_certificate", cert.clone()),
            ("transport/link/tls/listen_private_key", key.clone()),
            ("transport/link/tls/connect_certificate", cert),
            ("transport/link/tls/connect_private_key", key),
            ("transport/link/tls/enable_mtls", json(&true)),
        ]);
    }
    let mut config = zenoh::Config::default();
    for (key, value) in settings {
        config
            .insert_json5(key, &value)
            .map_err(|e| BridgeError::Zenoh(format!("{key} = {value}: {e}")))?;
    }
    Ok(config)
}

/// Notifiers on every service of the pipeline, rung once what came from the peers is in
/// shared memory: the link relays a sample and its notification on separate channels, and a
/// receiver woken before its sample landed would otherwise wait for its next time-out.
struct Doorbells(Vec<iceoryx2::port::notifier::Notifier<ipc::Transport>>);

impl Doorbells {
    fn open(node: &Node<ipc::Transport>, names: &ipc::ServiceNames) -> Result<Self, BridgeError> {
        let mut notifiers = Vec::new();
        for name in names.all() {
            let fail = |e: &dyn std::fmt::Debug| BridgeError::Iceoryx(format!("{name}: {e:?}"));
            let service_name = ServiceName::new(&name).map_err(|e| fail(&e))?;
            let service = node
                .service_builder(&service_name)
                .event()
                .open_or_create()
                .map_err(|e| fail(&e))?;
            notifiers.push(service.notifier_builder().create().map_err(|e| fail(&e))?);
        }
        Ok(Doorbells(notifiers))
    }

    fn ring(&self) {
        for n in &self.0 {
            // A receiver that is gone needs no wake-up.
            let _ = n.notify();
        }
    }
}

/// What the bridge did, for its last log line.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct Counts {
    pub cycles: u64,
    pub peers_joined: u64,
    pub failed_cycles: u64,
}

/// How the bridge runs.
#[derive(Clone, Debug)]
pub struct BridgeOptions {
    /// `<pipeline>@<host>`.
    pub prefix: String,
    pub endpoints: Endpoints,
    /// How long the bridge sleeps between looks for samples, local and remote: the latency
    /// it adds per crossing is up to this (iceoryx2's link has no wake-up on local senders).
    pub poll: Duration,
    /// How often it looks for services that appeared or went on either side.
    pub discovery: Duration,
}

/// Runs the bridge until SIGTERM or SIGINT (`ipc::stop_requested`); prints `ready` once its
/// zenoh session is open and it announces itself.
pub fn run(options: &BridgeOptions) -> Result<Counts, BridgeError> {
    let (pipeline, host) = match ipc::split_host(&options.prefix) {
        (pipeline, Some(host)) => (pipeline.to_string(), host.to_string()),
        _ => return Err(BridgeError::NoHost(options.prefix.clone())),
    };
    ipc::ServiceNames::new(&options.prefix)?;
    let me = Identity {
        pipeline: pipeline.clone(),
        host,
        layout: ipc::layout_fingerprint(),
    };
    let iox_config = ipc::pipeline_config(&options.prefix)?;
    let session = zenoh::open(zenoh_config(&options.endpoints)?)
        .wait()
        .map_err(|e| BridgeError::Zenoh(format!("opening the session: {e}")))?;
    let (peer_events, peers) = peers::watch(&session, &me)?;
    let node = NodeBuilder::new()
        .config(&iox_config)
        .create::<ipc::Transport>()
        .map_err(|e| BridgeError::Iceoryx(format!("creating the node: {e:?}")))?;
    ipc::make_files_private(std::path::Path::new("/dev/shm"), &options.prefix)
        .map_err(|e| BridgeError::Iceoryx(format!("making its shared memory private: {e}")))?;
    let carrier = ZenohCarrier::open(session.clone())
        .map_err(|e| BridgeError::Zenoh(format!("the link's carrier: {e:?}")))?;
    let scope = format!("{pipeline}/");
    let mut link = Link::new(node, Tunnel::new(carrier, &iox_config))
        .with_filter(move |name| name.as_str().starts_with(&scope));
    let wake = link
        .listener()
        .map_err(|e| BridgeError::Iceoryx(format!("the link's wake-up: {e:?}")))?;
    let wake_receivers = Doorbells::open(link.node(), &ipc::ServiceNames::new(&options.prefix)?)?;
    println!("ready");
    tracing::info!(
        prefix = %options.prefix,
        layout = %me.layout,
        listen = ?options.endpoints.listen,
        connect = ?options.endpoints.connect,
        tls = options.endpoints.tls.is_some(),
        "bridge ready"
    );
    let mut counts = Counts::default();
    let mut next_discovery = Instant::now();
    while !ipc::stop_requested() {
        // The link is not woken by local senders, and its listener's timed wait oversleeps
        // by milliseconds: a plain sleep, then whatever is pending.
        std::thread::sleep(options.poll);
        let mut arrived = 0u32;
        wake.try_wait(|_| arrived += 1)
            .map_err(|e| BridgeError::Iceoryx(format!("the link's wake-up: {e:?}")))?;
        for event in peer_events.try_iter() {
            match event {
                PeerEvent::Joined(peer) => {
                    me.accepts(&peer)?;
                    counts.peers_joined += 1;
                    tracing::info!(host = %peer.host, "bridge: peer joined");
                }
                PeerEvent::Left(peer) => tracing::info!(host = %peer.host, "bridge: peer left"),
            }
        }
        let mut failed = false;
        if Instant::now() >= next_discovery {
            next_discovery = Instant::now() + options.discovery;
            if let Err(e) = link.discover() {
                failed = true;
                tracing::warn!("bridge: discovery: {e}");
            }
        }
        if let Err(e) = link.propagate() {
            failed = true;
            tracing::warn!("bridge: propagation: {e}");
        }
        if arrived > 0 {
            wake_receivers.ring();
        }
        counts.cycles += 1;
        counts.failed_cycles += u64::from(failed);
    }
    drop(link);
    drop(peers);
    let _ = session.close().wait();
    Ok(counts)
}
