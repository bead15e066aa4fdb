//! Replay: the recorded forcing of a run played to a new ice in place of the ocean and the
//! atmosphere, over the same transport API, paced by the ice's feedback (never by the clock),
//! and the new feedback compared bit for bit with the recorded one.
//!
//! [`ReplayPlan::from_recording`] sorts a recording into what each recorded peer sent
//! (handshake, the forcing of every step, its end) and what the ice answered. [`replay`]
//! speaks the coupling protocol of each peer with those bytes:
//! 1. wait for the ice's subscribers, publish the recorded handshake, read the ice's;
//! 2. for every step k: publish each peer's recorded forcing of step k (the exact bytes), then
//!    wait for the ice's feedback of step k to each peer and compare it with the recorded;
//! 3. publish each peer's `Finish` and wait for the ice's.
//!
//! A recording that breaks part-way (cut, corrupt) or ends early (an aborted run) is played up
//! to its last complete step ([`ReplayPlan::steps`]); then the ice is sent an `Abort` that says
//! where the recording ends, and [`replay`] returns that as its error: the ice's outputs hold
//! every step played.

use std::collections::BTreeMap;
use std::time::Duration;

use interfaces::transport::{
    ABORT_LINGER, publish_abort, receive_first_from, receive_from, wait_for_subscribers_of,
    wait_until_gone,
};
use interfaces::{
    Body, ComponentName, Control, Message, Publisher, RunId, Stream, Subscriber, Topic, Transport,
    TransportError, codec,
};

use crate::file::{Break, Recording};

/// What a peer sent in the recorded run.
#[derive(Clone, Debug)]
pub struct RecordedPeer {
    /// The peer.
    pub name: ComponentName,
    /// Its handshake, as recorded.
    pub handshake: Vec<u8>,
    /// Its forcing of steps `first_step`, `first_step` + 1, ..., as recorded (complete steps
    /// only).
    pub forcing: Vec<Vec<u8>>,
    /// The step its handshake starts at (0, or the step of a restarted run).
    pub first_step: u64,
    /// Its `Finish`, if recorded.
    pub finish: Option<Vec<u8>>,
}

/// A recording sorted for replay.
#[derive(Clone, Debug)]
pub struct ReplayPlan {
    /// The recorded run.
    pub run: RunId,
    /// The peers, in the order the ice reads them (ocean, then atmosphere).
    pub peers: Vec<RecordedPeer>,
    /// The ice's recorded feedback: (stream, step) → message.
    pub feedback: BTreeMap<(Stream, u64), Message>,
    /// The first step played (0, unless the recorded run was restarted or
    /// [`ReplayPlan::start_at`] moved it).
    pub first_step: u64,
    /// Steps every peer's forcing is complete for, counted from step 0 (the last played is
    /// `steps - 1`).
    pub steps: u64,
    /// Steps the recorded run was to run (the handshakes' schedule).
    pub scheduled_steps: u64,
    /// Model start, s since 1970-01-01 UTC.
    pub start_s: f64,
    /// Coupling interval, s.
    pub interval_s: f64,
    /// Where the recording breaks, with the last step complete before it.
    pub broken: Option<Break>,
    /// Why the recorded run stopped early, if it did (an `Abort`).
    pub aborted: Option<String>,
}

/// Why a recording cannot be replayed, or the replay failed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// A recorded message does not decode.
    #[error(
        "message {index} of the recording ({topic}, sequence {sequence}) does not decode: {why}"
    )]
    Undecodable {
        /// Its place in the file.
        index: usize,
        /// Its channel.
        topic: String,
        /// Its sequence number.
        sequence: u32,
        /// Why.
        why: String,
    },
    /// Something the replay needs is not in the recording.
    #[error("the recording cannot be replayed: {0}")]
    Incomplete(String),
    /// The recording ends before its run's last step: every complete step was played.
    #[error("{0}")]
    RecordingEnds(String),
    /// The bus failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The ice aborted.
    #[error("the ice aborted the replay: {0}")]
    IceAborted(String),
    /// The ice sent something unexpected.
    #[error("the ice sent {0}")]
    Unexpected(String),
}

