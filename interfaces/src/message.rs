//! Message types of the coupling contract. The byte layout is documented in
//! `docs/wire-format.md`; [`crate::codec`] encodes and decodes it.

use serde::{Deserialize, Serialize};

use crate::grid::Grid;
use crate::names::{ComponentName, RunId};
use crate::topic::Stream;
use crate::wire;

/// The four bytes every message starts with: ASCII `SICE`.
pub const MAGIC: [u8; 4] = *b"SICE";
/// Version of the schema described in `docs/wire-format.md`. Bumped on every layout change.
pub const SCHEMA_VERSION: u32 = 1;

/// Header of every message.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Always [`MAGIC`].
    pub magic: [u8; 4],
    /// Always [`SCHEMA_VERSION`] for messages this library writes.
    pub schema_version: u32,
    /// The run this message belongs to.
    pub run: RunId,
    /// The component that produced it.
    pub producer: ComponentName,
    /// Coupling step index k; for a handshake, the first step its sender exchanges (0 in a
    /// fresh run, K when continuing from a checkpoint of step K).
    pub step: u64,
    /// Model time t_k, seconds since 1970-01-01T00:00:00 UTC (an f64: exact for whole seconds).
    pub model_time_s: f64,
    /// Identifier of the grid of the message's fields: [`Grid::id`] of the grid
    /// (FNV-1a 64 of its encoded bytes), 0 for messages without a grid.
    pub grid_id: u64,
}

/// Direction of a field set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Direction {
    /// Ocean forcing for the ice.
    OceanToIce,
    /// Atmosphere forcing for the ice.
    AtmosphereToIce,
    /// Ice feedback for the ocean.
    IceToOcean,
    /// Ice feedback for the atmosphere.
    IceToAtmosphere,
}

impl Direction {
    /// The stream that carries field sets of this direction.
    pub fn stream(self) -> Stream {
        match self {
            Direction::OceanToIce | Direction::AtmosphereToIce => Stream::ToIce,
            Direction::IceToOcean => Stream::ToOcean,
            Direction::IceToAtmosphere => Stream::ToAtmosphere,
        }
    }
}

/// One field: a named, SI-unit array of values on the message's grid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Field {
    /// Wire name from the [`crate::catalogue`].
    #[serde(deserialize_with = "wire::de_name")]
    pub name: String,
    /// SI unit, UDUNITS spelling, equal to the catalogue's.
    #[serde(deserialize_with = "wire::de_name")]
    pub unit: String,
    /// Values, `grid.len()` of them, row-major south→north, west→east.
    #[serde(with = "wire::f64_le")]
    pub data: Vec<f64>,
}

/// A set of fields on one grid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FieldSet {
    /// The grid of every field in the set.
    pub grid: Grid,
    /// The fields, at most [`crate::limits::MAX_FIELDS`], names unique.
    #[serde(deserialize_with = "wire::de_bounded_vec")]
    pub fields: Vec<Field>,
}

impl FieldSet {
    /// The field called `name`, if present.
    pub fn get(&self, name: &str) -> Option<&Field> {
        self.fields.iter().find(|f| f.name == name)
    }
}

/// A field a component provides or needs, named as in the catalogue.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct FieldSpec {
    /// Direction of the stream carrying it.
    pub direction: Direction,
    /// Wire name.
    #[serde(deserialize_with = "wire::de_name")]
    pub name: String,
    /// SI unit.
    #[serde(deserialize_with = "wire::de_name")]
    pub unit: String,
}

/// What a component announces before the run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Handshake {
    /// Fields this component publishes.
    #[serde(deserialize_with = "wire::de_bounded_vec")]
    pub provides: Vec<FieldSpec>,
    /// Fields this component requires from others (only what its physics uses).
    #[serde(deserialize_with = "wire::de_bounded_vec")]
    pub needs: Vec<FieldSpec>,
    /// Grid of the fields it publishes, if it publishes any.
    pub grid: Option<Grid>,
    /// Coupling interval, s (> 0).
    pub coupling_interval_s: f64,
    /// Start of the run, s since 1970-01-01 UTC.
    pub start_time_s: f64,
    /// End of the run, s since 1970-01-01 UTC (≥ start).
    pub end_time_s: f64,
}

