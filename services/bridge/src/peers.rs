//! Who the other bridges are: each declares a zenoh liveliness token naming its pipeline,
//! message layout and host, and watches the others'. A peer of another pipeline or layout,
//! or one claiming this bridge's host, is refused by name.

use crate::BridgeError;
use std::sync::mpsc;
use zenoh::Wait;

const NAMESPACE: &str = "tgrasp/bridge";

/// What one bridge says of itself.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Identity {
    pub pipeline: String,
    pub host: String,
    /// `ipc::layout_fingerprint`.
    pub layout: String,
}

/// A peer this bridge will not relay for.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("bridge of host {me_host} (pipeline {me_pipeline}, message layout {me_layout}) refuses the peer of host {peer_host} (pipeline {peer_pipeline}, message layout {peer_layout}): {why}")]
pub struct Refusal {
    pub me_host: String,
    pub me_pipeline: String,
    pub me_layout: String,
    pub peer_host: String,
    pub peer_pipeline: String,
    pub peer_layout: String,
    pub why: &'static str,
}

impl Identity {
    /// The liveliness key this bridge is known by.
    pub fn key(&self) -> String {
        format!(
            "{NAMESPACE}/{}/{}/{}",
            self.pipeline, self.layout, self.host
        )
    }

    /// The identity a liveliness key names.
    pub fn from_key(key: &str) -> Option<Identity> {
        let rest = key.strip_prefix(NAMESPACE)?.strip_prefix('/')?;
        let mut parts = rest.split('/');
        let (pipeline, layout, host) = (parts.next()?, parts.next()?, parts.next()?);
        if parts.next().is_some() {
            return None;
        }
        Some(Identity {
            pipeline: pipeline.to_string(),
            host: host.to_string(),
            layout: layout.to_string(),
        })
    }

    /// Ok when `peer` is another host of the same pipeline, built with the same messages.
    pub fn accepts(&self, peer: &Identity) -> Result<(), Box<Refusal>> {
        let why = if peer.pipeline != self.pipeline {
            "another pipeline"
        } else if peer.layout != self.layout {
            "another message layout (rebuild both hosts from one commit)"
        } else if peer.host == self.host {
            "the same host name (each host of a pipeline runs one bridge)"
        } else {
            return Ok(());
        };
        Err(Box::new(Refusal {
            me_host: self.host.clone(),
            me_pipeline: self.pipeline.clone(),
            me_layout: self.layout.clone(),
            peer_host: peer.host.clone(),
            peer_pipeline: peer.pipeline.clone(),
            peer_layout: peer.layout.clone(),
            why,
        }))
    }
}

/// A peer bridge came or went.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PeerEvent {
    Joined(Identity),
    Left(Identity),
}

/// What keeps the announcement and the watch alive: drop it to withdraw.
pub struct Watch {
    _token: zenoh::liveliness::LivelinessToken,
    _subscriber: zenoh::pubsub::Subscriber<()>,
}

impl std::fmt::Debug for Watch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Watch")
    }
}

/// Announces `me` on `session` and reports every other bridge's arrival and departure.
pub fn watch(
    session: &zenoh::Session,
    me: &Identity,
) -> Result<(mpsc::Receiver<PeerEvent>, Watch), BridgeError> {
    let zenoh_error = |what: &str, e: zenoh::Error| BridgeError::Zenoh(format!("{what}: {e}"));
    let token = session
        .liveliness()
        .declare_token(me.key())
        .wait()
        .map_err(|e| zenoh_error("announcing the bridge", e))?;
    let (tx, rx) = mpsc::channel();
    let own_key = me.key();
    let subscriber = session
        .liveliness()
        .declare_subscriber(format!("{NAMESPACE}/**"))
        .history(true)
        .callback(move |sample| {
            let key = sample.key_expr().as_str();
            if key == own_key {
                return;
            }
            let Some(peer) = Identity::from_key(key) else {
                return;
            };
            let event = match sample.kind() {
                zenoh::sample::SampleKind::Put => PeerEvent::Joined(peer),
                zenoh::sample::SampleKind::Delete => PeerEvent::Left(peer),
            };
            let _ = tx.send(event);
        })
        .wait()
        .map_err(|e| zenoh_error("watching the peers", e))?;
    Ok((
        rx,
        Watch {
            _token: token,
            _subscriber: subscriber,
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn id(pipeline: &str, host: &str, layout: &str) -> Identity {
        Identity {
            pipeline: pipeline.into(),
            host: host.into(),
            layout: layout.into(),
        }
    }

    #[test]
    fn an_identity_round_trips_through_its_key() {
        let me = id("tgrasp", "robot", "v1-0badc0de");
        assert_eq!(me.key(), "tgrasp/bridge/tgrasp/v1-0badc0de/robot");
        assert_eq!(Identity::from_key(&me.key()), Some(me));
        assert_eq!(Identity::from_key("tgrasp/bridge/a/b"), None);
        assert_eq!(Identity::from_key("tgrasp/bridge/a/b/c/d"), None);
        assert_eq!(Identity::from_key("iox2/v1/offer/a/b/c"), None);
    }

    #[test]
    fn a_peer_of_another_pipeline_layout_or_the_same_host_is_refused_naming_both() {
        let me = id("tgrasp", "robot", "v1-aaaa");
        assert_eq!(me.accepts(&id("tgrasp", "server", "v1-aaaa")), Ok(()));
        let e = me.accepts(&id("qa", "server", "v1-aaaa")).unwrap_err();
        let text = e.to_string();
        for word in [
            "robot",
            "pipeline tgrasp",
            "server",
            "pipeline qa",
            "another pipeline",
        ] {
            assert!(text.contains(word), "{word:?} not in {text}");
        }
        let e = me.accepts(&id("tgrasp", "server", "v2-bbbb")).unwrap_err();
        assert!(
            e.to_string().contains("layout v1-aaaa") && e.to_string().contains("layout v2-bbbb")
        );
        assert_eq!(
            me.accepts(&id("tgrasp", "robot", "v1-aaaa"))
                .unwrap_err()
                .why,
            "the same host name (each host of a pipeline runs one bridge)"
        );
    }
}
