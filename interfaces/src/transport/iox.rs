//! iceoryx2 backend: zero-copy shared memory on one host, no daemon.
//!
//! - One publish-subscribe service of `[u8]` per topic (the service name is the topic), with
//!   slices that grow by powers of two, so any message size up to the codec limit fits; messages
//!   are encoded straight into the loaned shared-memory sample and decoded straight out of it.
//! - Beside it an event service of the same name: the publisher notifies after each send and
//!   subscribers sleep in `Listener::timed_wait` instead of spinning.
//! - No loss: the subscriber buffer does not overflow; a publisher facing a full buffer retries
//!   until the send timeout, then fails with [`TransportError::SendTimeout`]. iceoryx2 blocks
//!   only on subscribers that have taken over the connection (which they do when they receive
//!   or update connections), so each subscriber runs a small thread that updates its connections
//!   every [`CONNECT_PERIOD`], and `wait_for_subscribers` returns only a few periods after the
//!   subscribers appeared. The thread-safe service variant (`ipc_threadsafe`) makes that sharing
//!   of the port sound.
//! - Liveness: each transport is an iceoryx2 node named `seaice/<run>/<component>`; a node whose
//!   process died (SIGKILL included) is reported dead by the node list, and its stale resources
//!   are removed when the next node starts.
//! - SIGINT/SIGTERM: the node installs iceoryx2's handler; waits check it at least every 100 ms
//!   and return [`TransportError::Interrupted`].
//!
//! Shared memory lives in `/dev/shm`: a publisher sized for 16 MiB messages maps a few hundred
//! MiB (sparse). A container with the 64 MB default `/dev/shm` is too small; give it ≥ 1 GiB.

use std::collections::HashSet;
use std::mem::MaybeUninit;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use iceoryx2::node::NodeView;
use iceoryx2::port::BackpressureAction;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use super::{
    Backend, PeerState, Publisher, Subscriber, Transport, TransportConfig, TransportError,
    check_termination, check_topic, wait_for_message,
};
use crate::codec;
use crate::message::Message;
use crate::names::{ComponentName, RunId};
use crate::topic::{TOPIC_PREFIX, Topic};

const NAME: &str = "iceoryx2";
/// Messages a subscriber buffers before the publisher has to wait.
pub const SUBSCRIBER_BUFFER: usize = 4;
/// Slice size a new publisher starts with, bytes (grows by powers of two on demand).
pub const INITIAL_SLICE: usize = 64 * 1024;
/// How often a subscriber takes over connections to new publishers.
pub const CONNECT_PERIOD: Duration = Duration::from_millis(5);

fn err(what: impl std::fmt::Display) -> TransportError {
    TransportError::backend(NAME, what)
}

fn node_name(run: &RunId, component: &ComponentName) -> String {
    format!("{TOPIC_PREFIX}/{run}/{component}")
}

/// One component's iceoryx2 transport (an iceoryx2 node).
pub struct IoxTransport {
    node: Node<ipc_threadsafe::Service>,
    run: RunId,
    component: ComponentName,
    send_timeout: Duration,
    spin: Duration,
    seen: HashSet<ComponentName>,
}

impl std::fmt::Debug for IoxTransport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IoxTransport")
            .field("run", &self.run)
            .field("component", &self.component)
            .finish()
    }
}

impl IoxTransport {
    /// Creates the node (cleaning up nodes of dead processes first).
    pub fn new(cfg: &TransportConfig) -> Result<Self, TransportError> {
        iceoryx2::prelude::set_log_level(LogLevel::Error);
        crate::signals::install();
        let name = NodeName::new(&node_name(&cfg.run, &cfg.component))
            .map_err(|e| err(format!("node name: {e:?}")))?;
        let node = NodeBuilder::new()
            .name(&name)
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<ipc_threadsafe::Service>()
            .map_err(|e| err(format!("cannot create node: {e:?}")))?;
        let cleaned = node.try_cleanup_dead_nodes();
        if cleaned.cleanups > 0 || cleaned.failed_cleanups > 0 {
            tracing::info!(
                cleaned = cleaned.cleanups,
                failed = cleaned.failed_cleanups,
                "removed resources of dead iceoryx2 nodes"
            );
        }
        Ok(Self {
            node,
            run: cfg.run.clone(),
            component: cfg.component.clone(),
            send_timeout: cfg.send_timeout,
            spin: cfg.receive_spin,
            seen: HashSet::new(),
        })
    }

    fn pubsub(
        &self,
        topic: &Topic,
    ) -> Result<PubSubFactory<ipc_threadsafe::Service, [u8], ()>, TransportError> {
        let name = ServiceName::new(&topic.to_string())
            .map_err(|e| err(format!("service name {topic}: {e:?}")))?;
        // Every process opens the service with the same settings, or opening fails.
        self.node
            .service_builder(&name)
            .publish_subscribe::<[u8]>()
            .enable_safe_overflow(false)
            .history_size(0)
            .subscriber_max_buffer_size(SUBSCRIBER_BUFFER)
            .subscriber_max_borrowed_samples(2)
            .max_publishers(4)
            .max_subscribers(8)
            .max_nodes(16)
            .open_or_create()
            .map_err(|e| err(format!("publish-subscribe service {topic}: {e:?}")))
    }

