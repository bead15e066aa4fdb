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
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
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
    /// A termination request (SIGINT/SIGTERM) stopped the run.
    #[error("at {time}: interrupted (SIGINT/SIGTERM)")]
    Interrupted {
        /// UTC time reached.
        time: String,
    },
    /// A step did not conserve energy (or its residual is not a number).
    #[error(
        "at {time}: energy residual {residual:e} W/m² exceeds the bar of {MAX_RESIDUAL:e} W/m² (a NaN residual means a non-finite state)"
    )]
    Budget {
        /// UTC time.
        time: String,
        /// Residual.
        residual: f64,
    },
}

/// `acc += w f` for every flux (means and sums of fluxes over steps).
pub fn add(acc: &mut Fluxes, f: &Fluxes, w: f64) {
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

/// A column run: the records computed, and why it stopped early, if it did.
#[derive(Debug)]
pub struct ColumnRun {
    /// Records up to the last completed step (the first is the initial state; when the run
    /// stopped early the last one closes the interrupted interval at the last good step).
    pub records: Vec<Record>,
    /// Why the run stopped before its end (`None`: it completed).
    pub stopped: Option<ColumnRunError>,
}

/// Runs the scene; the first record is the initial state (fluxes zero).
pub fn run_column(scene: &ColumnScene) -> Result<Vec<Record>, ColumnRunError> {
    let run = run_column_until(scene, &|| false);
    match run.stopped {
        None => Ok(run.records),
        Some(e) => Err(e),
    }
}

/// Runs the scene until its end, a failing step or `stop()` returning true (checked before
/// every step); the records computed so far are kept in every case.
pub fn run_column_until(scene: &ColumnScene, stop: &dyn Fn() -> bool) -> ColumnRun {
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
    let mut stopped = None;
    // The state before the step, restored when the step fails (one buffer, reused).
    let mut before = col.clone();
    for k in 0..steps {
        let t = scene.start_s + k as f64 * scene.dt_s;
        let time = || crate::scene::time::format_utc(t);
        if stop() {
            stopped = Some(ColumnRunError::Interrupted { time: time() });
            break;
        }
        before.clone_from(&col);
        let r: StepReport = match step(p, &mut col, &scene.forcing_at(t), scene.dt_s) {
            Ok(r) => r,
            Err(source) => {
                std::mem::swap(&mut col, &mut before);
                stopped = Some(ColumnRunError::Step {
                    time: time(),
                    source,
                });
                break;
            }
        };
        // The paper's literal ρL is not the energy of salty ice, so its budget cannot close; the
        // residual is still reported (and written), the run is stopped only in enthalpy mode.
        // A NaN residual fails in both modes (written so that NaN cannot pass the comparison).
        let within = r.energy_residual.abs() <= MAX_RESIDUAL;
        if !r.energy_residual.is_finite() || (p.latent == LatentHeat::Enthalpy && !within) {
            std::mem::swap(&mut col, &mut before);
            stopped = Some(ColumnRunError::Budget {
                time: time(),
                residual: r.energy_residual,
            });
            break;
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
    if stopped.is_some() && n > 0 {
        // Close the interrupted interval at the last good step.
        let t_last = out[out.len() - 1].time_s + n as f64 * scene.dt_s;
        let mut mean = Fluxes::default();
        add(&mut mean, &acc, 1.0 / n as f64);
        out.push(record(&col, t_last, mean, top, bottom, worst));
    }
    ColumnRun {
        records: out,
        stopped,
    }
}
