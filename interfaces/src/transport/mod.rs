//! The transport trait and its backends.
//!
//! A [`Transport`] is one component's connection to the bus for one run. It makes
//! [`Publisher`]s and [`Subscriber`]s for [`Topic`]s and tells whether a peer component is alive.
//! The same contract holds for every backend (the conformance suite in
//! `interfaces/tests/conformance.rs` checks it for each):
//! - messages on one topic arrive complete, in order, without loss (publishers block, up to a
//!   bounded time, when a subscriber falls behind);
//! - a subscriber receives what is published after it exists; a publisher can wait for its
//!   subscribers before sending ([`Publisher::wait_for_subscribers`]);
//! - every receive has a timeout;
//! - a peer that dies (even by SIGKILL) is reported as [`PeerState::Gone`] within a bounded time;
//! - runs with different run ids never see each other's messages;
//! - a message is delivered only while its publisher exists: a component keeps its transport
//!   until its last message was taken (the coupling protocol ends with an acknowledged
//!   `Finish`, and the last to speak waits for its peer to leave).

use std::time::{Duration, Instant};

use thiserror::Error;

use crate::codec;
use crate::error::{DecodeError, EncodeError};
use crate::message::Message;
use crate::names::{ComponentName, RunId};
use crate::topic::Topic;
use crate::view::{self, MessageView};

pub mod inproc;
#[cfg(feature = "iceoryx2")]
pub mod iox;
pub mod timing;
#[cfg(feature = "zenoh")]
pub mod zenoh;
mod zenoh_config;

pub use zenoh_config::{TlsFiles, ZenohConfig};

/// Errors of a transport.
#[derive(Debug, Error)]
pub enum TransportError {
    /// Nothing arrived within the timeout.
    #[error("no message on {topic} within {timeout:?}")]
    Timeout {
        /// The topic waited on.
        topic: String,
        /// How long.
        timeout: Duration,
    },
    /// Not enough subscribers appeared in time.
    #[error("{topic}: {found} of {wanted} subscribers after {timeout:?}")]
    NoSubscribers {
        /// The topic.
        topic: String,
        /// Found.
        found: usize,
        /// Wanted.
        wanted: usize,
        /// How long it waited.
        timeout: Duration,
    },
    /// A subscriber did not take a message within the send timeout.
    #[error("{topic}: a subscriber did not take the message within {timeout:?} (is it alive?)")]
    SendTimeout {
        /// The topic.
        topic: String,
        /// How long it tried.
        timeout: Duration,
    },
    /// The message does not belong on the topic (stream, run or producer differ).
    #[error(transparent)]
    WrongTopic(DecodeError),
    /// SIGINT or SIGTERM arrived while waiting.
    #[error("interrupted by a termination request (SIGINT/SIGTERM)")]
    Interrupted,
    /// The message could not be encoded.
    #[error(transparent)]
    Encode(#[from] EncodeError),
    /// A message arrived but is not valid; the transport stays usable.
    #[error("bad message on {topic}: {source}")]
    Decode {
        /// The topic.
        topic: String,
        /// Why.
        source: DecodeError,
    },
    /// A peer this component was talking to has gone (exited or killed) while it waited.
    #[error("the {peer} process is gone (waiting for {waiting_for})")]
    PeerGone {
        /// The peer component.
        peer: String,
        /// What was being waited for, e.g. "feedback of step 3".
        waiting_for: String,
    },
    /// Another live process already is this component of this run.
    #[error(
        "run id {run:?} is in use: a live {component} process{} already runs it ({backend}); choose another run id or stop that process",
        pid.map(|p| format!(" (pid {p})")).unwrap_or_default()
    )]
    RunIdInUse {
        /// The run.
        run: String,
        /// The component.
        component: String,
        /// Process id of the live process, when the backend knows it.
        pid: Option<u32>,
        /// Which backend found it.
        backend: &'static str,
    },
    /// A diagnostics record that cannot be sent (see [`crate::diagnostics`]).
    #[error(transparent)]
    Diagnostics(#[from] crate::diagnostics::DiagnosticsError),
    /// The transport's settings are not acceptable (an endpoint, a certificate file).
    #[error("{0}")]
    Config(String),
    /// The backend failed.
    #[error("{backend}: {what}")]
    Backend {
        /// Which backend.
        backend: &'static str,
        /// What failed.
        what: String,
    },
}

