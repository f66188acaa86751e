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
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::ZeroCopySend;
use iceoryx2::prelude::{CallbackProgression, WaitSetBuilder};
use iceoryx2::service::service_name::ServiceName;
use iceoryx2::waitset::WaitSetRunResult;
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

/// How many samples landed on one service since the last look.
type Landed = Box<dyn Fn() -> Result<usize, ipc::TransportError>>;

/// Per service of the pipeline: a subscriber that sees each sample that lands in this host's
/// shared memory, and a notifier. The link relays a sample and its notification on separate
/// channels, so a receiver may be woken before its sample lands and then sleep until its
/// next time-out; ringing each service whose samples landed wakes it again. Only samples
/// ring, never a notification alone: a ring the link relays to the peers rings nothing
/// there, so two bridges never ring each other in a loop.
struct Doorbells(Vec<(Landed, Notifier<ipc::Transport>)>);

impl Doorbells {
    fn open(node: &Node<ipc::Transport>, names: &ipc::ServiceNames) -> Result<Self, BridgeError> {
        fn landed<T: std::fmt::Debug + ZeroCopySend + Copy + 'static>(
            node: &Node<ipc::Transport>,
            name: &str,
        ) -> Result<Landed, BridgeError> {
            let tap =
                ipc::Tap::<T>::open(node, name).map_err(|e| BridgeError::Iceoryx(e.to_string()))?;
            Ok(Box::new(move || tap.drain().map(|v| v.len())))
        }
        let taps = [
            landed::<ipc::TrialStart>(node, &names.trial_start())?,
            landed::<ipc::TrialSetup>(node, &names.trial_setup())?,
            landed::<ipc::ObjectPoseEstimate>(node, &names.object_pose())?,
            landed::<ipc::GraspCommand>(node, &names.grasp_command())?,
            landed::<ipc::TactileFrame>(node, &names.tactile_frame())?,
            landed::<ipc::StabilityVerdict>(node, &names.stability_verdict())?,
            landed::<ipc::Adjustment>(node, &names.adjustment())?,
            landed::<ipc::ExplorationResult>(node, &names.exploration())?,
            landed::<ipc::TrialReport>(node, &names.trial_report())?,
        ];
        let mut out = Vec::new();
        for (tap, name) in taps.into_iter().zip(names.all()) {
            let notifier = event_service(node, &name)?
                .notifier_builder()
                .create()
                .map_err(|e| iceoryx_error(&name, &e))?;
            out.push((tap, notifier));
        }
        Ok(Doorbells(out))
    }

    /// Rings every service whose samples landed since the last call.
    fn ring_where_landed(&self) -> Result<(), BridgeError> {
        for (landed, notifier) in &self.0 {
            if landed().map_err(|e| BridgeError::Iceoryx(e.to_string()))? > 0 {
                // A receiver that is gone needs no wake-up.
                let _ = notifier.notify();
            }
        }
        Ok(())
    }
}

/// Listeners on every service of the pipeline: a local sender's notification wakes the
/// bridge (iceoryx2's link itself is woken only by the peers).
struct LocalSenders(Vec<Listener<ipc::Transport>>);

impl LocalSenders {
    fn open(node: &Node<ipc::Transport>, names: &ipc::ServiceNames) -> Result<Self, BridgeError> {
        let mut listeners = Vec::new();
        for name in names.all() {
            listeners.push(listener(node, &name)?);
        }
        Ok(LocalSenders(listeners))
    }
}

fn iceoryx_error(name: &str, e: &dyn std::fmt::Debug) -> BridgeError {
    BridgeError::Iceoryx(format!("{name}: {e:?}"))
}

