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
/// Name of the schema of the diagnostics channels.
pub const DIAGNOSTICS_SCHEMA_NAME: &str = "seaice.Diagnostics";
/// Encoding of the diagnostics channels' schema and messages (JSON Schema, JSON): what MCAP
/// tools such as Foxglove Studio plot without a plugin.
pub const DIAGNOSTICS_SCHEMA_ENCODING: &str = "jsonschema";
/// Encoding of diagnostics messages.
pub const DIAGNOSTICS_ENCODING: &str = "json";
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
    json_schema: u16,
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
        Self::create_with(path, false)
    }

    /// Creates `path`, which must not exist yet (a recording is never overwritten), and writes
    /// the MCAP header and the schema.
    pub fn create_new(path: &Path) -> Result<Self, RecordError> {
        Self::create_with(path, true)
    }

    fn create_with(path: &Path, new: bool) -> Result<Self, RecordError> {
        let file = if new {
            File::create_new(path)
        } else {
            File::create(path)
        };
        let file = file.map_err(|source| RecordError::Io {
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
        let json_schema = writer
            .add_schema(
                DIAGNOSTICS_SCHEMA_NAME,
                DIAGNOSTICS_SCHEMA_ENCODING,
                interfaces::diagnostics::SCHEMA.as_bytes(),
            )
            .map_err(write_error(path))?;
        Ok(Self {
            path: path.to_owned(),
            writer: Some(writer),
            schema,
            json_schema,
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
        self.write_on(false, topic, model_time_s, publish_ns, bytes)
    }

    /// Appends a diagnostics record (JSON) on `topic`'s channel (schema
    /// [`DIAGNOSTICS_SCHEMA_NAME`], encoding [`DIAGNOSTICS_ENCODING`]).
    pub fn write_json(
        &mut self,
        topic: &str,
        model_time_s: f64,
        publish_ns: u64,
        bytes: &[u8],
    ) -> Result<(), RecordError> {
        self.write_on(true, topic, model_time_s, publish_ns, bytes)
    }

    fn write_on(
        &mut self,
        json: bool,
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
                let (schema, encoding) = if json {
                    (self.json_schema, DIAGNOSTICS_ENCODING)
                } else {
                    (self.schema, MESSAGE_ENCODING)
                };
                let c = w
                    .add_channel(schema, topic, encoding, &BTreeMap::new())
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

    /// Writes a metadata record `name` (key/value text, outside any chunk, so a reader finds it
    /// even in a cut file). Closes the open chunk first.
    pub fn write_metadata(
        &mut self,
        name: &str,
        values: &BTreeMap<String, String>,
    ) -> Result<(), RecordError> {
        let err = write_error(&self.path);
        let Some(w) = self.writer.as_mut() else {
            return Err(RecordError::Write {
                path: self.path.clone(),
                message: "the recording is finished".into(),
            });
        };
        w.write_metadata(&mcap::records::Metadata {
            name: name.to_owned(),
            metadata: values.clone(),
        })
        .map_err(err)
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

/// Where and why a recording breaks.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Break {
    /// Byte offset of the first record that is cut or corrupt (every record before it is
    /// whole).
    pub offset: u64,
    /// What is wrong there.
    pub reason: String,
}

/// The complete messages of a recording, in file order, its metadata, and where the file
/// breaks if it does.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Recording {
    /// Every complete message.
    pub messages: Vec<Recorded>,
    /// Metadata records (name, key/values) before the break, in file order.
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Why reading stopped before the end of a well-formed file (truncated, corrupt).
    pub broken: Option<Break>,
    /// Size of the file, bytes.
    pub bytes: u64,
}

impl Recording {
    /// The values of the first metadata record called `name`.
    pub fn metadata(&self, name: &str) -> Option<&BTreeMap<String, String>> {
        self.metadata
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v)
    }
}

/// MCAP opcodes this reader names.
fn op_name(op: u8) -> &'static str {
    match op {
        0x01 => "header",
        0x02 => "footer",
        0x03 => "schema",
        0x04 => "channel",
        0x05 => "message",
        0x06 => "chunk",
        0x07 => "message index",
        0x08 => "chunk index",
        0x09 => "attachment",
        0x0A => "attachment index",
        0x0B => "statistics",
        0x0C => "metadata",
        0x0D => "metadata index",
        0x0E => "summary offset",
        0x0F => "data end",
        _ => "unknown",
    }
}

fn le_u64(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?))
}

