//! # interfaces — the coupling contract of the SPH sea-ice component
//!
//! Everything that crosses a process boundary is defined here, and nothing else. The modules
//! depend one way, each only on those listed before it (and [`error`]):
//! - [`limits`]: the bounds of the wire format;
//! - [`names`]: run ids and component names;
//! - [`topic`]: topic names `seaice/<run>/<producer>/<stream>`, built in one place;
//! - [`grid`]: grid descriptions (regular lon/lat, local Cartesian metres);
//! - `wire`: the bounded serde helpers that give the documented byte layout;
//! - [`message`]: the messages (header, handshake, field sets, control);
//! - [`catalogue`]: every field of every stream with its SI unit and accepted range;
//! - [`codec`]: serde + bincode with fixed-width little-endian integers, validating decoder;
//! - [`view`]: a received message read in place, its field values borrowed from the received
//!   bytes;
//! - [`diagnostics`]: the JSON records of the diagnostics stream;
//! - [`signals`]: SIGINT/SIGTERM handling shared by every backend;
//! - [`transport`]: the [`Transport`](transport::Transport) trait and its backends
//!   (in-process, iceoryx2, zenoh);
//! - [`protocol`]: the step, model-time and grid checks every coupling loop applies.
//!
//! The byte layout is documented in `docs/wire-format.md` at the repository root, with a worked
//! example that a test checks against this encoder, so that a decoder can be written in another
//! language without reading Rust.

pub mod alloc;
pub mod catalogue;
pub mod codec;
pub mod diagnostics;
pub mod error;
pub mod grid;
pub mod limits;
pub mod message;
pub mod names;
pub mod protocol;
pub mod signals;
pub mod topic;
pub mod transport;
pub mod view;
mod wire;

pub use error::{DecodeError, EncodeError, NameError, ValidationError};
pub use grid::Grid;
pub use message::{
    Body, Control, Direction, Field, FieldSet, FieldSpec, Handshake, Header, Message,
};
pub use names::{ComponentName, RunId};
pub use topic::{Stream, Topic};
pub use transport::{
    Backend, PeerState, Publisher, Subscriber, Transport, TransportConfig, TransportError,
};
pub use view::MessageView;
