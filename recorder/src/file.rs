//! The recording file: MCAP (<https://mcap.dev>) with one channel per topic
//! (`seaice/<run>/<producer>/<stream>`), every message stored as the exact bytes that crossed
//! the bus.
//!
//! - one schema, [`SCHEMA_NAME`], encoding [`SCHEMA_ENCODING`]; its data is the byte layout of
//!   a message (`docs/wire-format.md`, schema version 1), so a file documents itself;
//! - message encoding [`MESSAGE_ENCODING`];
//! - log time = the message's model time (ns since 1970-01-01 UTC), publish time = the wall
//!   time at which the recorder received it (ns since 1970-01-01 UTC);
//! - chunked, uncompressed (f64 fields barely compress: zstd 1.06× on this data); the writer
//!   closes a chunk on [`RecordingWriter::flush`], so a file cut after a flush loses nothing
//!   before it.
//!
//! [`read_recording`] returns every complete message of a file and, for a truncated or
//! corrupt file, where it breaks.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use thiserror::Error;

/// Name of the one schema of a recording.
pub const SCHEMA_NAME: &str = "seaice.Message";
/// The schema's encoding: its data is the wire-format page (Markdown).
pub const SCHEMA_ENCODING: &str = "x-seaice-wire-layout";
/// Encoding of every message: the wire format, schema version 1.
pub const MESSAGE_ENCODING: &str = "x-seaice-wire-v1";
/// The byte layout stored as the schema's data.
pub const WIRE_LAYOUT: &str = include_str!("../../docs/wire-format.md");
/// Chunk size at which the writer closes a chunk by itself, bytes.
const CHUNK_BYTES: u64 = 4 << 20;

/// Errors of reading or writing a recording.
#[derive(Debug, Error)]
pub enum RecordError {
    /// The file cannot be created, written or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The MCAP writer failed.
    #[error("{path}: writing MCAP: {message}")]
    Write {
        /// The file.
        path: PathBuf,
        /// What the writer said.
        message: String,
    },
    /// A message's model time cannot be a log time.
    #[error("{topic}: model time {time_s} s is not a time after 1970-01-01 UTC")]
    Time {
        /// The topic.
        topic: String,
        /// The model time.
        time_s: f64,
    },
    /// The file is not an MCAP file at all.
    #[error("{path}: not an MCAP file: {message}")]
    NotMcap {
        /// The file.
        path: PathBuf,
        /// What the reader said.
        message: String,
    },
}

/// Nanoseconds since 1970-01-01 UTC of a model time in seconds.
pub fn log_time_ns(topic: &str, time_s: f64) -> Result<u64, RecordError> {
    let ns = (time_s * 1e9).round();
    if time_s.is_finite() && ns >= 0.0 && ns < u64::MAX as f64 {
        Ok(ns as u64)
    } else {
        Err(RecordError::Time {
            topic: topic.to_owned(),
            time_s,
        })
    }
}

/// Writes a recording.
#[allow(missing_debug_implementations)] // the MCAP writer has no Debug
pub struct RecordingWriter {
    path: PathBuf,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    schema: u16,
    channels: HashMap<String, u16>,
    sequence: HashMap<u16, u32>,
    messages: u64,
}

/// The error of the MCAP writer of `path`.
fn write_error(path: &Path) -> impl Fn(mcap::McapError) -> RecordError + '_ {
    move |e| RecordError::Write {
        path: path.to_owned(),
        message: e.to_string(),
    }
}

