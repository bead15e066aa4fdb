//! The recorder: a passive subscriber of every stream of a run ([`crate::recorded_topics`])
//! that writes each message, as the bytes that crossed the bus, into a recording
//! ([`crate::file`]).
//!
//! The recording protocol (what the other components do for it, given `--recorded`):
//! - every component of a recorded run waits, before its first message on a topic, until the
//!   recorder subscribes to that topic too; so the recorder misses nothing, handshakes
//!   included;
//! - every component stays on the bus at its end until the recorder has left (a message is
//!   delivered only while its publisher exists), at most its timeout.
//!
//! The recorder leaves when the run is over: the ice's `Finish` and the `Finish` of every
//! other producer that announced itself (a handshake) are recorded; or 0.5 s after the last
//! message once an `Abort` was recorded; or when the ice has gone; or on SIGINT/SIGTERM (once
//! the bus has been quiet for 0.5 s, at most 3 s later). Each time, everything still pending is
//! recorded first and the file is finished with its summary and index, also when the recorder
//! stops on an error of its own. The file is flushed after every message of the ice's feedback and
//! whenever the bus is quiet, so a SIGKILL loses at most the step being written.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use interfaces::transport::TransportError;
use interfaces::view::{self, BodyView};
use interfaces::{ComponentName, Control, PeerState, Stream, Subscriber, Topic, Transport};

use crate::file::{RecordError, RecordingWriter};

/// Name of the metadata record that describes the run.
pub const RUN_METADATA: &str = "seaice.run";

/// How the recorder runs.
#[derive(Clone, Debug)]
pub struct RecorderSettings {
    /// The recording to write; it must not exist. Created at the first message (so a run that
    /// never starts leaves no file).
    pub out: PathBuf,
    /// Written as the [`RUN_METADATA`] record (scene, version, transport, ...).
    pub metadata: BTreeMap<String, String>,
}

/// Why the recording ended.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Ending {
    /// Every producer finished.
    Finished,
    /// A component aborted the run.
    Aborted {
        /// Who.
        by: String,
        /// Its reason.
        reason: String,
    },
    /// The ice left without a `Finish`.
    IceGone,
    /// SIGINT or SIGTERM.
    Interrupted,
}

impl std::fmt::Display for Ending {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Ending::Finished => write!(f, "the run finished"),
            Ending::Aborted { by, reason } => write!(f, "the {by} aborted the run: {reason}"),
            Ending::IceGone => write!(f, "the ice left without finishing"),
            Ending::Interrupted => write!(f, "interrupted (SIGINT/SIGTERM)"),
        }
    }
}

/// What the recorder did.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordSummary {
    /// The file, if any message came.
    pub file: Option<PathBuf>,
    /// Messages recorded.
    pub messages: u64,
    /// Bytes of messages recorded.
    pub bytes: u64,
    /// Messages that did not decode (recorded anyway, at the last model time seen).
    pub undecodable: u64,
    /// Time spent decoding headers and writing the file (not waiting).
    pub busy: Duration,
    /// Why it ended.
    pub ending: Ending,
}

/// How long the recorder stays after a recorded `Abort` once the bus is quiet.
pub const ABORT_QUIET: Duration = Duration::from_millis(500);
/// Longest time the recorder stays after SIGINT/SIGTERM to record the components' last words.
pub const TERMINATION_LINGER: Duration = Duration::from_secs(3);
/// How long the recorder waits for the other producers' `Finish` after the ice's.
pub const FINISH_WAIT: Duration = Duration::from_secs(10);
/// How often the recorder checks, while the bus is quiet, whether the ice is still there.
const LIVENESS_EVERY: Duration = Duration::from_millis(100);
/// Sleep between two passes over the subscribers when nothing came, for the first
/// [`IDLE_FAST_PASSES`] quiet passes after a message (a burst: the next message of a step is
/// near); then [`IDLE_SLOW`], so that a recorder waiting through the ice's computation of a
/// step takes next to no CPU from it (a subscriber buffers 4 messages, a step sends one per
/// stream, so no publisher waits for it).
const IDLE: Duration = Duration::from_millis(1);
/// See [`IDLE`].
const IDLE_SLOW: Duration = Duration::from_millis(10);
/// See [`IDLE`].
const IDLE_FAST_PASSES: u32 = 20;

