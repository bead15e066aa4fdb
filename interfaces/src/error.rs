//! Typed errors of the contract. None of the library's code panics on bad input.

use thiserror::Error;

/// A run id or component name that does not fit the rules.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum NameError {
    /// Empty or too long.
    #[error("{kind} {value:?} must be 1 to {max} bytes long")]
    Length {
        /// What was named.
        kind: &'static str,
        /// The rejected text.
        value: String,
        /// The limit.
        max: usize,
    },
    /// A character outside `[A-Za-z0-9_-]`.
    #[error(
        "{kind} {value:?} contains {character:?}; allowed are ASCII letters, digits, '-' and '_'"
    )]
    Character {
        /// What was named.
        kind: &'static str,
        /// The rejected text.
        value: String,
        /// The first bad character.
        character: char,
    },
}

/// A message that is well-formed bytes but breaks the contract.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ValidationError {
    /// Grid with no points or too many.
    #[error("grid of {nx}×{ny} points: must have between 1 and {max} points")]
    GridSize {
        /// Columns.
        nx: u32,
        /// Rows.
        ny: u32,
        /// Limit.
        max: u64,
    },
    /// A grid number that is not finite or a spacing ≤ 0.
    #[error("grid parameter {name} = {value}: {reason}")]
    GridParameter {
        /// Parameter name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// Why it is rejected.
        reason: &'static str,
    },
    /// A field name the stream's catalogue does not have.
    #[error("field {name:?} is not part of the {direction} catalogue")]
    UnknownField {
        /// The field name.
        name: String,
        /// The stream direction.
        direction: String,
    },
    /// Unit differs from the catalogue.
    #[error("field {name:?} has unit {unit:?}; the contract requires {expected:?}")]
    WrongUnit {
        /// Field name.
        name: String,
        /// Unit in the message.
        unit: String,
        /// Unit of the catalogue.
        expected: &'static str,
    },
    /// The same field twice in one set.
    #[error("field {name:?} appears twice in one message")]
    DuplicateField {
        /// Field name.
        name: String,
    },
    /// Data length differs from the grid.
    #[error("field {name:?} has {len} values but its grid has {expected} points")]
    FieldLength {
        /// Field name.
        name: String,
        /// Values in the message.
        len: usize,
        /// Points of the grid.
        expected: usize,
    },
    /// A value outside the accepted range (NaN and infinities included).
    #[error(
        "field {name:?} value {value} at index {index} (column {i}, row {j}) is outside the accepted range [{min}, {max}] {unit}"
    )]
    FieldValue {
        /// Field name.
        name: String,
        /// Flat index.
        index: usize,
        /// Column.
        i: usize,
        /// Row.
        j: usize,
        /// The value.
        value: f64,
        /// Range minimum.
        min: f64,
        /// Range maximum.
        max: f64,
        /// Unit.
        unit: &'static str,
    },
    /// A header or handshake number that is not acceptable.
    #[error("{name} = {value}: {reason}")]
    Number {
        /// What it is.
        name: &'static str,
        /// Its value.
        value: f64,
        /// Why it is rejected.
        reason: &'static str,
    },
    /// The header's grid id does not match the body's grid.
    #[error("header grid_id {header:#018x} does not match the body's grid ({body:#018x})")]
    GridId {
        /// In the header.
        header: u64,
        /// Computed from the body.
        body: u64,
    },
}

/// Why bytes could not be decoded into a valid message.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DecodeError {
    /// Fewer bytes than a header.
    #[error("message of {len} bytes is shorter than the {min}-byte minimum")]
    TooShort {
        /// Bytes given.
        len: usize,
        /// Minimum.
        min: usize,
    },
    /// Larger than the limit.
    #[error("message of {len} bytes exceeds the limit of {max} bytes")]
    TooLong {
        /// Bytes given.
        len: usize,
        /// Limit.
        max: usize,
    },
    /// Wrong magic.
    #[error("bad magic {found:02x?}: not a sea-ice coupling message (expected \"SICE\")")]
    Magic {
        /// The first four bytes.
        found: [u8; 4],
    },
    /// Unsupported schema version.
    #[error("schema version {found} is not supported (this build speaks version {supported})")]
    Version {
        /// In the message.
        found: u32,
        /// Supported.
        supported: u32,
    },
    /// The bytes end inside the message: its layout needs at least `missing` more bytes than the
    /// `len` given (a message cut in transit or a short read).
    #[error(
        "truncated message: {len} bytes given, its layout needs at least {missing} more (cut in transit?)"
    )]
    Truncated {
        /// Bytes given.
        len: usize,
        /// At least this many more are needed.
        missing: usize,
    },
    /// bincode could not decode the layout (bad enum tag, bad UTF-8, over a bound).
    #[error("malformed message: {0}")]
    Malformed(String),
    /// Bytes left after the message.
    #[error("{extra} unexpected bytes after the end of the message")]
    TrailingBytes {
        /// How many.
        extra: usize,
    },
    /// Decoded but violates the contract.
    #[error("invalid message: {0}")]
    Invalid(#[from] ValidationError),
    /// The message does not belong on the topic it came on or is sent to.
    #[error(
        "message (stream {stream:?}, run {run:?}, producer {producer:?}) does not belong on topic {topic}"
    )]
    WrongTopic {
        /// The body's stream.
        stream: &'static str,
        /// The header's run.
        run: String,
        /// The header's producer.
        producer: String,
        /// The topic.
        topic: String,
    },
}

/// Why a message could not be encoded.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum EncodeError {
    /// The message breaks the contract; nothing was written.
    #[error("refusing to encode an invalid message: {0}")]
    Invalid(#[from] ValidationError),
    /// The destination buffer is too small.
    #[error("destination buffer of {have} bytes is too small for a {need}-byte message")]
    BufferTooSmall {
        /// Buffer size.
        have: usize,
        /// Needed.
        need: usize,
    },
    /// Larger than the limit.
    #[error("message of {len} bytes exceeds the limit of {max} bytes")]
    TooLong {
        /// Size.
        len: usize,
        /// Limit.
        max: usize,
    },
    /// bincode failed (should not happen for valid messages).
    #[error("encoder failure: {0}")]
    Bincode(String),
}
