//! `seaice run SCENE` and `seaice check SCENE` for the scenes that run without a bus (column
//! thermodynamics, SPH dynamics): validate, run until the end, an error or SIGINT/SIGTERM,
//! and write every output of what was computed — complete files only, with the manifest last.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};

use super::outdir::{Manifest, RunOutput};
use crate::driver::column::run_column_until;
use crate::driver::dynamics::run_dynamics_streaming;
use crate::dynamics::timestep::limits;
use crate::output::spool::SnapshotSpool;

use crate::output::csv::write_column_csv;
use crate::scene::column::{ColumnForcingSeries, load_column_scene};
use crate::scene::dynamics::{DynScene, load_dynamics_scene};
use crate::scene::time::format_utc;

/// Where a scene run writes: `--out` and whether it may replace a previous run's outputs.
#[derive(Clone, Debug)]
pub struct OutChoice {
    /// Folder (default `out/<scene file stem>`).
    pub dir: Option<PathBuf>,
    /// Replace a previous seaice run's outputs in it.
    pub force: bool,
}

fn default_out(scene: &Path) -> PathBuf {
    let stem = scene
        .file_stem()
        .map_or_else(|| "run".to_owned(), |s| s.to_string_lossy().into_owned());
    PathBuf::from("out").join(stem)
}

/// Runs a column or dynamics scene (chosen by its `[scene] kind`).
pub fn run_scene(path: &Path, out: &OutChoice) -> Result<()> {
    match crate::scene::scene_kind(path)?.as_str() {
        "dynamics" => run_dynamics_scene(path, out),
        _ => run_column_scene(path, out),
    }
}

/// Validates a scene and prints what it models and needs.
pub fn check_scene(path: &Path) -> Result<()> {
    match crate::scene::scene_kind(path)?.as_str() {
        "dynamics" => check_dynamics_scene(path),
        "coupled" => super::coupled_run::check_coupled(path),
        _ => check_column_scene(path),
    }
}

/// Prepares the output folder (manifest `running`) and installs the SIGINT/SIGTERM handler
/// that [`interrupted`] reads.
pub(crate) fn open_output(
    path: &Path,
    choice: &OutChoice,
    name: &str,
    kind: &str,
    (start_s, end_s): (f64, f64),
) -> Result<RunOutput> {
    let dir = choice.dir.clone().unwrap_or_else(|| default_out(path));
    let out = RunOutput::create(
        &dir,
        choice.force,
        Manifest::start(path, name, kind, start_s, end_s),
    )?;
    interfaces::signals::install();
    Ok(out)
}

/// Stop request of a scene run: SIGINT or SIGTERM (the handler is installed by the caller).
fn interrupted() -> bool {
    interfaces::signals::termination_requested()
}

fn run_column_scene(path: &Path, choice: &OutChoice) -> Result<()> {
    let scene = load_column_scene(path)?;
    let mut out = open_output(
        path,
        choice,
        &scene.name,
        "column",
        (scene.start_s, scene.start_s + scene.duration_s),
    )?;
    eprintln!(
        "seaice run: {} — one column, {} layers, {} h from {} in steps of {} s",
        scene.name,
        scene.params.layers,
        scene.duration_s / 3600.0,
        format_utc(scene.start_s),
        scene.dt_s
    );
    let t0 = Instant::now();
    let run = run_column_until(&scene, &interrupted);
    let records = &run.records;
    let first = &records[0];
    let last = &records[records.len() - 1];
    let worst = records.iter().map(|r| r.max_residual).fold(0.0, f64::max);
    println!(
        "column: thickness {:.4} m → {:.4} m over {} h; largest energy residual {worst:.1e} W/m²; {:.2} s",
        first.h,
        last.h,
        (last.time_s - first.time_s) / 3600.0,
        t0.elapsed().as_secs_f64()
    );
    let write = |out: &RunOutput| -> Result<Vec<PathBuf>> {
        let csv = out.staged("column.csv");
        {
            let f = std::fs::File::create(&csv)
                .with_context(|| format!("creating {}", csv.display()))?;
            let mut w = std::io::BufWriter::new(f);
            write_column_csv(&mut w, records, scene.params.layers)
                .and_then(|()| std::io::Write::flush(&mut w))
                .with_context(|| format!("writing {}", csv.display()))?;
        }
        let nc = out.staged("column.nc");
        crate::output::netcdf::write_column_netcdf(&nc, &scene, records)?;
        let figs = crate::output::figures::write_column_figures(
            out.staging(),
            records,
            scene.params.emissivity_ice,
        )?;
        let mut staged = vec![csv, nc];
        staged.extend(figs);
        Ok(staged)
    };
    let staged = match write(&out) {
        Ok(s) => s,
        Err(e) => return Err(mark_failed(out, scene.start_s, e)),
    };
    let written = out.commit(&staged)?;
    finish(
        out,
        last.time_s,
        run.stopped.map(|e| e.to_string()),
        &written,
    )
}

