//! The catalogue of coupling fields: every field a stream may carry, with its SI unit
//! (UDUNITS spelling, as written on the wire), the range a decoder accepts, and its meaning.
//!
//! A field message whose field is not in its stream's catalogue, whose unit differs from the
//! catalogue's, or whose values leave the accepted range is rejected when decoded. The ranges are
//! wide sanity bounds that catch unit mistakes (°C sent as K, cm/s as m/s), not physics limits.

use crate::message::{Direction, FieldSpec};

impl FieldSpec {
    /// The spec of a catalogue entry.
    pub fn of(q: &Quantity) -> FieldSpec {
        FieldSpec {
            direction: q.direction,
            name: q.name.to_owned(),
            unit: q.unit.to_owned(),
        }
    }
}

/// One entry of the catalogue.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quantity {
    /// Wire name of the field.
    pub name: &'static str,
    /// SI unit, UDUNITS spelling (exactly as on the wire).
    pub unit: &'static str,
    /// The stream direction that carries it.
    pub direction: Direction,
    /// Smallest accepted value.
    pub min: f64,
    /// Largest accepted value.
    pub max: f64,
    /// CF standard name where one exists (for NetCDF output), else a descriptive name.
    pub standard_name: &'static str,
    /// Whether a consumer may do without it (e.g. radiation fluxes that replace parameterisations).
    pub optional: bool,
    /// Meaning, sign convention.
    pub description: &'static str,
}

#[allow(clippy::too_many_arguments)] // a table row: every column is a field
const fn q(
    name: &'static str,
    unit: &'static str,
    direction: Direction,
    min: f64,
    max: f64,
    standard_name: &'static str,
    optional: bool,
    description: &'static str,
) -> Quantity {
    Quantity {
        name,
        unit,
        direction,
        min,
        max,
        standard_name,
        optional,
        description,
    }
}

use Direction::{
    AtmosphereToIce as A2I, IceToAtmosphere as I2A, IceToOcean as I2O, OceanToIce as O2I,
};

