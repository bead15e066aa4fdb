//! A received message read where it lies: [`MessageView`] borrows its field values from the
//! received bytes (for iceoryx2, the shared-memory sample itself) instead of copying them into
//! vectors. [`decode_view`] checks it exactly as [`codec::decode`] checks an owned message —
//! preamble, layout, bounds, names, units, sizes, grid id, every value against its range — in
//! one pass over the values, and refuses it with the same [`DecodeError`]s.
//!
//! A view encodes to the same bytes as the [`Message`] with the same content (it implements
//! [`codec::Encode`]), so a component can forward or re-publish what it received without
//! decoding it into vectors first. [`MessageView::to_message`] makes the owned copy when one
//! is wanted.

use serde::de::{self, Deserializer, Visitor};
use serde::{Deserialize, Serialize, Serializer};
use std::fmt;
use std::mem::MaybeUninit;

use crate::codec::{self, BodyParts, Encode, FieldValues, Values};
use crate::error::{DecodeError, EncodeError};
use crate::grid::Grid;
use crate::limits::{MAX_GRID_POINTS, MAX_MESSAGE_BYTES};
use crate::message::{Body, Control, Direction, Field, FieldSet, Handshake, Header, Message};
use crate::topic::{Stream, Topic};
use crate::wire;

/// A message whose field values stay in the bytes it was decoded from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MessageView<'a> {
    /// The header (owned: a few dozen bytes).
    pub header: Header,
    /// The body.
    #[serde(borrow)]
    pub body: BodyView<'a>,
}

/// The body of a [`MessageView`]: [`Body`] with borrowed field values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum BodyView<'a> {
    /// Announcement of a component.
    Handshake(Handshake),
    /// Ocean → ice forcing.
    OceanToIce(#[serde(borrow)] FieldSetView<'a>),
    /// Atmosphere → ice forcing.
    AtmosphereToIce(#[serde(borrow)] FieldSetView<'a>),
    /// Ice → ocean feedback.
    IceToOcean(#[serde(borrow)] FieldSetView<'a>),
    /// Ice → atmosphere feedback.
    IceToAtmosphere(#[serde(borrow)] FieldSetView<'a>),
    /// Control.
    Control(Control),
}

/// A field set whose values are borrowed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FieldSetView<'a> {
    /// The grid of every field in the set.
    pub grid: Grid,
    /// The fields.
    #[serde(borrow, deserialize_with = "wire::de_bounded_vec")]
    pub fields: Vec<FieldView<'a>>,
}

/// One field whose values are borrowed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FieldView<'a> {
    /// Wire name.
    #[serde(deserialize_with = "wire::de_name")]
    pub name: String,
    /// SI unit.
    #[serde(deserialize_with = "wire::de_name")]
    pub unit: String,
    /// The values, in the received bytes.
    #[serde(borrow)]
    pub data: FieldData<'a>,
}

/// Field values as they lie in a message: IEEE-754 binary64, little-endian, not necessarily
/// aligned. Read them one by one ([`FieldData::get`], [`FieldData::iter`]) or copy them out
/// ([`FieldData::copy_to`], [`FieldData::to_vec`]).
#[derive(Clone, Copy, PartialEq)]
pub struct FieldData<'a>(&'a [u8]);

impl<'a> FieldData<'a> {
    /// Values of little-endian f64 bytes; `None` unless the length is a multiple of 8.
    pub fn new(le_bytes: &'a [u8]) -> Option<Self> {
        le_bytes
            .len()
            .is_multiple_of(8)
            .then_some(FieldData(le_bytes))
    }
    /// Number of values.
    pub fn len(&self) -> usize {
        self.0.len() / 8
    }
    /// Whether there are no values.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
    /// Value `k` (panics if `k >= len()`, as slice indexing does).
    pub fn get(&self, k: usize) -> f64 {
        codec::le_value(self.0, k)
    }
    /// The values in order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = f64> + 'a {
        self.0
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
    }
    /// Copies the values into `out`, which must hold exactly [`FieldData::len`] of them.
    pub fn copy_to(&self, out: &mut [f64]) {
        assert_eq!(
            out.len(),
            self.len(),
            "copy_to: destination of another length"
        );
        for (o, v) in out.iter_mut().zip(self.iter()) {
            *o = v;
        }
    }
    /// The values in a new vector.
    pub fn to_vec(&self) -> Vec<f64> {
        wire::bytes_to_f64(self.0)
    }
    /// The wire bytes.
    pub fn as_le_bytes(&self) -> &'a [u8] {
        self.0
    }
}

impl fmt::Debug for FieldData<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "FieldData({} values)", self.len())
    }
}

impl Serialize for FieldData<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_bytes(self.0)
    }
}

struct BorrowedValues;

impl<'de> Visitor<'de> for BorrowedValues {
    type Value = FieldData<'de>;
    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a byte string of little-endian f64 values, borrowed from the input")
    }
    fn visit_borrowed_bytes<E: de::Error>(self, b: &'de [u8]) -> Result<FieldData<'de>, E> {
        let data = FieldData::new(b).ok_or_else(|| {
            E::custom(format_args!(
                "field data of {} bytes is not a whole number of f64 values",
                b.len()
            ))
        })?;
        if data.len() as u64 > MAX_GRID_POINTS {
            return Err(E::custom(format_args!(
                "field of {} values exceeds the limit of {MAX_GRID_POINTS}",
                data.len()
            )));
        }
        Ok(data)
    }
}

