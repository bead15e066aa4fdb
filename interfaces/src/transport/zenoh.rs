//! zenoh backend: publish/subscribe over TCP or TLS, one host or many.
//!
//! - Synchronous API (`.wait()`; no async runtime in the model). A process that listens
//!   ([`ZenohConfig::listen`]; default an ephemeral loopback port, resolved so it can be
//!   printed) is a zenoh **peer** and routes for its clients; a process that only connects is a
//!   **client** of the peer it connects to (the forcing roles, the recorder, an outside model).
//!   Multicast scouting is off; gossip only with [`ZenohConfig::gossip`]. Endpoints are checked
//!   first ([`ZenohConfig::check`]: plain TCP off loopback needs `insecure`, `tls/` needs
//!   certificates, and then mutual authentication is on).
//! - Publishers use blocking congestion control (no drops) and zenoh's default reliable delivery. The low-latency
//!   transport mode is never enabled (it silently drops messages above ~64 KB).
//! - Subscriber counting: every subscriber also declares a liveliness token
//!   `<topic>/subscriber/<id>`, so a publisher can wait for a given number of subscribers before
//!   its first put (messages published before a subscriber is known are lost).
//! - Liveness: each transport declares the token `seaice/<run>/<component>/alive`; it vanishes
//!   when the session closes or its TCP link drops (a killed process: the kernel closes the
//!   socket, so within milliseconds). A liveliness subscriber on `seaice/<run>/*/alive` keeps
//!   the set of live components up to date, so [`Transport::peer_state`] is a lookup, cheap
//!   enough to call between every slice of a wait.
//! - Run id in use: before declaring its token, a transport asks for a live token of its own
//!   component and run (after waiting up to [`LINK_WAIT`] for a first link when it connects to
//!   endpoints) and fails with [`TransportError::RunIdInUse`] if there is one.

use std::collections::HashSet;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::liveliness::LivelinessToken;
use zenoh::qos::CongestionControl;
use zenoh::sample::Sample;

use super::{
    Backend, PeerState, Publisher, Subscriber, Transport, TransportConfig, TransportError,
    check_encoded, check_topic, timing, wait_for_message,
};
use crate::codec;
use crate::names::{ComponentName, RunId};
use crate::topic::Topic;

const NAME: &str = "zenoh";
const QUERY_TIMEOUT: Duration = Duration::from_millis(500);
/// How long a transport that connects to endpoints waits for its first link before it checks
/// that no live process of its run and component exists.
pub const LINK_WAIT: Duration = Duration::from_secs(1);

fn err(what: impl std::fmt::Display) -> TransportError {
    TransportError::backend(NAME, what)
}

pub use super::zenoh_config::{TlsFiles, ZenohConfig};

/// The zenoh configuration of `z`.
fn to_zenoh(z: &ZenohConfig) -> Result<zenoh::Config, TransportError> {
    let mut c = match &z.config_file {
        Some(p) => zenoh::Config::from_file(p).map_err(|e| {
            TransportError::Config(format!("zenoh configuration {}: {e}", p.display()))
        })?,
        None => zenoh::Config::default(),
    };
    // Values as JSON: quoted and escaped strings, lists of them.
    fn json<T: serde::Serialize + ?Sized>(v: &T) -> String {
        serde_json::to_string(v).expect("strings and lists of strings serialize")
    }
    let set = |c: &mut zenoh::Config, k: &str, v: &str| {
        c.insert_json5(k, v)
            .map_err(|e| err(format!("config {k} = {v}: {e}")))
    };
    let mode = if z.is_client() { "client" } else { "peer" };
    set(&mut c, "mode", &json(mode))?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(&mut c, "scouting/gossip/enabled", &z.gossip.to_string())?;
    set(&mut c, "listen/endpoints", &json(&z.listen))?;
    set(&mut c, "connect/endpoints", &json(&z.connect))?;
    if z.is_client() {
        let ms = z.connect_timeout.as_millis().min(i64::MAX as u128);
        set(&mut c, "connect/timeout_ms", &ms.to_string())?;
        set(
            &mut c,
            "connect/retry",
            "{period_init_ms: 50, period_max_ms: 1000, period_increase_factor: 2}",
        )?;
    }
    set(&mut c, "transport/unicast/lowlatency", "false")?;
    if let Some(t) = &z.tls {
        let path = |p: &Path| json(&p.display().to_string());
        for (key, p) in [
            ("root_ca_certificate", &t.ca),
            ("listen_certificate", &t.cert),
            ("listen_private_key", &t.key),
            ("connect_certificate", &t.cert),
            ("connect_private_key", &t.key),
        ] {
            set(&mut c, &format!("transport/link/tls/{key}"), &path(p))?;
        }
        set(&mut c, "transport/link/tls/enable_mtls", "true")?;
    }
    Ok(c)
}

