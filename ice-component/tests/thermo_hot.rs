//! Hot air on thin ice (issue 9): air of 310-330 K (the weather CSV accepts up to 330 K), strong
//! sun and wind over 2-30 cm of ice is a normal melting state. Every case must run to the end
//! with every step converged, an energy residual ≤ 1e-3 W/m², a thickness that never goes
//! negative and ends lower (or melted out), and a surface melt that matches the surplus of the
//! surface balance. Before the fix, 10 layers of 10 cm ice under 310 K air stopped at the first
//! step with "conduction did not converge in 100 iterations".

mod common;

use common::{CASE, jz_forcing};
use ice_component::thermo::column::{Column, ColumnForcing, step};
use ice_component::thermo::params::{Salinity, ThermoParams};

/// Energy to melt 1 m³ of ice of temperature `t` and salinity `s` into brine at its melting
/// point, J/m³ (Bitz & Lipscomb 1999; PHYSICS.md §3.3-3.4): ρ [c (T_m − T) + L (1 − T_m/T)],
/// T_m = −μ S. Written out here, independently of the library's enthalpy.
fn melt_energy(p: &ThermoParams, t: f64, s: f64) -> f64 {
    let tm = -p.mu_liquidus * s;
    p.rho_ice * (p.c_ice * (tm - t) + p.latent_fusion * (1.0 - tm / t))
}

/// Outcome of one case.
#[derive(Default)]
struct Outcome {
    worst_residual: f64,
    max_iterations: usize,
    /// Extremes of (surface melt × melt energy of the top ice) / (surplus × dt): exact cases
    /// (zero-layer; one layer losing ice at the base) and layered cases.
    exact: (f64, f64),
    layered: (f64, f64),
    /// Fastest surface melt, cm/h.
    max_melt_cm_h: f64,
}

#[test]
fn hot_air_melts_thin_ice_with_closed_budgets() {
    const S: f64 = 5.0; // the default uniform salinity, ppt
    const DT: f64 = 600.0;
    let mut all = Outcome {
        exact: (f64::MAX, f64::MIN),
        layered: (f64::MAX, f64::MIN),
        ..Outcome::default()
    };
    let mut cases = 0;
    for t_air_k in [310.0, 315.0, 320.0, 330.0] {
        for wind in [5.0, 20.0] {
            for sw in [600.0, 1200.0] {
                for h0 in [0.02, 0.1, 0.3] {
                    for layers in [0usize, 1, 2, 5, 10, 20] {
                        let name =
                            format!("{t_air_k} K, {wind} m/s, SW {sw}, {h0} m, {layers} layers");
                        // Without sublimation: the humid hot air deposits ice at the surface
                        // (its own test: coupled_model.rs), which the remap mixes into the top
                        // layer and the exact melt check below does not model.
                        let p = ThermoParams {
                            layers,
                            salinity: Salinity::Uniform(S),
                            sublimation: false,
                            ..ThermoParams::default()
                        };
                        let t_melt = -p.mu_liquidus * S;
                        let mut col = Column::linear(&p, h0, -8.0);
                        let mut melted_out = false;
                        // 48 h, or until the ice is gone.
                        for k in 0..288 {
                            let f = ColumnForcing {
                                t_air: t_air_k - 273.15,
                                wind,
                                q_air: 0.015,
                                cloud: 0.0,
                                sw_down: Some(sw),
                                ..jz_forcing(CASE + k as f64 * DT)
                            };
                            let before = col.clone();
                            let r = step(&p, &mut col, &f, DT)
                                .unwrap_or_else(|e| panic!("{name}: step {k}: {e}"));
                            assert!(
                                r.energy_residual.abs() <= 1e-3,
                                "{name}: step {k}: residual {} W/m²",
                                r.energy_residual
                            );
                            assert!(col.h.is_finite() && col.h >= 0.0, "{name}: h = {}", col.h);
                            assert!(
                                col.t_surface.is_finite() && col.t.iter().all(|t| t.is_finite()),
                                "{name}: step {k}: non-finite state"
                            );
                            assert!(r.dh_top <= 0.0, "{name}: step {k}: surface grew");
                            all.worst_residual = all.worst_residual.max(r.energy_residual.abs());
                            all.max_iterations = all.max_iterations.max(r.iterations);
                            if r.open_water {
                                melted_out = true;
                                break;
                            }
                            // 35-57 °C air with sun and wind: the surface melts from the first
                            // step on and sits at its melting point.
                            assert!(r.surface_melting, "{name}: step {k}: surface not melting");
                            assert!(
                                (col.t_surface - t_melt).abs() < 1e-9,
                                "{name}: step {k}: T_s = {} °C",
                                col.t_surface
                            );
                            let surplus = r.fluxes.net_surface - r.fluxes.cond_top;
                            assert!(surplus > 0.0, "{name}: step {k}: surplus {surplus}");
                            all.max_melt_cm_h =
                                all.max_melt_cm_h.max(-r.dh_top * 100.0 * 3600.0 / DT);
                            // Surface melt against surplus / (energy to melt the top ice).
                            // Zero-layer ice has the enthalpy of new ice at the base
                            // temperature; a single layer that loses ice at its base (no new
                            // slab mixed in) keeps the temperature the conduction left, which
                            // is the temperature after the step. There the match is exact up
                            // to the solver's convergence (mismatch < 1e-5 W/m² against
                            // surpluses of hundreds of W/m²): 1e-6.
                            let exact_t = if before.t.is_empty() && col.t.is_empty() {
                                Some(p.base_temperature)
                            } else if before.t.len() == 1
                                && col.t.len() == 1
                                && r.dh_bottom < 0.0
                                && col.t[0] < t_melt
                            {
                                Some(col.t[0])
                            } else {
                                None
                            };
                            let ratio_at =
                                |t: f64| -r.dh_top * melt_energy(&p, t, S) / (surplus * DT);
                            if let Some(t) = exact_t {
                                let ratio = ratio_at(t);
                                assert!((ratio - 1.0).abs() <= 1e-6, "{name}: step {k}: {ratio}");
                                all.exact = (all.exact.0.min(ratio), all.exact.1.max(ratio));
                            } else if !before.t.is_empty() && !col.t.is_empty() {
                                // Layered: the ice melted is the top layer as the conduction
                                // left it, the test sees it after the remap mixed in the
                                // layer below (colder or warmer) and, for thin columns that
                                // warm by several degrees in a step, it was warmer than
                                // that. Band −5 %/+25 % (measured 0.995-1.19): wide enough
                                // for that mixing, narrow enough to catch a melt at plain ρL
                                // (0.83 for 5 ppt ice at −1.5 °C), a lost or doubled surplus.
                                let ratio = ratio_at(col.t[0]);
                                assert!(
                                    (0.95..=1.25).contains(&ratio),
                                    "{name}: step {k}: melt ratio {ratio}"
                                );
                                all.layered = (all.layered.0.min(ratio), all.layered.1.max(ratio));
                            }
                        }
                        assert!(
                            melted_out || col.h < h0,
                            "{name}: ice did not thin ({h0} m → {} m)",
                            col.h
                        );
                        cases += 1;
                    }
                }
            }
        }
    }
    println!(
        "{cases} hot cases: worst |residual| {:.1e} W/m², at most {} iterations, melt ratio exact {:.9}..{:.9}, layered {:.3}..{:.3}, fastest melt {:.2} cm/h",
        all.worst_residual,
        all.max_iterations,
        all.exact.0,
        all.exact.1,
        all.layered.0,
        all.layered.1,
        all.max_melt_cm_h
    );
}