fn wall_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos().min(u128::from(u64::MAX)) as u64)
}

struct State {
    out: PathBuf,
    metadata: BTreeMap<String, String>,
    writer: Option<RecordingWriter>,
    dirty: bool,
    last_time_s: f64,
    announced: Vec<ComponentName>,
    finished: Vec<ComponentName>,
    abort: Option<(String, String)>,
    last_message: Instant,
    summary: RecordSummary,
}

impl State {
    fn writer(&mut self) -> Result<&mut RecordingWriter, RecordError> {
        if self.writer.is_none() {
            let mut w = RecordingWriter::create_new(&self.out)?;
            w.write_metadata(RUN_METADATA, &self.metadata)?;
            self.summary.file = Some(self.out.clone());
            self.writer = Some(w);
        }
        Ok(self.writer.as_mut().expect("just created"))
    }

    fn take(&mut self, topic: &Topic, bytes: &[u8]) -> Result<(), RecordError> {
        let clock = Instant::now();
        let name = topic.to_string();
        // A model time that cannot be a log time (before 1970, past 2554) is recorded at the
        // last one seen rather than lost.
        let loggable = |t: f64| crate::file::log_time_ns("", t).is_ok();
        if topic.stream == Stream::Diagnostics {
            // JSON, on a channel any MCAP tool plots; the log time is the record's model time.
            let time = interfaces::diagnostics::time_and_step(bytes)
                .map(|(t, _)| t)
                .filter(|&t| loggable(t))
                .unwrap_or(self.last_time_s);
            self.writer()?.write_json(&name, time, wall_ns(), bytes)?;
        } else {
            // Checked in place (a view of the received bytes): the values are not copied.
            let time = match view::decode_view_for(bytes, topic) {
                Ok(m) => {
                    let time = m.header.model_time_s;
                    self.note(&topic.producer, &m.body);
                    if loggable(time) {
                        time
                    } else {
                        self.last_time_s
                    }
                }
                Err(e) => {
                    self.summary.undecodable += 1;
                    eprintln!(
                        "recorder: {topic}: a message that does not decode ({e}); recorded as is"
                    );
                    self.last_time_s
                }
            };
            self.last_time_s = time;
            self.writer()?.write(&name, time, wall_ns(), bytes)?;
        }
        self.dirty = true;
        self.summary.messages += 1;
        self.summary.bytes += bytes.len() as u64;
        // The ice's feedback ends a coupling step: on disk before the next one.
        if topic.producer == ComponentName::ice()
            && matches!(topic.stream, Stream::ToOcean | Stream::ToAtmosphere)
        {
            self.flush()?;
        }
        self.last_message = Instant::now();
        self.summary.busy += clock.elapsed();
        Ok(())
    }

    /// Notes what a message of `producer` says of the run's progress (handshake, finish, abort).
    fn note(&mut self, producer: &ComponentName, body: &BodyView<'_>) {
        match body {
            BodyView::Handshake(_) if !self.announced.contains(producer) => {
                self.announced.push(producer.clone());
            }
            BodyView::Control(Control::Finish) if !self.finished.contains(producer) => {
                self.finished.push(producer.clone());
            }
            BodyView::Control(Control::Abort { reason }) if self.abort.is_none() => {
                self.abort = Some((producer.to_string(), reason.clone()));
            }
            _ => {}
        }
    }

    fn flush(&mut self) -> Result<(), RecordError> {
        if self.dirty
            && let Some(w) = self.writer.as_mut()
        {
            w.flush()?;
            self.dirty = false;
        }
        Ok(())
    }

    /// Every producer that announced itself finished (the ice among them).
    fn all_finished(&self) -> bool {
        self.finished.contains(&ComponentName::ice())
            && self.announced.iter().all(|p| self.finished.contains(p))
    }
}

/// Errors of the recorder.
#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    /// The bus failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The file failed.
    #[error(transparent)]
    File(#[from] RecordError),
}

/// Takes everything pending on every subscriber; true if anything came.
fn drain(subs: &mut [Box<dyn Subscriber>], st: &mut State) -> Result<bool, RecorderError> {
    let mut any = false;
    for s in subs.iter_mut() {
        let topic = s.topic().clone();
        loop {
            let mut got = None;
            match s.next_with(Duration::ZERO, &mut |b| got = Some(st.take(&topic, b))) {
                Ok(()) => {
                    any = true;
                    if let Some(res) = got {
                        res?;
                    }
                }
                Err(TransportError::Timeout { .. }) => break,
                Err(e) => return Err(e.into()),
            }
        }
    }
    Ok(any)
}

