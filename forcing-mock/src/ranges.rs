//! Accepted range of each forcing value, SI, the air temperature in kelvin as it crosses
//! interfaces: the one home of these bounds for the column physics and the scene readers of the
//! ice component (re-exported as `ice_component::thermo::params::forcing_range`), the station
//! CSV and the atmosphere/ocean configs of this crate, and — checked by a test — the coupling
//! catalogue of `interfaces`.

/// 10 m wind speed, m/s.
pub const WIND_M_S: (f64, f64) = (0.0, 100.0);
/// Air temperature, K.
pub const T_AIR_K: (f64, f64) = (180.0, 330.0);
/// Specific humidity, kg/kg.
pub const Q_AIR_KG_KG: (f64, f64) = (0.0, 0.05);
/// Cloud fraction.
pub const CLOUD: (f64, f64) = (0.0, 1.0);
/// Downward shortwave, W/m².
pub const SW_DOWN_W_M2: (f64, f64) = (0.0, 1500.0);
/// Downward longwave, W/m².
pub const LW_DOWN_W_M2: (f64, f64) = (0.0, 800.0);
/// Ocean heat flux into the ice base, W/m².
pub const OCEAN_HEAT_FLUX_W_M2: (f64, f64) = (-2000.0, 2000.0);

#[cfg(test)]
mod tests {
    use super::*;
    use interfaces::{Direction, catalogue};

    #[test]
    fn ranges_agree_with_the_catalogue() {
        let cat = |d, n| {
            let q = catalogue::lookup(d, n).unwrap();
            (q.min, q.max)
        };
        use Direction::{AtmosphereToIce as A, OceanToIce as O};
        assert_eq!(T_AIR_K, cat(A, "t_air"));
        assert_eq!(Q_AIR_KG_KG, cat(A, "q_air"));
        assert_eq!(CLOUD, cat(A, "cloud"));
        assert_eq!(SW_DOWN_W_M2, cat(A, "sw_down"));
        assert_eq!(LW_DOWN_W_M2, cat(A, "lw_down"));
        assert_eq!(OCEAN_HEAT_FLUX_W_M2, cat(O, "q_ocean"));
        // The wind components span ± the largest speed.
        assert_eq!((-WIND_M_S.1, WIND_M_S.1), cat(A, "u_wind"));
    }
}