impl ReplayPlan {
    /// Sorts a recording.
    pub fn from_recording(rec: &Recording) -> Result<Self, ReplayError> {
        let mut run: Option<RunId> = None;
        let mut peers: BTreeMap<ComponentName, RecordedPeer> = BTreeMap::new();
        let mut feedback = BTreeMap::new();
        let mut schedule = None;
        let mut aborted = None;
        for (index, r) in rec.messages.iter().enumerate() {
            let bad = |why: String| ReplayError::Undecodable {
                index,
                topic: r.topic.clone(),
                sequence: r.sequence,
                why,
            };
            let topic = Topic::parse(&r.topic).ok_or_else(|| bad("not a seaice topic".into()))?;
            if topic.stream == Stream::Diagnostics {
                continue; // JSON for monitoring; not part of the coupling
            }
            let msg = codec::decode_for(&r.data, &topic).map_err(|e| bad(e.to_string()))?;
            run.get_or_insert_with(|| topic.run.clone());
            if topic.producer == ComponentName::ice() {
                match (&msg.body, topic.stream) {
                    (Body::Handshake(h), _) => {
                        schedule = Some((h.start_time_s, h.coupling_interval_s, h.end_time_s));
                    }
                    (Body::Control(Control::Abort { reason }), _) => {
                        aborted.get_or_insert_with(|| format!("the ice: {reason}"));
                    }
                    (_, s @ (Stream::ToOcean | Stream::ToAtmosphere)) => {
                        feedback.insert((s, msg.header.step), msg);
                    }
                    _ => {}
                }
                continue;
            }
            let p = peers
                .entry(topic.producer.clone())
                .or_insert_with(|| RecordedPeer {
                    name: topic.producer.clone(),
                    handshake: Vec::new(),
                    forcing: Vec::new(),
                    first_step: 0,
                    finish: None,
                });
            match (&msg.body, topic.stream) {
                (Body::Handshake(_), _) => {
                    p.handshake = r.data.clone();
                    p.first_step = msg.header.step;
                }
                (Body::Control(Control::Finish), _) => p.finish = Some(r.data.clone()),
                (Body::Control(Control::Abort { reason }), _) => {
                    aborted.get_or_insert_with(|| format!("the {}: {reason}", topic.producer));
                }
                (_, Stream::ToIce) => {
                    // Saturating: a recorded handshake may claim any first step.
                    let expected = p.first_step.saturating_add(p.forcing.len() as u64);
                    if msg.header.step != expected {
                        return Err(ReplayError::Incomplete(format!(
                            "the {}'s forcing of step {} follows its step {} (a gap or a repeat)",
                            topic.producer,
                            msg.header.step,
                            expected as i64 - 1
                        )));
                    }
                    p.forcing.push(r.data.clone());
                }
                _ => {}
            }
        }
        let run = run.ok_or_else(|| ReplayError::Incomplete("it holds no message".into()))?;
        let (start_s, interval_s, end_s) = schedule
            .ok_or_else(|| ReplayError::Incomplete("it holds no handshake of the ice".into()))?;
        // The ice reads the ocean first, then the atmosphere.
        let order = [ComponentName::ocean(), ComponentName::atmosphere()];
        let mut sorted = Vec::new();
        for name in order {
            if let Some(p) = peers.remove(&name) {
                sorted.push(p);
            }
        }
        if let Some(other) = peers.keys().next() {
            return Err(ReplayError::Incomplete(format!(
                "it holds messages of {other}, which is neither the ocean nor the atmosphere"
            )));
        }
        if sorted.is_empty() {
            return Err(ReplayError::Incomplete(
                "it holds no forcing peer (ocean or atmosphere)".into(),
            ));
        }
        for p in &sorted {
            if p.handshake.is_empty() {
                return Err(ReplayError::Incomplete(format!(
                    "it holds no handshake of the {}",
                    p.name
                )));
            }
        }
        let first_step = sorted[0].first_step;
        if let Some(p) = sorted.iter().find(|p| p.first_step != first_step) {
            return Err(ReplayError::Incomplete(format!(
                "the {} starts at step {} and the {} at step {first_step}",
                p.name, p.first_step, sorted[0].name
            )));
        }
        let steps = first_step.saturating_add(
            sorted
                .iter()
                .map(|p| p.forcing.len() as u64)
                .min()
                .unwrap_or(0),
        );
        let scheduled_steps = ((end_s - start_s) / interval_s).round() as u64;
        Ok(Self {
            run,
            peers: sorted,
            feedback,
            first_step,
            steps,
            scheduled_steps,
            start_s,
            interval_s,
            broken: rec.broken.clone(),
            aborted,
        })
    }

