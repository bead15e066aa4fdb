//! # forcing-mock — stand-ins for the ocean and atmosphere models
//!
//! Analytic forcing published over the coupling bus, so the ice component can run coupled
//! without a real ocean or atmosphere model, and so that an external model can replace either
//! mock by speaking the same contract (`interfaces`).
//!
//! - [`ocean`]: an M2 tidal current with a steady drift, the matching sea-surface elevation,
//!   a constant ocean heat flux and the freezing point, on any grid.
//! - [`driver`]: the lagged coupling loop of a forcing process (handshake, publish at t_k, wait
//!   for the ice's feedback, repeat, finish).
//!
//! Fields are pure functions of grid position and model time: the same step gives the same bits.

pub mod driver;
pub mod ocean;