impl RecordingWriter {
    /// Creates (or truncates) `path` and writes the MCAP header and the schema.
    pub fn create(path: &Path) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|source| RecordError::Io {
            path: path.to_owned(),
            source,
        })?;
        let mut writer = mcap::WriteOptions::new()
            .profile("seaice")
            .compression(None)
            .chunk_size(Some(CHUNK_BYTES))
            .create(BufWriter::new(file))
            .map_err(write_error(path))?;
        let schema = writer
            .add_schema(SCHEMA_NAME, SCHEMA_ENCODING, WIRE_LAYOUT.as_bytes())
            .map_err(write_error(path))?;
        Ok(Self {
            path: path.to_owned(),
            writer: Some(writer),
            schema,
            channels: HashMap::new(),
            sequence: HashMap::new(),
            messages: 0,
        })
    }

    /// Appends `bytes` (an encoded message) on `topic`'s channel, with log time `model_time_s`
    /// and publish time `publish_ns`.
    pub fn write(
        &mut self,
        topic: &str,
        model_time_s: f64,
        publish_ns: u64,
        bytes: &[u8],
    ) -> Result<(), RecordError> {
        let log_time = log_time_ns(topic, model_time_s)?;
        let err = write_error(&self.path);
        let Some(w) = self.writer.as_mut() else {
            return Err(RecordError::Write {
                path: self.path.clone(),
                message: "the recording is finished".into(),
            });
        };
        let channel = match self.channels.get(topic) {
            Some(&c) => c,
            None => {
                let c = w
                    .add_channel(self.schema, topic, MESSAGE_ENCODING, &BTreeMap::new())
                    .map_err(&err)?;
                self.channels.insert(topic.to_owned(), c);
                c
            }
        };
        let seq = self.sequence.entry(channel).or_insert(0);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: *seq,
            log_time,
            publish_time: publish_ns,
        };
        *seq += 1;
        w.write_to_known_channel(&header, bytes).map_err(&err)?;
        self.messages += 1;
        Ok(())
    }

    /// Closes the open chunk and flushes it to the file: a file cut after this keeps every
    /// message written so far.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        match self.writer.as_mut() {
            Some(w) => w.flush().map_err(write_error(&self.path)),
            None => Ok(()),
        }
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Writes the summary and index and closes the file.
    pub fn finish(mut self) -> Result<(), RecordError> {
        match self.writer.take() {
            Some(mut w) => w
                .finish()
                .map(|_summary| ())
                .map_err(write_error(&self.path)),
            None => Ok(()),
        }
    }
}

/// One recorded message.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Recorded {
    /// Its channel's topic.
    pub topic: String,
    /// Sequence number within the channel.
    pub sequence: u32,
    /// Model time, ns since 1970-01-01 UTC.
    pub log_time_ns: u64,
    /// Wall time of the recording, ns since 1970-01-01 UTC.
    pub publish_time_ns: u64,
    /// The message as it crossed the bus.
    pub data: Vec<u8>,
}

/// The complete messages of a recording, in file order, and where the file breaks if it does.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Recording {
    /// Every complete message.
    pub messages: Vec<Recorded>,
    /// Why reading stopped before the end of a well-formed file (truncated, corrupt).
    pub broken: Option<String>,
}