fn le_u32(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?))
}

/// Checks a chunk record's body: its layout and, when it carries one, the CRC of its records.
fn check_chunk(body: &[u8]) -> Result<(), String> {
    // message_start_time, message_end_time, uncompressed_size (u64), uncompressed_crc (u32),
    // compression (u32 length + text), records (u64 length + bytes). Lengths come from the
    // file: every offset is computed in u64 and checked against the record.
    let short = || "its fields are cut short".to_owned();
    let size = le_u64(body, 16).ok_or_else(short)?;
    let crc = le_u32(body, 24).ok_or_else(short)?;
    let clen = u64::from(le_u32(body, 28).ok_or_else(short)?);
    let n = body.len() as u64;
    let at = 32u64
        .checked_add(clen)
        .filter(|&a| a + 8 <= n)
        .ok_or_else(short)?;
    let compression = &body[32..at as usize];
    let rlen = le_u64(body, at as usize).ok_or_else(short)?;
    let held = n - at - 8;
    if rlen != held {
        return Err(format!(
            "its records field says {rlen} bytes, the record holds {held}"
        ));
    }
    let records = &body[(at + 8) as usize..];
    if !compression.is_empty() {
        return Ok(()); // checked by the decompressing reader
    }
    if records.len() as u64 != size {
        return Err(format!(
            "it says {size} uncompressed bytes and holds {}",
            records.len()
        ));
    }
    if crc != 0 && crc32fast::hash(records) != crc {
        return Err("the CRC of its records does not match (corrupt bytes)".into());
    }
    Ok(())
}

/// Walks the top-level records of an MCAP file: the offset where every record before is whole,
/// and the break there if any.
fn scan(bytes: &[u8]) -> (usize, Option<Break>) {
    let n = bytes.len();
    let brk = |offset: usize, reason: String| {
        (
            offset,
            Some(Break {
                offset: offset as u64,
                reason,
            }),
        )
    };
    let mut pos = mcap::MAGIC.len();
    loop {
        if pos == n {
            return brk(
                pos,
                "the file ends without its footer (cut or still being written)".into(),
            );
        }
        if n - pos < 9 {
            return brk(
                pos,
                format!(
                    "the file ends inside a record's opcode and length ({} bytes left)",
                    n - pos
                ),
            );
        }
        let op = bytes[pos];
        let len = le_u64(bytes, pos + 1).unwrap_or(u64::MAX);
        let end = (pos as u64 + 9).checked_add(len).filter(|&e| e <= n as u64);
        let Some(end) = end else {
            return brk(
                pos,
                format!(
                    "a {} record of {len} bytes starts here but the file ends {} bytes later (cut)",
                    op_name(op),
                    n - pos - 9
                ),
            );
        };
        let end = end as usize;
        if op_name(op) == "unknown" && op < 0x80 {
            return brk(
                pos,
                format!("opcode {op:#04x} is not an MCAP record (corrupt bytes)"),
            );
        }
        if op == 0x06
            && let Err(why) = check_chunk(&bytes[pos + 9..end])
        {
            return brk(pos, format!("the chunk here is corrupt: {why}"));
        }
        pos = end;
        if op == 0x02 {
            return if bytes[pos..] == mcap::MAGIC[..] {
                (n, None)
            } else {
                brk(
                    pos,
                    "the footer is not followed by the closing magic bytes".into(),
                )
            };
        }
    }
}

