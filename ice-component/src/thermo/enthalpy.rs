//! Enthalpy, heat capacity and conductivity of brine-pocket ice (Bitz & Lipscomb 1999;
//! PHYSICS.md §3.3). Temperatures °C, salinity ppt.
//!
//! Enthalpy per unit volume relative to the fully melted state at the melting point
//! T_m = −μ S: e(T, S) = ρ_i [c_i (T − T_m) − L (1 − T_m/T)] (≤ 0; for S = 0, ρ_i (c_i T − L)).
//! Its derivative is the paper's ρc = ρ_i (c_i + L μ S / T²), and the difference quotient
//! ρ_i [c_i − L T_m/(T_old T_new)] makes the implicit scheme conserve energy exactly.

use super::params::ThermoParams;

/// Melting point of ice of salinity `s`, °C.
pub fn melting_point(p: &ThermoParams, s: f64) -> f64 {
    -p.mu_liquidus * s
}

/// Enthalpy per unit volume, J/m³ (T must be ≤ T_m(S), and < 0 when S > 0).
pub fn enthalpy(p: &ThermoParams, t: f64, s: f64) -> f64 {
    let tm = melting_point(p, s);
    if tm == 0.0 {
        p.rho_ice * (p.c_ice * t - p.latent_fusion)
    } else {
        p.rho_ice * (p.c_ice * (t - tm) - p.latent_fusion * (1.0 - tm / t))
    }
}

/// Temperature from enthalpy per unit volume (inverse of [`enthalpy`]); `e` is clamped to the
/// melting state (e ≤ 0).
pub fn temperature(p: &ThermoParams, e: f64, s: f64) -> f64 {
    let tm = melting_point(p, s);
    let e = e.min(0.0) / p.rho_ice;
    let (c, l) = (p.c_ice, p.latent_fusion);
    if tm == 0.0 {
        return ((e + l) / c).min(0.0);
    }
    // c T² − (c T_m + L + e) T + L T_m = 0, the negative root.
    let b = c * tm + l + e;
    let disc = b * b - 4.0 * c * l * tm;
    let t = (b - disc.sqrt()) / (2.0 * c);
    t.min(tm)
}

/// Volumetric heat capacity whose product with (T_new − T_old) is exactly the enthalpy change,
/// J/(m³ K).
pub fn heat_capacity(p: &ThermoParams, t_old: f64, t_new: f64, s: f64) -> f64 {
    let tm = melting_point(p, s);
    if tm == 0.0 {
        p.rho_ice * p.c_ice
    } else {
        p.rho_ice * (p.c_ice - p.latent_fusion * tm / (t_old * t_new))
    }
}

/// Conductivity K = k_i + β S / T with the floor k_min, W/(m K).
pub fn conductivity(p: &ThermoParams, t: f64, s: f64) -> f64 {
    if s == 0.0 {
        return p.k_ice;
    }
    (p.k_ice + p.beta_brine * s / t.min(-1e-6)).max(p.k_min)
}

/// Warmest temperature a layer may hold: its melting point (a hair below when salty, so that
/// 1/T stays finite and the capacity bounded).
pub fn warmest(p: &ThermoParams, s: f64) -> f64 {
    let tm = melting_point(p, s);
    if tm == 0.0 { 0.0 } else { tm * (1.0 + 1e-9) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn enthalpy_inverts_and_capacity_is_its_difference_quotient() {
        let p = ThermoParams::default();
        for s in [0.0, 0.1, 3.2, 5.0, 10.0] {
            for t in [-40.0f64, -10.0, -2.0, -0.6] {
                let t = t.min(warmest(&p, s));
                let e = enthalpy(&p, t, s);
                assert!(e < 0.0);
                assert!((temperature(&p, e, s) - t).abs() < 1e-9, "s={s} t={t}");
                let t2 = t - 0.7;
                let dq = (enthalpy(&p, t2, s) - e) / (t2 - t);
                let c = heat_capacity(&p, t, t2, s);
                assert!((dq - c).abs() < 1e-6 * c, "s={s} t={t}");
            }
        }
    }

    /// PHYSICS.md §3.4: energy to melt new ice relative to ρL (0.92 at 3.2 ppt, 0.84 at 5,
    /// 0.74 at 8, at the base temperature −1.73 °C), to within 0.02 of those hand values.
    #[test]
    fn salty_ice_needs_less_energy_to_melt() {
        let p = ThermoParams::default();
        for (s, r) in [(3.2, 0.92), (5.0, 0.84), (8.0, 0.74)] {
            let ratio = -enthalpy(&p, -1.73, s) / (p.rho_ice * p.latent_fusion);
            assert!((ratio - r).abs() < 0.02, "s={s}: {ratio}");
        }
    }

    #[test]
    fn conductivity_floor() {
        let p = ThermoParams::default();
        assert_eq!(conductivity(&p, -0.5, 8.0), 0.10);
        assert!((conductivity(&p, -10.0, 5.0) - (2.03 - 0.065)).abs() < 1e-12);
        assert_eq!(conductivity(&p, -10.0, 0.0), 2.03);
    }
}
