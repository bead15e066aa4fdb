//! Encoding and decoding of [`Message`]s: serde + bincode 2 with fixed-width little-endian
//! integers (`bincode::config::standard().with_fixed_int_encoding()`), the layout documented in
//! `docs/wire-format.md`.
//!
//! Decoding validates everything before a message is handed out: size limits, magic and version
//! (checked on the raw bytes first), every length against the remaining bytes and an upper bound
//! before anything is allocated, trailing bytes, names, units, grid sizes, finite values within the
//! catalogue's ranges. Every failure is a [`DecodeError`]; nothing panics.

use std::mem::MaybeUninit;

use bincode::config::{Config, Fixint, LittleEndian, NoLimit};

use crate::catalogue;
use crate::error::{DecodeError, EncodeError, ValidationError};
use crate::grid::Grid;
use crate::message::{
    Body, Direction, FieldSet, FieldSpec, Handshake, MAGIC, Message, SCHEMA_VERSION,
};
use crate::topic::Topic;

/// Largest encoded message accepted, bytes (1 GiB).
pub const MAX_MESSAGE_BYTES: usize = 1 << 30;
/// Most fields in one set, or field specs in one handshake list.
pub const MAX_FIELDS: usize = 64;
/// Longest name (field, unit, run id, component), bytes.
pub const MAX_NAME_LEN: usize = 64;
/// Longest abort reason, bytes.
pub const MAX_REASON_LEN: usize = 4096;
/// Bytes of the fixed start every message has (magic + schema version).
pub const PREAMBLE_LEN: usize = 8;

type WireConfig = bincode::config::Configuration<LittleEndian, Fixint, NoLimit>;

/// The bincode configuration of the wire format.
pub fn config() -> WireConfig {
    bincode::config::standard()
        .with_fixed_int_encoding()
        .with_little_endian()
}

fn bincode_size<T: serde::Serialize>(value: &T, cfg: impl Config) -> Result<usize, EncodeError> {
    let mut w = bincode::enc::write::SizeWriter::default();
    bincode::serde::encode_into_writer(value, &mut w, cfg)
        .map_err(|e| EncodeError::Bincode(e.to_string()))?;
    Ok(w.bytes_written)
}

/// Identifier of a grid: FNV-1a 64-bit hash of its encoded bytes.
pub fn grid_id(grid: &Grid) -> u64 {
    let bytes = bincode::serde::encode_to_vec(grid, config()).unwrap_or_default();
    fnv1a64(&bytes)
}

/// FNV-1a 64-bit hash (offset basis 0xcbf29ce484222325, prime 0x100000001b3).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Size of the encoded message in bytes (no validation).
pub fn encoded_len(msg: &Message) -> Result<usize, EncodeError> {
    bincode_size(msg, config())
}

/// Validates and encodes into a new vector.
pub fn encode_to_vec(msg: &Message) -> Result<Vec<u8>, EncodeError> {
    let len = checked_len(msg)?;
    let mut out: Vec<u8> = Vec::with_capacity(len);
    let written = encode_validated_into_uninit(msg, out.spare_capacity_mut())?;
    debug_assert_eq!(written, len);
    // SAFETY: the encoder initialised the first `written` bytes of the spare capacity.
    unsafe { out.set_len(written) };
    Ok(out)
}

/// Validates, then returns the encoded size so a caller can reserve a buffer (e.g. a loaned
/// shared-memory sample) and call [`encode_validated_into`].
pub fn checked_len(msg: &Message) -> Result<usize, EncodeError> {
    validate(msg)?;
    let len = encoded_len(msg)?;
    if len > MAX_MESSAGE_BYTES {
        return Err(EncodeError::TooLong {
            len,
            max: MAX_MESSAGE_BYTES,
        });
    }
    Ok(len)
}

/// Validates and encodes into `dst`, returning the number of bytes written.
pub fn encode_into(msg: &Message, dst: &mut [u8]) -> Result<usize, EncodeError> {
    let need = checked_len(msg)?;
    if dst.len() < need {
        return Err(EncodeError::BufferTooSmall {
            have: dst.len(),
            need,
        });
    }
    encode_unchecked(msg, dst)
}

/// Encodes a message already checked with [`checked_len`] into `dst`.
pub fn encode_validated_into(msg: &Message, dst: &mut [u8]) -> Result<usize, EncodeError> {
    encode_unchecked(msg, dst)
}

