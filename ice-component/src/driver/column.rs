//! The column driver: steps one column through a column scene, checks the energy budget of
//! every step (with the enthalpy form of the latent heat; the paper's literal ρL cannot close
//! it), and collects a record per output interval.

use crate::scene::column::ColumnScene;
use crate::thermo::column::{Column, Fluxes, StepReport, ThermoError, step};
use crate::thermo::params::LatentHeat;

/// Largest energy residual accepted in any step, W/m² (issue 3's bar).
pub const MAX_RESIDUAL: f64 = 1e-3;

/// One output record: the state at `time_s`, fluxes averaged over the interval that ends
/// there, growth and melt summed over it.
#[derive(Clone, Debug, PartialEq)]
pub struct Record {
    /// Model time, s since 1970-01-01 UTC.
    pub time_s: f64,
    /// Thickness, m.
    pub h: f64,
    /// Surface temperature, °C.
    pub t_surface_c: f64,
    /// Layer temperatures top to bottom, °C (empty for the zero-layer model).
    pub t_layers_c: Vec<f64>,
    /// Fluxes averaged over the interval, W/m² (albedo averaged too).
    pub fluxes: Fluxes,
    /// Surface thickness change over the interval, m.
    pub dh_top: f64,
    /// Basal thickness change over the interval, m.
    pub dh_bottom: f64,
    /// Largest |energy residual| of a step in the interval, W/m².
    pub max_residual: f64,
}

/// Why a column run stopped.
#[derive(Debug, thiserror::Error)]
pub enum ColumnRunError {
    /// The physics refused a step.
    #[error("at {time}: {source}")]
    Step {
        /// UTC time of the step.
        time: String,
        /// Cause.
        source: ThermoError,
    },
    /// A step did not conserve energy.
    #[error(
        "at {time}: energy residual {residual:e} W/m² exceeds the bar of {MAX_RESIDUAL:e} W/m²"
    )]
    Budget {
        /// UTC time.
        time: String,
        /// Residual.
        residual: f64,
    },
}

fn add(acc: &mut Fluxes, f: &Fluxes, w: f64) {
    acc.sw_down += w * f.sw_down;
    acc.sw_absorbed_surface += w * f.sw_absorbed_surface;
    acc.sw_absorbed_internal += w * f.sw_absorbed_internal;
    acc.sw_transmitted += w * f.sw_transmitted;
    acc.albedo += w * f.albedo;
    acc.lw_down += w * f.lw_down;
    acc.lw_up += w * f.lw_up;
    acc.sensible += w * f.sensible;
    acc.latent += w * f.latent;
    acc.net_surface += w * f.net_surface;
    acc.cond_top += w * f.cond_top;
    acc.cond_base += w * f.cond_base;
    acc.ocean += w * f.ocean;
}

fn record(col: &Column, t: f64, fluxes: Fluxes, top: f64, bottom: f64, res: f64) -> Record {
    Record {
        time_s: t,
        h: col.h,
        t_surface_c: col.t_surface,
        t_layers_c: col.t.clone(),
        fluxes,
        dh_top: top,
        dh_bottom: bottom,
        max_residual: res,
    }
}

/// Runs the scene; the first record is the initial state (fluxes zero).
pub fn run_column(scene: &ColumnScene) -> Result<Vec<Record>, ColumnRunError> {
    let p = &scene.params;
    let mut col = Column::linear(p, scene.h0, scene.t_surface0_c);
    let steps = (scene.duration_s / scene.dt_s).round() as usize;
    let per_out = (scene.output_interval_s / scene.dt_s).round() as usize;
    let mut out = vec![record(
        &col,
        scene.start_s,
        Fluxes::default(),
        0.0,
        0.0,
        0.0,
    )];
    let (mut acc, mut top, mut bottom, mut worst, mut n) =
        (Fluxes::default(), 0.0, 0.0, 0.0f64, 0usize);
    for k in 0..steps {
        let t = scene.start_s + k as f64 * scene.dt_s;
        let r: StepReport =
            step(p, &mut col, &scene.forcing_at(t), scene.dt_s).map_err(|source| {
                ColumnRunError::Step {
                    time: crate::scene::time::format_utc(t),
                    source,
                }
            })?;
        // The paper's literal ρL is not the energy of salty ice, so its budget cannot close; the
        // residual is still reported (and written), the run is stopped only in enthalpy mode.
        if p.latent == LatentHeat::Enthalpy && r.energy_residual.abs() > MAX_RESIDUAL {
            return Err(ColumnRunError::Budget {
                time: crate::scene::time::format_utc(t),
                residual: r.energy_residual,
            });
        }
        add(&mut acc, &r.fluxes, 1.0);
        top += r.dh_top;
        bottom += r.dh_bottom;
        worst = worst.max(r.energy_residual.abs());
        n += 1;
        if n == per_out || k + 1 == steps {
            let mut mean = Fluxes::default();
            add(&mut mean, &acc, 1.0 / n as f64);
            out.push(record(&col, t + scene.dt_s, mean, top, bottom, worst));
            (acc, top, bottom, worst, n) = (Fluxes::default(), 0.0, 0.0, 0.0, 0);
        }
    }
    Ok(out)
}
