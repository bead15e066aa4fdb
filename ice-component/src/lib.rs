//! # ice-component — the SPH sea-ice model of Wang et al. (2007) as a coupled component
//!
//! Layout (see `../shared/DESIGN.md`): physics modules take plain slices and parameter structs
//! and never touch files, clocks or transports; [`coupling`] is the only module that speaks the
//! `interfaces` contract; the `seaice` binary decides what to do with errors.

pub mod app;
pub mod constants;
pub mod coupling;
pub mod driver;
pub mod dynamics;
pub mod model;
pub mod output;
pub mod pipeline;
pub mod scene;
pub mod sph;
pub mod thermo;