    fn event(
        &self,
        topic: &Topic,
    ) -> Result<
        iceoryx2::service::port_factory::event::PortFactory<ipc_threadsafe::Service>,
        TransportError,
    > {
        let name = ServiceName::new(&topic.to_string())
            .map_err(|e| err(format!("service name {topic}: {e:?}")))?;
        self.node
            .service_builder(&name)
            .event()
            .max_notifiers(8)
            .max_listeners(8)
            .max_nodes(16)
            .open_or_create()
            .map_err(|e| err(format!("event service {topic}: {e:?}")))
    }
}

impl Transport for IoxTransport {
    fn backend(&self) -> Backend {
        Backend::Iceoryx2
    }
    fn run(&self) -> &RunId {
        &self.run
    }
    fn component(&self) -> &ComponentName {
        &self.component
    }

    fn publisher(&mut self, topic: &Topic) -> Result<Box<dyn Publisher>, TransportError> {
        let service = self.pubsub(topic)?;
        let timeout = self.send_timeout;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(INITIAL_SLICE)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .set_backpressure_handler(move |info: &iceoryx2::port::BackpressureInfo| {
                if info.elapsed_time > timeout {
                    BackpressureAction::DiscardDataAndFail
                } else {
                    if info.retries > 1000 {
                        std::thread::sleep(Duration::from_micros(50));
                    }
                    BackpressureAction::Retry
                }
            })
            .create()
            .map_err(|e| err(format!("publisher {topic}: {e:?}")))?;
        let notifier = self
            .event(topic)?
            .notifier_builder()
            .create()
            .map_err(|e| err(format!("notifier {topic}: {e:?}")))?;
        Ok(Box::new(IoxPublisher {
            topic: topic.clone(),
            service,
            publisher,
            notifier,
            send_timeout: timeout,
        }))
    }

    fn subscriber(&mut self, topic: &Topic) -> Result<Box<dyn Subscriber>, TransportError> {
        let service = self.pubsub(topic)?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(SUBSCRIBER_BUFFER)
            .create()
            .map_err(|e| err(format!("subscriber {topic}: {e:?}")))?;
        let listener = self
            .event(topic)?
            .listener_builder()
            .create()
            .map_err(|e| err(format!("listener {topic}: {e:?}")))?;
        Ok(Box::new(IoxSubscriber::new(
            topic.clone(),
            subscriber,
            listener,
            self.spin,
        )))
    }

    fn peer_state(&mut self, peer: &ComponentName) -> Result<PeerState, TransportError> {
        let wanted = node_name(&self.run, peer);
        let (mut alive, mut dead) = (false, false);
        Node::<ipc_threadsafe::Service>::list(self.node.config(), |state| {
            let (details, is_alive) = match &state {
                NodeState::Alive(v) => (v.details().clone(), true),
                NodeState::Dead(v) => (v.details().clone(), false),
                NodeState::Inaccessible(_) | NodeState::Undefined(_) => (None, false),
            };
            if details.is_some_and(|d| d.name().as_str() == wanted) {
                if is_alive {
                    alive = true;
                } else {
                    dead = true;
                }
            }
            CallbackProgression::Continue
        })
        .map_err(|e| err(format!("cannot list nodes: {e:?}")))?;
        Ok(if alive {
            self.seen.insert(peer.clone());
            PeerState::Alive
        } else if dead || self.seen.contains(peer) {
            PeerState::Gone
        } else {
            PeerState::Unknown
        })
    }
}

struct IoxPublisher {
    topic: Topic,
    service: PubSubFactory<ipc_threadsafe::Service, [u8], ()>,
    publisher: iceoryx2::port::publisher::Publisher<ipc_threadsafe::Service, [u8], ()>,
    notifier: Notifier<ipc_threadsafe::Service>,
    send_timeout: Duration,
}

impl IoxPublisher {
    /// Loans `len` bytes of shared memory, lets `write` fill all of them, sends and notifies.
    fn send_with(
        &mut self,
        len: usize,
        write: impl FnOnce(&mut [MaybeUninit<u8>]) -> Result<usize, TransportError>,
    ) -> Result<(), TransportError> {
        let mut sample = self
            .publisher
            .loan_slice_uninit(len)
            .map_err(|e| err(format!("cannot loan {len} bytes on {}: {e:?}", self.topic)))?;
        let written = write(sample.payload_mut())?;
        if written != len {
            return Err(err(format!(
                "encoder wrote {written} bytes into a {len}-byte sample"
            )));
        }
        // SAFETY: `write` initialised all `len` bytes (checked just above).
        let sample = unsafe { sample.assume_init() };
        sample.send().map_err(|e| match e {
            iceoryx2::port::SendError::UnableToDeliver => TransportError::SendTimeout {
                topic: self.topic.to_string(),
                timeout: self.send_timeout,
            },
            e => err(format!("send on {}: {e:?}", self.topic)),
        })?;
        self.notifier
            .notify()
            .map_err(|e| err(format!("notify on {}: {e:?}", self.topic)))?;
        Ok(())
    }
}