/// Encodes a message already checked with [`checked_len`] into possibly uninitialised memory
/// (a loaned shared-memory sample), returning the number of bytes written. Only the first
/// returned-count bytes are initialised afterwards.
pub fn encode_validated_into_uninit(
    msg: &Message,
    dst: &mut [MaybeUninit<u8>],
) -> Result<usize, EncodeError> {
    let mut w = UninitWriter { buf: dst, pos: 0 };
    bincode::serde::encode_into_writer(msg, &mut w, config()).map_err(|e| match e {
        bincode::error::EncodeError::UnexpectedEnd => EncodeError::BufferTooSmall {
            have: w.buf.len(),
            need: encoded_len(msg).unwrap_or(usize::MAX),
        },
        e => EncodeError::Bincode(e.to_string()),
    })?;
    Ok(w.pos)
}

/// A bincode writer into uninitialised bytes.
struct UninitWriter<'a> {
    buf: &'a mut [MaybeUninit<u8>],
    pos: usize,
}

impl bincode::enc::write::Writer for UninitWriter<'_> {
    fn write(&mut self, bytes: &[u8]) -> Result<(), bincode::error::EncodeError> {
        let end = self
            .pos
            .checked_add(bytes.len())
            .filter(|&e| e <= self.buf.len())
            .ok_or(bincode::error::EncodeError::UnexpectedEnd)?;
        // SAFETY: `pos..end` lies inside `buf` (checked above); the source is a distinct,
        // initialised slice; writing u8 values into MaybeUninit<u8> storage is always allowed.
        unsafe {
            std::ptr::copy_nonoverlapping(
                bytes.as_ptr(),
                self.buf.as_mut_ptr().add(self.pos).cast::<u8>(),
                bytes.len(),
            );
        }
        self.pos = end;
        Ok(())
    }
}

fn encode_unchecked(msg: &Message, dst: &mut [u8]) -> Result<usize, EncodeError> {
    bincode::serde::encode_into_slice(msg, dst, config()).map_err(|e| match e {
        bincode::error::EncodeError::UnexpectedEnd => EncodeError::BufferTooSmall {
            have: dst.len(),
            need: encoded_len(msg).unwrap_or(usize::MAX),
        },
        e => EncodeError::Bincode(e.to_string()),
    })
}

/// Checks the preamble (size, magic, version) of raw bytes without decoding the rest.
pub fn check_preamble(bytes: &[u8]) -> Result<(), DecodeError> {
    if bytes.len() > MAX_MESSAGE_BYTES {
        return Err(DecodeError::TooLong {
            len: bytes.len(),
            max: MAX_MESSAGE_BYTES,
        });
    }
    if bytes.len() < PREAMBLE_LEN {
        return Err(DecodeError::TooShort {
            len: bytes.len(),
            min: PREAMBLE_LEN,
        });
    }
    let found = [bytes[0], bytes[1], bytes[2], bytes[3]];
    if found != MAGIC {
        return Err(DecodeError::Magic { found });
    }
    let version = u32::from_le_bytes([bytes[4], bytes[5], bytes[6], bytes[7]]);
    if version != SCHEMA_VERSION {
        return Err(DecodeError::Version {
            found: version,
            supported: SCHEMA_VERSION,
        });
    }
    Ok(())
}

/// Decodes and validates one message occupying all of `bytes`.
pub fn decode(bytes: &[u8]) -> Result<Message, DecodeError> {
    check_preamble(bytes)?;
    let (msg, used): (Message, usize) = bincode::serde::borrow_decode_from_slice(bytes, config())
        .map_err(|e| match e {
        bincode::error::DecodeError::UnexpectedEnd { additional } => DecodeError::Truncated {
            len: bytes.len(),
            missing: additional,
        },
        e => DecodeError::Malformed(e.to_string()),
    })?;
    if used != bytes.len() {
        return Err(DecodeError::TrailingBytes {
            extra: bytes.len() - used,
        });
    }
    validate(&msg)?;
    Ok(msg)
}

/// Decodes a message that arrived on `topic`, checking that it belongs there: its body's
/// stream, its run and its producer must be the topic's.
pub fn decode_for(bytes: &[u8], topic: &Topic) -> Result<Message, DecodeError> {
    let msg = decode(bytes)?;
    check_belongs(&msg, topic)?;
    Ok(msg)
}

/// Checks that a message belongs on `topic` (stream, run and producer).
pub fn check_belongs(msg: &Message, topic: &Topic) -> Result<(), DecodeError> {
    let body = msg.body.stream();
    if body != topic.stream || msg.header.run != topic.run || msg.header.producer != topic.producer
    {
        return Err(DecodeError::WrongTopic {
            stream: body.as_str(),
            run: msg.header.run.to_string(),
            producer: msg.header.producer.to_string(),
            topic: topic.to_string(),
        });
    }
    Ok(())
}

