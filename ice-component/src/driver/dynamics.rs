//! The dynamics driver: steps the particles of a dynamics scene, checks the mass budget after
//! every step (particle mass plus recorded outflow equals the initial mass to round-off), and
//! projects the particles onto the output grid at every snapshot time.

use crate::dynamics::forcing::DynForcing;
use crate::pipeline::{DynError, Dynamics};
use crate::scene::dynamics::DynScene;
use crate::scene::time::format_utc;
use crate::sph::Particles;
use crate::sph::interpolate::Gridded;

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
    /// Snapshots, the first at the start: all of them from [`run_dynamics_until`]; from
    /// [`run_dynamics_streaming`], which hands each to its sink as it is made, only the first
    /// and the last (one if they are the same), so memory does not grow with the run.
    pub snapshots: Vec<Snapshot>,
    /// How many snapshots the run made (handed to the sink, or in `snapshots`).
    pub snapshot_count: usize,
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
    /// The snapshot sink refused a snapshot (e.g. its file could not be written).
    #[error("at {time}: the snapshot could not be kept: {message}")]
    Output {
        /// UTC time of the snapshot.
        time: String,
        /// What failed.
        message: String,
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
        gridded: d.project(p, scene.grid, MIN_COVER),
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
/// the reason in [`DynRun::stopped`]; `Err` only when the dynamics cannot start. Every snapshot
/// stays in memory ([`run_dynamics_streaming`] hands them on instead).
pub fn run_dynamics_until(
    scene: &DynScene,
    forcing: &dyn DynForcing,
    stop: &dyn Fn() -> bool,
) -> Result<DynRun, DynRunError> {
    let mut all = Vec::new();
    let mut run = run_dynamics_streaming(scene, forcing, stop, &mut |s| {
        all.push(s.clone());
        Ok(())
    })?;
    run.snapshots = all;
    Ok(run)
}

/// [`run_dynamics_until`], handing each snapshot to `sink` as it is made and keeping only the
/// first and the last in [`DynRun::snapshots`] (for the figure). A sink error stops the run
/// with [`DynRunError::Output`] in [`DynRun::stopped`].
pub fn run_dynamics_streaming(
    scene: &DynScene,
    forcing: &dyn DynForcing,
    stop: &dyn Fn() -> bool,
    sink: &mut dyn FnMut(&Snapshot) -> Result<(), String>,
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
    let mut kept = Kept::default();
    let first = snapshot(scene, &d, &p, scene.start_s, 0.0, 0, 0);
    sink(&first).map_err(|message| DynRunError::Output {
        time: format_utc(scene.start_s),
        message,
    })?;
    kept.push(first);
    let (mut outflow, mut substeps, mut since, mut contacts) = (0.0, 0, 0, 0);
    let mut stopped = None;
    let mut done = 0;
    let mut keep = |kept: &mut Kept, s: Snapshot| -> Result<(), DynRunError> {
        sink(&s).map_err(|message| DynRunError::Output {
            time: format_utc(s.time_s),
            message,
        })?;
        kept.push(s);
        Ok(())
    };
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
        done = s + 1;
        if (s + 1) % per_snapshot == 0 || s + 1 == steps {
            let t_end = scene.start_s + (s + 1) as f64 * scene.dt_s;
            let snap = snapshot(scene, &d, &p, t_end, outflow, rep.yielding, since);
            since = 0;
            if let Err(e) = keep(&mut kept, snap) {
                stopped = Some(e);
                break;
            }
        }
    }
    if matches!(stopped, Some(DynRunError::Interrupted { .. })) && done % per_snapshot != 0 {
        // Interrupted between steps: the state is that of the last good step; close the
        // interval there (a failed step may have left the state half-updated, so no snapshot
        // follows one).
        let t_end = scene.start_s + done as f64 * scene.dt_s;
        let snap = snapshot(scene, &d, &p, t_end, outflow, 0, since);
        if let Err(e) = keep(&mut kept, snap) {
            stopped = Some(e);
        }
    }
    Ok(DynRun {
        snapshot_count: kept.count,
        snapshots: kept.into_vec(),
        particles: p,
        initial_mass: m0,
        steps: done,
        substeps,
        coast_contacts: contacts,
        stopped,
    })
}

/// The first and the last snapshot handed on, and how many there were.
#[derive(Default)]
struct Kept {
    first: Option<Snapshot>,
    last: Option<Snapshot>,
    count: usize,
}

impl Kept {
    fn push(&mut self, s: Snapshot) {
        self.count += 1;
        if self.first.is_none() {
            self.first = Some(s);
        } else {
            self.last = Some(s);
        }
    }
    fn into_vec(self) -> Vec<Snapshot> {
        self.first.into_iter().chain(self.last).collect()
    }
}