impl Publisher for IoxPublisher {
    fn topic(&self) -> &Topic {
        &self.topic
    }
    fn publish(&mut self, msg: &Message) -> Result<(), TransportError> {
        check_topic(&self.topic, msg)?;
        let len = codec::checked_len(msg)?;
        self.send_with(len, |buf| {
            Ok(codec::encode_validated_into_uninit(msg, buf)?)
        })
    }
    fn publish_encoded(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        codec::decode_for(bytes, &self.topic).map_err(|source| TransportError::Decode {
            topic: self.topic.to_string(),
            source,
        })?;
        self.send_with(bytes.len(), |buf| {
            for (d, s) in buf.iter_mut().zip(bytes) {
                d.write(*s);
            }
            Ok(bytes.len().min(buf.len()))
        })
    }
    fn subscriber_count(&mut self) -> Result<usize, TransportError> {
        // Connections to new subscribers are made on send or on this call.
        self.publisher
            .update_connections()
            .map_err(|e| err(format!("update connections on {}: {e:?}", self.topic)))?;
        Ok(self.service.dynamic_config().number_of_subscribers())
    }
    fn wait_for_subscribers(&mut self, n: usize, timeout: Duration) -> Result<(), TransportError> {
        let deadline = Instant::now() + timeout;
        loop {
            check_termination()?;
            let found = self.subscriber_count()?;
            if found >= n {
                // Give the subscribers' connector threads time to take the connection.
                std::thread::sleep(4 * CONNECT_PERIOD);
                return Ok(());
            }
            if Instant::now() >= deadline {
                return Err(TransportError::NoSubscribers {
                    topic: self.topic.to_string(),
                    found,
                    wanted: n,
                    timeout,
                });
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

type IoxSub = iceoryx2::port::subscriber::Subscriber<ipc_threadsafe::Service, [u8], ()>;

struct IoxSubscriber {
    topic: Topic,
    subscriber: Arc<IoxSub>,
    listener: Listener<ipc_threadsafe::Service>,
    stop: Arc<AtomicBool>,
    connector: Option<std::thread::JoinHandle<()>>,
    spin: Duration,
}

impl IoxSubscriber {
    /// A subscriber takes over connections to new publishers only when it calls
    /// `update_connections` (or `receive`); until then a publisher that fills the buffer would
    /// have its messages dropped. A small thread keeps the connections current, so a subscriber
    /// that is busy elsewhere is connected within [`CONNECT_PERIOD`].
    fn new(
        topic: Topic,
        subscriber: IoxSub,
        listener: Listener<ipc_threadsafe::Service>,
        spin: Duration,
    ) -> Self {
        let subscriber = Arc::new(subscriber);
        let stop = Arc::new(AtomicBool::new(false));
        let (s, st) = (subscriber.clone(), stop.clone());
        let connector = std::thread::Builder::new()
            .name("iox-connector".into())
            .spawn(move || {
                while !st.load(Ordering::Relaxed) {
                    if let Err(e) = s.update_connections() {
                        tracing::warn!("iceoryx2 subscriber cannot update connections: {e:?}");
                    }
                    std::thread::sleep(CONNECT_PERIOD);
                }
            })
            .ok();
        Self {
            topic,
            subscriber,
            listener,
            stop,
            connector,
            spin,
        }
    }
}

impl Drop for IoxSubscriber {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.connector.take() {
            let _ = h.join();
        }
    }
}

impl Subscriber for IoxSubscriber {
    fn topic(&self) -> &Topic {
        &self.topic
    }
    fn next_with(
        &mut self,
        timeout: Duration,
        f: &mut dyn FnMut(&[u8]),
    ) -> Result<(), TransportError> {
        let (sub, listener, topic) = (&self.subscriber, &self.listener, &self.topic);
        wait_for_message(
            topic,
            timeout,
            self.spin,
            &mut || match sub.receive() {
                Ok(Some(sample)) => {
                    f(sample.payload());
                    Ok(true)
                }
                Ok(None) => Ok(false),
                Err(e) => Err(err(format!("receive on {topic}: {e:?}"))),
            },
            &mut |wait| match listener.timed_wait(|_| {}, wait) {
                Ok(_) | Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => Ok(()),
                Err(e) => Err(err(format!("wait on {topic}: {e:?}"))),
            },
        )
    }
}