/// Number of liveliness tokens matching `key` (alive components or subscribers).
fn count_tokens(session: &zenoh::Session, key: &str) -> Result<usize, TransportError> {
    let replies = session
        .liveliness()
        .get(key)
        .timeout(QUERY_TIMEOUT)
        .wait()
        .map_err(|e| err(format!("liveliness query {key}: {e}")))?;
    let mut n = 0;
    while let Ok(reply) = replies.recv() {
        if reply.result().is_ok() {
            n += 1;
        }
    }
    Ok(n)
}

/// Components of the run whose liveliness token exists now, and those ever seen.
#[derive(Debug, Default)]
struct Live {
    alive: HashSet<String>,
    seen: HashSet<String>,
}

/// The component of a liveliness key `seaice/<run>/<component>/alive`.
fn component_of_key(key: &str) -> Option<&str> {
    let mut it = key.rsplit('/');
    match (it.next(), it.next()) {
        (Some("alive"), Some(c)) => Some(c),
        _ => None,
    }
}

/// One component's zenoh session.
pub struct ZenohTransport {
    session: zenoh::Session,
    endpoints: Vec<String>,
    run: RunId,
    component: ComponentName,
    _alive: LivelinessToken,
    live: Arc<Mutex<Live>>,
    _tracker: zenoh::pubsub::Subscriber<()>,
    send_timeout: Duration,
    send_values: codec::Values,
    spin: Duration,
}

impl std::fmt::Debug for ZenohTransport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ZenohTransport")
            .field("run", &self.run)
            .field("component", &self.component)
            .field("zid", &self.session.zid())
            .finish()
    }
}

static SUBSCRIBER_SEQ: AtomicU64 = AtomicU64::new(0);

