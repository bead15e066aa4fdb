//! Shortwave with solar geometry (eq. 8-9, PHYSICS.md §3.1), albedo, longwave (eq. 10-11).
//! Angles in degrees at the interface, radians inside; time as seconds since 1970-01-01 UTC.

use super::params::{Albedo, Longwave, ThermoParams};

/// Celsius to kelvin offset.
pub const KELVIN: f64 = 273.15;

/// Civil date (year, month, day) and seconds of the day, UTC, of a unix time.
pub fn civil_from_unix(t_s: f64) -> (i64, u32, u32, f64) {
    let days = (t_s / 86_400.0).floor() as i64;
    let secs = t_s - days as f64 * 86_400.0;
    // Howard Hinnant's days-to-civil algorithm.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d, secs)
}

/// Day of the year (1 = 1 January) and UTC hours of a unix time.
pub fn day_of_year(t_s: f64) -> (u32, f64) {
    let (y, m, d, secs) = civil_from_unix(t_s);
    const CUM: [u32; 12] = [0, 31, 59, 90, 120, 151, 181, 212, 243, 273, 304, 334];
    let leap = (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
    let doy = CUM[(m - 1) as usize] + d + u32::from(leap && m > 2);
    (doy, secs / 3600.0)
}

/// Solar declination δ, degrees (CICE form): 23.44° cos(2π(172 − D)/365).
pub fn declination_deg(day: u32) -> f64 {
    23.44 * (2.0 * std::f64::consts::PI * (172.0 - f64::from(day)) / 365.0).cos()
}

/// Cosine of the solar zenith angle at (lat, lon) and unix time (eq. 9):
/// sin β sin δ + cos β cos δ cos H, H = (12 − t_solar) π/12, t_solar = UTC hours + lon/15.
pub fn cos_zenith(lat_deg: f64, lon_deg: f64, t_s: f64) -> f64 {
    let (day, utc_h) = day_of_year(t_s);
    let delta = declination_deg(day).to_radians();
    let beta = lat_deg.to_radians();
    let t_solar = utc_h + lon_deg / 15.0;
    let h = (12.0 - t_solar) * std::f64::consts::PI / 12.0;
    beta.sin() * delta.sin() + beta.cos() * delta.cos() * h.cos()
}

/// Downward shortwave at the surface, W/m² (eq. 8-9 with the 0.033 orbital factor):
/// Q_se = (1 − 0.0065 C²) Q_s cos Z a^m, C in tenths, zero at night.
pub fn shortwave_down(
    p: &ThermoParams,
    lat_deg: f64,
    lon_deg: f64,
    t_s: f64,
    cloud_tenths: f64,
) -> f64 {
    let cz = cos_zenith(lat_deg, lon_deg, t_s);
    if cz <= 0.0 {
        return 0.0;
    }
    let (day, _) = day_of_year(t_s);
    let q_s = p.solar_constant
        * (1.0 + 0.033 * (2.0 * std::f64::consts::PI * f64::from(day) / 365.0).cos());
    let m = p.air_mass.unwrap_or(1.0 / cz);
    let cloud = (1.0 - 0.0065 * cloud_tenths * cloud_tenths).max(0.0);
    cloud * q_s * cz * p.transparency.powf(m)
}

/// Broadband albedo for ice of thickness `h` (m).
pub fn albedo(p: &ThermoParams, h: f64) -> f64 {
    match p.albedo {
        Albedo::Constant(a) => a,
        Albedo::ThinIce {
            open_water,
            thick_ice,
        } => {
            let f = ((4.0 * h.max(0.0)).atan() / 1.2f64.atan()).min(1.0);
            open_water + (thick_ice - open_water) * f
        }
    }
}

/// Downward longwave from the parameterisation, W/m² (before the surface emissivity):
/// air temperature in °C, cloud as a fraction.
pub fn longwave_down(p: &ThermoParams, t_air_c: f64, cloud_fraction: f64) -> f64 {
    let ta = t_air_c + KELVIN;
    let sigma = p.stefan_boltzmann;
    match p.longwave {
        Longwave::Paper { k, emissivity_air } => {
            let c = 10.0 * cloud_fraction;
            (1.0 + k * c * c) * emissivity_air * sigma * ta.powi(4)
        }
        Longwave::Cice => {
            let d = KELVIN - ta;
            sigma
                * ta.powi(4)
                * (1.0 - 0.261 * (-7.77e-4 * d * d).exp())
                * (1.0 + 0.275 * cloud_fraction)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 2000-01-24 00:40 UTC = 08:40 Beijing time.
    const CASE: f64 = 948_674_400.0;
    const LAT: f64 = 40.5;
    const LON: f64 = 121.35;

    #[test]
    fn calendar() {
        assert_eq!(
            civil_from_unix(CASE).0..=civil_from_unix(CASE).0,
            2000..=2000
        );
        let (y, m, d, s) = civil_from_unix(CASE);
        assert_eq!((y, m, d), (2000, 1, 24));
        assert!((s - 2400.0).abs() < 1e-9);
        assert_eq!(day_of_year(CASE).0, 24);
        // 2000 is a leap year: 1 March is day 61.
        assert_eq!(day_of_year(951_868_800.0).0, 61);
    }

    /// PHYSICS.md §3.1 case check: δ = −19.43°, solar noon elevation 30.07°, day length 9.66 h,
    /// elevation 14.9° at 08:40 Beijing time (independent numbers computed by hand there).
    #[test]
    fn solar_geometry_of_the_case() {
        let d = declination_deg(24);
        assert!((d + 19.43).abs() < 0.01, "{d}");
        // Solar noon: t_solar = 12 → UTC = 12 − lon/15.
        let noon = CASE - 2400.0 + (12.0 - LON / 15.0) * 3600.0;
        let elev = cos_zenith(LAT, LON, noon).asin().to_degrees();
        assert!((elev - 30.07).abs() < 0.01, "{elev}");
        let at_case = cos_zenith(LAT, LON, CASE).asin().to_degrees();
        assert!((at_case - 14.9).abs() < 0.1, "{at_case}");
        // Day length from the sunrise hour angle: cos H0 = −tan β tan δ.
        let h0 = (-(LAT.to_radians().tan()) * d.to_radians().tan()).acos();
        let len = 2.0 * h0.to_degrees() / 15.0;
        assert!((len - 9.66).abs() < 0.01, "{len}");
    }

    #[test]
    fn shortwave_is_zero_at_night_and_cloud_reduces_it() {
        let p = ThermoParams::default();
        let midnight = CASE - 2400.0 + (24.0 - LON / 15.0) * 3600.0;
        assert_eq!(shortwave_down(&p, LAT, LON, midnight, 3.0), 0.0);
        let noon = CASE - 2400.0 + (12.0 - LON / 15.0) * 3600.0;
        let clear = shortwave_down(&p, LAT, LON, noon, 0.0);
        let overcast = shortwave_down(&p, LAT, LON, noon, 10.0);
        assert!((overcast / clear - 0.35).abs() < 1e-12);
        // By hand from the case's noon elevation 30.07° (PHYSICS.md): Q_s = 1361 × 1.0301,
        // cos Z = 0.5011, a^m = 0.83^(1/0.5011) = 0.6893 → 484 W/m².
        assert!((clear - 484.4).abs() < 0.5, "{clear}");
    }

    /// PHYSICS.md §3.2: CICE longwave at −10 °C: 206 W/m² clear, 263 overcast.
    #[test]
    fn cice_longwave_reference_values() {
        let p = ThermoParams::default();
        assert!((longwave_down(&p, -10.0, 0.0) - 206.0).abs() < 1.0);
        assert!((longwave_down(&p, -10.0, 1.0) - 263.0).abs() < 1.0);
    }

    #[test]
    fn thin_ice_albedo() {
        let p = ThermoParams::default();
        assert!((albedo(&p, 0.0) - 0.06).abs() < 1e-12);
        assert!((albedo(&p, 0.3) - 0.57).abs() < 1e-12);
        assert!(albedo(&p, 0.1) < albedo(&p, 0.2));
    }
}
