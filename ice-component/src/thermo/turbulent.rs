//! Sensible and latent heat by bulk formulas (eq. 12) and saturation humidity over ice.

use super::params::ThermoParams;
use super::radiation::KELVIN;

/// Saturation specific humidity over ice at `t_c` °C, kg/kg (CICE):
/// q_s = (1.16378e7/ρ_a) exp(−5897.8/T), T in K.
pub fn q_sat_ice(p: &ThermoParams, t_c: f64) -> f64 {
    1.163_78e7 / p.rho_air * (-5897.8 / (t_c + KELVIN)).exp()
}

/// d q_s / dT at `t_c`, kg/kg/K.
pub fn dq_sat_ice(p: &ThermoParams, t_c: f64) -> f64 {
    let t = t_c + KELVIN;
    q_sat_ice(p, t_c) * 5897.8 / (t * t)
}

/// Sensible heat into the surface Q_c = ρ_a c_p C_H V (T_a − T_s), W/m².
pub fn sensible(p: &ThermoParams, wind: f64, t_air_c: f64, t_s_c: f64) -> f64 {
    p.rho_air * p.cp_air * p.c_h * wind * (t_air_c - t_s_c)
}

/// Latent heat into the surface Q_e = ρ_a L_sub C_E V (q_a − q_s(T_s)), W/m².
pub fn latent(p: &ThermoParams, wind: f64, q_air: f64, t_s_c: f64) -> f64 {
    p.rho_air * p.latent_sublimation * p.c_e * wind * (q_air - q_sat_ice(p, t_s_c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn saturation_humidity_at_minus_ten() {
        let p = ThermoParams::default();
        let q = q_sat_ice(&p, -10.0);
        assert!((q - 1.65e-3).abs() < 0.02e-3, "{q}");
        // Derivative against a centred difference.
        let d = (q_sat_ice(&p, -9.999) - q_sat_ice(&p, -10.001)) / 0.002;
        assert!((dq_sat_ice(&p, -10.0) - d).abs() < 1e-9 * d.abs().max(1e-6) + 1e-12);
    }

    #[test]
    fn signs() {
        let p = ThermoParams::default();
        assert!(sensible(&p, 5.0, -5.0, -10.0) > 0.0);
        assert!(latent(&p, 5.0, 0.0, -10.0) < 0.0);
        assert_eq!(sensible(&p, 0.0, -5.0, -10.0), 0.0);
    }
}
