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
//!   are removed when the next node starts (including files iceoryx2's own cleanup leaves
//!   behind when a process was killed during start-up: see `cleanup_dead_nodes`).
//! - Run id in use: a new node fails with [`TransportError::RunIdInUse`] (naming the pid) if a
//!   live node of the same name, i.e. the same run and component, exists.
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
use iceoryx2::service::service_hash::ServiceHash;

use super::{
    Backend, PeerState, Publisher, Subscriber, Transport, TransportConfig, TransportError,
    check_encoded, check_termination, check_topic, timing, wait_for_message,
};
use crate::codec;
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

/// The process id of another live node with the name of `node` (the same run and component), if
/// there is one; `Some(None)` if it exists but its details are unreadable.
fn other_live_node(
    node: &Node<ipc_threadsafe::Service>,
) -> Result<Option<Option<u32>>, TransportError> {
    let (me, name) = (*node.id(), node.name().as_str().to_owned());
    let mut found = None;
    Node::<ipc_threadsafe::Service>::list(node.config(), |state| {
        if let NodeState::Alive(v) = &state
            && *v.id() != me
            && let Some(d) = v.details()
            && d.name().as_str() == name
        {
            found = Some(u32::try_from(d.process_id().value()).ok());
            return CallbackProgression::Stop;
        }
        CallbackProgression::Continue
    })
    .map_err(|e| err(format!("cannot list nodes: {e:?}")))?;
    Ok(found)
}

/// Removes the resources of nodes whose processes died, logging what it did; returns the
/// numbers of nodes cleaned and of those that could not be.
///
/// iceoryx2's own cleanup cannot remove a node killed while it was creating one of its files
/// (a service or port tag, its details): such a file keeps its initial permissions (owner
/// read-write) until it is complete, iceoryx2 skips files in that state, so the node's
/// directory is never empty and is never removed — every later start counted it as a failed
/// cleanup, for ever. Those files belong to nobody (the node's process is dead), so for each
/// node that stays dead after iceoryx2's cleanup they are removed and the cleanup is retried.
fn cleanup_dead_nodes(node: &Node<ipc_threadsafe::Service>) -> (u64, u64) {
    let first = node.try_cleanup_dead_nodes();
    let (mut cleaned, mut failed) = (first.cleanups, 0);
    if first.failed_cleanups > 0 {
        let dir = node_directory_of(node.config());
        let listed = Node::<ipc_threadsafe::Service>::list(node.config(), |state| {
            if let NodeState::Dead(view) = state {
                let id = view.id().value();
                remove_unfinished_files(&dir.join(id.to_string()));
                match view.try_remove_stale_resources() {
                    Ok(()) => cleaned += 1,
                    Err(e) => {
                        failed += 1;
                        tracing::warn!("cannot remove the dead iceoryx2 node {id}: {e:?}");
                    }
                }
            }
            CallbackProgression::Continue
        });
        if let Err(e) = listed {
            tracing::warn!("cannot list iceoryx2 nodes for cleanup: {e:?}");
            failed = first.failed_cleanups;
        }
    }
    if cleaned > 0 || failed > 0 {
        tracing::info!("dead iceoryx2 nodes: {cleaned} cleaned, {failed} failed");
    }
    (cleaned, failed)
}

/// Where POSIX shared memory lives on Linux.
const SHM_DIR: &str = "/dev/shm";

