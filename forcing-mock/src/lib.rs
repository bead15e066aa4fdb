//! # forcing-mock — stand-ins for the ocean and atmosphere models
//!
//! Analytic forcing published over the coupling bus, so the ice component can run coupled
//! without a real ocean or atmosphere model, and so that an external model can replace either
//! mock by speaking the same contract (`interfaces`).
//!
//! - [`ocean`]: an M2 + K1 standing-wave tide along the bay axis with the elevation continuity
//!   requires, a steady drift, a constant ocean heat flux and the freezing point, zero on land.
//! - [`atmosphere`]: constant weather, a station series applied over the grid, or an analytic
//!   Liaodong Bay mid-winter (diurnal cycle, swinging northerly).
//! - [`station`]: the station weather CSV (parser, checks, linear-in-time interpolation), shared
//!   with the ice component's column scenes.
//! - [`ranges`]: the accepted range of each forcing value (one home, re-exported by the ice).
//! - [`grids`]: a lon/lat grid covering a box, node positions, cell areas.
//! - [`tides`]: tidal periods (one home).
//! - [`time`]: UTC timestamps.
//! - [`config`]: the error of the `[ocean]`/`[atmosphere]` scene tables.
//! - [`driver`]: the lagged coupling loop of a forcing process (handshake, publish at t_k, wait
//!   for the ice's feedback, use it, repeat, finish) and the budget of the feedback.
//!
//! Fields are pure functions of grid position and model time: the same step gives the same bits.

pub mod atmosphere;
pub mod config;
pub mod driver;
pub mod grids;
pub mod ocean;
pub mod ranges;
pub mod station;
pub mod tides;
pub mod time;