/// Reads every complete message of an MCAP file's bytes (`path` names it in errors). A file
/// that breaks part-way (cut, corrupt) gives the messages before the break and the reason; a
/// file that does not start as MCAP is an error.
pub fn read_recording(bytes: &[u8], path: &Path) -> Result<Recording, RecordError> {
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(RecordError::NotMcap {
            path: path.to_owned(),
            message: "it does not start with the MCAP magic bytes".into(),
        });
    }
    let stream = mcap::MessageStream::new(bytes).map_err(|e| RecordError::NotMcap {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    let mut out = Recording::default();
    for m in stream {
        match m {
            Ok(m) => out.messages.push(Recorded {
                topic: m.channel.topic.clone(),
                sequence: m.sequence,
                log_time_ns: m.log_time,
                publish_time_ns: m.publish_time,
                data: m.data.into_owned(),
            }),
            Err(e) => {
                let after = out.messages.last().map_or_else(
                    || "before the first message".to_owned(),
                    |l| {
                        format!(
                            "after message {} of {} ({} messages read)",
                            l.sequence,
                            l.topic,
                            out.messages.len()
                        )
                    },
                );
                out.broken = Some(format!("{}: the file breaks {after}: {e}", path.display()));
                break;
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("recorder-{}-{name}", std::process::id()))
    }

    #[test]
    fn a_recording_reads_back_what_was_written() {
        let p = tmp("roundtrip.mcap");
        let mut w = RecordingWriter::create(&p).unwrap();
        w.write("seaice/r/ocean/to-ice", 948_674_400.0, 5, b"abc")
            .unwrap();
        w.write("seaice/r/ice/to-ocean", 948_674_400.5, 6, b"defg")
            .unwrap();
        w.write("seaice/r/ocean/to-ice", 948_678_000.0, 7, b"h")
            .unwrap();
        w.finish().unwrap();
        let r = read_recording(&std::fs::read(&p).unwrap(), &p).unwrap();
        assert_eq!(r.broken, None);
        let got: Vec<(&str, u32, u64, u64, &[u8])> = r
            .messages
            .iter()
            .map(|m| {
                (
                    m.topic.as_str(),
                    m.sequence,
                    m.log_time_ns,
                    m.publish_time_ns,
                    m.data.as_slice(),
                )
            })
            .collect();
        assert_eq!(
            got,
            [
                (
                    "seaice/r/ocean/to-ice",
                    0,
                    948_674_400_000_000_000,
                    5,
                    &b"abc"[..]
                ),
                (
                    "seaice/r/ice/to-ocean",
                    0,
                    948_674_400_500_000_000,
                    6,
                    &b"defg"[..]
                ),
                (
                    "seaice/r/ocean/to-ice",
                    1,
                    948_678_000_000_000_000,
                    7,
                    &b"h"[..]
                ),
            ]
        );
        let _ = std::fs::remove_file(&p);
    }

    #[test]
    fn a_file_cut_after_a_flush_keeps_what_was_flushed_and_says_where_it_breaks() {
        let p = tmp("cut.mcap");
        let mut w = RecordingWriter::create(&p).unwrap();
        let mut flushed = Vec::new();
        for k in 0..3u32 {
            w.write(
                "seaice/r/ocean/to-ice",
                1e9 + f64::from(k),
                0,
                &[k as u8; 64],
            )
            .unwrap();
            w.flush().unwrap();
            flushed.push(std::fs::metadata(&p).unwrap().len() as usize);
        }
        // A fourth message in an open chunk, and the writer "killed" (never finished): at most
        // the start of that chunk is on disk.
        w.write("seaice/r/ocean/to-ice", 1e9 + 3.0, 0, &[3u8; 64])
            .unwrap();
        std::mem::forget(w);
        let bytes = std::fs::read(&p).unwrap();
        let r = read_recording(&bytes, &p).unwrap();
        assert_eq!(r.messages.len(), 3);
        let why = r.broken.expect("a cut file is reported");
        assert!(
            why.contains("after message 2 of seaice/r/ocean/to-ice"),
            "{why}"
        );
        // Cut in the middle of the third chunk: the two before it remain.
        let r = read_recording(&bytes[..(flushed[1] + flushed[2]) / 2], &p).unwrap();
        assert_eq!(r.messages.len(), 2, "{:?}", r.broken);
        assert!(r.broken.is_some());
        // Not MCAP at all.
        assert!(matches!(
            read_recording(b"not an mcap file", &p),
            Err(RecordError::NotMcap { .. })
        ));
        let _ = std::fs::remove_file(&p);
    }

    #[test]
    fn model_times_before_1970_or_not_finite_are_refused() {
        for t in [-1.0, f64::NAN, f64::INFINITY, 1e11] {
            assert!(log_time_ns("x", t).is_err(), "{t}");
        }
        assert_eq!(log_time_ns("x", 1.5).unwrap(), 1_500_000_000);
    }
}