    /// Puts every message to be played on run `run` (re-encoded with that run id in its
    /// header; the fields keep their bits). Nothing changes when `run` is the recorded run.
    pub fn rename_run(&mut self, run: &RunId) -> Result<(), ReplayError> {
        if *run == self.run {
            return Ok(());
        }
        let redo = |bytes: &mut Vec<u8>| -> Result<(), ReplayError> {
            let mut m = codec::decode(bytes).map_err(|e| ReplayError::Incomplete(e.to_string()))?;
            m.header.run = run.clone();
            *bytes =
                codec::encode_to_vec(&m).map_err(|e| ReplayError::Incomplete(e.to_string()))?;
            Ok(())
        };
        for p in &mut self.peers {
            redo(&mut p.handshake)?;
            for f in &mut p.forcing {
                redo(f)?;
            }
            if let Some(f) = &mut p.finish {
                redo(f)?;
            }
        }
        for m in self.feedback.values_mut() {
            m.header.run = run.clone();
        }
        self.run = run.clone();
        Ok(())
    }

    /// Plays from step `k` on (for an ice restarted from a checkpoint taken there): the forcing
    /// before it is dropped and each peer's handshake says it starts at `k`. Fails if `k` is
    /// not among the recorded complete steps.
    pub fn start_at(&mut self, k: u64) -> Result<(), ReplayError> {
        if k < self.first_step || k >= self.steps {
            return Err(ReplayError::Incomplete(format!(
                "it holds the complete steps {} to {}, not step {k}",
                self.first_step,
                self.steps as i64 - 1
            )));
        }
        let time = self.start_s + k as f64 * self.interval_s;
        for p in &mut self.peers {
            let mut m =
                codec::decode(&p.handshake).map_err(|e| ReplayError::Incomplete(e.to_string()))?;
            m.header.step = k;
            m.header.model_time_s = time;
            p.handshake =
                codec::encode_to_vec(&m).map_err(|e| ReplayError::Incomplete(e.to_string()))?;
            p.forcing.drain(..(k - p.first_step) as usize);
            p.first_step = k;
        }
        self.first_step = k;
        Ok(())
    }

    /// Whether the recorded run is whole: every scheduled step and every peer's `Finish`.
    pub fn is_whole(&self) -> bool {
        self.first_step == 0
            && self.steps == self.scheduled_steps
            && self.peers.iter().all(|p| p.finish.is_some())
    }
}

/// Where the new feedback first differs from the recorded.
#[derive(Clone, Debug, PartialEq)]
pub struct Difference {
    /// Coupling step.
    pub step: u64,
    /// The stream (to-ocean, to-atmosphere).
    pub stream: Stream,
    /// What differs: a field name, or "header"/"fields"/"missing".
    pub field: String,
    /// Node index, for a field's value.
    pub index: Option<usize>,
    /// The recorded value.
    pub recorded: String,
    /// The new value.
    pub replayed: String,
}

impl std::fmt::Display for Difference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "step {}, {}, {}{}: recorded {}, now {}",
            self.step,
            self.stream.as_str(),
            self.field,
            self.index.map(|i| format!("[{i}]")).unwrap_or_default(),
            self.recorded,
            self.replayed
        )
    }
}

