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

pub use crate::limits::{
    MAX_FIELDS, MAX_MESSAGE_BYTES, MAX_NAME_LEN, MAX_REASON_LEN, PREAMBLE_LEN, fnv1a64,
};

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

/// Identifier of a grid: FNV-1a 64-bit hash of its encoded bytes ([`Grid::id`]).
pub fn grid_id(grid: &Grid) -> u64 {
    grid.id()
}

/// Size of the encoded message in bytes (no validation).
pub fn encoded_len(msg: &Message) -> Result<usize, EncodeError> {
    bincode_size(msg, config())
}

/// Validates and encodes into a new vector.
pub fn encode_to_vec(msg: &Message) -> Result<Vec<u8>, EncodeError> {
    encode_to_vec_checking(msg, Values::Checked)
}

/// Whether an encoder scans every field value against its range (NaN, infinities, the
/// catalogue's bounds) or checks the message's structure only (names, units, sizes, grid id,
/// times) and leaves the values to the receiver, whose decoder checks everything: the value
/// scan then runs once per leg instead of twice.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Values {
    /// Every value scanned before the message is written.
    Checked,
    /// Values left to the receiver.
    LeftToReceiver,
}

/// [`encode_to_vec`] with the value scan as `values` says.
pub fn encode_to_vec_checking(msg: &Message, values: Values) -> Result<Vec<u8>, EncodeError> {
    let len = checked_len_checking(msg, values)?;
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
    checked_len_checking(msg, Values::Checked)
}

/// [`checked_len`] with the value scan as `values` says.
pub fn checked_len_checking(msg: &Message, values: Values) -> Result<usize, EncodeError> {
    validate_checking(msg, values)?;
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

/// The typed error of a bincode decoding failure of a `len`-byte message: a cut message lacks a
/// plausible number of bytes; a length prefix that claims more than any message may hold is
/// corruption, not a cut.
fn malformed(e: bincode::error::DecodeError, len: usize) -> DecodeError {
    match e {
        bincode::error::DecodeError::UnexpectedEnd { additional }
            if additional <= MAX_MESSAGE_BYTES.saturating_sub(len) =>
        {
            DecodeError::Truncated {
                len,
                missing: additional,
            }
        }
        bincode::error::DecodeError::UnexpectedEnd { additional } => {
            DecodeError::Malformed(format!(
                "a length prefix claims {additional} bytes more than the {len} given, beyond the {MAX_MESSAGE_BYTES}-byte limit of a message"
            ))
        }
        e => DecodeError::Malformed(e.to_string()),
    }
}

/// Decodes and validates one message occupying all of `bytes`.
pub fn decode(bytes: &[u8]) -> Result<Message, DecodeError> {
    check_preamble(bytes)?;
    let (msg, used): (Message, usize) = bincode::serde::borrow_decode_from_slice(bytes, config())
        .map_err(|e| malformed(e, bytes.len()))?;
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
    validate_checking(msg, Values::Checked)
}

/// [`validate`], with or without the scan of every field value.
pub fn validate_checking(msg: &Message, values: Values) -> Result<(), ValidationError> {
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
            Some((dir, set)) => validate_field_set(dir, set, values),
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

fn validate_field_set(
    dir: Direction,
    set: &FieldSet,
    values: Values,
) -> Result<(), ValidationError> {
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
        if values == Values::LeftToReceiver {
            continue;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_grid_id_is_the_hash_of_the_grid_as_encoded() {
        for g in [
            Grid::LonLat {
                lon0_deg: 119.5,
                lat0_deg: 38.7,
                dlon_deg: 1.0 / 30.0,
                dlat_deg: 0.25,
                nx: 91,
                ny: 70,
            },
            Grid::Cartesian {
                origin_lon_deg: 121.35,
                origin_lat_deg: 40.5,
                x0_m: -3.0,
                y0_m: 2.5,
                dx_m: 1000.0,
                dy_m: 500.0,
                nx: 2,
                ny: 1,
            },
        ] {
            let bytes = bincode::serde::encode_to_vec(&g, config()).unwrap();
            assert_eq!(g.wire_bytes(), bytes);
            assert_eq!(grid_id(&g), fnv1a64(&bytes));
        }
    }
}
