//! zenoh backend: publish/subscribe over TCP, one host or many.
//!
//! - Peer mode, synchronous API (`.wait()`; no async runtime in the model), multicast scouting
//!   off. Every peer listens on the endpoints of [`ZenohConfig::listen`] (default: an ephemeral
//!   loopback port) and connects to [`ZenohConfig::connect`]; gossip over those links lets peers
//!   that reach one common peer find each other.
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
use std::path::{Path, PathBuf};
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
    check_topic, timing, wait_for_message,
};
use crate::codec;
use crate::message::Message;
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

/// Certificates of a TLS link (PEM files): zenoh's `transport_tls` with mutual authentication,
/// so that only holders of a certificate signed by `ca` can join.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TlsFiles {
    /// The certificate authority every peer's certificate must be signed by.
    pub ca: PathBuf,
    /// This process's certificate (signed by `ca`).
    pub cert: PathBuf,
    /// This process's private key.
    pub key: PathBuf,
}

/// How a process reaches a zenoh network.
///
/// - **Peer mode** when it listens (the ice: it routes for its clients); **client mode** when it
///   only connects (the forcing peers, the recorder, an outside model): everything then goes
///   through the peer it connects to, which is what lets a recorder see every component's
///   messages without gossip.
/// - Multicast scouting is always off; gossip (peers telling each other of more peers) only with
///   [`ZenohConfig::gossip`].
/// - Endpoints are `tcp/HOST:PORT` or `tls/HOST:PORT`. A TCP endpoint off the loopback
///   interface is refused unless [`ZenohConfig::insecure`]: on an open link any process that
///   reaches it can read the run and stop it with an injected `Abort`. `tls/` needs
///   [`ZenohConfig::tls`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ZenohConfig {
    /// Endpoints to listen on, e.g. `tcp/127.0.0.1:7447`; port 0 picks a free port (see
    /// [`ZenohTransport::endpoints`]). Empty with `connect` given: client mode.
    pub listen: Vec<String>,
    /// Endpoints to connect to (retried until they appear, within the connect timeout).
    pub connect: Vec<String>,
    /// Let peers tell each other of further peers (zenoh gossip scouting). Off by default: a
    /// process links only to the endpoints it is given.
    pub gossip: bool,
    /// TLS certificates for `tls/` endpoints (mutual authentication).
    pub tls: Option<TlsFiles>,
    /// Allow `tcp/` endpoints off the loopback interface (no encryption, no authentication).
    pub insecure: bool,
    /// A zenoh configuration file (JSON5) to start from, e.g. with an `access_control` section;
    /// the settings above override its mode, scouting, endpoints and TLS keys.
    pub config_file: Option<PathBuf>,
    /// How long a client keeps trying to reach its endpoints.
    pub connect_timeout: Duration,
}

impl Default for ZenohConfig {
    /// Listen on an ephemeral loopback port, connect to nobody.
    fn default() -> Self {
        Self {
            listen: vec!["tcp/127.0.0.1:0".into()],
            connect: Vec::new(),
            gossip: false,
            tls: None,
            insecure: false,
            config_file: None,
            connect_timeout: Duration::from_secs(60),
        }
    }
}