/// Records every stream of `t`'s run until the run is over (see the module's text). `t` is
/// the recorder's own connection (component [`ComponentName::recorder`]). Stops on its own
/// errors only: a broken run is what it records.
pub fn record(
    t: &mut dyn Transport,
    settings: &RecorderSettings,
) -> Result<RecordSummary, RecorderError> {
    let run = t.run().clone();
    let mut subs = Vec::new();
    for topic in crate::recorded_topics(&run) {
        subs.push(t.subscriber(&topic)?);
    }
    eprintln!(
        "recorder: subscribed to the {} streams of run {run}; recording into {}",
        subs.len(),
        settings.out.display()
    );
    let mut st = State {
        out: settings.out.clone(),
        metadata: settings.metadata.clone(),
        writer: None,
        dirty: false,
        last_time_s: 0.0,
        announced: Vec::new(),
        finished: Vec::new(),
        abort: None,
        last_message: Instant::now(),
        summary: RecordSummary {
            file: None,
            messages: 0,
            bytes: 0,
            undecodable: 0,
            busy: Duration::ZERO,
            ending: Ending::Finished,
        },
    };
    let looped = record_loop(t, &mut subs, &mut st);
    // The file is finished (summary and index) whatever ended the loop.
    let clock = Instant::now();
    let finished = match st.writer.take() {
        Some(w) => w.finish(),
        None => Ok(()),
    };
    st.summary.busy += clock.elapsed();
    st.summary.ending = looped?;
    finished?;
    Ok(st.summary)
}

/// The recorder's loop; returns why it ended.
fn record_loop(
    t: &mut dyn Transport,
    subs: &mut [Box<dyn Subscriber>],
    st: &mut State,
) -> Result<Ending, RecorderError> {
    let mut ice_finished_at: Option<Instant> = None;
    let mut stopping_since: Option<Instant> = None;
    let mut liveness_checked = Instant::now();
    let mut quiet_passes = 0u32;
    let ending = loop {
        if drain(subs, st)? {
            quiet_passes = 0;
            continue;
        }
        quiet_passes = quiet_passes.saturating_add(1);
        st.flush()?;
        if st.all_finished() {
            break Ending::Finished;
        }
        if interfaces::signals::termination_requested() {
            // The components are stopping too and may still send their Abort: record what
            // comes while the bus is not quiet, at most TERMINATION_LINGER.
            let since = *stopping_since.get_or_insert_with(Instant::now);
            if since.elapsed() > TERMINATION_LINGER
                || (since.elapsed() > ABORT_QUIET && st.last_message.elapsed() > ABORT_QUIET)
            {
                break Ending::Interrupted;
            }
        }
        if st.finished.contains(&ComponentName::ice()) {
            let at = *ice_finished_at.get_or_insert_with(Instant::now);
            if at.elapsed() > FINISH_WAIT {
                break Ending::Finished;
            }
        }
        if let Some((by, reason)) = &st.abort
            && st.last_message.elapsed() > ABORT_QUIET
        {
            break Ending::Aborted {
                by: by.clone(),
                reason: reason.clone(),
            };
        }
        if liveness_checked.elapsed() >= LIVENESS_EVERY {
            liveness_checked = Instant::now();
            if t.peer_state(&ComponentName::ice())? == PeerState::Gone {
                // What it sent before it left is pending: take it first.
                drain(subs, st)?;
                break if st.all_finished() {
                    Ending::Finished
                } else {
                    Ending::IceGone
                };
            }
        }
        std::thread::sleep(if quiet_passes < IDLE_FAST_PASSES {
            IDLE
        } else {
            IDLE_SLOW
        });
    };
    drain(subs, st)?;
    Ok(ending)
}

/// The default file name of a run's recording, beside its outputs.
pub const RECORDING_FILE: &str = "run.mcap";

/// `dir/run.mcap`.
pub fn recording_in(dir: &Path) -> PathBuf {
    dir.join(RECORDING_FILE)
}
