//! In-process backend: bounded queues inside one process, for unit tests and single-process
//! runs. It follows the same contract as the other backends: bounded queues with a blocking send
//! (up to the send timeout), liveness tied to the lifetime of the [`InProcTransport`].

use std::collections::{HashMap, VecDeque};
use std::sync::{Arc, Condvar, LazyLock, Mutex, Weak};
use std::time::{Duration, Instant};

use super::{
    Backend, PeerState, Publisher, Subscriber, Transport, TransportConfig, TransportError,
    check_encoded, check_topic, timing, wait_for_message,
};
use crate::codec;
use crate::names::{ComponentName, RunId};
use crate::topic::Topic;

/// Messages a subscriber queue holds before publishers block.
pub const QUEUE_DEPTH: usize = 16;

#[derive(Debug, Default)]
struct Queue {
    items: Mutex<VecDeque<Vec<u8>>>,
    changed: Condvar,
}

#[derive(Default)]
struct Bus {
    queues: HashMap<String, Vec<Weak<Queue>>>,
    alive: HashMap<(RunId, ComponentName), Vec<Weak<()>>>,
}

static BUS: LazyLock<Mutex<Bus>> = LazyLock::new(|| Mutex::new(Bus::default()));

fn bus() -> std::sync::MutexGuard<'static, Bus> {
    // A panic elsewhere while holding the lock leaves the data consistent (only Vec pushes).
    BUS.lock().unwrap_or_else(|p| p.into_inner())
}

/// One component's in-process transport. Dropping it marks the component gone.
#[derive(Debug)]
pub struct InProcTransport {
    run: RunId,
    component: ComponentName,
    send_timeout: Duration,
    send_values: codec::Values,
    spin: Duration,
    _token: Arc<()>,
}

impl InProcTransport {
    /// Registers the component as alive.
    pub fn new(cfg: &TransportConfig) -> Result<Self, TransportError> {
        let token = Arc::new(());
        bus()
            .alive
            .entry((cfg.run.clone(), cfg.component.clone()))
            .or_default()
            .push(Arc::downgrade(&token));
        Ok(Self {
            run: cfg.run.clone(),
            component: cfg.component.clone(),
            send_timeout: cfg.send_timeout,
            send_values: cfg.send_values,
            spin: cfg.receive_spin,
            _token: token,
        })
    }
}

impl Transport for InProcTransport {
    fn backend(&self) -> Backend {
        Backend::InProcess
    }
    fn run(&self) -> &RunId {
        &self.run
    }
    fn component(&self) -> &ComponentName {
        &self.component
    }
    fn publisher(&mut self, topic: &Topic) -> Result<Box<dyn Publisher>, TransportError> {
        Ok(Box::new(InProcPublisher {
            topic: topic.clone(),
            key: topic.to_string(),
            send_timeout: self.send_timeout,
            values: self.send_values,
        }))
    }
    fn subscriber(&mut self, topic: &Topic) -> Result<Box<dyn Subscriber>, TransportError> {
        let queue = Arc::new(Queue::default());
        bus()
            .queues
            .entry(topic.to_string())
            .or_default()
            .push(Arc::downgrade(&queue));
        Ok(Box::new(InProcSubscriber {
            topic: topic.clone(),
            queue,
            spin: self.spin,
        }))
    }
    fn peer_state(&mut self, peer: &ComponentName) -> Result<PeerState, TransportError> {
        let b = bus();
        Ok(match b.alive.get(&(self.run.clone(), peer.clone())) {
            None => PeerState::Unknown,
            Some(tokens) if tokens.iter().any(|t| t.strong_count() > 0) => PeerState::Alive,
            Some(_) => PeerState::Gone,
        })
    }
}

struct InProcPublisher {
    topic: Topic,
    key: String,
    send_timeout: Duration,
    values: codec::Values,
}

impl InProcPublisher {
    fn live_queues(&self) -> Vec<Arc<Queue>> {
        let mut b = bus();
        let list = b.queues.entry(self.key.clone()).or_default();
        list.retain(|q| q.strong_count() > 0);
        list.iter().filter_map(Weak::upgrade).collect()
    }

    fn deliver(&self, bytes: &[u8]) -> Result<(), TransportError> {
        let deadline = Instant::now() + self.send_timeout;
        for q in self.live_queues() {
            let mut items = q.items.lock().unwrap_or_else(|p| p.into_inner());
            while items.len() >= QUEUE_DEPTH {
                let now = Instant::now();
                if now >= deadline {
                    return Err(TransportError::SendTimeout {
                        topic: self.key.clone(),
                        timeout: self.send_timeout,
                    });
                }
                items = q
                    .changed
                    .wait_timeout(items, deadline - now)
                    .unwrap_or_else(|p| p.into_inner())
                    .0;
            }
            items.push_back(bytes.to_vec());
            q.changed.notify_all();
        }
        Ok(())
    }
}

impl Publisher for InProcPublisher {
    fn topic(&self) -> &Topic {
        &self.topic
    }
    fn publish_any(&mut self, msg: &dyn codec::Encode) -> Result<(), TransportError> {
        let bytes = timing::encoding(|| {
            check_topic(&self.topic, msg)?;
            Ok::<_, TransportError>(codec::encode_any_to_vec(msg, self.values)?)
        })?;
        timing::sending(|| self.deliver(&bytes))
    }
    fn publish_encoded(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        check_encoded(&self.topic, bytes)?;
        timing::sending(|| self.deliver(bytes))
    }
    fn publish_diagnostics(&mut self, json: &str) -> Result<(), TransportError> {
        crate::diagnostics::check(&self.topic, json)?;
        timing::sending(|| self.deliver(json.as_bytes()))
    }
    #[cfg(feature = "fault-injection")]
    fn publish_unchecked(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        self.deliver(bytes)
    }
    fn subscriber_count(&mut self) -> Result<usize, TransportError> {
        Ok(self.live_queues().len())
    }
}

struct InProcSubscriber {
    topic: Topic,
    queue: Arc<Queue>,
    spin: Duration,
}

impl Subscriber for InProcSubscriber {
    fn topic(&self) -> &Topic {
        &self.topic
    }
    fn next_with(
        &mut self,
        timeout: Duration,
        f: &mut dyn FnMut(&[u8]),
    ) -> Result<(), TransportError> {
        let q = &self.queue;
        let lock = || q.items.lock().unwrap_or_else(|p| p.into_inner());
        wait_for_message(
            &self.topic,
            timeout,
            self.spin,
            &mut || {
                let item = lock().pop_front();
                match item {
                    Some(bytes) => {
                        q.changed.notify_all();
                        f(&bytes);
                        Ok(true)
                    }
                    None => Ok(false),
                }
            },
            &mut |wait| {
                let items = lock();
                if items.is_empty() {
                    let _ = q.changed.wait_timeout(items, wait);
                }
                Ok(())
            },
        )
    }
}