/// The first difference between two feedback messages (their values compared bit for bit).
pub fn first_difference(
    step: u64,
    stream: Stream,
    rec: &Message,
    new: &Message,
) -> Option<Difference> {
    let diff = |field: &str, index, a: String, b: String| Difference {
        step,
        stream,
        field: field.to_owned(),
        index,
        recorded: a,
        replayed: b,
    };
    let (Some((_, a)), Some((_, b))) = (rec.body.field_set(), new.body.field_set()) else {
        return Some(diff(
            "body",
            None,
            rec.body.kind().into(),
            new.body.kind().into(),
        ));
    };
    if rec.header.model_time_s.to_bits() != new.header.model_time_s.to_bits() {
        return Some(diff(
            "model_time_s",
            None,
            rec.header.model_time_s.to_string(),
            new.header.model_time_s.to_string(),
        ));
    }
    if a.grid != b.grid {
        return Some(diff(
            "grid",
            None,
            format!("{:?}", a.grid),
            format!("{:?}", b.grid),
        ));
    }
    for fa in &a.fields {
        let Some(fb) = b.fields.iter().find(|f| f.name == fa.name) else {
            return Some(diff(&fa.name, None, "present".into(), "absent".into()));
        };
        if fa.unit != fb.unit {
            return Some(diff(&fa.name, None, fa.unit.clone(), fb.unit.clone()));
        }
        if let Some(i) = fa
            .data
            .iter()
            .zip(&fb.data)
            .position(|(x, y)| x.to_bits() != y.to_bits())
        {
            return Some(diff(
                &fa.name,
                Some(i),
                format!("{:e}", fa.data[i]),
                format!("{:e}", fb.data[i]),
            ));
        }
    }
    if let Some(fb) = b
        .fields
        .iter()
        .find(|f| !a.fields.iter().any(|x| x.name == f.name))
    {
        return Some(diff(&fb.name, None, "absent".into(), "present".into()));
    }
    None
}

/// What a replay did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReplaySummary {
    /// Steps played.
    pub steps: u64,
    /// Feedback messages compared with the recording (a step whose feedback was not recorded
    /// counts as a difference).
    pub compared: u64,
    /// Values compared bit for bit.
    pub values: u64,
    /// The first difference, if any.
    pub first_difference: Option<Difference>,
    /// Differing feedback messages.
    pub differing: u64,
}

struct PeerPorts<'a> {
    rec: &'a RecordedPeer,
    t: Box<dyn Transport>,
    ice_handshake: Box<dyn Subscriber>,
    feedback: Box<dyn Subscriber>,
    ice_control: Box<dyn Subscriber>,
    handshake: Box<dyn Publisher>,
    data: Box<dyn Publisher>,
    control: Box<dyn Publisher>,
    stream: Stream,
}

/// Plays `plan` to the ice: `transports` holds one transport per recorded peer (opened as
/// that peer, on the recorded run id), in [`ReplayPlan::peers`] order. Plays
/// [`ReplayPlan::steps`] steps; the ice must have been started for that many.
pub fn replay(
    plan: &ReplayPlan,
    transports: Vec<Box<dyn Transport>>,
    timeout: Duration,
) -> Result<ReplaySummary, ReplayError> {
    let ice = ComponentName::ice();
    let mut ports = Vec::new();
    for (rec, mut t) in plan.peers.iter().zip(transports) {
        let run = t.run().clone();
        let me = t.component().clone();
        let stream = if me == ComponentName::ocean() {
            Stream::ToOcean
        } else {
            Stream::ToAtmosphere
        };
        ports.push(PeerPorts {
            rec,
            ice_handshake: t.subscriber(&Topic::new(&run, &ice, Stream::Handshake))?,
            feedback: t.subscriber(&Topic::new(&run, &ice, stream))?,
            ice_control: t.subscriber(&Topic::new(&run, &ice, Stream::Control))?,
            handshake: t.publisher(&Topic::new(&run, &me, Stream::Handshake))?,
            data: t.publisher(&Topic::new(&run, &me, Stream::ToIce))?,
            control: t.publisher(&Topic::new(&run, &me, Stream::Control))?,
            stream,
            t,
        });
    }
    let mut at = (
        plan.first_step,
        plan.start_s + plan.first_step as f64 * plan.interval_s,
    );
    let result = replay_loop(plan, &mut ports, timeout, &mut at);
    if let Err(e) = &result
        && !matches!(e, ReplayError::IceAborted(_))
    {
        let mut told = false;
        for p in &mut ports {
            told |= publish_abort(&mut *p.control, at.0, at.1, &format!("replay: {e}"));
        }
        if told && let Some(p) = ports.first_mut() {
            wait_until_gone(&mut *p.t, &ice, ABORT_LINGER);
        }
    }
    result
}