impl TransportError {
    pub(crate) fn backend(backend: &'static str, what: impl std::fmt::Display) -> Self {
        TransportError::Backend {
            backend,
            what: what.to_string(),
        }
    }
}

/// What is known of a peer component of the same run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PeerState {
    /// Never seen.
    Unknown,
    /// Alive now.
    Alive,
    /// Was alive, is no longer (exited or killed).
    Gone,
}

/// Which backend a transport uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Backend {
    /// Channels inside one process.
    InProcess,
    /// iceoryx2 zero-copy shared memory (one host).
    Iceoryx2,
    /// zenoh over TCP (one or many hosts).
    Zenoh,
}

impl Backend {
    /// Name as used on command lines.
    pub fn as_str(self) -> &'static str {
        match self {
            Backend::InProcess => "inproc",
            Backend::Iceoryx2 => "iceoryx2",
            Backend::Zenoh => "zenoh",
        }
    }
}

impl std::str::FromStr for Backend {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "inproc" | "in-process" => Ok(Backend::InProcess),
            "iceoryx2" | "iox" | "shm" => Ok(Backend::Iceoryx2),
            "zenoh" => Ok(Backend::Zenoh),
            other => Err(format!(
                "unknown transport {other:?}; choose iceoryx2, zenoh or inproc"
            )),
        }
    }
}

/// Publishing end of one topic.
pub trait Publisher {
    /// The topic.
    fn topic(&self) -> &Topic;

    /// Validates, encodes and sends a message, owned or a view. Fails without sending if the
    /// message is invalid or does not belong on this topic's stream. The structure is checked
    /// first; the values are checked as they are written (into the loaned shared-memory sample
    /// for iceoryx2), so each is read once.
    fn publish_any(&mut self, msg: &dyn codec::Encode) -> Result<(), TransportError>;

    /// [`Publisher::publish_any`] of an owned message.
    fn publish(&mut self, msg: &Message) -> Result<(), TransportError> {
        self.publish_any(msg)
    }

    /// [`Publisher::publish_any`] of a view (e.g. one received, forwarded with a new header):
    /// its values are copied from where they lie straight into the outgoing message.
    fn publish_view(&mut self, view: &MessageView<'_>) -> Result<(), TransportError> {
        self.publish_any(view)
    }

    /// Sends bytes that already are an encoded message (replay). They are checked with
    /// [`view::decode_view_for`] first (everything [`codec::decode_for`] checks, without
    /// copying the values out), so nothing invalid leaves this process.
    fn publish_encoded(&mut self, bytes: &[u8]) -> Result<(), TransportError>;

    /// Sends a diagnostics record (a JSON object) on this diagnostics topic, checked with
    /// [`crate::diagnostics::check`] first.
    fn publish_diagnostics(&mut self, json: &str) -> Result<(), TransportError>;

    /// Fault injection for tests (feature `fault-injection`): sends `bytes` exactly as given,
    /// without any of the checks of [`Publisher::publish_encoded`], so a test can put an invalid
    /// message on the bus and check that the receiver rejects it.
    #[cfg(feature = "fault-injection")]
    fn publish_unchecked(&mut self, bytes: &[u8]) -> Result<(), TransportError>;

    /// Number of subscribers currently connected.
    fn subscriber_count(&mut self) -> Result<usize, TransportError>;