/// A writer failed: the manifest says so (incomplete, with the error; no output listed) before
/// the error is returned, so the folder never claims a run that is still going.
pub(crate) fn mark_failed(out: RunOutput, start_s: f64, e: anyhow::Error) -> anyhow::Error {
    let reason = format!("writing the outputs failed: {e:#}");
    match out.finish(start_s, Some(reason)) {
        Ok(_) => e,
        Err(m) => e.context(format!("the manifest could not be written either: {m}")),
    }
}

/// Writes the manifest last and reports; a run that stopped early is an error (exit 1) after
/// its outputs were written.
pub(crate) fn finish(
    out: RunOutput,
    reached_s: f64,
    reason: Option<String>,
    written: &[PathBuf],
) -> Result<()> {
    let dir = out.dir().to_path_buf();
    let manifest = out.finish(reached_s, reason.clone())?;
    let names: Vec<String> = written
        .iter()
        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    println!(
        "wrote {} and {} in {}",
        names.join(", "),
        manifest
            .file_name()
            .map_or(String::new(), |n| n.to_string_lossy().into_owned()),
        dir.display()
    );
    if let Some(r) = reason {
        bail!(
            "the run stopped early: {r}; the outputs in {} hold what was computed up to {} and the manifest says incomplete",
            dir.display(),
            format_utc(reached_s)
        );
    }
    Ok(())
}

fn check_column_scene(path: &Path) -> Result<()> {
    let scene = load_column_scene(path)?;
    println!("{}: {} (column scene)", path.display(), scene.name);
    println!(
        "  models: column thermodynamics, {} layers{}; no particles, no transport",
        scene.params.layers,
        if scene.params.layers == 0 {
            " (zero-layer model)"
        } else {
            ""
        }
    );
    println!(
        "  time: {} for {} h, dt {} s, output every {} s",
        format_utc(scene.start_s),
        scene.duration_s / 3600.0,
        scene.dt_s,
        scene.output_interval_s
    );
    let forcing = match &scene.forcing {
        ColumnForcingSeries::Constant(_) => "constant values".to_owned(),
        ColumnForcingSeries::Series(v) => format!("a series of {} records", v.len()),
    };
    println!(
        "  needs: 10 m wind, air temperature, specific humidity, cloud ({forcing}); shortwave and longwave from the parameterisations unless given; ocean heat flux {} W/m² unless given",
        scene.params.ocean_heat_flux
    );
    Ok(())
}

fn describe_dynamics(scene: &DynScene) {
    let [w, e, s, n] = scene.bounds_deg;
    println!(
        "  domain: {w:.4}-{e:.4} E, {s:.4}-{n:.4} N ({:.0} x {:.0} km), coasts from the mask, open boundaries at the box edge",
        (scene.domain.x_max - scene.domain.x_min) / 1000.0,
        (scene.domain.y_max - scene.domain.y_min) / 1000.0
    );
    println!(
        "  ice: {} particles at {} m spacing; {:?} kernel",
        scene.particles.len(),
        scene.spacing_m,
        scene.params.kernel
    );
    println!(
        "  time: {} for {} h, dt {} s (sub-cycled to the stability limits{}), snapshots every {} s on a {} x {} grid of {} m",
        format_utc(scene.start_s),
        scene.duration_s / 3600.0,
        scene.dt_s,
        if scene.params.subcycle {
            ""
        } else {
            ": off, a step beyond them is an error"
        },
        scene.output_interval_s,
        scene.grid.nx,
        scene.grid.ny,
        scene.grid.dx
    );
    let f = &scene.forcing;
    println!(
        "  needs: 10 m wind ({:.1}, {:.1}) m/s; surface current (tide {} m/s toward {}°, period {} s); sea-surface slope ({:e}, {:e}); no radiation, no thermodynamics",
        f.wind[0], f.wind[1], f.amplitude, f.direction_deg, f.period_s, f.slope[0], f.slope[1]
    );
}

fn check_dynamics_scene(path: &Path) -> Result<()> {
    let scene = load_dynamics_scene(path)?;
    println!("{}: {} (dynamics scene)", path.display(), scene.name);
    describe_dynamics(&scene);
    check_time_step(&scene)
}