/// Removes iceoryx2 shared-memory segments that were never initialised: empty, write-only (the
/// state between `shm_open` and `ftruncate`) and older than iceoryx2's creation timeout, i.e.
/// left by a process killed while it created a service. iceoryx2's dead-node cleanup, which runs
/// when any node is created, opens the dynamic configuration of each service of a dead node and
/// waits for an empty segment to grow, without a timeout: one such segment made every later
/// node creation on the host hang for ever. A live creator truncates its segment right after
/// creating it, so an old empty one has no owner. A young one (its creator killed a moment ago,
/// or still at work) is waited for until it is as old as the creation timeout, then looked at
/// again: a process started right after such a kill hung before. Runs before the node is
/// created.
fn remove_unfinished_segments(config: &iceoryx2::config::Config) {
    use std::os::unix::fs::PermissionsExt;
    let g = &config.global;
    let prefix = g.prefix.to_string();
    let unfinished = || -> Vec<(std::path::PathBuf, std::fs::Metadata)> {
        let Ok(entries) = std::fs::read_dir(SHM_DIR) else {
            return Vec::new();
        };
        entries
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
            .filter_map(|e| Some((e.path(), e.metadata().ok()?)))
            .filter(|(_, m)| m.is_file() && m.len() == 0 && m.permissions().mode() & 0o777 == 0o200)
            .collect()
    };
    let remove = |path: &std::path::Path| match std::fs::remove_file(path) {
        Ok(()) => tracing::info!("removed the never-initialised segment {}", path.display()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => tracing::warn!("cannot remove {}: {e}", path.display()),
    };
    let mut young = false;
    for (path, meta) in unfinished() {
        if older_than(&meta, g.creation_timeout) {
            remove(&path);
        } else {
            young = true;
        }
    }
    if young {
        // Once: a live creator has sized its segment by then.
        std::thread::sleep(g.creation_timeout + Duration::from_millis(50));
        for (path, meta) in unfinished() {
            if older_than(&meta, g.creation_timeout) {
                remove(&path);
            }
        }
    }
}

/// Removes the files of a dead node's directory that were never completed (still owner
/// read-write, the mode iceoryx2 gives a file until it is written in full).
fn remove_unfinished_files(dir: &std::path::Path) {
    use std::os::unix::fs::PermissionsExt;
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let Ok(meta) = entry.metadata() else { continue };
        if meta.is_file() && meta.permissions().mode() & 0o777 == 0o600 {
            match std::fs::remove_file(entry.path()) {
                Ok(()) => tracing::debug!("removed unfinished {}", entry.path().display()),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => tracing::warn!("cannot remove {}: {e}", entry.path().display()),
            }
        }
    }
}

fn node_directory_of(config: &iceoryx2::config::Config) -> std::path::PathBuf {
    std::path::PathBuf::from(config.global.node_dir().to_string())
}

/// The directory in which iceoryx2 keeps one sub-directory per node (named by the node id in
/// decimal), for diagnostics and tests.
pub fn node_directory() -> std::path::PathBuf {
    iceoryx2::prelude::set_log_level(LogLevel::Error);
    node_directory_of(iceoryx2::config::Config::global_config())
}

/// The directory of iceoryx2's static service configurations, and its creation timeout, for
/// diagnostics and tests.
pub fn service_directory() -> (std::path::PathBuf, Duration) {
    iceoryx2::prelude::set_log_level(LogLevel::Error);
    let g = &iceoryx2::config::Config::global_config().global;
    (
        std::path::PathBuf::from(g.service_dir().to_string()),
        g.creation_timeout,
    )
}