impl ZenohTransport {
    /// Opens the session, checks that no live process is this component of this run already,
    /// declares this component alive and starts tracking the liveliness of the run's components.
    pub fn new(cfg: &TransportConfig) -> Result<Self, TransportError> {
        crate::signals::install();
        cfg.zenoh.check()?;
        // A free port is found by binding and releasing it; another process may take it before
        // zenoh binds it, so a session that asked for one is retried with a fresh port.
        let attempts = if cfg.zenoh.has_ephemeral() { 3 } else { 1 };
        let mut attempt = 0;
        let (zc, session) = loop {
            attempt += 1;
            let zc = cfg.zenoh.resolve_ports()?;
            match zenoh::open(to_zenoh(&zc)?).wait() {
                Ok(s) => break (zc, s),
                Err(e) if attempt < attempts => {
                    tracing::debug!(
                        "zenoh: listen on {:?} failed ({e}); another port",
                        zc.listen
                    );
                }
                Err(e) => {
                    return Err(err(format!(
                        "cannot open session (listen {:?}, connect {:?}): {e}",
                        zc.listen, zc.connect
                    )));
                }
            }
        };
        if !zc.connect.is_empty() {
            let deadline = Instant::now() + LINK_WAIT;
            let linked = |s: &zenoh::Session| {
                s.info().peers_zid().wait().next().is_some()
                    || s.info().routers_zid().wait().next().is_some()
            };
            while !linked(&session) && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        let key = Topic::liveliness_key(&cfg.run, &cfg.component);
        if count_tokens(&session, &key)? > 0 {
            return Err(TransportError::RunIdInUse {
                run: cfg.run.to_string(),
                component: cfg.component.to_string(),
                pid: None,
                backend: NAME,
            });
        }
        let live = Arc::new(Mutex::new(Live::default()));
        let l = live.clone();
        let tracker = session
            .liveliness()
            .declare_subscriber(format!(
                "{}/{}/*/alive",
                crate::topic::TOPIC_PREFIX,
                cfg.run
            ))
            .history(true)
            .callback(move |sample: Sample| {
                let Some(c) = component_of_key(sample.key_expr().as_str()) else {
                    return;
                };
                let mut l = l.lock().unwrap_or_else(|p| p.into_inner());
                match sample.kind() {
                    zenoh::sample::SampleKind::Put => {
                        l.alive.insert(c.to_owned());
                        l.seen.insert(c.to_owned());
                    }
                    zenoh::sample::SampleKind::Delete => {
                        l.alive.remove(c);
                    }
                }
            })
            .wait()
            .map_err(|e| err(format!("liveliness subscriber: {e}")))?;
        let alive = session
            .liveliness()
            .declare_token(key)
            .wait()
            .map_err(|e| err(format!("liveliness token: {e}")))?;
        Ok(Self {
            session,
            endpoints: zc.listen,
            run: cfg.run.clone(),
            component: cfg.component.clone(),
            _alive: alive,
            live,
            _tracker: tracker,
            send_timeout: cfg.send_timeout,
            send_values: cfg.send_values,
            spin: cfg.receive_spin,
        })
    }
}

impl Transport for ZenohTransport {
    fn backend(&self) -> Backend {
        Backend::Zenoh
    }
    fn endpoints(&self) -> Vec<String> {
        self.endpoints.clone()
    }
    fn run(&self) -> &RunId {
        &self.run
    }
    fn component(&self) -> &ComponentName {
        &self.component
    }

    fn publisher(&mut self, topic: &Topic) -> Result<Box<dyn Publisher>, TransportError> {
        let key = topic.to_string();
        let publisher = self
            .session
            .declare_publisher(key.clone())
            // Diagnostics are best effort: dropped rather than blocking the run.
            .congestion_control(if topic.stream == crate::topic::Stream::Diagnostics {
                CongestionControl::Drop
            } else {
                CongestionControl::Block
            })
            .wait()
            .map_err(|e| err(format!("publisher {key}: {e}")))?;
        Ok(Box::new(ZenohPublisher {
            topic: topic.clone(),
            session: self.session.clone(),
            publisher,
            tokens: format!("{key}/subscriber/*"),
            send_timeout: self.send_timeout,
            values: self.send_values,
        }))
    }

    fn subscriber(&mut self, topic: &Topic) -> Result<Box<dyn Subscriber>, TransportError> {
        let key = topic.to_string();
        let subscriber = self
            .session
            .declare_subscriber(key.clone())
            .wait()
            .map_err(|e| err(format!("subscriber {key}: {e}")))?;
        let n = SUBSCRIBER_SEQ.fetch_add(1, Ordering::Relaxed);
        let token = self
            .session
            .liveliness()
            .declare_token(format!("{key}/subscriber/{}-{n}", self.session.zid()))
            .wait()
            .map_err(|e| err(format!("subscriber token {key}: {e}")))?;
        Ok(Box::new(ZenohSubscriber {
            topic: topic.clone(),
            spin: self.spin,
            subscriber,
            _token: token,
        }))
    }

