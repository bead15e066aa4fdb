//! What a recording holds: channels, message counts, model-time range, gaps and repeated steps,
//! where it breaks ([`inspect`]); and every message decoded with the codec ([`verify`]).

use std::collections::BTreeMap;

use interfaces::{Message, Stream, Topic, codec};

use crate::file::{Break, Recording};

/// Most gaps or repeats listed per channel.
pub const MAX_LISTED: usize = 100;

/// One channel of a recording.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelStats {
    /// The topic.
    pub topic: String,
    /// Messages on it.
    pub messages: u64,
    /// Their bytes.
    pub bytes: u64,
    /// First and last model time, s since 1970-01-01 UTC.
    pub time_range_s: (f64, f64),
    /// For field streams: the steps recorded, as contiguous runs `(first, last)`.
    pub step_runs: Vec<(u64, u64)>,
    /// Field streams: steps missing between the first and the last recorded (the first
    /// [`MAX_LISTED`]).
    pub gaps: Vec<u64>,
    /// Field streams: how many steps are missing in all.
    pub missing: u64,
    /// Field streams: steps recorded more than once.
    pub repeats: Vec<u64>,
    /// Kinds of message on it (e.g. `Finish`, `Abort`) with their counts.
    pub kinds: BTreeMap<&'static str, u64>,
}

/// A recording, summarised.
#[derive(Clone, Debug, PartialEq)]
pub struct Inspection {
    /// File size, bytes.
    pub bytes: u64,
    /// Complete messages.
    pub messages: u64,
    /// Per channel, in the order they first appear.
    pub channels: Vec<ChannelStats>,
    /// Where the file breaks.
    pub broken: Option<Break>,
    /// The last step of the last complete field message before the break.
    pub last_step: Option<u64>,
    /// Messages that do not decode (index in the file, topic, why), at most 10.
    pub undecodable: Vec<(usize, String, String)>,
}

/// Decodes message `index` of a recording on its topic.
pub fn decode_recorded(rec: &Recording, index: usize) -> Result<Message, String> {
    let r = &rec.messages[index];
    let topic =
        Topic::parse(&r.topic).ok_or_else(|| format!("{:?} is not a seaice topic", r.topic))?;
    codec::decode_for(&r.data, &topic).map_err(|e| e.to_string())
}

/// Checks message `index`: a wire-format message decoded on its topic, or a diagnostics
/// record checked as one. Returns its kind and the message.
fn check_recorded(
    rec: &Recording,
    index: usize,
) -> Result<(&'static str, Option<Message>), String> {
    let r = &rec.messages[index];
    let topic =
        Topic::parse(&r.topic).ok_or_else(|| format!("{:?} is not a seaice topic", r.topic))?;
    if topic.stream == Stream::Diagnostics {
        let text = std::str::from_utf8(&r.data).map_err(|e| format!("not UTF-8: {e}"))?;
        interfaces::diagnostics::check(&topic, text).map_err(|e| e.to_string())?;
        return Ok(("diagnostics", None));
    }
    let m = decode_recorded(rec, index)?;
    Ok((m.body.kind(), Some(m)))
}

/// Summarises a recording.
pub fn inspect(rec: &Recording) -> Inspection {
    let mut channels: Vec<ChannelStats> = Vec::new();
    let mut steps: Vec<Vec<u64>> = Vec::new();
    let mut undecodable = Vec::new();
    let mut last_step = None;
    for (i, r) in rec.messages.iter().enumerate() {
        let k = match channels.iter().position(|c| c.topic == r.topic) {
            Some(k) => k,
            None => {
                channels.push(ChannelStats {
                    topic: r.topic.clone(),
                    messages: 0,
                    bytes: 0,
                    time_range_s: (f64::INFINITY, f64::NEG_INFINITY),
                    step_runs: Vec::new(),
                    gaps: Vec::new(),
                    missing: 0,
                    repeats: Vec::new(),
                    kinds: BTreeMap::new(),
                });
                steps.push(Vec::new());
                channels.len() - 1
            }
        };
        let c = &mut channels[k];
        c.messages += 1;
        c.bytes += r.data.len() as u64;
        let t = r.log_time_ns as f64 / 1e9;
        c.time_range_s = (c.time_range_s.0.min(t), c.time_range_s.1.max(t));
        match check_recorded(rec, i) {
            Ok((kind, m)) => {
                *c.kinds.entry(kind).or_insert(0) += 1;
                if let Some(m) = m
                    && m.body.field_set().is_some()
                {
                    steps[k].push(m.header.step);
                    last_step = Some(m.header.step);
                }
            }
            Err(why) => {
                if undecodable.len() < 10 {
                    undecodable.push((i, r.topic.clone(), why));
                }
            }
        }
    }
    for (c, s) in channels.iter_mut().zip(steps) {
        let field_stream = Topic::parse(&c.topic).is_some_and(|t| {
            matches!(
                t.stream,
                Stream::ToIce | Stream::ToOcean | Stream::ToAtmosphere
            )
        });
        if !field_stream || s.is_empty() {
            continue;
        }
        let mut sorted = s.clone();
        sorted.sort_unstable();
        for w in sorted.windows(2) {
            if w[0] == w[1] && c.repeats.last() != Some(&w[0]) && c.repeats.len() < MAX_LISTED {
                c.repeats.push(w[0]);
            }
            // At most MAX_LISTED missing steps are listed (a hostile file may claim any step).
            for g in (w[0] + 1..w[1]).take(MAX_LISTED.saturating_sub(c.gaps.len())) {
                c.gaps.push(g);
            }
            c.missing += w[1] - w[0] - 1;
        }
        sorted.dedup();
        let mut run = (sorted[0], sorted[0]);
        for &x in &sorted[1..] {
            if x == run.1 + 1 {
                run.1 = x;
            } else {
                c.step_runs.push(run);
                run = (x, x);
            }
        }
        c.step_runs.push(run);
    }
    Inspection {
        bytes: rec.bytes,
        messages: rec.messages.len() as u64,
        channels,
        broken: rec.broken.clone(),
        last_step,
        undecodable,
    }
}

/// The first message that does not decode with the codec (its index in the file, topic,
/// sequence and why), or the number of messages checked.
pub fn verify(rec: &Recording) -> Result<u64, (usize, String, u32, String)> {
    for i in 0..rec.messages.len() {
        if let Err(why) = check_recorded(rec, i) {
            let r = &rec.messages[i];
            return Err((i, r.topic.clone(), r.sequence, why));
        }
    }
    Ok(rec.messages.len() as u64)
}
