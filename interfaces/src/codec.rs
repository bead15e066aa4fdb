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
    Body, Direction, Field, FieldSpec, Handshake, Header, MAGIC, Message, SCHEMA_VERSION,
};
use crate::topic::{Stream, Topic};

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

pub(crate) fn bincode_size<T: serde::Serialize>(
    value: &T,
    cfg: impl Config,
) -> Result<usize, EncodeError> {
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
    // Structure, size, then values: the order the transports' writer finds faults in.
    validate_checking(msg, Values::LeftToReceiver)?;
    let len = encoded_len(msg)?;
    if len > MAX_MESSAGE_BYTES {
        return Err(EncodeError::TooLong {
            len,
            max: MAX_MESSAGE_BYTES,
        });
    }
    if values == Values::Checked {
        validate_checking(msg, Values::Checked)?;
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
    encode_serde_into_uninit(msg, dst)
}

/// Encodes any value of the wire format with bincode into possibly uninitialised memory.
pub(crate) fn encode_serde_into_uninit<T: serde::Serialize>(
    value: &T,
    dst: &mut [MaybeUninit<u8>],
) -> Result<usize, EncodeError> {
    let mut w = UninitWriter { buf: dst, pos: 0 };
    bincode::serde::encode_into_writer(value, &mut w, config()).map_err(|e| match e {
        bincode::error::EncodeError::UnexpectedEnd => EncodeError::BufferTooSmall {
            have: w.buf.len(),
            need: bincode_size(value, config()).unwrap_or(usize::MAX),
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
pub(crate) fn malformed(e: bincode::error::DecodeError, len: usize) -> DecodeError {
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
    check_header_belongs(&msg.header, msg.body.stream(), topic)
}

/// [`check_belongs`] of a header and the stream of its body.
pub fn check_header_belongs(h: &Header, body: Stream, topic: &Topic) -> Result<(), DecodeError> {
    if body != topic.stream || h.run != topic.run || h.producer != topic.producer {
        return Err(DecodeError::WrongTopic {
            stream: body.as_str(),
            run: h.run.to_string(),
            producer: h.producer.to_string(),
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
    validate_parts(&msg.header, body_parts(&msg.body), values)
}

/// A body as the validator and the field-set writer see it, whether its fields are owned
/// ([`Field`]) or borrowed from received bytes ([`crate::view::FieldView`]).
pub(crate) enum BodyParts<'b, F> {
    /// A handshake.
    Handshake(&'b Handshake),
    /// A control message.
    Control,
    /// A field set of a direction.
    Fields(Direction, &'b Grid, &'b [F]),
}

fn body_parts(body: &Body) -> BodyParts<'_, Field> {
    match body {
        Body::Handshake(hs) => BodyParts::Handshake(hs),
        Body::Control(_) => BodyParts::Control,
        body => match body.field_set() {
            Some((dir, set)) => BodyParts::Fields(dir, &set.grid, &set.fields),
            None => BodyParts::Control,
        },
    }
}

/// What the validator and the writer need of a field: its name, unit and values as
/// little-endian bytes (owned values on a little-endian machine are their own wire bytes;
/// a received field is a slice of the received message).
pub(crate) trait FieldValues {
    /// Wire name.
    fn name(&self) -> &str;
    /// Unit.
    fn unit(&self) -> &str;
    /// The values as IEEE-754 binary64 little-endian bytes (a multiple of 8 long).
    fn le_bytes(&self) -> std::borrow::Cow<'_, [u8]>;
}

impl FieldValues for Field {
    fn name(&self) -> &str {
        &self.name
    }
    fn unit(&self) -> &str {
        &self.unit
    }
    fn le_bytes(&self) -> std::borrow::Cow<'_, [u8]> {
        #[cfg(target_endian = "little")]
        {
            // SAFETY: f64 has no padding; the slice covers exactly the vector's initialised
            // elements; on a little-endian target the in-memory bytes are the wire bytes.
            std::borrow::Cow::Borrowed(unsafe {
                std::slice::from_raw_parts(
                    self.data.as_ptr().cast::<u8>(),
                    std::mem::size_of_val(self.data.as_slice()),
                )
            })
        }
        #[cfg(not(target_endian = "little"))]
        {
            std::borrow::Cow::Owned(self.data.iter().flat_map(|v| v.to_le_bytes()).collect())
        }
    }
}

/// Checks a header and a body against the contract ([`validate_checking`] for owned and
/// borrowed messages alike).
pub(crate) fn validate_parts<F: FieldValues>(
    h: &Header,
    body: BodyParts<'_, F>,
    values: Values,
) -> Result<(), ValidationError> {
    number(
        "model_time_s",
        h.model_time_s,
        h.model_time_s.is_finite(),
        "model time must be finite",
    )?;
    let grid = match &body {
        BodyParts::Handshake(hs) => hs.grid.as_ref(),
        BodyParts::Control => None,
        BodyParts::Fields(_, grid, _) => Some(*grid),
    };
    let expected_grid = grid.map_or(0, grid_id);
    if h.grid_id != expected_grid {
        return Err(ValidationError::GridId {
            header: h.grid_id,
            body: expected_grid,
        });
    }
    match body {
        BodyParts::Handshake(hs) => validate_handshake(hs),
        BodyParts::Control => Ok(()),
        BodyParts::Fields(dir, grid, fields) => validate_field_set(dir, grid, fields, values),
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

/// Values per chunk of the scans and of the check-and-copy writer: 32 KiB, so a chunk checked is
/// still in L1 when it is copied (the source is read from memory once).
const CHUNK_VALUES: usize = 4096;

/// The value at `index` of little-endian f64 bytes.
pub(crate) fn le_value(bytes: &[u8], index: usize) -> f64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(&bytes[index * 8..index * 8 + 8]);
    f64::from_le_bytes(b)
}

/// Whether every value of little-endian f64 bytes lies in `[min, max]` (NaN fails): a
/// branch-free loop the compiler vectorises (unaligned loads cost nothing extra on x86-64).
/// Written plainly on purpose: unrolled by hand into blocks of eight or with several
/// accumulators it measured slower, by up to 7× with AVX-512.
#[inline(always)]
fn all_in_range_portable(bytes: &[u8], min: f64, max: f64) -> bool {
    let mut ok = true;
    for c in bytes.chunks_exact(8) {
        let v = f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]);
        ok &= (v >= min) & (v <= max);
    }
    ok
}

/// [`all_in_range_portable`] compiled for AVX2 (four values per comparison).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn all_in_range_avx2(bytes: &[u8], min: f64, max: f64) -> bool {
    all_in_range_portable(bytes, min, max)
}

/// [`all_in_range_portable`] compiled for AVX-512 (eight values per comparison).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq")]
fn all_in_range_avx512(bytes: &[u8], min: f64, max: f64) -> bool {
    all_in_range_portable(bytes, min, max)
}

/// Whether every value lies in `[min, max]`, with the widest vector instructions the
/// processor has (chosen at run time; comparisons are exact, so every build gives the same
/// answer). The baseline x86-64 build (SSE2) scans no faster than `memcpy` copies; AVX2 and
/// AVX-512 scan two to four times faster, which is what lets the writer check while it copies.
fn all_in_range(bytes: &[u8], min: f64, max: f64) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512vl")
            && std::arch::is_x86_feature_detected!("avx512dq")
        {
            // SAFETY: the processor has the features the function is compiled for.
            return unsafe { all_in_range_avx512(bytes, min, max) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: as above.
            return unsafe { all_in_range_avx2(bytes, min, max) };
        }
    }
    all_in_range_portable(bytes, min, max)
}

/// Index of the first value outside `[min, max]` (NaN included) of little-endian f64 bytes,
/// if any. The fast path is the branch-free scan; the slow path runs only on failure.
pub(crate) fn first_out_of_range(bytes: &[u8], min: f64, max: f64) -> Option<usize> {
    let ok = bytes
        .chunks(CHUNK_VALUES * 8)
        .all(|c| all_in_range(c, min, max));
    if ok {
        None
    } else {
        (0..bytes.len() / 8).find(|&k| {
            let v = le_value(bytes, k);
            !(v >= min && v <= max)
        })
    }
}

/// Copies little-endian f64 bytes into `dst` (as long), checking each chunk against
/// `range` just after it is copied — the copy, not the source, so a source another process
/// can still write (a received shared-memory sample being forwarded) cannot change a value
/// between its check and its copy. On a value out of range returns its index and value; what
/// was copied is left in `dst` (the caller discards the buffer).
fn copy_checked(
    src: &[u8],
    dst: &mut [MaybeUninit<u8>],
    range: Option<(f64, f64)>,
) -> Result<(), (usize, f64)> {
    assert_eq!(src.len(), dst.len(), "copy_checked: lengths differ");
    for (k, (s, d)) in src
        .chunks(CHUNK_VALUES * 8)
        .zip(dst.chunks_mut(CHUNK_VALUES * 8))
        .enumerate()
    {
        // SAFETY: `s` and `d` have the same length (chunks of equal-length slices, checked
        // above); distinct buffers; writing bytes into MaybeUninit<u8> storage is always
        // allowed, and afterwards all of `d` is initialised, so it can be read as bytes.
        let copied = unsafe {
            std::ptr::copy_nonoverlapping(s.as_ptr(), d.as_mut_ptr().cast::<u8>(), s.len());
            std::slice::from_raw_parts(d.as_ptr().cast::<u8>(), d.len())
        };
        if let Some((min, max)) = range
            && !all_in_range(copied, min, max)
        {
            let at = first_out_of_range(copied, min, max).unwrap_or(0);
            return Err((k * CHUNK_VALUES + at, le_value(copied, at)));
        }
    }
    Ok(())
}

fn value_error(
    name: &str,
    nx: usize,
    index: usize,
    value: f64,
    q: &catalogue::Quantity,
) -> ValidationError {
    ValidationError::FieldValue {
        name: name.to_string(),
        index,
        i: index % nx,
        j: index / nx,
        value,
        min: q.min,
        max: q.max,
        unit: q.unit,
    }
}

fn validate_field_set<F: FieldValues>(
    dir: Direction,
    grid: &Grid,
    fields: &[F],
    values: Values,
) -> Result<(), ValidationError> {
    grid.validate()?;
    let (nx, _) = grid.shape();
    let points = grid.len();
    // The structure of every field first, then the values: every encoder and decoder names
    // the same fault of a message that has several.
    for (k, f) in fields.iter().enumerate() {
        quantity_of(dir, fields, k)?;
        let n = f.le_bytes().len() / 8;
        if n != points {
            return Err(ValidationError::FieldLength {
                name: f.name().to_string(),
                len: n,
                expected: points,
            });
        }
    }
    if values == Values::LeftToReceiver {
        return Ok(());
    }
    for (k, f) in fields.iter().enumerate() {
        let q = quantity_of(dir, fields, k)?;
        let bytes = f.le_bytes();
        if let Some(index) = first_out_of_range(&bytes, q.min, q.max) {
            let value = le_value(&bytes, index);
            return Err(value_error(f.name(), nx as usize, index, value, q));
        }
    }
    Ok(())
}

/// The catalogue entry of field `k` of a set, after checking its unit and that its name is
/// not used by an earlier field.
fn quantity_of<F: FieldValues>(
    dir: Direction,
    fields: &[F],
    k: usize,
) -> Result<&'static catalogue::Quantity, ValidationError> {
    let f = &fields[k];
    let q = catalogue::lookup(dir, f.name()).ok_or_else(|| ValidationError::UnknownField {
        name: f.name().to_string(),
        direction: format!("{dir:?}"),
    })?;
    if q.unit != f.unit() {
        return Err(ValidationError::WrongUnit {
            name: f.name().to_string(),
            unit: f.unit().to_string(),
            expected: q.unit,
        });
    }
    if fields[..k].iter().any(|o| o.name() == f.name()) {
        return Err(ValidationError::DuplicateField {
            name: f.name().to_string(),
        });
    }
    Ok(q)
}

mod sealed {
    /// Only this crate's message types are [`super::Encode`]: the transports trust the byte
    /// count its writer returns (they mark that much of a buffer initialised).
    pub trait Sealed {}
    impl Sealed for crate::message::Message {}
    impl Sealed for crate::view::MessageView<'_> {}
}

/// A message the transports can send: an owned [`Message`] or a borrowed
/// [`crate::view::MessageView`]. The two write the same bytes for the same content. Sealed:
/// implemented for those two only.
pub trait Encode: sealed::Sealed {
    /// The header.
    fn header(&self) -> &Header;
    /// The stream its body travels on.
    fn stream(&self) -> Stream;
    /// Checks everything but the field values (names, units, sizes, grid id, times) and
    /// returns the encoded size; [`Encode::write_checked_into`] then checks the values while
    /// it writes them.
    fn structure_len(&self) -> Result<usize, EncodeError>;
    /// Writes the message into `dst` (at least [`Encode::structure_len`] bytes), checking
    /// every field value against its range on the way when `values` is
    /// [`Values::Checked`]; returns the bytes written. On a value out of range it fails and
    /// the caller discards `dst`.
    fn write_checked_into(
        &self,
        dst: &mut [MaybeUninit<u8>],
        values: Values,
    ) -> Result<usize, EncodeError>;
}

impl Encode for Message {
    fn header(&self) -> &Header {
        &self.header
    }
    fn stream(&self) -> Stream {
        self.body.stream()
    }
    fn structure_len(&self) -> Result<usize, EncodeError> {
        checked_len_checking(self, Values::LeftToReceiver)
    }
    fn write_checked_into(
        &self,
        dst: &mut [MaybeUninit<u8>],
        values: Values,
    ) -> Result<usize, EncodeError> {
        match body_parts(&self.body) {
            BodyParts::Fields(dir, grid, fields) => {
                write_field_set(&self.header, dir, grid, fields, dst, values)
            }
            _ => encode_validated_into_uninit(self, dst),
        }
    }
}

/// Validates (values checked while they are written) and encodes any [`Encode`] into a new
/// vector.
pub fn encode_any_to_vec(msg: &dyn Encode, values: Values) -> Result<Vec<u8>, EncodeError> {
    let len = msg.structure_len()?;
    let mut out: Vec<u8> = Vec::with_capacity(len);
    let written = msg.write_checked_into(out.spare_capacity_mut(), values)?;
    if written != len {
        return Err(EncodeError::Bincode(format!(
            "the writer wrote {written} bytes of a {len}-byte message"
        )));
    }
    // SAFETY: the writer initialised the first `written` bytes of the spare capacity.
    unsafe { out.set_len(written) };
    Ok(out)
}

/// The bincode variant index of the body of a field set of `dir` (the order of [`Body`]).
fn body_tag(dir: Direction) -> u32 {
    match dir {
        Direction::OceanToIce => 1,
        Direction::AtmosphereToIce => 2,
        Direction::IceToOcean => 3,
        Direction::IceToAtmosphere => 4,
    }
}

/// Writes a field-set message in the layout bincode gives it (`docs/wire-format.md`:
/// header, body tag u32, grid, u64 field count, per field name, unit and data as byte
/// strings with u64 lengths), the structure already checked, the values checked chunk by
/// chunk while they are copied.
pub(crate) fn write_field_set<F: FieldValues>(
    header: &Header,
    dir: Direction,
    grid: &Grid,
    fields: &[F],
    dst: &mut [MaybeUninit<u8>],
    values: Values,
) -> Result<usize, EncodeError> {
    let need = bincode_size(header, config())?
        + 4
        + bincode_size(grid, config())?
        + 8
        + fields
            .iter()
            .map(|f| 24 + f.name().len() + f.unit().len() + f.le_bytes().len())
            .sum::<usize>();
    if dst.len() < need {
        return Err(EncodeError::BufferTooSmall {
            have: dst.len(),
            need,
        });
    }
    // From here on no write can run past the end of `dst`.
    let failed = |e: bincode::error::EncodeError| EncodeError::Bincode(e.to_string());
    let mut w = UninitWriter { buf: dst, pos: 0 };
    bincode::serde::encode_into_writer(header, &mut w, config()).map_err(failed)?;
    put(&mut w, &body_tag(dir).to_le_bytes()).map_err(failed)?;
    bincode::serde::encode_into_writer(grid, &mut w, config()).map_err(failed)?;
    put(&mut w, &(fields.len() as u64).to_le_bytes()).map_err(failed)?;
    let (nx, _) = grid.shape();
    for (k, f) in fields.iter().enumerate() {
        for s in [f.name(), f.unit()] {
            put(&mut w, &(s.len() as u64).to_le_bytes()).map_err(failed)?;
            put(&mut w, s.as_bytes()).map_err(failed)?;
        }
        let bytes = f.le_bytes();
        put(&mut w, &(bytes.len() as u64).to_le_bytes()).map_err(failed)?;
        let end = w.pos + bytes.len();
        let range = match values {
            Values::Checked => {
                let q = quantity_of(dir, fields, k)?;
                Some((q, (q.min, q.max)))
            }
            Values::LeftToReceiver => None,
        };
        copy_checked(&bytes, &mut w.buf[w.pos..end], range.map(|r| r.1)).map_err(
            |(index, value)| {
                let q = range.expect("only a checked copy fails").0;
                EncodeError::Invalid(value_error(f.name(), nx as usize, index, value, q))
            },
        )?;
        w.pos = end;
    }
    Ok(w.pos)
}

fn put(w: &mut UninitWriter<'_>, bytes: &[u8]) -> Result<(), bincode::error::EncodeError> {
    bincode::enc::write::Writer::write(w, bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every build of the range scan this processor can run gives the plain comparison's answer
    /// on the edge cases: NaN, ±infinity, ±0, the exact bounds, subnormals, one value past a
    /// bound, at every position of a block and past the vector width.
    #[test]
    fn every_scan_build_agrees_with_the_plain_comparison() {
        let (min, max) = (-2.0, 3.5);
        let specials = [
            f64::NAN,
            -f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.0,
            -0.0,
            min,
            max,
            f64::from_bits(1),
            -f64::from_bits(1),
            f64::MIN_POSITIVE,
            min - f64::EPSILON * 4.0,
            max + f64::EPSILON * 4.0,
            1.0,
        ];
        type Scan = fn(&[u8], f64, f64) -> bool;
        let mut builds: Vec<(&str, Scan)> =
            vec![("portable", |b, lo, hi| all_in_range_portable(b, lo, hi))];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the processor has AVX2.
                builds.push(("avx2", |b, lo, hi| unsafe { all_in_range_avx2(b, lo, hi) }));
            }
            if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512vl")
                && std::arch::is_x86_feature_detected!("avx512dq")
            {
                // SAFETY: the processor has the AVX-512 subsets the build enables.
                builds.push(("avx512", |b, lo, hi| unsafe {
                    all_in_range_avx512(b, lo, hi)
                }));
            }
        }
        for len in [1usize, 7, 8, 9, 16, 33] {
            for at in 0..len {
                for &x in &specials {
                    let values: Vec<f64> =
                        (0..len).map(|k| if k == at { x } else { 0.5 }).collect();
                    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
                    let plain = values.iter().all(|&v| v >= min && v <= max);
                    for (name, scan) in &builds {
                        assert_eq!(
                            scan(&bytes, min, max),
                            plain,
                            "{name}: {x:e} at {at} of {len}"
                        );
                    }
                    let first = values.iter().position(|&v| !(v >= min && v <= max));
                    assert_eq!(first_out_of_range(&bytes, min, max), first);
                }
            }
        }
    }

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
