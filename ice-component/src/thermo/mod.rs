//! Column thermodynamics of the paper (eq. 8-13, 18-20) with the corrections of PHYSICS.md §3:
//! no I/O, plain parameter structs, results plus diagnostics.
//!
//! - [`radiation`]: solar geometry, shortwave (eq. 8-9), albedo, longwave (eq. 10-11);
//! - [`turbulent`]: sensible and latent heat (eq. 12);
//! - [`enthalpy`]: brine-pocket enthalpy, heat capacity, conductivity;
//! - [`conduction`]: the implicit, energy-conserving N-layer solve (eq. 13);
//! - [`column`](mod@column): state, forcing, growth and melt (eq. 18-20), energy budget.

pub mod column;
pub mod conduction;
pub mod enthalpy;
pub mod params;
pub mod radiation;
pub mod turbulent;

pub use column::{Column, ColumnForcing, StepReport, ThermoError, step};
pub use params::ThermoParams;