    /// Waits until at least `n` subscribers are connected (stops on SIGINT/SIGTERM).
    fn wait_for_subscribers(&mut self, n: usize, timeout: Duration) -> Result<(), TransportError> {
        let deadline = std::time::Instant::now() + timeout;
        loop {
            check_termination()?;
            let found = self.subscriber_count()?;
            if found >= n {
                return Ok(());
            }
            if std::time::Instant::now() >= deadline {
                return Err(TransportError::NoSubscribers {
                    topic: self.topic().to_string(),
                    found,
                    wanted: n,
                    timeout,
                });
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

/// Receiving end of one topic.
pub trait Subscriber {
    /// The topic.
    fn topic(&self) -> &Topic;

    /// Waits up to `timeout` for the next message and hands its raw bytes to `f` (for
    /// shared memory: without copying them out first).
    fn next_with(
        &mut self,
        timeout: Duration,
        f: &mut dyn FnMut(&[u8]),
    ) -> Result<(), TransportError>;

    /// Receives and decodes the next message.
    fn receive(&mut self, timeout: Duration) -> Result<Message, TransportError> {
        let topic = self.topic().clone();
        let mut out = None;
        self.next_with(timeout, &mut |b| {
            out = Some(timing::decoding(|| codec::decode_for(b, &topic)))
        })?;
        taken(&topic, out)
    }

    /// Receives the next message as a [`MessageView`] of the received bytes (for iceoryx2:
    /// of the shared-memory sample, without copying it), checked exactly as
    /// [`Subscriber::receive`] checks, and hands it to `f`. The view lives only during `f`:
    /// copy out what must outlive it.
    fn receive_view(
        &mut self,
        timeout: Duration,
        f: &mut dyn FnMut(&MessageView<'_>),
    ) -> Result<(), TransportError> {
        let topic = self.topic().clone();
        let mut out = None;
        self.next_with(timeout, &mut |b| {
            out = Some(
                timing::decoding(|| view::decode_view_for(b, &topic)).map(|v| {
                    f(&v);
                }),
            )
        })?;
        taken(&topic, out)
    }

    /// Receives the next message as bytes, checked to be a valid message of this stream.
    fn receive_encoded(&mut self, timeout: Duration) -> Result<Vec<u8>, TransportError> {
        let topic = self.topic().clone();
        let mut out = None;
        self.next_with(timeout, &mut |b| {
            out = Some(timing::decoding(|| view::decode_view_for(b, &topic)).map(|_| b.to_vec()))
        })?;
        taken(&topic, out)
    }
}

/// One component's connection to the bus for one run.
pub trait Transport {
    /// The backend.
    fn backend(&self) -> Backend;
    /// The run.
    fn run(&self) -> &RunId;
    /// This component.
    fn component(&self) -> &ComponentName;
    /// A publisher for `topic` (normally a topic this component produces).
    fn publisher(&mut self, topic: &Topic) -> Result<Box<dyn Publisher>, TransportError>;
    /// A subscriber for `topic`.
    fn subscriber(&mut self, topic: &Topic) -> Result<Box<dyn Subscriber>, TransportError>;
    /// Liveness of another component of the same run.
    fn peer_state(&mut self, peer: &ComponentName) -> Result<PeerState, TransportError>;
    /// Network endpoints this transport listens on, for other processes to connect to (zenoh:
    /// e.g. `tcp/127.0.0.1:40123`); empty for backends without any.
    fn endpoints(&self) -> Vec<String> {
        Vec::new()
    }
}

/// `Err(Interrupted)` once SIGINT or SIGTERM has been received.
pub(crate) fn check_termination() -> Result<(), TransportError> {
    if crate::signals::termination_requested() {
        Err(TransportError::Interrupted)
    } else {
        Ok(())
    }
}

/// Checks that `msg` belongs on `topic` before it is sent.
pub(crate) fn check_topic(topic: &Topic, msg: &dyn codec::Encode) -> Result<(), TransportError> {
    codec::check_header_belongs(msg.header(), msg.stream(), topic)
        .map_err(TransportError::WrongTopic)
}

/// Checks that `bytes` are a valid message of `topic` before they are sent as they are.
pub(crate) fn check_encoded(topic: &Topic, bytes: &[u8]) -> Result<(), TransportError> {
    taken(
        topic,
        Some(timing::decoding(|| view::decode_view_for(bytes, topic)).map(|_| ())),
    )
}

/// What a receive's decoding of the message handed over gave: the value, its decoding error
/// named with the topic, or a backend error if no message was handed over.
fn taken<T>(topic: &Topic, out: Option<Result<T, DecodeError>>) -> Result<T, TransportError> {
    match out {
        Some(Ok(m)) => Ok(m),
        Some(Err(source)) => Err(TransportError::Decode {
            topic: topic.to_string(),
            source,
        }),
        None => Err(TransportError::backend(
            "transport",
            "receive produced no message",
        )),
    }
}

/// Longest single sleep inside a wait, so termination requests are seen promptly.
pub const WAIT_SLICE: Duration = Duration::from_millis(100);

/// The receive loop every backend shares: poll `try_once` (which returns true once it handed a
/// message over) busily for up to `spin`, then sleep in `block` (the backend's event wait) in
/// slices of at most [`WAIT_SLICE`], checking for SIGINT/SIGTERM in between, until `timeout`.
pub(crate) fn wait_for_message(
    topic: &Topic,
    timeout: Duration,
    spin: Duration,
    try_once: &mut dyn FnMut() -> Result<bool, TransportError>,
    block: &mut dyn FnMut(Duration) -> Result<(), TransportError>,
) -> Result<(), TransportError> {
    let start = Instant::now();
    let deadline = start + timeout;
    let spin_until = start + spin.min(timeout);
    loop {
        timing::begin_take();
        let clock = Instant::now();
        if try_once()? {
            timing::add_take(clock.elapsed());
            return Ok(());
        }
        timing::add_wait(clock.elapsed());
        let now = Instant::now();
        if now < spin_until {
            std::hint::spin_loop();
            timing::add_wait(now.elapsed());
            continue;
        }
        check_termination()?;
        if now >= deadline {
            return Err(TransportError::Timeout {
                topic: topic.to_string(),
                timeout,
            });
        }
        let clock = Instant::now();
        let blocked = block((deadline - now).min(WAIT_SLICE));
        timing::add_wait(clock.elapsed());
        blocked?;
    }
}

/// Waits for the first message on any of `subs`, up to `timeout`; returns its index in `subs`
/// and the message. Polls the subscribers in turn (the first with short sleeps, the others
/// without waiting), so a data stream and a control stream can be watched together.
pub fn receive_first(
    subs: &mut [&mut dyn Subscriber],
    timeout: Duration,
) -> Result<(usize, Message), TransportError> {
    const POLL: Duration = Duration::from_millis(5);
    let deadline = Instant::now() + timeout;
    let take = |k: usize, s: &mut dyn Subscriber, wait| match s.receive(wait) {
        Ok(m) => Ok(Some((k, m))),
        Err(TransportError::Timeout { .. }) => Ok(None),
        Err(e) => Err(e),
    };
    loop {
        // What is already there, on every subscriber (a Finish on the control stream must not
        // wait for a poll of the data stream); then a short wait on the first, never past the
        // deadline (so a zero timeout is one pass).
        for (k, s) in subs.iter_mut().enumerate() {
            if let Some(got) = take(k, &mut **s, Duration::ZERO)? {
                return Ok(got);
            }
        }
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            let topics: Vec<String> = subs.iter().map(|s| s.topic().to_string()).collect();
            return Err(TransportError::Timeout {
                topic: topics.join(" | "),
                timeout,
            });
        }
        if let Some(got) = take(0, &mut *subs[0], left.min(POLL))? {
            return Ok(got);
        }
    }
}

/// Longest slice of a wait on a peer between two checks of its liveness: a peer that dies is
/// reported within about this time plus the backend's detection time (a zenoh link drop or an
/// iceoryx2 node whose process is gone: milliseconds).
pub const LIVENESS_SLICE: Duration = Duration::from_millis(200);

/// `Err(PeerGone)` if `peer` is known to have gone.
fn check_peer(
    t: &mut dyn Transport,
    peer: &ComponentName,
    waiting_for: &dyn Fn() -> String,
) -> Result<(), TransportError> {
    if t.peer_state(peer)? == PeerState::Gone {
        return Err(TransportError::PeerGone {
            peer: peer.to_string(),
            waiting_for: waiting_for(),
        });
    }
    Ok(())
}

/// [`receive_first`] on messages of `peer`, which must stay alive: waits in slices of at most
/// [`LIVENESS_SLICE`] and checks [`Transport::peer_state`] before and between them, so a peer that
/// dies is reported as [`TransportError::PeerGone`] (naming it and `waiting_for`) within a
/// fraction of a second instead of at the end of `timeout`. A peer not seen yet (`Unknown`) may
/// still start; only a peer seen alive and then gone stops the wait early.
pub fn receive_first_from(
    t: &mut dyn Transport,
    peer: &ComponentName,
    waiting_for: &dyn Fn() -> String,
    subs: &mut [&mut dyn Subscriber],
    timeout: Duration,
) -> Result<(usize, Message), TransportError> {
    let deadline = Instant::now() + timeout;
    // A message already there needs no liveness check (which, over iceoryx2, lists the nodes).
    match receive_first(subs, Duration::ZERO) {
        Err(TransportError::Timeout { .. }) => {}
        other => return other,
    }
    loop {
        if let Err(gone) = check_peer(t, peer, waiting_for) {
            // What the peer sent before it left (its Abort, typically) comes first.
            return match receive_first(subs, Duration::ZERO) {
                Err(TransportError::Timeout { .. }) => Err(gone),
                other => other,
            };
        }
        let left = deadline.saturating_duration_since(Instant::now());
        match receive_first(subs, left.min(LIVENESS_SLICE)) {
            Err(TransportError::Timeout { .. }) if !left.is_zero() => {}
            Err(TransportError::Timeout { topic, .. }) => {
                // A timeout from a peer that died in the last slice is reported as its death.
                check_peer(t, peer, waiting_for)?;
                return Err(TransportError::Timeout { topic, timeout });
            }
            other => return other,
        }
    }
}

/// [`Subscriber::receive`] of a message of `peer`, watching its liveness as
/// [`receive_first_from`] does.
pub fn receive_from(
    t: &mut dyn Transport,
    peer: &ComponentName,
    waiting_for: &dyn Fn() -> String,
    sub: &mut dyn Subscriber,
    timeout: Duration,
) -> Result<Message, TransportError> {
    receive_first_from(t, peer, waiting_for, &mut [sub], timeout).map(|(_, m)| m)
}

/// [`Publisher::wait_for_subscribers`] for subscribers of `peer`, which must stay alive: fails
/// with [`TransportError::PeerGone`] as soon as the peer was seen and has gone.
pub fn wait_for_subscribers_of(
    t: &mut dyn Transport,
    peer: &ComponentName,
    publisher: &mut dyn Publisher,
    n: usize,
    timeout: Duration,
) -> Result<(), TransportError> {
    let deadline = Instant::now() + timeout;
    let what = format!("a subscriber of {}", publisher.topic());
    let waiting_for = || what.clone();
    loop {
        check_peer(t, peer, &waiting_for)?;
        let left = deadline.saturating_duration_since(Instant::now());
        match publisher.wait_for_subscribers(n, left.min(LIVENESS_SLICE)) {
            Err(TransportError::NoSubscribers { topic, found, .. }) if left <= LIVENESS_SLICE => {
                check_peer(t, peer, &waiting_for)?;
                return Err(TransportError::NoSubscribers {
                    topic,
                    found,
                    wanted: n,
                    timeout,
                });
            }
            Err(TransportError::NoSubscribers { .. }) => {}
            other => return other,
        }
    }
}

/// Longest time a component that sent `Abort` stays for its peer to take it and leave (a
/// message is delivered only while its publisher exists).
pub const ABORT_LINGER: Duration = Duration::from_secs(2);

/// Waits until `peer` is no longer alive, at most `bound` (so that a last message reaches it).
pub fn wait_until_gone(t: &mut dyn Transport, peer: &ComponentName, bound: Duration) {
    let deadline = Instant::now() + bound;
    while Instant::now() < deadline && !crate::signals::termination_requested() {
        match t.peer_state(peer) {
            Ok(PeerState::Alive) => std::thread::sleep(Duration::from_millis(5)),
            _ => return,
        }
    }
}

/// Publishes `Control::Abort { reason }` on `control` (a topic of this component's control
/// stream), best effort: waits briefly for a subscriber (so the peer that is about to be left
/// alone learns why), truncates an over-long reason, and logs instead of failing if it cannot
/// be sent. Every coupling loop calls it before it stops with an error, then
/// [`wait_until_gone`] with [`ABORT_LINGER`].
pub fn publish_abort(
    control: &mut dyn Publisher,
    step: u64,
    model_time_s: f64,
    reason: &str,
) -> bool {
    const SUBSCRIBER_WAIT: Duration = Duration::from_millis(500);
    let topic = control.topic().clone();
    let mut reason = reason.to_owned();
    if reason.len() > codec::MAX_REASON_LEN {
        let mut end = codec::MAX_REASON_LEN;
        while !reason.is_char_boundary(end) {
            end -= 1;
        }
        reason.truncate(end);
    }
    let time = if model_time_s.is_finite() {
        model_time_s
    } else {
        0.0
    };
    let msg = Message::new(
        &topic.run,
        &topic.producer,
        step,
        time,
        crate::message::Body::Control(crate::message::Control::Abort {
            reason: reason.clone(),
        }),
    );
    if let Err(e) = control.wait_for_subscribers(1, SUBSCRIBER_WAIT) {
        tracing::debug!("abort on {topic}: {e}; sending anyway");
    }
    match control.publish(&msg) {
        Ok(()) => {
            tracing::info!("sent Abort on {topic}: {reason}");
            true
        }
        Err(e) => {
            tracing::warn!("could not send Abort on {topic} ({reason}): {e}");
            false
        }
    }
}

/// Default busy-poll time of a receive before it sleeps.
pub const DEFAULT_RECEIVE_SPIN: Duration = Duration::from_micros(100);

/// Settings to open a transport of any backend.
#[derive(Clone, Debug)]
pub struct TransportConfig {
    /// Which backend.
    pub backend: Backend,
    /// The run.
    pub run: RunId,
    /// This component.
    pub component: ComponentName,
    /// How long a publisher keeps trying to hand a message to a full subscriber before it reports
    /// [`TransportError::SendTimeout`].
    pub send_timeout: Duration,
    /// How long a receive polls busily before it sleeps on the backend's wake-up event. A short
    /// spin hides the scheduler's wake-up latency (tens of µs on a virtual machine) for messages
    /// that arrive quickly; `Duration::ZERO` gives pure event wake-up.
    pub receive_spin: Duration,
    /// Whether a publisher scans every field value before sending
    /// ([`codec::Values::Checked`]), or checks the structure and leaves the values to the
    /// receiver, whose decoder checks everything ([`codec::Values::LeftToReceiver`]: one value
    /// scan per leg instead of two).
    pub send_values: codec::Values,
    /// zenoh settings (ignored by the other backends).
    pub zenoh: ZenohConfig,
}

impl TransportConfig {
    /// Defaults: 60 s send timeout, [`DEFAULT_RECEIVE_SPIN`], zenoh on loopback.
    pub fn new(backend: Backend, run: RunId, component: ComponentName) -> Self {
        Self {
            backend,
            run,
            component,
            send_timeout: Duration::from_secs(60),
            receive_spin: DEFAULT_RECEIVE_SPIN,
            send_values: codec::Values::Checked,
            zenoh: ZenohConfig::default(),
        }
    }
}

/// Opens a transport of the configured backend.
pub fn open(cfg: &TransportConfig) -> Result<Box<dyn Transport>, TransportError> {
    Ok(match cfg.backend {
        Backend::InProcess => Box::new(inproc::InProcTransport::new(cfg)?),
        #[cfg(feature = "iceoryx2")]
        Backend::Iceoryx2 => Box::new(iox::IoxTransport::new(cfg)?),
        #[cfg(feature = "zenoh")]
        Backend::Zenoh => Box::new(zenoh::ZenohTransport::new(cfg)?),
        #[allow(unreachable_patterns)] // with every backend built in
        other => {
            return Err(TransportError::Config(format!(
                "this build has no {} backend: build interfaces with its cargo feature (\"{}\")",
                other.as_str(),
                other.as_str()
            )));
        }
    })
}
