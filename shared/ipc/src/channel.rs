//! A pub-sub service paired with an event service of the same name: senders publish and
//! notify; a receiver is an inbox of the service loop (`serve`), which waits for it by the
//! process's idle strategy and then drains it.

use crate::node::Transport;
use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::ZeroCopySend;
use iceoryx2::service::service_name::ServiceName;
use std::fmt::Debug;

/// Any failure of the transport, with what was being done.
#[derive(Debug, thiserror::Error)]
#[error("{what}: {why}")]
pub struct TransportError {
    pub what: String,
    pub why: String,
}

fn err(what: &str, name: &str) -> impl Fn(&dyn Debug) -> TransportError {
    let what = format!("{what} {name}");
    move |e| TransportError {
        what: what.clone(),
        why: format!("{e:?}"),
    }
}

/// Messages a receiver can hold before the oldest is overwritten: a pipeline process that
/// is busy (the stability hull, a query) must not lose the frames that queue meanwhile.
pub const QUEUE_DEPTH: usize = 16;

fn service_name(name: &str) -> Result<ServiceName, TransportError> {
    ServiceName::new(name).map_err(|e| err("service name", name)(&e))
}

/// The sending end of a channel.
pub struct Sender<T: Debug + ZeroCopySend + Copy + 'static> {
    publisher: Publisher<Transport, T, ()>,
    notifier: Notifier<Transport>,
}

/// The receiving end of a channel.
pub struct Receiver<T: Debug + ZeroCopySend + Copy + 'static> {
    subscriber: Subscriber<Transport, T, ()>,
    listener: Listener<Transport>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> crate::serve::Inbox for Receiver<T> {
    fn listener(&self) -> &Listener<Transport> {
        &self.listener
    }

    fn has_pending(&self) -> Result<bool, TransportError> {
        self.subscriber.has_samples().map_err(|e| TransportError {
            what: "checking for samples".to_string(),
            why: format!("{e:?}"),
        })
    }
}

type PubSub<T> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<Transport, T, ()>;
type Event = iceoryx2::service::port_factory::event::PortFactory<Transport>;

/// The pub-sub service and its paired event service of one channel.
pub(crate) fn open_services<T: Debug + ZeroCopySend + Copy + 'static>(
    node: &Node<Transport>,
    name: &str,
) -> Result<(PubSub<T>, Event), TransportError> {
    let n = service_name(name)?;
    let e = err("open", name);
    let ps = node
        .service_builder(&n)
        .publish_subscribe::<T>()
        .subscriber_max_buffer_size(QUEUE_DEPTH)
        .open_or_create()
        .map_err(|x| e(&x))?;
    let ev = node
        .service_builder(&n)
        .event()
        .open_or_create()
        .map_err(|x| e(&x))?;
    Ok((ps, ev))
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Debug for Sender<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Sender<{}>", std::any::type_name::<T>())
    }
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Debug for Receiver<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Receiver<{}>", std::any::type_name::<T>())
    }
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Sender<T> {
    pub fn open(node: &Node<Transport>, name: &str) -> Result<Self, TransportError> {
        let (ps, ev) = open_services::<T>(node, name)?;
        let e = err("open", name);
        Ok(Sender {
            publisher: ps.publisher_builder().create().map_err(|x| e(&x))?,
            notifier: ev.notifier_builder().create().map_err(|x| e(&x))?,
        })
    }

    /// Publishes a copy of `value` into shared memory and wakes the receivers.
    pub fn send(&self, value: T) -> Result<(), TransportError> {
        let e = |x: &dyn Debug| TransportError {
            what: "send".to_string(),
            why: format!("{x:?}"),
        };
        let sample = self.publisher.loan_uninit().map_err(|x| e(&x))?;
        sample.write_payload(value).send().map_err(|x| e(&x))?;
        self.notifier.notify().map_err(|x| e(&x))?;
        Ok(())
    }
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Receiver<T> {
    pub fn open(node: &Node<Transport>, name: &str) -> Result<Self, TransportError> {
        let (ps, ev) = open_services::<T>(node, name)?;
        let e = err("open", name);
        Ok(Receiver {
            subscriber: ps
                .subscriber_builder()
                .buffer_size(QUEUE_DEPTH)
                .create()
                .map_err(|x| e(&x))?,
            listener: ev.listener_builder().create().map_err(|x| e(&x))?,
        })
    }

    /// Hands every sample that arrived since the last call to `f`, in place in shared
    /// memory (no copy), in order; the number handled. Notifications are the service loop's
    /// business (see `serve`).
    pub fn for_each(
        &self,
        mut f: impl FnMut(&T) -> Result<(), TransportError>,
    ) -> Result<usize, TransportError> {
        let mut n = 0;
        while let Some(sample) = self.subscriber.receive().map_err(|x| TransportError {
            what: "receive".to_string(),
            why: format!("{x:?}"),
        })? {
            f(&sample)?;
            n += 1;
        }
        Ok(n)
    }

    /// Everything that arrived since the last call, copied out of shared memory (for
    /// messages a process keeps or reorders).
    pub fn drain(&self) -> Result<Vec<T>, TransportError> {
        let e = |x: &dyn Debug| TransportError {
            what: "receive".to_string(),
            why: format!("{x:?}"),
        };
        let mut out = Vec::new();
        while let Some(sample) = self.subscriber.receive().map_err(|x| e(&x))? {
            out.push(*sample);
        }
        Ok(out)
    }
}

/// Opens a pipeline process's iceoryx2 node (files named after the prefix) and its names.
pub fn open_node(
    prefix: &str,
) -> Result<(crate::PipelineNode, crate::ServiceNames), TransportError> {
    let fail = |why: String| TransportError {
        what: format!("pipeline {prefix}"),
        why,
    };
    let names = crate::ServiceNames::new(prefix).map_err(|e| fail(e.to_string()))?;
    let config = crate::pipeline_config(prefix).map_err(|e| fail(e.to_string()))?;
    let node = iceoryx2::prelude::NodeBuilder::new()
        .config(&config)
        .create::<Transport>()
        .map_err(|e| fail(format!("creating the iceoryx2 node: {e:?}")))?;
    // The node may have made the management segment, world-writable (`make_files_private`).
    crate::make_files_private(std::path::Path::new("/dev/shm"), prefix)
        .map_err(|e| fail(format!("making its shared memory private: {e}")))?;
    Ok((node, names))
}

/// A subscriber alone, without a listener: for a process that only watches a service (the
/// recorder, the launcher's message counts) and polls it, so that no sender wakes it.
pub struct Tap<T: Debug + ZeroCopySend + Copy + 'static> {
    subscriber: Subscriber<Transport, T, ()>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Debug for Tap<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Tap<{}>", std::any::type_name::<T>())
    }
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Tap<T> {
    pub fn open(node: &Node<Transport>, name: &str) -> Result<Self, TransportError> {
        let (ps, _) = open_services::<T>(node, name)?;
        let e = err("open", name);
        Ok(Tap {
            subscriber: ps
                .subscriber_builder()
                .buffer_size(QUEUE_DEPTH)
                .create()
                .map_err(|x| e(&x))?,
        })
    }

    /// Everything that arrived since the last call, copied out, in order.
    pub fn drain(&self) -> Result<Vec<T>, TransportError> {
        let mut out = Vec::new();
        while let Some(sample) = self.subscriber.receive().map_err(|x| TransportError {
            what: "receive".to_string(),
            why: format!("{x:?}"),
        })? {
            out.push(*sample);
        }
        Ok(out)
    }
}