/// Evaluates the time-step limits at t = 0 and says how the step will be taken; an error when
/// the step exceeds them and sub-cycling is off, or needs more sub-steps than allowed. The ice
/// starts at rest, so the advection limit uses the speed it will soon reach: free drift in the
/// scene's wind (2.8 % of it, PHYSICS.md §4) plus the tidal amplitude.
fn check_time_step(scene: &DynScene) -> Result<()> {
    let f = &scene.forcing;
    let speed = f.amplitude + 0.028 * f.wind[0].hypot(f.wind[1]);
    let mut moving = scene.particles.clone();
    moving.u.iter_mut().for_each(|u| *u = speed);
    moving.v.iter_mut().for_each(|v| *v = 0.0);
    let cell = scene.domain.mask.as_ref().map(|m| m.cell());
    let lim = limits(&scene.params, &moving, cell);
    let (name, allowed) = lim.governing();
    let substeps = if allowed.is_finite() {
        (scene.dt_s / allowed).ceil().max(1.0)
    } else {
        1.0
    };
    println!(
        "  time-step limits at t = 0 (cfl {} applied; advection at {speed:.2} m/s): elastic {:.3e} s, viscous {:.3e} s, advection {:.3e} s; dt {} s → {substeps} sub-step{} ({name} limit)",
        scene.params.cfl,
        lim.elastic,
        lim.viscous,
        lim.advection,
        scene.dt_s,
        if substeps == 1.0 { "" } else { "s" }
    );
    if substeps > 1.0 && !scene.params.subcycle && !scene.params.enforce_limits {
        println!(
            "  physics.enforce_limits = false: the step of {} s runs beyond the {name} limit (a stability experiment)",
            scene.dt_s
        );
    } else if substeps > 1.0 && !scene.params.subcycle {
        bail!(
            "scene.dt_s = {} s exceeds the {name} limit of {allowed:.3e} s at t = 0, and physics.subcycle = false (shorten dt_s or allow sub-cycling)",
            scene.dt_s
        );
    }
    if substeps > scene.params.max_substeps as f64 {
        bail!(
            "scene.dt_s = {} s needs {substeps} sub-steps at t = 0 (the {name} limit is {allowed:.3e} s), more than physics.max_substeps = {}",
            scene.dt_s,
            scene.params.max_substeps
        );
    }
    Ok(())
}

fn run_dynamics_scene(path: &Path, choice: &OutChoice) -> Result<()> {
    let scene = load_dynamics_scene(path)?;
    let mut out = open_output(
        path,
        choice,
        &scene.name,
        "dynamics",
        (scene.start_s, scene.start_s + scene.duration_s),
    )?;
    eprintln!("seaice run: {} — SPH dynamics only", scene.name);
    describe_dynamics(&scene);
    let t0 = Instant::now();
    // Each snapshot goes to a spool file in the staging folder as it is made (memory holds the
    // first and the last, for the figure) and from there into the NetCDF file, one at a time.
    let mut spool = match SnapshotSpool::create(&out.staged("snapshots.spool")) {
        Ok(s) => s,
        Err(e) => return Err(mark_failed(out, scene.start_s, anyhow::Error::msg(e))),
    };
    let run = run_dynamics_streaming(&scene, &scene.forcing, &interrupted, &mut |s| spool.push(s))?;
    let last = &run.snapshots[run.snapshots.len() - 1];
    println!(
        "dynamics: {} steps ({} sub-steps) in {:.2} s; {} → {} particles; mass {:.6e} kg → {:.6e} kg + {:.6e} kg outflow; max thickness {:.3} m, max speed {:.3} m/s; {} coast contacts",
        run.steps,
        run.substeps,
        t0.elapsed().as_secs_f64(),
        scene.particles.len(),
        run.particles.len(),
        run.initial_mass,
        last.mass,
        last.outflow,
        last.max_thickness,
        last.max_speed,
        run.coast_contacts
    );
    let write = |out: &RunOutput| -> Result<Vec<PathBuf>> {
        let nc = out.staged("dynamics.nc");
        let count = spool.len();
        let mut snaps = spool.into_reader().map_err(anyhow::Error::msg)?;
        crate::output::dynamics_netcdf::write_dynamics_netcdf_streamed(
            &nc, &scene, count, &mut snaps,
        )?;
        drop(snaps);
        let png =
            crate::output::dynamics_figure::write_dynamics_figure(out.staging(), &scene, &run)?;
        Ok(vec![nc, png])
    };
    let staged = match write(&out) {
        Ok(s) => s,
        Err(e) => return Err(mark_failed(out, scene.start_s, e)),
    };
    let written = out.commit(&staged)?;
    let reached = last.time_s;
    finish(out, reached, run.stopped.map(|e| e.to_string()), &written)
}