fn number(
    name: &'static str,
    value: f64,
    ok: bool,
    reason: &'static str,
) -> Result<(), ValidationError> {
    if ok {
        Ok(())
    } else {
        Err(ValidationError::Number {
            name,
            value,
            reason,
        })
    }
}

/// Checks a message against the contract (what [`decode`] does after parsing, and what the
/// encoders do before writing).
pub fn validate(msg: &Message) -> Result<(), ValidationError> {
    let h = &msg.header;
    number(
        "model_time_s",
        h.model_time_s,
        h.model_time_s.is_finite(),
        "model time must be finite",
    )?;
    let expected_grid = msg.body.grid().map_or(0, grid_id);
    if h.grid_id != expected_grid {
        return Err(ValidationError::GridId {
            header: h.grid_id,
            body: expected_grid,
        });
    }
    match &msg.body {
        Body::Handshake(hs) => validate_handshake(hs),
        Body::Control(_) => Ok(()),
        body => match body.field_set() {
            Some((dir, set)) => validate_field_set(dir, set),
            None => Ok(()),
        },
    }
}

fn validate_specs(specs: &[FieldSpec]) -> Result<(), ValidationError> {
    for (k, s) in specs.iter().enumerate() {
        let q = catalogue::lookup(s.direction, &s.name).ok_or_else(|| {
            ValidationError::UnknownField {
                name: s.name.clone(),
                direction: format!("{:?}", s.direction),
            }
        })?;
        if q.unit != s.unit {
            return Err(ValidationError::WrongUnit {
                name: s.name.clone(),
                unit: s.unit.clone(),
                expected: q.unit,
            });
        }
        if specs[..k]
            .iter()
            .any(|o| o.name == s.name && o.direction == s.direction)
        {
            return Err(ValidationError::DuplicateField {
                name: s.name.clone(),
            });
        }
    }
    Ok(())
}

fn validate_handshake(hs: &Handshake) -> Result<(), ValidationError> {
    number(
        "coupling_interval_s",
        hs.coupling_interval_s,
        hs.coupling_interval_s.is_finite() && hs.coupling_interval_s > 0.0,
        "coupling interval must be finite and > 0",
    )?;
    number(
        "start_time_s",
        hs.start_time_s,
        hs.start_time_s.is_finite(),
        "start time must be finite",
    )?;
    number(
        "end_time_s",
        hs.end_time_s,
        hs.end_time_s.is_finite() && hs.end_time_s >= hs.start_time_s,
        "end time must be finite and not before the start time",
    )?;
    if let Some(g) = &hs.grid {
        g.validate()?;
    }
    validate_specs(&hs.provides)?;
    validate_specs(&hs.needs)
}

/// Index of the first value outside `[min, max]` (NaN included), if any. The fast path is a
/// branch-free scan the compiler vectorises; the slow path runs only on failure.
fn first_out_of_range(data: &[f64], min: f64, max: f64) -> Option<usize> {
    let in_range = |c: &[f64]| {
        let mut m = true;
        for &v in c {
            m &= (v >= min) & (v <= max);
        }
        m
    };
    let mut chunks = data.chunks_exact(16);
    let ok = chunks.all(in_range) && in_range(chunks.remainder());
    if ok {
        None
    } else {
        data.iter().position(|&v| !(v >= min && v <= max))
    }
}

fn validate_field_set(dir: Direction, set: &FieldSet) -> Result<(), ValidationError> {
    set.grid.validate()?;
    let (nx, _) = set.grid.shape();
    let points = set.grid.len();
    for (k, f) in set.fields.iter().enumerate() {
        let q = catalogue::lookup(dir, &f.name).ok_or_else(|| ValidationError::UnknownField {
            name: f.name.clone(),
            direction: format!("{dir:?}"),
        })?;
        if q.unit != f.unit {
            return Err(ValidationError::WrongUnit {
                name: f.name.clone(),
                unit: f.unit.clone(),
                expected: q.unit,
            });
        }
        if set.fields[..k].iter().any(|o| o.name == f.name) {
            return Err(ValidationError::DuplicateField {
                name: f.name.clone(),
            });
        }
        if f.data.len() != points {
            return Err(ValidationError::FieldLength {
                name: f.name.clone(),
                len: f.data.len(),
                expected: points,
            });
        }
        if let Some(index) = first_out_of_range(&f.data, q.min, q.max) {
            let nx = nx as usize;
            return Err(ValidationError::FieldValue {
                name: f.name.clone(),
                index,
                i: index % nx,
                j: index / nx,
                value: f.data[index],
                min: q.min,
                max: q.max,
                unit: q.unit,
            });
        }
    }
    Ok(())
}