/// Control messages.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Control {
    /// The producer finished step `header.step`.
    StepDone,
    /// The producer finished the run normally.
    Finish,
    /// The producer stops the run; the reason is for humans.
    Abort {
        /// Why, at most [`crate::limits::MAX_REASON_LEN`] bytes.
        #[serde(deserialize_with = "wire::de_reason")]
        reason: String,
    },
}

/// Body of a message.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Body {
    /// Announcement of a component.
    Handshake(Handshake),
    /// Ocean → ice forcing.
    OceanToIce(FieldSet),
    /// Atmosphere → ice forcing.
    AtmosphereToIce(FieldSet),
    /// Ice → ocean feedback.
    IceToOcean(FieldSet),
    /// Ice → atmosphere feedback.
    IceToAtmosphere(FieldSet),
    /// Control.
    Control(Control),
}

impl Body {
    /// The stream this body travels on.
    pub fn stream(&self) -> Stream {
        match self {
            Body::Handshake(_) => Stream::Handshake,
            Body::Control(_) => Stream::Control,
            _ => self
                .field_set()
                .map(|(d, _)| d.stream())
                .unwrap_or(Stream::Control),
        }
    }

    /// What the body is, in words: `handshake`, `ocean-to-ice fields`, ..., `Finish`, `Abort`.
    pub fn kind(&self) -> &'static str {
        match self {
            Body::Handshake(_) => "handshake",
            Body::OceanToIce(_) => "ocean-to-ice fields",
            Body::AtmosphereToIce(_) => "atmosphere-to-ice fields",
            Body::IceToOcean(_) => "ice-to-ocean fields",
            Body::IceToAtmosphere(_) => "ice-to-atmosphere fields",
            Body::Control(Control::StepDone) => "StepDone",
            Body::Control(Control::Finish) => "Finish",
            Body::Control(Control::Abort { .. }) => "Abort",
        }
    }

    /// The field set and its direction, for field bodies.
    pub fn field_set(&self) -> Option<(Direction, &FieldSet)> {
        match self {
            Body::OceanToIce(s) => Some((Direction::OceanToIce, s)),
            Body::AtmosphereToIce(s) => Some((Direction::AtmosphereToIce, s)),
            Body::IceToOcean(s) => Some((Direction::IceToOcean, s)),
            Body::IceToAtmosphere(s) => Some((Direction::IceToAtmosphere, s)),
            Body::Handshake(_) | Body::Control(_) => None,
        }
    }

    /// The grid the body carries, if any.
    pub fn grid(&self) -> Option<&Grid> {
        match self {
            Body::Handshake(h) => h.grid.as_ref(),
            Body::Control(_) => None,
            _ => self.field_set().map(|(_, s)| &s.grid),
        }
    }

    /// Wraps a field set in the body variant of `direction`.
    pub fn fields(direction: Direction, set: FieldSet) -> Body {
        match direction {
            Direction::OceanToIce => Body::OceanToIce(set),
            Direction::AtmosphereToIce => Body::AtmosphereToIce(set),
            Direction::IceToOcean => Body::IceToOcean(set),
            Direction::IceToAtmosphere => Body::IceToAtmosphere(set),
        }
    }
}

/// A complete message: header and body.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Message {
    /// The header.
    pub header: Header,
    /// The body.
    pub body: Body,
}

impl Message {
    /// Builds a message with the current schema, filling `grid_id` from the body's grid.
    pub fn new(
        run: &RunId,
        producer: &ComponentName,
        step: u64,
        model_time_s: f64,
        body: Body,
    ) -> Self {
        let grid_id = body.grid().map_or(0, Grid::id);
        Message {
            header: Header {
                magic: MAGIC,
                schema_version: SCHEMA_VERSION,
                run: run.clone(),
                producer: producer.clone(),
                step,
                model_time_s,
                grid_id,
            },
            body,
        }
    }
}