/// Whether `host` (of an endpoint `proto/host:port`) is the loopback interface.
fn is_loopback(host: &str) -> bool {
    let h = host.trim_start_matches('[').trim_end_matches(']');
    h == "localhost"
        || h.parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

/// `(protocol, host, port)` of an endpoint `proto/host:port[#...]`.
fn split_endpoint(e: &str) -> Result<(&str, &str, u16), TransportError> {
    let bad = |why: &str| TransportError::Config(format!("zenoh endpoint {e:?}: {why}"));
    let (proto, rest) = e
        .split_once('/')
        .ok_or_else(|| bad("expected PROTOCOL/HOST:PORT, e.g. tcp/127.0.0.1:7447"))?;
    let addr = rest.split(['#', '?']).next().unwrap_or(rest);
    let (host, port) = addr
        .rsplit_once(':')
        .ok_or_else(|| bad("no :PORT after the host"))?;
    let port = port
        .parse::<u16>()
        .map_err(|_| bad("the port is not a number in 0..=65535"))?;
    if host.is_empty() {
        return Err(bad("no host"));
    }
    Ok((proto, host, port))
}

impl ZenohConfig {
    /// Listen on `listen` and connect to `connect`, as given on a command line: with neither,
    /// the default ephemeral loopback port; with `connect` alone, a client that listens nowhere.
    pub fn from_endpoints(listen: &[String], connect: &[String]) -> Self {
        let mut z = Self::default();
        if !listen.is_empty() || !connect.is_empty() {
            z.listen = listen.to_vec();
        }
        z.connect = connect.to_vec();
        z
    }

    /// A hub on `endpoint`: listens there.
    pub fn hub(endpoint: &str) -> Self {
        Self::from_endpoints(&[endpoint.to_owned()], &[])
    }
    /// A spoke: a client of the hub at `endpoint`.
    pub fn spoke(endpoint: &str) -> Self {
        Self::from_endpoints(&[], &[endpoint.to_owned()])
    }

    /// Client mode: connects, listens nowhere.
    pub fn is_client(&self) -> bool {
        self.listen.is_empty() && !self.connect.is_empty()
    }

    /// Checks every endpoint: protocol `tcp` or `tls`, `tls` only with certificates, `tcp` off
    /// loopback only when [`Self::insecure`]; and that the certificate files exist.
    pub fn check(&self) -> Result<(), TransportError> {
        if self.listen.is_empty() && self.connect.is_empty() {
            return Err(TransportError::Config(
                "zenoh: neither an endpoint to listen on nor one to connect to".into(),
            ));
        }
        for e in self.listen.iter().chain(&self.connect) {
            let (proto, host, _) = split_endpoint(e)?;
            match proto {
                "tcp" if !self.insecure && !is_loopback(host) => {
                    return Err(TransportError::Config(format!(
                        "zenoh endpoint {e}: plain TCP off the loopback interface lets anyone who reaches it read the run and stop it with an injected Abort; use tls/{host}:PORT with certificates (--tls-ca, --tls-cert, --tls-key; docs/protocol.md, \"Security\") or pass --insecure"
                    )));
                }
                "tcp" => {}
                "tls" if self.tls.is_none() => {
                    return Err(TransportError::Config(format!(
                        "zenoh endpoint {e}: tls needs certificates (--tls-ca, --tls-cert, --tls-key)"
                    )));
                }
                "tls" => {}
                other => {
                    return Err(TransportError::Config(format!(
                        "zenoh endpoint {e}: protocol {other:?} is not supported; use tcp or tls"
                    )));
                }
            }
        }
        if let Some(t) = &self.tls {
            for (what, p) in [
                ("CA certificate", &t.ca),
                ("certificate", &t.cert),
                ("key", &t.key),
            ] {
                if !p.is_file() {
                    return Err(TransportError::Config(format!(
                        "zenoh TLS {what} {}: no such file",
                        p.display()
                    )));
                }
            }
        }
        Ok(())
    }

    /// The listen endpoints with every port 0 replaced by a free port of that host, so that
    /// the endpoint can be printed and given to other processes.
    pub fn resolve_ports(&self) -> Result<Self, TransportError> {
        let mut z = self.clone();
        for e in &mut z.listen {
            let (proto, host, port) = split_endpoint(e)?;
            if port == 0 {
                let bare = host.trim_start_matches('[').trim_end_matches(']');
                let l = std::net::TcpListener::bind((bare, 0)).map_err(|err| {
                    TransportError::Config(format!("zenoh endpoint {e}: cannot bind {host}: {err}"))
                })?;
                let p = l
                    .local_addr()
                    .map_err(|err| TransportError::Config(format!("zenoh endpoint {e}: {err}")))?
                    .port();
                *e = format!("{proto}/{host}:{p}");
            }
        }
        Ok(z)
    }

    fn to_zenoh(&self) -> Result<zenoh::Config, TransportError> {
        let mut c = match &self.config_file {
            Some(p) => zenoh::Config::from_file(p).map_err(|e| {
                TransportError::Config(format!("zenoh configuration {}: {e}", p.display()))
            })?,
            None => zenoh::Config::default(),
        };
        let json = |v: &[String]| serde_json_list(v);
        let set = |c: &mut zenoh::Config, k: &str, v: &str| {
            c.insert_json5(k, v)
                .map_err(|e| err(format!("config {k} = {v}: {e}")))
        };
        let quote = |p: &Path| serde_json_list(&[p.display().to_string()]);
        let mode = if self.is_client() { "client" } else { "peer" };
        set(&mut c, "mode", &format!("\"{mode}\""))?;
        set(&mut c, "scouting/multicast/enabled", "false")?;
        set(
            &mut c,
            "scouting/gossip/enabled",
            if self.gossip { "true" } else { "false" },
        )?;
        set(&mut c, "listen/endpoints", &json(&self.listen))?;
        set(&mut c, "connect/endpoints", &json(&self.connect))?;
        if self.is_client() {
            let ms = self.connect_timeout.as_millis().min(i64::MAX as u128);
            set(&mut c, "connect/timeout_ms", &ms.to_string())?;
            set(
                &mut c,
                "connect/retry",
                "{period_init_ms: 50, period_max_ms: 1000, period_increase_factor: 2}",
            )?;
        }
        set(&mut c, "transport/unicast/lowlatency", "false")?;
        if let Some(t) = &self.tls {
            let one = |p: &Path| {
                quote(p)
                    .trim_start_matches('[')
                    .trim_end_matches(']')
                    .to_owned()
            };
            set(
                &mut c,
                "transport/link/tls/root_ca_certificate",
                &one(&t.ca),
            )?;
            set(
                &mut c,
                "transport/link/tls/listen_certificate",
                &one(&t.cert),
            )?;
            set(
                &mut c,
                "transport/link/tls/listen_private_key",
                &one(&t.key),
            )?;
            set(
                &mut c,
                "transport/link/tls/connect_certificate",
                &one(&t.cert),
            )?;
            set(
                &mut c,
                "transport/link/tls/connect_private_key",
                &one(&t.key),
            )?;
            set(&mut c, "transport/link/tls/enable_mtls", "true")?;
        }
        Ok(c)
    }
}

fn serde_json_list(v: &[String]) -> String {
    let items: Vec<String> = v
        .iter()
        .map(|s| format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\"")))
        .collect();
    format!("[{}]", items.join(","))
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
        let zc = cfg.zenoh.resolve_ports()?;
        let session = zenoh::open(zc.to_zenoh()?).wait().map_err(|e| {
            err(format!(
                "cannot open session (listen {:?}, connect {:?}): {e}",
                zc.listen, zc.connect
            ))
        })?;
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
            spin: cfg.receive_spin,
        })
    }
}

impl ZenohTransport {
    /// The endpoints this session listens on, ports resolved (what other processes connect to).
    pub fn endpoints(&self) -> &[String] {
        &self.endpoints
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
    fn publish(&mut self, msg: &Message) -> Result<(), TransportError> {
        let bytes = timing::encoding(|| {
            check_topic(&self.topic, msg)?;
            Ok::<_, TransportError>(codec::encode_to_vec(msg)?)
        })?;
        timing::sending(|| self.put(bytes))
    }
    fn publish_encoded(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        timing::decoding(|| codec::decode_for(bytes, &self.topic)).map_err(|source| {
            TransportError::Decode {
                topic: self.topic.to_string(),
                source,
            }
        })?;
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