    fn peer_state(&mut self, peer: &ComponentName) -> Result<PeerState, TransportError> {
        let l = self.live.lock().unwrap_or_else(|p| p.into_inner());
        Ok(if l.alive.contains(peer.as_str()) {
            PeerState::Alive
        } else if l.seen.contains(peer.as_str()) {
            PeerState::Gone
        } else {
            PeerState::Unknown
        })
    }
}

struct ZenohPublisher {
    topic: Topic,
    session: zenoh::Session,
    publisher: zenoh::pubsub::Publisher<'static>,
    tokens: String,
    send_timeout: Duration,
    values: codec::Values,
}

impl ZenohPublisher {
    fn put(&self, bytes: Vec<u8>) -> Result<(), TransportError> {
        let t0 = Instant::now();
        self.publisher
            .put(bytes)
            .wait()
            .map_err(|e| err(format!("put on {}: {e}", self.topic)))?;
        if t0.elapsed() > self.send_timeout {
            return Err(TransportError::SendTimeout {
                topic: self.topic.to_string(),
                timeout: self.send_timeout,
            });
        }
        Ok(())
    }
}

impl Publisher for ZenohPublisher {
    fn topic(&self) -> &Topic {
        &self.topic
    }
    fn publish_any(&mut self, msg: &dyn codec::Encode) -> Result<(), TransportError> {
        let bytes = timing::encoding(|| {
            check_topic(&self.topic, msg)?;
            Ok::<_, TransportError>(codec::encode_any_to_vec(msg, self.values)?)
        })?;
        timing::sending(|| self.put(bytes))
    }
    fn publish_encoded(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        check_encoded(&self.topic, bytes)?;
        timing::sending(|| self.put(bytes.to_vec()))
    }
    fn publish_diagnostics(&mut self, json: &str) -> Result<(), TransportError> {
        crate::diagnostics::check(&self.topic, json)?;
        timing::sending(|| self.put(json.as_bytes().to_vec()))
    }
    #[cfg(feature = "fault-injection")]
    fn publish_unchecked(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        self.put(bytes.to_vec())
    }
    fn subscriber_count(&mut self) -> Result<usize, TransportError> {
        let matching = self
            .publisher
            .matching_status()
            .wait()
            .map_err(|e| err(format!("matching status {}: {e}", self.topic)))?
            .matching();
        if !matching {
            return Ok(0);
        }
        count_tokens(&self.session, &self.tokens)
    }
}

struct ZenohSubscriber {
    topic: Topic,
    spin: Duration,
    subscriber: zenoh::pubsub::Subscriber<FifoChannelHandler<Sample>>,
    _token: LivelinessToken,
}

impl Subscriber for ZenohSubscriber {
    fn topic(&self) -> &Topic {
        &self.topic
    }
    fn next_with(
        &mut self,
        timeout: Duration,
        f: &mut dyn FnMut(&[u8]),
    ) -> Result<(), TransportError> {
        let (sub, topic) = (&self.subscriber, &self.topic);
        let mut deliver = |sample: Sample| {
            let bytes = sample.payload().to_bytes();
            f(&bytes);
        };
        let pending: std::cell::RefCell<Option<Sample>> = std::cell::RefCell::new(None);
        wait_for_message(
            topic,
            timeout,
            self.spin,
            &mut || {
                if let Some(s) = pending.borrow_mut().take() {
                    deliver(s);
                    return Ok(true);
                }
                match sub.try_recv() {
                    Ok(Some(s)) => {
                        deliver(s);
                        Ok(true)
                    }
                    Ok(None) => Ok(false),
                    Err(e) => Err(err(format!("receive on {topic}: {e}"))),
                }
            },
            &mut |wait| {
                *pending.borrow_mut() = sub
                    .recv_timeout(wait)
                    .map_err(|e| err(format!("receive on {topic}: {e}")))?;
                Ok(())
            },
        )
    }
}
