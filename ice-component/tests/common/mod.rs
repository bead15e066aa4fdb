//! Shared inputs of the column-physics tests.

#![allow(dead_code)]

use ice_component::thermo::column::ColumnForcing;

/// 2000-01-24T00:40:00Z (08:40 Beijing time), the JZ20-2 case start.
pub const CASE: f64 = 948_674_400.0;

/// Mid-winter weather at JZ20-2 (121.35°E, 40.5°N): 5 m/s, −10 °C, 1.2 g/kg, cloud 0.3,
/// radiation from the parameterisations, the default ocean heat flux.
pub fn jz_forcing(t: f64) -> ColumnForcing {
    ColumnForcing {
        time_s: t,
        lat_deg: 40.5,
        lon_deg: 121.35,
        wind: 5.0,
        t_air: -10.0,
        q_air: 1.2e-3,
        cloud: 0.3,
        sw_down: None,
        lw_down: None,
        ocean_heat_flux: None,
    }
}
