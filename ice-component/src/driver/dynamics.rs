//! The dynamics driver: steps the particles of a dynamics scene, checks the mass budget after
//! every step (particle mass plus recorded outflow equals the initial mass to round-off), and
//! projects the particles onto the output grid at every snapshot time.

use crate::dynamics::forcing::DynForcing;
use crate::pipeline::{DynError, Dynamics};
use crate::scene::dynamics::DynScene;
use crate::scene::time::format_utc;
use crate::sph::Particles;
use crate::sph::interpolate::{Gridded, project};

/// Relative mass-budget residual accepted after a step.
pub const MAX_MASS_RESIDUAL: f64 = 1e-12;

/// Shepard weight below which a grid node counts as ice-free (thickness and velocity undefined).
pub const MIN_COVER: f64 = 0.05;

/// The state at one snapshot time.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Snapshot {
    /// Model time, s since 1970-01-01 UTC.
    pub time_s: f64,
    /// Fields on the output grid.
    pub gridded: Gridded,
    /// Particles alive.
    pub particles: usize,
    /// Ice mass in the domain, kg.
    pub mass: f64,
    /// Mass that has left through open boundaries so far, kg.
    pub outflow: f64,
    /// Fastest particle, m/s.
    pub max_speed: f64,
    /// Thickest particle, m.
    pub max_thickness: f64,
    /// Particles on the yield surface.
    pub yielding: usize,
    /// Sub-steps since the previous snapshot.
    pub substeps: usize,
}

/// A finished run.
#[derive(Debug)]
pub struct DynRun {
    /// Snapshots, the first at the start.
    pub snapshots: Vec<Snapshot>,
    /// Particles at the end.
    pub particles: Particles,
    /// Initial mass, kg.
    pub initial_mass: f64,
    /// Steps completed.
    pub steps: usize,
    /// Sub-steps in all.
    pub substeps: usize,
    /// Coast contacts in all.
    pub coast_contacts: usize,
    /// Why the run stopped before its end (`None`: it completed); the snapshots are those
    /// completed before.
    pub stopped: Option<DynRunError>,
}

/// Why a dynamics run stopped.
#[derive(Debug, thiserror::Error)]
pub enum DynRunError {
    /// The physics refused a step.
    #[error("at {time}: {source}")]
    Step {
        /// UTC time.
        time: String,
        /// Cause.
        source: DynError,
    },
    /// A termination request (SIGINT/SIGTERM) stopped the run.
    #[error("at {time}: interrupted (SIGINT/SIGTERM)")]
    Interrupted {
        /// UTC time reached.
        time: String,
    },
    /// Mass not conserved (or its residual is not a number).
    #[error(
        "at {time}: mass budget residual {residual:e} (relative) exceeds {MAX_MASS_RESIDUAL:e} (a NaN residual means a non-finite state)"
    )]
    Mass {
        /// UTC time.
        time: String,
        /// Relative residual.
        residual: f64,
    },
}

fn snapshot(
    scene: &DynScene,
    d: &Dynamics,
    p: &Particles,
    time_s: f64,
    outflow: f64,
    yielding: usize,
    substeps: usize,
) -> Snapshot {
    Snapshot {
        time_s,
        gridded: project(
            p,
            d.kernel.as_ref(),
            scene.grid,
            MIN_COVER,
            scene.params.n_max,
        ),
        particles: p.len(),
        mass: p.total_mass(),
        outflow,
        max_speed: (0..p.len())
            .map(|k| p.u[k].hypot(p.v[k]))
            .fold(0.0, f64::max),
        max_thickness: p.thickness.iter().copied().fold(0.0, f64::max),
        yielding,
        substeps,
    }
}

/// Runs the scene with its own forcing.
pub fn run_dynamics(scene: &DynScene) -> Result<DynRun, DynRunError> {
    run_dynamics_with(scene, &scene.forcing)
}

/// Runs the scene with the given forcing (sampled at absolute model time, s since 1970 UTC).
pub fn run_dynamics_with(
    scene: &DynScene,
    forcing: &dyn DynForcing,
) -> Result<DynRun, DynRunError> {
    let mut run = run_dynamics_until(scene, forcing, &|| false)?;
    match run.stopped.take() {
        None => Ok(run),
        Some(e) => Err(e),
    }
}

/// Runs the scene until its end, a failing step or `stop()` returning true (checked before
/// every step). A run that stops early returns `Ok` with the snapshots completed so far and
/// the reason in [`DynRun::stopped`]; `Err` only when the dynamics cannot start.
pub fn run_dynamics_until(
    scene: &DynScene,
    forcing: &dyn DynForcing,
    stop: &dyn Fn() -> bool,
) -> Result<DynRun, DynRunError> {
    let mut d = Dynamics::new(scene.params.clone(), scene.domain.clone()).map_err(|source| {
        DynRunError::Step {
            time: format_utc(scene.start_s),
            source,
        }
    })?;
    let mut p = scene.particles.clone();
    let m0 = p.total_mass();
    let steps = (scene.duration_s / scene.dt_s).round() as usize;
    let per_snapshot = (scene.output_interval_s / scene.dt_s).round() as usize;
    let mut snapshots = vec![snapshot(scene, &d, &p, scene.start_s, 0.0, 0, 0)];
    let (mut outflow, mut substeps, mut since, mut contacts) = (0.0, 0, 0, 0);
    let mut stopped = None;
    let mut done = 0;
    for s in 0..steps {
        let t = scene.start_s + s as f64 * scene.dt_s;
        let time = || format_utc(t);
        if stop() {
            stopped = Some(DynRunError::Interrupted { time: time() });
            break;
        }
        let rep = match d.step(&mut p, forcing, t, scene.dt_s) {
            Ok(rep) => rep,
            Err(source) => {
                stopped = Some(DynRunError::Step {
                    time: time(),
                    source,
                });
                break;
            }
        };
        outflow += rep.outflow_mass;
        substeps += rep.substeps;
        since += rep.substeps;
        contacts += rep.coast_contacts;
        let residual = (p.total_mass() + outflow - m0) / m0;
        // A NaN residual fails too.
        if residual.is_nan() || residual.abs() > MAX_MASS_RESIDUAL {
            stopped = Some(DynRunError::Mass {
                time: time(),
                residual,
            });
            break;
        }
        if (s + 1) % per_snapshot == 0 || s + 1 == steps {
            let t_end = scene.start_s + (s + 1) as f64 * scene.dt_s;
            snapshots.push(snapshot(scene, &d, &p, t_end, outflow, rep.yielding, since));
            since = 0;
        }
        done = s + 1;
    }
    if matches!(stopped, Some(DynRunError::Interrupted { .. })) && done % per_snapshot != 0 {
        // Interrupted between steps: the state is that of the last good step; close the
        // interval there (a failed step may have left the state half-updated, so no snapshot
        // follows one).
        let t_end = scene.start_s + done as f64 * scene.dt_s;
        snapshots.push(snapshot(scene, &d, &p, t_end, outflow, 0, since));
    }
    Ok(DynRun {
        snapshots,
        particles: p,
        initial_mass: m0,
        steps: done,
        substeps,
        coast_contacts: contacts,
        stopped,
    })
}