/// Reads every complete message of an MCAP file's bytes (`path` names it in errors). A file
/// that breaks part-way (cut, corrupt) gives the messages before the break and where and why
/// it breaks; a file that does not start as MCAP is an error.
pub fn read_recording(bytes: &[u8], path: &Path) -> Result<Recording, RecordError> {
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(RecordError::NotMcap {
            path: path.to_owned(),
            message: "it does not start with the MCAP magic bytes".into(),
        });
    }
    let (good, mut broken) = scan(bytes);
    let whole = &bytes[..good];
    let mut out = Recording {
        bytes: bytes.len() as u64,
        ..Recording::default()
    };
    if let Ok(records) = mcap::read::LinearReader::new_with_options(
        whole,
        mcap::read::Options::IgnoreEndMagic.into(),
    ) {
        for r in records {
            match r {
                Ok(mcap::records::Record::Metadata(m)) => out.metadata.push((m.name, m.metadata)),
                Ok(_) => {}
                Err(_) => break,
            }
        }
    }
    let stream =
        mcap::MessageStream::new_with_options(whole, mcap::read::Options::IgnoreEndMagic.into())
            .map_err(|e| RecordError::NotMcap {
                path: path.to_owned(),
                message: e.to_string(),
            })?;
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
                // The walk found the records before `good` whole; an error inside them (or
                // the missing end of a cut file, already reported) stops here.
                if broken.is_none() {
                    broken = Some(Break {
                        offset: good as u64,
                        reason: e.to_string(),
                    });
                }
                break;
            }
        }
    }
    out.broken = broken;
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
        assert_eq!(why.offset as usize, flushed[2], "{why:?}");
        assert!(
            why.reason.contains("chunk") && why.reason.contains("cut"),
            "{why:?}"
        );
        // Cut in the middle of the third chunk: the two before it remain.
        let r = read_recording(&bytes[..(flushed[1] + flushed[2]) / 2], &p).unwrap();
        assert_eq!(r.messages.len(), 2, "{:?}", r.broken);
        assert_eq!(r.broken.map(|b| b.offset as usize), Some(flushed[1]));
        // Not MCAP at all.
        assert!(matches!(
            read_recording(b"not an mcap file", &p),
            Err(RecordError::NotMcap { .. })
        ));
        let _ = std::fs::remove_file(&p);
    }

    #[test]
    fn a_flipped_byte_in_a_chunk_is_named_with_its_offset() {
        let p = tmp("flip.mcap");
        let mut w = RecordingWriter::create(&p).unwrap();
        let mut ends = Vec::new();
        for k in 0..3u32 {
            w.write("seaice/r/ocean/to-ice", 1e9 + f64::from(k), 0, &[7u8; 256])
                .unwrap();
            w.flush().unwrap();
            ends.push(std::fs::metadata(&p).unwrap().len() as usize);
        }
        let mut meta = BTreeMap::new();
        meta.insert("scene".to_owned(), "x.toml".to_owned());
        w.write_metadata("seaice.run", &meta).unwrap();
        w.finish().unwrap();
        let good = std::fs::read(&p).unwrap();
        let r = read_recording(&good, &p).unwrap();
        assert_eq!((r.messages.len(), r.broken.clone()), (3, None));
        assert_eq!(r.metadata("seaice.run"), Some(&meta));
        // A byte of the second message's payload flipped: the second chunk (starting where
        // the first one ended) is named; the first message is kept.
        let mut bad = good.clone();
        let at = (ends[0] + ends[1]) / 2;
        bad[at] ^= 0x40;
        let r = read_recording(&bad, &p).unwrap();
        let b = r.broken.expect("the flip is found");
        assert_eq!(r.messages.len(), 1, "{b:?}");
        assert_eq!(b.offset as usize, ends[0], "{b:?}");
        assert!(b.reason.contains("CRC"), "{b:?}");
    }

    #[test]
    fn model_times_before_1970_or_not_finite_are_refused() {
        for t in [-1.0, f64::NAN, f64::INFINITY, 1e11] {
            assert!(log_time_ns("x", t).is_err(), "{t}");
        }
        assert_eq!(log_time_ns("x", 1.5).unwrap(), 1_500_000_000);
    }
}