/// One component's iceoryx2 transport (an iceoryx2 node).
pub struct IoxTransport {
    node: Node<ipc_threadsafe::Service>,
    run: RunId,
    component: ComponentName,
    send_timeout: Duration,
    send_values: codec::Values,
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
        remove_unfinished_segments(iceoryx2::config::Config::global_config());
        let node = NodeBuilder::new()
            .name(&name)
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<ipc_threadsafe::Service>()
            .map_err(|e| err(format!("cannot create node: {e:?}")))?;
        tracing::debug!("created iceoryx2 node {}", node.id().value());
        cleanup_dead_nodes(&node);
        if let Some(pid) = other_live_node(&node)? {
            return Err(TransportError::RunIdInUse {
                run: cfg.run.to_string(),
                component: cfg.component.to_string(),
                pid,
                backend: NAME,
            });
        }
        Ok(Self {
            node,
            run: cfg.run.clone(),
            component: cfg.component.clone(),
            send_timeout: cfg.send_timeout,
            send_values: cfg.send_values,
            spin: cfg.receive_spin,
            seen: HashSet::new(),
        })
    }

    /// A service whose creator was killed before it finished (during its start-up) can never
    /// be opened, and iceoryx2 reports `HangsInCreation` after its creation timeout. The
    /// creator writes, in order, the static configuration (unfinished: owner read-write; then
    /// finished: read-only), the service's resources and the dynamic configuration (a
    /// shared-memory segment, write-only until initialised), so a kill leaves either
    /// - an unfinished static configuration, or
    /// - a finished one whose dynamic configuration is missing or was never initialised.
    ///
    /// Neither iceoryx2's dead-node cleanup nor `force_remove_service` touch these. Nobody can
    /// be using such a service (opening it needs both configurations), and a live creator
    /// finishes within the creation timeout, so the files of this service name and pattern
    /// older than that are removed; the caller then opens the service again once.
    fn remove_hung_service(&self, name: &ServiceName, pattern: MessagingPattern, topic: &Topic) {
        use std::os::unix::fs::PermissionsExt;
        tracing::warn!("{topic}: the service's creator died during its creation; removing it");
        let g = &self.node.config().global;
        let dir = std::path::PathBuf::from(g.service_dir().to_string());
        let suffix = g.service.static_config_storage_suffix.to_string();
        let dynamic_suffix = g.service.dynamic_config_storage_suffix.to_string();
        // The file is named after the service's hash (of its name and messaging pattern): a
        // creator killed before it wrote the content leaves an empty or partial file, so the
        // name is what identifies it.
        let hash = ServiceHash::new::<
            <ipc_threadsafe::Service as iceoryx2::service::Service>::ServiceNameHasher,
        >(name, pattern);
        let Ok(entries) = std::fs::read_dir(&dir) else {
            return;
        };
        let remove = |path: &std::path::Path, what: &str| match std::fs::remove_file(path) {
            Ok(()) => tracing::info!("removed the {what} {}", path.display()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => tracing::warn!("cannot remove {}: {e}", path.display()),
        };
        for entry in entries.flatten() {
            let path = entry.path();
            let file_name = entry.file_name().to_string_lossy().into_owned();
            if !(file_name.ends_with(&suffix) && file_name.contains(hash.as_str())) {
                continue;
            }
            // Age, mode and content from one open file, and the same file still at the path
            // when it is removed: a peer that removed these leftovers first may be creating
            // the service afresh under the same name.
            let Ok(mut file) = std::fs::File::open(&path) else {
                continue;
            };
            let Ok(meta) = file.metadata() else { continue };
            if !(meta.is_file() && older_than(&meta, g.creation_timeout)) {
                continue;
            }
            let same_file = || {
                std::fs::metadata(&path).is_ok_and(|now| {
                    use std::os::unix::fs::MetadataExt;
                    now.ino() == meta.ino() && now.mtime_nsec() == meta.mtime_nsec()
                })
            };
            if meta.permissions().mode() & 0o777 == 0o600 {
                if same_file() {
                    remove(&path, "unfinished configuration of the hung service");
                }
                continue;
            }
            // A finished configuration is whole: it names the dynamic part.
            let mut text = String::new();
            if std::io::Read::read_to_string(&mut file, &mut text).is_err() {
                continue;
            }
            let Some(id) = unique_service_id(&text) else {
                continue;
            };
            let tail = format!("_{id}{dynamic_suffix}");
            let shm = match std::fs::read_dir(SHM_DIR) {
                Ok(d) => d,
                Err(e) => {
                    tracing::warn!("cannot list {SHM_DIR}: {e}; leaving {}", path.display());
                    continue;
                }
            };
            let dynamic = shm
                .flatten()
                .find(|e| e.file_name().to_string_lossy().ends_with(&tail));
            match dynamic {
                None if same_file() => {
                    remove(&path, "configuration of the hung service (no dynamic part)");
                }
                None => {}
                Some(d) => {
                    let unfinished = d.metadata().is_ok_and(|m| {
                        m.permissions().mode() & 0o777 == 0o200
                            && older_than(&m, g.creation_timeout)
                    });
                    if unfinished && same_file() {
                        remove(
                            &d.path(),
                            "never-initialised dynamic part of the hung service",
                        );
                        remove(&path, "configuration of the hung service");
                    }
                }
            }
        }
    }

    fn pubsub(
        &self,
        topic: &Topic,
    ) -> Result<PubSubFactory<ipc_threadsafe::Service, [u8], ()>, TransportError> {
        use iceoryx2::service::builder::publish_subscribe::{
            PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
        };
        let name = ServiceName::new(&topic.to_string())
            .map_err(|e| err(format!("service name {topic}: {e:?}")))?;
        // Every process opens the service with the same settings, or opening fails.
        let open = || {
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
        };
        match open() {
            Err(PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                PublishSubscribeOpenError::HangsInCreation,
            )) => {
                self.remove_hung_service(&name, MessagingPattern::PublishSubscribe, topic);
                open()
            }
            other => other,
        }
        .map_err(|e| err(format!("publish-subscribe service {topic}: {e:?}")))
    }

    fn event(
        &self,
        topic: &Topic,
    ) -> Result<
        iceoryx2::service::port_factory::event::PortFactory<ipc_threadsafe::Service>,
        TransportError,
    > {
        use iceoryx2::service::builder::event::{EventOpenError, EventOpenOrCreateError};
        let name = ServiceName::new(&topic.to_string())
            .map_err(|e| err(format!("service name {topic}: {e:?}")))?;
        let open = || {
            self.node
                .service_builder(&name)
                .event()
                .max_notifiers(8)
                .max_listeners(8)
                .max_nodes(16)
                .open_or_create()
        };
        match open() {
            Err(EventOpenOrCreateError::EventOpenError(EventOpenError::HangsInCreation)) => {
                self.remove_hung_service(&name, MessagingPattern::Event, topic);
                open()
            }
            other => other,
        }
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
        // A second handle on the service, for the handler: a subscriber whose process died
        // (a killed recorder, say) never takes its samples; the handler finds it among the
        // service's subscribers, sees its node dead, removes the node's stale resources and
        // skips it, instead of blocking the run until the send timeout.
        let watch = self.pubsub(topic)?;
        let config = self.node.config().clone();
        let timeout = self.send_timeout;
        // Diagnostics are best effort: a full subscriber (a slow watcher) loses a record
        // rather than blocking the run.
        let lossy = topic.stream == crate::topic::Stream::Diagnostics;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(INITIAL_SLICE)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .set_backpressure_handler(move |info: &iceoryx2::port::BackpressureInfo| {
                if lossy {
                    BackpressureAction::DiscardData
                } else if info.elapsed_time > timeout {
                    BackpressureAction::DiscardDataAndFail
                } else if info.retries > 0
                    && info.retries.is_multiple_of(DEAD_CHECK_RETRIES)
                    && subscriber_is_dead(&watch, &config, info.receiver_port_id)
                {
                    tracing::warn!(
                        "a subscriber of this service belongs to a dead process: skipped, its resources removed"
                    );
                    BackpressureAction::DiscardData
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
            values: self.send_values,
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

/// Retries of a blocked send between two checks that the full subscriber is alive (the
/// handler sleeps 50 µs per retry after the first 1000: about every 100 ms).
const DEAD_CHECK_RETRIES: u64 = 2000;

/// Whether the subscriber `port` of `service` belongs to a dead node (whose stale resources
/// are then removed) or is no longer registered at all.
fn subscriber_is_dead(
    service: &PubSubFactory<ipc_threadsafe::Service, [u8], ()>,
    config: &iceoryx2::config::Config,
    port: u128,
) -> bool {
    let mut node = None;
    service.dynamic_config().list_subscribers(|d| {
        if d.subscriber_id.value() == port {
            node = Some(d.node_id);
            CallbackProgression::Stop
        } else {
            CallbackProgression::Continue
        }
    });
    let Some(node) = node else {
        return true;
    };
    let mut dead = false;
    let _ = Node::<ipc_threadsafe::Service>::list(config, |state| {
        if let NodeState::Dead(v) = state
            && *v.id() == node
        {
            dead = true;
            if let Err(e) = v.try_remove_stale_resources() {
                tracing::warn!("cannot remove the stale resources of a dead node: {e:?}");
            }
            return CallbackProgression::Stop;
        }
        CallbackProgression::Continue
    });
    dead
}

struct IoxPublisher {
    topic: Topic,
    service: PubSubFactory<ipc_threadsafe::Service, [u8], ()>,
    publisher: iceoryx2::port::publisher::Publisher<ipc_threadsafe::Service, [u8], ()>,
    notifier: Notifier<ipc_threadsafe::Service>,
    send_timeout: Duration,
    values: codec::Values,
}

impl IoxPublisher {
    /// Sends `bytes` as they are (the callers check them first).
    fn send_bytes(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        self.send_with(bytes.len(), |buf| {
            let n = bytes.len().min(buf.len());
            // SAFETY: `n` bytes fit in both; the sample is a distinct buffer; writing bytes
            // into MaybeUninit<u8> storage is always allowed.
            unsafe {
                std::ptr::copy_nonoverlapping(bytes.as_ptr(), buf.as_mut_ptr().cast::<u8>(), n)
            };
            Ok(n)
        })
    }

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
    fn publish_any(&mut self, msg: &dyn codec::Encode) -> Result<(), TransportError> {
        let len = timing::encoding(|| {
            check_topic(&self.topic, msg)?;
            Ok::<_, TransportError>(msg.structure_len()?)
        })?;
        // The encoder writes into the loaned shared memory: its time is encoding, the rest of
        // the send (loan, deliver, notify) is the transport's.
        let clock = Instant::now();
        let mut encoding = Duration::ZERO;
        let values = self.values;
        let sent = self.send_with(len, |buf| {
            let clock = Instant::now();
            let written = msg.write_checked_into(buf, values);
            encoding = clock.elapsed();
            Ok(written?)
        });
        timing::add_encode(encoding);
        timing::add_send(clock.elapsed().saturating_sub(encoding));
        sent
    }
    fn publish_encoded(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        check_encoded(&self.topic, bytes)?;
        timing::sending(|| self.send_bytes(bytes))
    }
    fn publish_diagnostics(&mut self, json: &str) -> Result<(), TransportError> {
        crate::diagnostics::check(&self.topic, json)?;
        let bytes = json.as_bytes();
        timing::sending(|| self.send_bytes(bytes))
    }
    #[cfg(feature = "fault-injection")]
    fn publish_unchecked(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        self.send_bytes(bytes)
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

/// The unique service id of a service's static configuration (its `[unique_service_id]`
/// table: `unique_value` in the high and `payload_value` in the low 64 bits), which names its
/// dynamic configuration segment.
fn unique_service_id(static_config: &str) -> Option<u128> {
    let mut in_table = false;
    let (mut payload, mut unique) = (None, None);
    for line in static_config.lines().map(str::trim) {
        if line.starts_with('[') {
            in_table = line == "[unique_service_id]";
            continue;
        }
        if !in_table {
            continue;
        }
        let value = |key: &str| -> Option<u64> {
            line.strip_prefix(key)?
                .trim_start()
                .strip_prefix('=')?
                .trim()
                .parse()
                .ok()
        };
        payload = payload.or(value("payload_value"));
        unique = unique.or(value("unique_value"));
    }
    Some(((unique? as u128) << 64) | payload? as u128)
}

/// True when the file was last modified more than `age` ago (false if that is unknown).
fn older_than(meta: &std::fs::Metadata, age: Duration) -> bool {
    meta.modified()
        .ok()
        .and_then(|m| m.elapsed().ok())
        .is_some_and(|a| a > age)
}

#[cfg(test)]
mod tests {
    use super::unique_service_id;

    #[test]
    fn the_unique_service_id_names_the_dynamic_segment() {
        // A static configuration written by iceoryx2 0.10 and the name of its dynamic segment,
        // as found together in /tmp/iceoryx2/services and /dev/shm.
        let text = "service_hash = \"c7ee7ce1ddbb980e837723f13d3ebaed57c56e94\"\n\
                    service_name = \"seaice/probe4/ocean/to-ice\"\nattributes = []\n\n\
                    [iceoryx2_version]\nmajor = 0\nminor = 10\npatch = 0\n\n\
                    [unique_service_id]\npayload_value = 3105778451890571566\n\
                    unique_value = 141733946161\n\n[messaging_pattern.Event]\nmax_nodes = 16\n";
        assert_eq!(
            unique_service_id(text),
            Some(2_614_529_831_392_001_182_745_485_117_742)
        );
        assert_eq!(
            unique_service_id("[unique_service_id]\npayload_value = 1\n"),
            None
        );
        assert_eq!(
            unique_service_id("payload_value = 1\nunique_value = 2\n"),
            None
        );
    }
}
