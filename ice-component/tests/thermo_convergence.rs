//! Convergence: the error of the final thickness and of the mean ice temperature against a
//! fine reference (80 layers, dt = 30 s) decreases as layers and time step are refined. The
//! observed orders are printed (`--nocapture`) and recorded in docs/stability.md.

use ice_component::thermo::column::{Column, ColumnForcing, step};
use ice_component::thermo::params::ThermoParams;

const CASE: f64 = 948_674_400.0;
const HOURS: f64 = 48.0;

fn forcing(t: f64) -> ColumnForcing {
    let hour = ((t - CASE) / 3600.0 + 8.67) % 24.0; // Beijing time of day
    let sun = (std::f64::consts::PI * (hour - 7.2) / 9.66).sin().max(0.0);
    ColumnForcing {
        time_s: t,
        lat_deg: 40.5,
        lon_deg: 121.35,
        wind: 6.0,
        t_air: -9.0 + 4.0 * sun,
        q_air: 1.3e-3,
        cloud: 0.3,
        sw_down: Some(420.0 * sun),
        lw_down: None,
        ocean_heat_flux: None,
    }
}

/// Final thickness and mean layer temperature.
fn run(layers: usize, dt: f64) -> (f64, f64) {
    let p = ThermoParams {
        layers,
        ..ThermoParams::default()
    };
    let mut col = Column::linear(&p, 0.3, -6.0);
    let steps = (HOURS * 3600.0 / dt).round() as usize;
    for k in 0..steps {
        step(&p, &mut col, &forcing(CASE + k as f64 * dt), dt).unwrap();
    }
    let mean_t = col.t.iter().sum::<f64>() / col.t.len() as f64;
    (col.h, mean_t)
}

fn orders(errors: &[f64]) -> Vec<f64> {
    errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
}

#[test]
fn refining_layers_and_time_step_converges() {
    let (h_ref, t_ref) = run(80, 30.0);
    let mut eh = Vec::new();
    let mut et = Vec::new();
    for n in [5, 10, 20, 40] {
        let (h, t) = run(n, 30.0);
        eh.push((h - h_ref).abs());
        et.push((t - t_ref).abs());
    }
    println!(
        "layers 5,10,20,40 (dt 30 s): |Δh| = {eh:?} m, orders {:.2?}; |ΔT| = {et:?} °C, orders {:.2?}",
        orders(&eh),
        orders(&et)
    );
    // Halving the layer thickness must reduce both errors. Centred differences alone would give
    // order 2; the piecewise-constant remap of the layers after growth and melt is first order,
    // and it dominates (observed 1.1-1.6): require > 0.8.
    for o in orders(&eh).iter().chain(&orders(&et)) {
        assert!(*o > 0.8, "layer refinement order {o}");
    }
    let mut eh = Vec::new();
    let mut et = Vec::new();
    for dt in [3600.0, 1800.0, 900.0, 450.0] {
        let (h, t) = run(80, dt);
        eh.push((h - h_ref).abs());
        et.push((t - t_ref).abs());
    }
    println!(
        "dt 3600,1800,900,450 s (80 layers): |Δh| = {eh:?} m, orders {:.2?}; |ΔT| = {et:?} °C, orders {:.2?}",
        orders(&eh),
        orders(&et)
    );
    // Backward Euler is first order. The first halving (1 h → 30 min) is pre-asymptotic: a 1 h
    // step samples the 9.7 h day coarsely. Require > 0.6 there and > 0.85 after.
    for (k, o) in orders(&eh)
        .iter()
        .enumerate()
        .chain(orders(&et).iter().enumerate())
    {
        let bar = if k == 0 { 0.6 } else { 0.85 };
        assert!(*o > bar, "time-step refinement order {o} (halving {k})");
    }
}
