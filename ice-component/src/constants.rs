//! Physical constants shared by the dynamics and the thermodynamics: one home for each, so the
//! SPH mass of a particle and the heat of its column use the same ice and air densities.
//! [`crate::dynamics::params::DynParams`] and [`crate::thermo::params::ThermoParams`] take their
//! defaults from here; a coupled model refuses parameters in which they differ
//! ([`crate::model::IceModel::new`]) and a coupled scene sets them once, in `[thermodynamics]`.

/// Ice density ρ_i, kg/m³ (the paper's Table 1: 917).
pub const RHO_ICE: f64 = 917.0;

/// Air density ρ_a, kg/m³ (the paper's Table 1: 1.29).
pub const RHO_AIR: f64 = 1.29;