fn replay_loop(
    plan: &ReplayPlan,
    ports: &mut [PeerPorts<'_>],
    timeout: Duration,
    at: &mut (u64, f64),
) -> Result<ReplaySummary, ReplayError> {
    let ice = ComponentName::ice();
    let mut summary = ReplaySummary::default();
    for p in ports.iter_mut() {
        for publ in [&mut p.handshake, &mut p.data, &mut p.control] {
            wait_for_subscribers_of(&mut *p.t, &ice, &mut **publ, 1, timeout)?;
        }
        p.handshake.publish_encoded(&p.rec.handshake)?;
    }
    for p in ports.iter_mut() {
        let what = || "the ice's handshake".to_owned();
        receive_from(&mut *p.t, &ice, &what, &mut *p.ice_handshake, timeout)?;
    }
    for k in plan.first_step..plan.steps {
        *at = (k, plan.start_s + k as f64 * plan.interval_s);
        for p in ports.iter_mut() {
            p.data
                .publish_encoded(&p.rec.forcing[(k - plan.first_step) as usize])?;
        }
        for p in ports.iter_mut() {
            let what = || format!("the ice's feedback of step {k}");
            let (which, msg) = receive_first_from(
                &mut *p.t,
                &ice,
                &what,
                &mut [&mut *p.feedback, &mut *p.ice_control],
                timeout,
            )?;
            if which == 1 {
                return Err(match msg.body {
                    Body::Control(Control::Abort { reason }) => ReplayError::IceAborted(reason),
                    other => ReplayError::Unexpected(format!(
                        "{} on its control stream while the replay waited for {}",
                        other.kind(),
                        what()
                    )),
                });
            }
            if msg.header.step != k {
                return Err(ReplayError::Unexpected(format!(
                    "its feedback of step {} while the replay waited for step {k}",
                    msg.header.step
                )));
            }
            if !plan.feedback.contains_key(&(p.stream, k)) {
                // Nothing to compare with is a difference, not a pass.
                summary.differing += 1;
                summary.first_difference.get_or_insert(Difference {
                    step: k,
                    stream: p.stream,
                    field: "message".into(),
                    index: None,
                    recorded: "absent".into(),
                    replayed: "present".into(),
                });
            }
            if let Some(rec) = plan.feedback.get(&(p.stream, k)) {
                summary.compared += 1;
                summary.values += rec.body.field_set().map_or(0, |(_, s)| {
                    s.fields.iter().map(|f| f.data.len() as u64).sum()
                });
                if let Some(d) = first_difference(k, p.stream, rec, &msg) {
                    summary.differing += 1;
                    summary.first_difference.get_or_insert(d);
                }
            }
        }
        summary.steps = k + 1 - plan.first_step;
    }
    *at = (
        plan.steps,
        plan.start_s + plan.steps as f64 * plan.interval_s,
    );
    if plan.steps < plan.scheduled_steps {
        return Err(ReplayError::RecordingEnds(format!(
            "the recording ends after step {} of the {} its run was to run{}",
            plan.steps as i64 - 1,
            plan.scheduled_steps,
            plan.broken
                .as_ref()
                .map(|b| format!(" (it breaks at byte {}: {})", b.offset, b.reason))
                .unwrap_or_default()
        )));
    }
    for p in ports.iter_mut() {
        match &p.rec.finish {
            Some(bytes) => p.control.publish_encoded(bytes)?,
            None => {
                // The recorded peer's Finish was not recorded (cut just before it).
                let me = p.t.component().clone();
                let run = p.t.run().clone();
                p.control.publish(&Message::new(
                    &run,
                    &me,
                    at.0,
                    at.1,
                    Body::Control(Control::Finish),
                ))?;
            }
        }
    }
    for p in ports.iter_mut() {
        let what = || "the ice's Finish".to_owned();
        let msg = receive_from(&mut *p.t, &ice, &what, &mut *p.ice_control, timeout)?;
        match msg.body {
            Body::Control(Control::Finish) => {}
            Body::Control(Control::Abort { reason }) => {
                return Err(ReplayError::IceAborted(reason));
            }
            other => {
                return Err(ReplayError::Unexpected(format!(
                    "{} instead of its Finish",
                    other.kind()
                )));
            }
        }
    }
    // The ice leaves once its peers have: dropping the ports is the replay's leaving.
    Ok(summary)
}
