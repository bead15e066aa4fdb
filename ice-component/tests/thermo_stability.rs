//! Stability of the column at the extremes (issue 3): every case runs to the end with finite
//! values, a non-negative thickness and an energy residual ≤ 1e-3 W/m² in every step. The
//! matrix and its outcomes are recorded in docs/stability.md (run with `--nocapture` to print
//! the table).

mod common;

use common::{CASE, jz_forcing};
use ice_component::thermo::column::{Column, ColumnForcing, step};
use ice_component::thermo::params::{Salinity, ThermoParams};

struct Case {
    name: String,
    params: ThermoParams,
    h0: f64,
    t_surface0: f64,
    forcing: Box<dyn Fn(f64) -> ColumnForcing>,
    dt: f64,
    hours: f64,
}

fn run(c: &Case) -> (f64, f64, f64, bool) {
    let mut col = Column::linear(&c.params, c.h0, c.t_surface0);
    let steps = ((c.hours * 3600.0) / c.dt).ceil() as usize;
    let mut worst: f64 = 0.0;
    let mut open = false;
    for k in 0..steps {
        let f = (c.forcing)(CASE + k as f64 * c.dt);
        let r = step(&c.params, &mut col, &f, c.dt)
            .unwrap_or_else(|e| panic!("{}: step {k}: {e}", c.name));
        assert!(
            col.h.is_finite() && col.h >= 0.0,
            "{}: h = {}",
            c.name,
            col.h
        );
        assert!(col.t_surface.is_finite(), "{}", c.name);
        assert!(col.t.iter().all(|t| t.is_finite()), "{}", c.name);
        for v in [
            r.fluxes.net_surface,
            r.fluxes.cond_base,
            r.fluxes.cond_top,
            r.energy_residual,
        ] {
            assert!(v.is_finite(), "{}: non-finite flux", c.name);
        }
        worst = worst.max(r.energy_residual.abs());
        open |= r.open_water;
    }
    (col.h, col.t_surface, worst, open)
}

fn cases() -> Vec<Case> {
    let p = ThermoParams::default();
    let mut v = Vec::new();
    let f = |g: fn(ColumnForcing) -> ColumnForcing| -> Box<dyn Fn(f64) -> ColumnForcing> {
        Box::new(move |t| g(jz_forcing(t)))
    };
    for h in [0.01, 0.02, 0.05, 1.0, 5.0] {
        v.push(Case {
            name: format!("thickness {h} m"),
            params: p.clone(),
            h0: h,
            t_surface0: -8.0,
            forcing: f(|x| x),
            dt: 600.0,
            hours: 48.0,
        });
    }
    for (ta, name) in [(-45.0, "air −45 °C"), (5.0, "air +5 °C")] {
        v.push(Case {
            name: name.into(),
            params: p.clone(),
            h0: 0.2,
            t_surface0: -8.0,
            forcing: Box::new(move |t| ColumnForcing {
                t_air: ta,
                q_air: if ta > 0.0 { 5e-3 } else { 5e-5 },
                ..jz_forcing(t)
            }),
            dt: 600.0,
            hours: 48.0,
        });
    }
    for s in [0.0, 0.1, 10.0] {
        v.push(Case {
            name: format!("salinity {s} ppt"),
            params: ThermoParams {
                salinity: Salinity::Uniform(s),
                ..p.clone()
            },
            h0: 0.2,
            t_surface0: -8.0,
            forcing: f(|x| x),
            dt: 600.0,
            hours: 48.0,
        });
    }
    v.push(Case {
        name: "layers just below melting (S = 8 ppt, −0.45 °C)".into(),
        params: ThermoParams {
            salinity: Salinity::Uniform(8.0),
            ..p.clone()
        },
        h0: 0.3,
        t_surface0: -0.433,
        forcing: Box::new(|t| ColumnForcing {
            t_air: -0.5,
            q_air: 3.5e-3,
            ..jz_forcing(t)
        }),
        dt: 600.0,
        hours: 24.0,
    });
    v.push(Case {
        name: "shortwave 1000 W/m²".into(),
        params: p.clone(),
        h0: 0.5,
        t_surface0: -5.0,
        forcing: f(|x| ColumnForcing {
            sw_down: Some(1000.0),
            t_air: -2.0,
            ..x
        }),
        dt: 600.0,
        hours: 24.0,
    });
    for dt in [1.0, 21_600.0] {
        v.push(Case {
            name: format!("time step {dt} s"),
            params: p.clone(),
            h0: 0.2,
            t_surface0: -8.0,
            forcing: f(|x| x),
            dt,
            hours: if dt < 10.0 { 2.0 } else { 96.0 },
        });
    }
    v.push(Case {
        name: "complete melt-out (warm, sunny, Q_w 200 W/m²)".into(),
        params: p.clone(),
        h0: 0.05,
        t_surface0: -1.0,
        forcing: f(|x| ColumnForcing {
            t_air: 5.0,
            q_air: 5e-3,
            sw_down: Some(600.0),
            ocean_heat_flux: Some(200.0),
            ..x
        }),
        dt: 600.0,
        hours: 24.0,
    });
    v.push(Case {
        name: "zero wind".into(),
        params: p.clone(),
        h0: 0.2,
        t_surface0: -8.0,
        forcing: f(|x| ColumnForcing { wind: 0.0, ..x }),
        dt: 600.0,
        hours: 48.0,
    });
    v.push(Case {
        name: "zero-layer model".into(),
        params: ThermoParams {
            layers: 0,
            ..p.clone()
        },
        h0: 0.2,
        t_surface0: -8.0,
        forcing: f(|x| x),
        dt: 600.0,
        hours: 48.0,
    });
    v.push(Case {
        name: "one layer".into(),
        params: ThermoParams {
            layers: 1,
            ..p.clone()
        },
        h0: 0.2,
        t_surface0: -8.0,
        forcing: f(|x| x),
        dt: 600.0,
        hours: 48.0,
    });
    v
}

#[test]
fn extremes_stay_finite_with_closed_budgets() {
    println!(
        "| case | h0 (m) | dt (s) | final h (m) | final T_s (°C) | max |residual| (W/m²) | melted out |"
    );
    println!("|---|---|---|---|---|---|---|");
    for c in cases() {
        let (h, ts, worst, open) = run(&c);
        println!(
            "| {} | {} | {} | {h:.4} | {ts:.2} | {worst:.1e} | {} |",
            c.name,
            c.h0,
            c.dt,
            if open { "yes" } else { "no" }
        );
        assert!(worst <= 1e-3, "{}: residual {worst} W/m²", c.name);
        if c.name.starts_with("complete melt-out") {
            assert!(open && h == 0.0, "{}: not melted out (h = {h})", c.name);
        }
    }
}