impl<'de: 'a, 'a> Deserialize<'de> for FieldData<'a> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_bytes(BorrowedValues)
    }
}

impl FieldValues for FieldView<'_> {
    fn name(&self) -> &str {
        &self.name
    }
    fn unit(&self) -> &str {
        &self.unit
    }
    fn le_bytes(&self) -> std::borrow::Cow<'_, [u8]> {
        std::borrow::Cow::Borrowed(self.data.0)
    }
}

impl<'a> FieldSetView<'a> {
    /// The field called `name`, if present.
    pub fn get(&self, name: &str) -> Option<&FieldView<'a>> {
        self.fields.iter().find(|f| f.name == name)
    }

    /// The owned copy.
    pub fn to_field_set(&self) -> FieldSet {
        FieldSet {
            grid: self.grid.clone(),
            fields: self
                .fields
                .iter()
                .map(|f| Field {
                    name: f.name.clone(),
                    unit: f.unit.clone(),
                    data: f.data.to_vec(),
                })
                .collect(),
        }
    }
}

impl<'a> BodyView<'a> {
    /// The field set and its direction, for field bodies.
    pub fn field_set(&self) -> Option<(Direction, &FieldSetView<'a>)> {
        match self {
            BodyView::OceanToIce(s) => Some((Direction::OceanToIce, s)),
            BodyView::AtmosphereToIce(s) => Some((Direction::AtmosphereToIce, s)),
            BodyView::IceToOcean(s) => Some((Direction::IceToOcean, s)),
            BodyView::IceToAtmosphere(s) => Some((Direction::IceToAtmosphere, s)),
            BodyView::Handshake(_) | BodyView::Control(_) => None,
        }
    }

    /// The stream this body travels on.
    pub fn stream(&self) -> Stream {
        match self {
            BodyView::Handshake(_) => Stream::Handshake,
            BodyView::Control(_) => Stream::Control,
            _ => self
                .field_set()
                .map(|(d, _)| d.stream())
                .unwrap_or(Stream::Control),
        }
    }

    fn parts(&self) -> BodyParts<'_, FieldView<'a>> {
        match self {
            BodyView::Handshake(hs) => BodyParts::Handshake(hs),
            BodyView::Control(_) => BodyParts::Control,
            body => match body.field_set() {
                Some((dir, set)) => BodyParts::Fields(dir, &set.grid, &set.fields),
                None => BodyParts::Control,
            },
        }
    }

    /// The owned copy.
    pub fn to_body(&self) -> Body {
        match self {
            BodyView::Handshake(hs) => Body::Handshake(hs.clone()),
            BodyView::Control(c) => Body::Control(c.clone()),
            body => match body.field_set() {
                Some((dir, set)) => Body::fields(dir, set.to_field_set()),
                None => unreachable!("every other variant is a field set"),
            },
        }
    }
}

impl MessageView<'_> {
    /// The owned copy (the values copied into vectors).
    pub fn to_message(&self) -> Message {
        Message {
            header: self.header.clone(),
            body: self.body.to_body(),
        }
    }
}

impl Encode for MessageView<'_> {
    fn header(&self) -> &Header {
        &self.header
    }
    fn stream(&self) -> Stream {
        self.body.stream()
    }
    fn structure_len(&self) -> Result<usize, EncodeError> {
        codec::validate_parts(&self.header, self.body.parts(), Values::LeftToReceiver)?;
        let len = codec::bincode_size(self, codec::config())?;
        if len > MAX_MESSAGE_BYTES {
            return Err(EncodeError::TooLong {
                len,
                max: MAX_MESSAGE_BYTES,
            });
        }
        Ok(len)
    }
    fn write_checked_into(
        &self,
        dst: &mut [MaybeUninit<u8>],
        values: Values,
    ) -> Result<usize, EncodeError> {
        match self.body.parts() {
            BodyParts::Fields(dir, grid, fields) => {
                codec::write_field_set(&self.header, dir, grid, fields, dst, values)
            }
            _ => codec::encode_serde_into_uninit(self, dst),
        }
    }
}

/// Decodes and validates one message occupying all of `bytes`, leaving its field values in
/// `bytes`. Accepts and refuses exactly what [`codec::decode`] does, with the same errors.
pub fn decode_view(bytes: &[u8]) -> Result<MessageView<'_>, DecodeError> {
    codec::check_preamble(bytes)?;
    let (msg, used): (MessageView<'_>, usize) =
        bincode::serde::borrow_decode_from_slice(bytes, codec::config())
            .map_err(|e| codec::malformed(e, bytes.len()))?;
    if used != bytes.len() {
        return Err(DecodeError::TrailingBytes {
            extra: bytes.len() - used,
        });
    }
    codec::validate_parts(&msg.header, msg.body.parts(), Values::Checked)?;
    Ok(msg)
}

/// [`decode_view`] of a message that arrived on `topic`, checking that it belongs there
/// (stream, run and producer), as [`codec::decode_for`] does.
pub fn decode_view_for<'b>(bytes: &'b [u8], topic: &Topic) -> Result<MessageView<'b>, DecodeError> {
    let msg = decode_view(bytes)?;
    codec::check_header_belongs(&msg.header, msg.body.stream(), topic)?;
    Ok(msg)
}
