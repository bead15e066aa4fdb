//! Verification of the column thermodynamics against analytic solutions and conservation laws
//! (PHYSICS.md §4). Tolerances are stated where they are checked.

mod common;

use common::{CASE, jz_forcing};
use ice_component::thermo::column::{Column, ColumnForcing, step};
use ice_component::thermo::params::{LatentHeat, Salinity, SurfaceTemperature, ThermoParams};

const DAY: f64 = 86_400.0;

/// Stefan's problem: fresh ice (S = 0), base at 0 °C, surface held at −ΔT, no ocean heat, no
/// heat capacity (c_i → 1e-6 of its value: Stefan's law assumes a linear profile):
/// h² = h0² + (2 k/(ρL)) ΔT t. Tolerance 1 % of h after 30 days with 10 layers.
#[test]
fn stefan_growth_within_one_percent() {
    for &(dt_k, h0) in &[
        (2.0, 0.05),
        (5.0, 0.1),
        (10.0, 0.2),
        (20.0, 0.5),
        (10.0, 1.0),
    ] {
        let p = ThermoParams {
            layers: 10,
            c_ice: 2093.0e-6,
            salinity: Salinity::Uniform(0.0),
            base_temperature: 0.0,
            ocean_heat_flux: 0.0,
            surface: SurfaceTemperature::Prescribed(-dt_k),
            latent: LatentHeat::Enthalpy,
            ..ThermoParams::default()
        };
        let mut col = Column::linear(&p, h0, -dt_k);
        let dt = 3600.0;
        let steps = (30.0 * DAY / dt) as usize;
        for k in 0..steps {
            let mut f = jz_forcing(CASE + k as f64 * dt);
            f.ocean_heat_flux = Some(0.0);
            f.sw_down = Some(0.0); // Stefan's problem has no radiation inside the ice
            let r = step(&p, &mut col, &f, dt).unwrap();
            assert!(
                r.energy_residual.abs() < 1e-3,
                "residual {}",
                r.energy_residual
            );
        }
        let coeff = 2.0 * p.k_ice / (p.rho_ice * p.latent_fusion);
        assert!((coeff - 1.3416e-8).abs() < 1e-12);
        let exact = (h0 * h0 + coeff * dt_k * 30.0 * DAY).sqrt();
        let err = (col.h - exact) / exact;
        eprintln!(
            "Stefan ΔT={dt_k} h0={h0}: h={:.5} exact={exact:.5} error={:+.3}%",
            col.h,
            err * 100.0
        );
        assert!(err.abs() < 0.01, "ΔT={dt_k} h0={h0}: {} vs {exact}", col.h);
    }
}

/// The zero-layer model is Stefan's law itself (quasi-steady, no heat capacity).
#[test]
fn zero_layer_stefan() {
    let p = ThermoParams {
        layers: 0,
        salinity: Salinity::Uniform(0.0),
        base_temperature: 0.0,
        ocean_heat_flux: 0.0,
        surface: SurfaceTemperature::Prescribed(-10.0),
        ..ThermoParams::default()
    };
    let mut col = Column::linear(&p, 0.1, -10.0);
    let dt = 600.0;
    for k in 0..(30.0 * DAY / dt) as usize {
        let mut f = jz_forcing(CASE + k as f64 * dt);
        f.ocean_heat_flux = Some(0.0);
        f.sw_down = Some(0.0);
        step(&p, &mut col, &f, dt).unwrap();
    }
    let exact = (0.01f64 + 1.3416e-8 * 10.0 * 30.0 * DAY).sqrt();
    assert!(
        (col.h - exact).abs() / exact < 0.005,
        "{} vs {exact}",
        col.h
    );
}

fn run_budget(
    p: &ThermoParams,
    h0: f64,
    f_of: &dyn Fn(f64) -> ColumnForcing,
    dt: f64,
    hours: f64,
) -> (Column, f64) {
    let mut col = Column::linear(p, h0, -8.0);
    let mut worst: f64 = 0.0;
    for k in 0..(hours * 3600.0 / dt) as usize {
        let r = step(p, &mut col, &f_of(CASE + k as f64 * dt), dt).unwrap();
        worst = worst.max(r.energy_residual.abs());
        assert!(col.h >= 0.0 && col.h.is_finite());
    }
    (col, worst)
}

/// Energy conservation ≤ 1e-3 W/m² averaged over each step, in growth (cold night) and melt
/// (warm, sunny, warm ocean) cases, with brine (S = 5 ppt) and the BL99 profile.
#[test]
fn energy_is_conserved_in_growth_and_melt() {
    for sal in [Salinity::Uniform(5.0), Salinity::Bl99 { s_max: 3.2 }] {
        let p = ThermoParams {
            salinity: sal.clone(),
            ..ThermoParams::default()
        };
        let cold = |t| ColumnForcing {
            t_air: -20.0,
            ..jz_forcing(t)
        };
        let (c, worst) = run_budget(&p, 0.2, &cold, 600.0, 48.0);
        assert!(worst < 1e-3, "growth {sal:?}: residual {worst}");
        assert!(c.h > 0.2, "no growth: {}", c.h);
        let warm = |t| ColumnForcing {
            t_air: 3.0,
            q_air: 4.0e-3,
            sw_down: Some(400.0),
            ocean_heat_flux: Some(30.0),
            ..jz_forcing(t)
        };
        let (c, worst) = run_budget(&p, 0.2, &warm, 600.0, 48.0);
        assert!(worst < 1e-3, "melt {sal:?}: residual {worst}");
        assert!(c.h < 0.2, "no melt: {}", c.h);
    }
}