/// Event service `name`, opened (or made, with the defaults every process uses).
fn event_service(
    node: &Node<ipc::Transport>,
    name: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Transport>, BridgeError> {
    let service_name = ServiceName::new(name).map_err(|e| iceoryx_error(name, &e))?;
    node.service_builder(&service_name)
        .event()
        .open_or_create()
        .map_err(|e| iceoryx_error(name, &e))
}

/// A listener on event service `name`.
fn listener(
    node: &Node<ipc::Transport>,
    name: &str,
) -> Result<Listener<ipc::Transport>, BridgeError> {
    event_service(node, name)?
        .listener_builder()
        .create()
        .map_err(|e| iceoryx_error(name, &e))
}

/// Takes every pending notification of `l` (they only said: look).
fn drain(l: &Listener<ipc::Transport>) -> Result<(), BridgeError> {
    l.try_wait(|_| {})
        .map(|_| ())
        .map_err(|e| BridgeError::Iceoryx(format!("taking notifications: {e:?}")))
}

/// The link's wake-up (signalled by its carrier when the peers' data or offers arrive) is a
/// thread-local kind of event that an iceoryx2 WaitSet cannot watch beside the local
/// listeners: a thread waits on it and passes each wake-up on as a notification of an event
/// service of the host's own (outside the pipeline's names, so the link never relays it).
/// Returns that service's name.
fn relay_wake(
    prefix: &str,
    pipeline: &str,
    host: &str,
    wake: Listener<iceoryx2_link_backend::WakeService>,
) -> Result<String, BridgeError> {
    let name = format!("{pipeline}-bridge/{host}/peers-arrived");
    let config = ipc::pipeline_config(prefix)?;
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let thread_name = name.clone();
    std::thread::spawn(move || {
        let name = thread_name;
        let notifier = NodeBuilder::new()
            .config(&config)
            .create::<ipc::Transport>()
            .map_err(|e| iceoryx_error(&name, &e))
            .and_then(|node| {
                let service = event_service(&node, &name)?;
                let notifier = service
                    .notifier_builder()
                    .create()
                    .map_err(|e| iceoryx_error(&name, &e))?;
                Ok((node, service, notifier))
            });
        let (_node, _service, notifier) = match notifier {
            Ok(n) => {
                let _ = ready_tx.send(Ok(()));
                n
            }
            Err(e) => {
                let _ = ready_tx.send(Err(e));
                return;
            }
        };
        // Ends with the process (a blocked wait holds nothing the process needs at exit).
        while wake.blocking_wait(|_| {}).is_ok() {
            let _ = notifier.notify();
        }
    });
    match ready_rx.recv() {
        Ok(Ok(())) => Ok(name),
        Ok(Err(e)) => Err(e),
        Err(e) => Err(iceoryx_error(&name, &e)),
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
    let names = ipc::ServiceNames::new(&options.prefix)?;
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
    let senders = LocalSenders::open(link.node(), &names)?;
    let doorbells = Doorbells::open(link.node(), &names)?;
    let peers_arrived = relay_wake(&options.prefix, &pipeline, &me.host, wake)?;
    let peers_arrived_listener = listener(link.node(), &peers_arrived)?;
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Transport>()
        .map_err(|e| BridgeError::Iceoryx(format!("the WaitSet: {e:?}")))?;
    let attach_error =
        |e: &dyn std::fmt::Debug| BridgeError::Iceoryx(format!("attaching a listener: {e:?}"));
    let mut guards = vec![waitset
        .attach_notification(&peers_arrived_listener)
        .map_err(|e| attach_error(&e))?];
    for l in &senders.0 {
        guards.push(
            waitset
                .attach_notification(l)
                .map_err(|e| attach_error(&e))?,
        );
    }
    let _discovery_tick = waitset
        .attach_interval(options.discovery)
        .map_err(|e| BridgeError::Iceoryx(format!("attaching the discovery tick: {e:?}")))?;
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
        // Asleep until a local sender notifies, the peers' data or offers arrive, or the
        // discovery tick: no CPU while nothing moves.
        let woke = waitset
            .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, ipc::STOP_CHECK)
            .map_err(|e| BridgeError::Iceoryx(format!("waiting: {e:?}")))?;
        if matches!(woke, WaitSetRunResult::TerminationRequest) {
            break;
        }
        drain(&peers_arrived_listener)?;
        for l in &senders.0 {
            drain(l)?;
        }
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
        // Its own rings wake it once more, to find nothing new: cheaper than telling them
        // from a local sender's.
        doorbells.ring_where_landed()?;
        counts.cycles += 1;
        counts.failed_cycles += u64::from(failed);
    }
    drop(guards);
    drop(link);
    drop(peers);
    let _ = session.close().wait();
    Ok(counts)
}