/// Every field of the contract.
pub const CATALOGUE: &[Quantity] = &[
    // ocean → ice
    q(
        "u_ocean",
        "m s-1",
        O2I,
        -10.0,
        10.0,
        "surface_sea_water_x_velocity",
        false,
        "Surface current, eastward component.",
    ),
    q(
        "v_ocean",
        "m s-1",
        O2I,
        -10.0,
        10.0,
        "surface_sea_water_y_velocity",
        false,
        "Surface current, northward component.",
    ),
    q(
        "ssh",
        "m",
        O2I,
        -20.0,
        20.0,
        "sea_surface_height_above_mean_sea_level",
        false,
        "Sea-surface elevation ξ; its gradient drives the tilt force.",
    ),
    q(
        "q_ocean",
        "W m-2",
        O2I,
        -2000.0,
        2000.0,
        "upward_sea_water_heat_flux_at_ice_base",
        false,
        "Ocean heat flux into the ice base Q_w (positive warms the ice).",
    ),
    q(
        "sst",
        "K",
        O2I,
        260.0,
        320.0,
        "sea_surface_temperature",
        true,
        "Sea-surface temperature.",
    ),
    q(
        "t_freeze",
        "K",
        O2I,
        250.0,
        275.0,
        "sea_water_freezing_temperature",
        false,
        "Freezing point of the surface water (ice base temperature).",
    ),
    // atmosphere → ice
    q(
        "u_wind",
        "m s-1",
        A2I,
        -100.0,
        100.0,
        "eastward_wind",
        false,
        "10 m wind, eastward component.",
    ),
    q(
        "v_wind",
        "m s-1",
        A2I,
        -100.0,
        100.0,
        "northward_wind",
        false,
        "10 m wind, northward component.",
    ),
    q(
        "t_air",
        "K",
        A2I,
        180.0,
        330.0,
        "air_temperature",
        false,
        "Air temperature at 2 m.",
    ),
    q(
        "q_air",
        "kg kg-1",
        A2I,
        0.0,
        0.05,
        "specific_humidity",
        false,
        "Specific humidity at 2 m.",
    ),
    q(
        "cloud",
        "1",
        A2I,
        0.0,
        1.0,
        "cloud_area_fraction",
        false,
        "Total cloud cover as a fraction (the paper's tenths divided by 10).",
    ),
    q(
        "sw_down",
        "W m-2",
        A2I,
        0.0,
        1500.0,
        "surface_downwelling_shortwave_flux_in_air",
        true,
        "Downward shortwave; when present it replaces the paper's parameterisation.",
    ),
    q(
        "lw_down",
        "W m-2",
        A2I,
        0.0,
        800.0,
        "surface_downwelling_longwave_flux_in_air",
        true,
        "Downward longwave; when present it replaces the paper's parameterisation.",
    ),
    // ice → ocean
    q(
        "ice_concentration",
        "1",
        I2O,
        0.0,
        1.0,
        "sea_ice_area_fraction",
        false,
        "Ice concentration N.",
    ),
    q(
        "tau_x_ice_ocean",
        "Pa",
        I2O,
        -100.0,
        100.0,
        "downward_x_stress_at_sea_ice_base",
        false,
        "Stress of the ice on the ocean, eastward.",
    ),
    q(
        "tau_y_ice_ocean",
        "Pa",
        I2O,
        -100.0,
        100.0,
        "downward_y_stress_at_sea_ice_base",
        false,
        "Stress of the ice on the ocean, northward.",
    ),
    q(
        "q_ice_ocean",
        "W m-2",
        I2O,
        -5000.0,
        5000.0,
        "downward_heat_flux_at_sea_ice_base",
        false,
        "Heat flux from the ice into the ocean (positive warms the ocean).",
    ),
    q(
        "fw_flux",
        "kg m-2 s-1",
        I2O,
        -1.0,
        1.0,
        "water_flux_into_sea_water_due_to_sea_ice_thermodynamics",
        false,
        "Fresh-water flux into the ocean from melt (negative while freezing).",
    ),
    // ice → atmosphere
    q(
        "ice_concentration",
        "1",
        I2A,
        0.0,
        1.0,
        "sea_ice_area_fraction",
        false,
        "Ice concentration N.",
    ),
    q(
        "t_surface",
        "K",
        I2A,
        180.0,
        300.0,
        "sea_ice_surface_temperature",
        false,
        "Ice surface temperature (open water: the freezing point).",
    ),
    q(
        "albedo",
        "1",
        I2A,
        0.0,
        1.0,
        "surface_albedo",
        false,
        "Broadband surface albedo.",
    ),
    q(
        "q_sensible_up",
        "W m-2",
        I2A,
        -2000.0,
        2000.0,
        "surface_upward_sensible_heat_flux",
        false,
        "Upward sensible heat flux.",
    ),
    q(
        "q_latent_up",
        "W m-2",
        I2A,
        -2000.0,
        2000.0,
        "surface_upward_latent_heat_flux",
        false,
        "Upward latent heat flux.",
    ),
    q(
        "lw_up",
        "W m-2",
        I2A,
        0.0,
        1000.0,
        "surface_upwelling_longwave_flux_in_air",
        false,
        "Upward longwave flux.",
    ),
];

/// Looks up a field of a given direction.
pub fn lookup(direction: Direction, name: &str) -> Option<&'static Quantity> {
    CATALOGUE
        .iter()
        .find(|q| q.direction == direction && q.name == name)
}

/// All fields of a direction, in catalogue order.
pub fn fields_of(direction: Direction) -> impl Iterator<Item = &'static Quantity> {
    CATALOGUE.iter().filter(move |q| q.direction == direction)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_per_direction_and_ranges_ordered() {
        for (i, a) in CATALOGUE.iter().enumerate() {
            assert!(a.min < a.max, "{}", a.name);
            for b in &CATALOGUE[i + 1..] {
                assert!(
                    !(a.name == b.name && a.direction == b.direction),
                    "duplicate {}",
                    a.name
                );
            }
        }
        assert_eq!(lookup(A2I, "t_air").unwrap().unit, "K");
        assert!(lookup(O2I, "t_air").is_none());
        assert_eq!(fields_of(I2A).count(), 6);
    }
}
