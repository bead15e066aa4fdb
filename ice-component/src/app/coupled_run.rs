//! The coupled run of a scene: `seaice run [SCENE]` (the launcher) and the ice role
//! `seaice ice --scene SCENE` (the model, its outputs, the progress bar and the closing
//! breakdown). The forcing roles are in [`super::forcing_roles`].
//!
//! Roles: the launcher starts one OS process per role the scene needs — the ice always, the
//! ocean and the atmosphere when the scene's physics asks them for fields
//! ([`crate::coupling::peers`]) — supervises them ([`super::supervise`]) and returns when all
//! have finished; the first failure stops the others. With `--transport in-process` the roles
//! run as threads of one process on the in-process bus.

use std::ffi::OsString;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use interfaces::{Backend, ComponentName};

use super::checkpoint::{CHECKPOINTS, Checkpoint, OutputsState};
use super::coupled::BusChoice;
use super::outdir::{Manifest, RunOutput};
use super::scene_run::{OutChoice, finish, mark_failed};
use super::supervise::{Supervised, watch};
use crate::coupling::coupled_loop::{CoupledSummary, CouplingOptions, Observer, run_coupled_ice};
use crate::coupling::peers::{Role, needs};
use crate::driver::column::Record;
use crate::model::{Forcing, IceModel, IntervalReport};
use crate::output::coupled::{CoupledSnapshot, snapshot, write_fig2, write_grids, write_particles};
use crate::scene::coupled::{CoupledScene, load_coupled_scene};
use crate::scene::time::format_utc;
use crate::thermo::radiation::KELVIN;

/// The embedded default scene: Liaodong Bay, 48 h from 2000-01-24 08:40 Beijing time.
pub const DEFAULT_SCENE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/liaodong-bay.toml");

// Fails the build if the default scene is missing.
const _: &str = include_str!("../../../scenes/liaodong-bay.toml");

/// The default scene's path.
pub fn default_scene() -> PathBuf {
    PathBuf::from(DEFAULT_SCENE)
}

/// Loads a coupled scene, cut to its first `steps` coupling steps if given.
pub fn load(path: &Path, steps: Option<u64>) -> Result<CoupledScene> {
    let mut scene = load_coupled_scene(path)?;
    if let Some(n) = steps {
        let max = scene.steps();
        if n > max {
            bail!(
                "--steps {n}: the scene {} runs {max} coupling steps of {} s; give at most {max}",
                path.display(),
                scene.coupling_interval_s
            );
        }
        scene.duration_s = n as f64 * scene.coupling_interval_s;
    }
    Ok(scene)
}

/// A fresh default output folder: `out/<scene stem>-<UTC wall time>`.
fn fresh_out(scene: &Path) -> PathBuf {
    let stem = scene
        .file_stem()
        .map_or_else(|| "run".to_owned(), |s| s.to_string_lossy().into_owned());
    fresh_out_named(&stem)
}

/// A fresh output folder `out/<stem>-<UTC wall time>`.
pub fn fresh_out_named(stem: &str) -> PathBuf {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64());
    let stamp: String = format_utc(now.floor())
        .chars()
        .filter(|c| c.is_ascii_digit() || *c == 'T')
        .collect();
    PathBuf::from("out").join(format!("{stem}-{stamp}"))
}

/// A free loopback TCP port (for a zenoh hub).
pub fn free_port() -> Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

/// `seaice run [SCENE]` for a coupled scene (or the default): every role it needs as its own
/// process (or thread, in-process), supervised; with `record`, also the recorder, which writes
/// every message of the run into `run.mcap` beside the outputs. With `restart`, the ice
/// continues from that checkpoint and the forcing roles start at its step.
pub fn launch(
    path: &Path,
    bus: &BusChoice,
    out: &OutChoice,
    steps: Option<u64>,
    record: bool,
    restart: Option<&Path>,
) -> Result<()> {
    let scene = load(path, steps)?;
    // Checked here too, so a wrong checkpoint stops the run before any process starts.
    let out_dir = out.dir.clone().unwrap_or_else(|| fresh_out(path));
    let first_step = match restart {
        Some(r) => {
            let step = read_restart(r, &scene, &super::record::scene_file_hash(path)?)?.step;
            refuse_restart_in_forced(r, &out_dir, out.force)?;
            step
        }
        None => 0,
    };
    let bus = &BusChoice {
        recorded: record,
        ..bus.clone()
    };
    let peers = needs(&scene.settings);
    eprintln!(
        "seaice run: {} — run id {}, transport {}, {} coupling steps of {} s{}, roles: ice{}{}; outputs in {}",
        scene.name,
        bus.run,
        bus.transport.as_str(),
        scene.steps(),
        scene.coupling_interval_s,
        if first_step > 0 {
            format!(" (restarting at step {first_step})")
        } else {
            String::new()
        },
        peers
            .iter()
            .map(|p| format!(", {}", p.role.subcommand()))
            .collect::<String>(),
        if record { ", recorder" } else { "" },
        out_dir.display()
    );
    let scene_arg = std::fs::canonicalize(path)
        .with_context(|| format!("locating the scene {}", path.display()))?;
    let recording = out_dir.join(super::outdir::RECORDING);
    if bus.transport == Backend::InProcess {
        let r = launch_threads(
            &scene_arg, bus, &out_dir, out.force, steps, &peers, restart, first_step,
        );
        return list_recording(record, &out_dir, &recording, r);
    }
    let exe = std::env::current_exe().context("locating the seaice executable")?;
    let common = |role: &str| -> Vec<OsString> {
        let mut v: Vec<OsString> = [
            role,
            "--scene",
            &scene_arg.to_string_lossy(),
            "--transport",
            bus.transport.as_str(),
            "--run-id",
            bus.run.as_str(),
            "--timeout",
            &bus.timeout.as_secs_f64().to_string(),
        ]
        .iter()
        .map(OsString::from)
        .collect();
        if let Some(n) = steps {
            v.extend(["--steps".into(), n.to_string().into()]);
        }
        if bus.transport == Backend::Zenoh {
            v.extend(bus.security.flags());
        }
        if record && role != "record" {
            v.push("--recorded".into());
        }
        if first_step > 0 && role != "record" && role != "ice" {
            v.extend(["--start-step".into(), first_step.to_string().into()]);
        }
        v
    };
    let mut recorder_args = common("record");
    recorder_args.extend([OsString::from("--out"), recording.clone().into_os_string()]);
    let mut ice_args = common("ice");
    ice_args.extend([OsString::from("--out"), out_dir.clone().into_os_string()]);
    if let Some(r) = restart {
        ice_args.extend([OsString::from("--restart"), r.as_os_str().to_owned()]);
    }
    if out.force {
        ice_args.push("--force".into());
    }
    let mut peer_args: Vec<(Role, Vec<OsString>)> = peers
        .iter()
        .map(|p| (p.role, common(p.role.subcommand())))
        .collect();
    if bus.transport == Backend::Zenoh {
        // The ice listens (on --listen if given, else a free loopback port); the peers connect.
        let hub = bus.zenoh_hub()?;
        ice_args.extend(["--listen".into(), OsString::from(&hub)]);
        for a in peer_args
            .iter_mut()
            .map(|(_, a)| a)
            .chain(std::iter::once(&mut recorder_args))
        {
            a.extend(["--connect".into(), OsString::from(&hub)]);
        }
    }
    let t0 = Instant::now();
    // The recorder may start last: every other role waits for its subscriptions.
    let mut procs = vec![Supervised::spawn("ice", &exe, &ice_args)?];
    for (role, args) in &peer_args {
        procs.push(Supervised::spawn(role.subcommand(), &exe, args)?);
    }
    if record {
        let mut r = Supervised::spawn("recorder", &exe, &recorder_args)?;
        r.critical = false;
        procs.push(r);
    }
    eprintln!(
        "seaice run: started {}",
        procs
            .iter()
            .map(|p| format!("{} (pid {})", p.name, p.pid()))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let limit = bus.timeout * 2
        + bus
            .timeout
            .saturating_mul(scene.steps().min(u32::MAX as u64) as u32);
    let watched = watch(&mut procs, limit);
    if watched.is_ok() {
        eprintln!(
            "seaice run: finished in {:.2} s",
            t0.elapsed().as_secs_f64()
        );
    }
    list_recording(record, &out_dir, &recording, watched)
}

/// After the run: lists the recording (if one was written) in the output folder's manifest and
/// says where it is; returns the run's result.
fn list_recording(record: bool, out_dir: &Path, recording: &Path, run: Result<()>) -> Result<()> {
    if record && recording.exists() {
        let listed = super::outdir::list_in_manifest(out_dir, super::outdir::RECORDING);
        let size = std::fs::metadata(recording).map_or(0, |m| m.len());
        eprintln!(
            "seaice run: the recording is {} ({:.1} MB); replay it with `seaice replay {}`",
            recording.display(),
            size as f64 / 1e6,
            recording.display()
        );
        if let Err(e) = listed {
            eprintln!("seaice run: could not list the recording in the manifest: {e}");
        }
    }
    run
}

/// The roles as threads of this process on the in-process bus.
#[allow(clippy::too_many_arguments)] // the launcher's choices, passed on
fn launch_threads(
    scene: &Path,
    bus: &BusChoice,
    out: &Path,
    force: bool,
    steps: Option<u64>,
    peers: &[crate::coupling::peers::PeerNeed],
    restart: Option<&Path>,
    first_step: u64,
) -> Result<()> {
    interfaces::signals::install();
    let t0 = Instant::now();
    let recorder = if bus.recorded {
        let (scene, bus, file) = (
            scene.to_path_buf(),
            bus.clone(),
            out.join(super::outdir::RECORDING),
        );
        Some(
            std::thread::Builder::new()
                .name("recorder".into())
                .spawn(move || super::record::run_recorder(&file, Some(&scene), steps, &bus))
                .context("starting the recorder thread")?,
        )
    } else {
        None
    };
    let handles: Vec<_> = peers
        .iter()
        .map(|p| {
            let (role, scene, bus) = (p.role, scene.to_path_buf(), bus.clone());
            std::thread::Builder::new()
                .name(role.subcommand().into())
                .spawn(move || {
                    super::forcing_roles::run_role(role, &scene, &bus, steps, first_step)
                })
                .context("starting a role thread")
        })
        .collect::<Result<_>>()?;
    let ice = run_ice_role(
        scene,
        bus,
        &OutChoice {
            dir: Some(out.to_path_buf()),
            force,
        },
        steps,
        restart,
    );
    let mut first_err = ice.err();
    for (h, p) in handles.into_iter().zip(peers) {
        match h.join() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                first_err.get_or_insert(e.context(format!("the {}", p.role.subcommand())));
            }
            Err(_) => {
                first_err.get_or_insert(anyhow::anyhow!(
                    "the {} thread panicked",
                    p.role.subcommand()
                ));
            }
        }
    }
    if let Some(h) = recorder {
        match h.join() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                first_err.get_or_insert(e.context("the recorder"));
            }
            Err(_) => {
                first_err.get_or_insert(anyhow::anyhow!("the recorder thread panicked"));
            }
        }
    }
    match first_err {
        Some(e) => Err(e),
        None => {
            eprintln!(
                "seaice run: finished in {:.2} s",
                t0.elapsed().as_secs_f64()
            );
            Ok(())
        }
    }
}

/// Builds the model of a scene.
pub fn build_model(scene: &CoupledScene) -> Result<IceModel> {
    Ok(IceModel::new(
        scene.settings.clone(),
        scene.thermo.clone(),
        scene.dyn_params.clone(),
        scene.domain.clone(),
        scene.projection,
        scene.particles.clone(),
        scene.t_surface0_c,
        scene.nodes.clone(),
    )?)
}

/// What the ice role collects while it runs.
struct Outputs<'a> {
    scene: &'a CoupledScene,
    snaps: Vec<CoupledSnapshot>,
    station: Vec<Record>,
    bar: indicatif::ProgressBar,
    wall: Instant,
    reached_s: f64,
    worst_energy: f64,
    worst_mass: f64,
    substeps: usize,
    new_particles: usize,
    particles: usize,
    /// Where and how often to write checkpoints, and the scene's hash they carry.
    checkpoints: Option<Checkpoints>,
}

/// The checkpoint cadence of a run.
struct Checkpoints {
    dir: PathBuf,
    every: u64,
    scene_hash: String,
}

impl Outputs<'_> {
    /// What has been collected, for a checkpoint.
    fn state(&self) -> OutputsState {
        OutputsState {
            snaps: self.snaps.clone(),
            station: self.station.clone(),
            reached_s: self.reached_s,
            worst_energy: self.worst_energy,
            worst_mass: self.worst_mass,
            substeps: self.substeps,
            new_particles: self.new_particles,
            particles: self.particles,
        }
    }

    /// Takes up what a checkpoint collected.
    fn restore(&mut self, s: OutputsState) {
        self.snaps = s.snaps;
        self.station = s.station;
        self.reached_s = s.reached_s;
        self.worst_energy = s.worst_energy;
        self.worst_mass = s.worst_mass;
        self.substeps = s.substeps;
        self.new_particles = s.new_particles;
        self.particles = s.particles;
    }

    /// After step `k`: the checkpoint that continues from step k + 1, when due (never after
    /// the last step: nothing would be left to continue).
    fn checkpoint(&self, model: &IceModel, k: u64, t1: f64) -> Result<(), String> {
        let Some(c) = &self.checkpoints else {
            return Ok(());
        };
        let next = k + 1;
        if !next.is_multiple_of(c.every) || next >= self.scene.steps() {
            return Ok(());
        }
        let ck = Checkpoint {
            scene: self.scene.path.display().to_string(),
            scene_hash: c.scene_hash.clone(),
            step: next,
            time_s: t1,
            model: model.state(),
            outputs: self.state(),
        };
        let path = super::checkpoint::write(&c.dir, &ck).map_err(|e| e.to_string())?;
        tracing::info!(
            "ice: checkpoint {} (continues from step {next})",
            path.display()
        );
        Ok(())
    }
    /// The station's record: the column of the particle nearest the station.
    fn station_record(&self, model: &IceModel, t: f64) -> Option<Record> {
        let st = self.scene.station.as_ref()?;
        let (x, y) = self.scene.projection.forward(st.lon_deg, st.lat_deg);
        let k = model.nearest(x, y)?;
        let col = &model.columns[k];
        let d = &model.diag[k];
        let mut fluxes = d.fluxes.clone();
        if d.seconds > 0.0 {
            fluxes = crate::thermo::column::Fluxes::default();
            crate::driver::column::add(&mut fluxes, &d.fluxes, 1.0 / d.seconds);
        }
        Some(Record {
            time_s: t,
            h: col.h,
            t_surface_c: col.t_surface,
            t_layers_c: col.t.clone(),
            fluxes,
            dh_top: d.dh_top,
            dh_bottom: d.dh_bottom,
            max_residual: d.max_residual,
        })
    }
}

impl Observer for Outputs<'_> {
    fn start(&mut self, model: &IceModel, t0: f64) -> Result<(), String> {
        self.snaps.push(snapshot(
            self.scene,
            model,
            t0,
            0.0,
            self.scene.write_particles,
        ));
        if let Some(r) = self.station_record(model, t0) {
            self.station.push(r);
        }
        self.reached_s = t0;
        self.particles = model.particles.len();
        Ok(())
    }

    fn interval(
        &mut self,
        model: &IceModel,
        report: &IntervalReport,
        k: u64,
        t1: f64,
        _forcing: &Forcing,
    ) -> Result<(), String> {
        let s = self.scene;
        self.reached_s = t1;
        self.worst_energy = self.worst_energy.max(report.max_energy_residual);
        self.worst_mass = self.worst_mass.max(report.mass_residual.abs());
        self.substeps = self.substeps.saturating_add(report.substeps);
        self.new_particles = self.new_particles.saturating_add(report.new_particles);
        self.particles = report.particles;
        let since = t1 - s.start_s;
        let per = (s.output_interval_s / s.coupling_interval_s).round() as u64;
        if (k + 1).is_multiple_of(per) || k + 1 == s.steps() {
            self.snaps.push(snapshot(
                s,
                model,
                t1,
                s.coupling_interval_s,
                s.write_particles,
            ));
        }
        if let Some(r) = self.station_record(model, t1) {
            self.station.push(r);
        }
        self.checkpoint(model, k, t1)?;
        let rate = since / 3600.0 / self.wall.elapsed().as_secs_f64().max(1e-9);
        self.bar.set_position(k + 1);
        self.bar.set_message(format!(
            "{} · {rate:.1} model h/s · {} particles",
            format_utc(t1),
            report.particles
        ));
        Ok(())
    }
}

/// Writes every output of the run so far into the staging folder; returns the files.
fn write_outputs(out: &RunOutput, o: &Outputs<'_>, model: &IceModel) -> Result<Vec<PathBuf>> {
    let scene = o.scene;
    let mut staged = Vec::new();
    if o.snaps.is_empty() {
        // Stopped before its first step (a handshake refused): nothing computed to write but
        // the budget and the manifest with the reason.
        let budget = out.staged("budget.json");
        std::fs::write(&budget, budget_json(o, model) + "\n")
            .with_context(|| format!("writing {}", budget.display()))?;
        return Ok(vec![budget]);
    }
    let nc = out.staged("ice.nc");
    write_grids(&nc, scene, &o.snaps)?;
    staged.push(nc);
    if scene.write_particles {
        let p = out.staged("particles.nc");
        write_particles(&p, scene, &o.snaps)?;
        staged.push(p);
    }
    // Fig. 2: thickness and velocity at 0, 12, 24, 36 and 48 h (those reached).
    let picks: Vec<&CoupledSnapshot> = [0.0, 12.0, 24.0, 36.0, 48.0]
        .iter()
        .filter_map(|h| {
            o.snaps
                .iter()
                .find(|s| (s.snap.time_s - scene.start_s - h * 3600.0).abs() < 1.0)
        })
        .collect();
    if !picks.is_empty() {
        staged.push(write_fig2(
            &out.staged("fig2-thickness-velocity.png"),
            scene,
            &picks,
        )?);
    }
    if let Some(st) = &scene.station
        && o.station.len() >= 2
    {
        let stem = st
            .name
            .to_lowercase()
            .replace(|c: char| !c.is_ascii_alphanumeric(), "");
        let csv = out.staged(&format!("station-{stem}.csv"));
        {
            let f = std::fs::File::create(&csv)
                .with_context(|| format!("creating {}", csv.display()))?;
            let mut w = std::io::BufWriter::new(f);
            crate::output::csv::write_column_csv(&mut w, &o.station, scene.thermo.layers)
                .and_then(|()| w.flush())
                .with_context(|| format!("writing {}", csv.display()))?;
        }
        staged.push(csv);
        let column_scene = crate::scene::column::ColumnScene {
            name: format!("{} — station {}", scene.name, st.name),
            description: format!(
                "column of the particle nearest {} ({:.4} E, {:.4} N) at each time",
                st.name, st.lon_deg, st.lat_deg
            ),
            start_s: scene.start_s,
            duration_s: scene.duration_s,
            dt_s: scene.settings.thermo_dt_s,
            output_interval_s: scene.coupling_interval_s,
            lon_deg: st.lon_deg,
            lat_deg: st.lat_deg,
            h0: o.station[0].h,
            t_surface0_c: o.station[0].t_surface_c,
            params: scene.thermo.clone(),
            forcing: crate::scene::column::ColumnForcingSeries::Constant(
                crate::scene::column::Weather {
                    wind: 0.0,
                    t_air_c: 0.0,
                    q_air: 0.0,
                    cloud: 0.0,
                    sw_down: None,
                    lw_down: None,
                    q_ocean: None,
                },
            ),
        };
        let nc = out.staged(&format!("station-{stem}.nc"));
        crate::output::netcdf::write_column_netcdf(&nc, &column_scene, &o.station)?;
        staged.push(nc);
        let dir = out.staging().join(format!("station-{stem}"));
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        for f in crate::output::figures::write_column_figures(
            &dir,
            &o.station,
            scene.thermo.emissivity_ice,
        )? {
            // Flatten into the folder: station-<name>-fig3-….png
            let name = f
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let to = out.staged(&format!("station-{stem}-{name}"));
            std::fs::rename(&f, &to).with_context(|| format!("moving {}", f.display()))?;
            staged.push(to);
        }
        let _ = std::fs::remove_dir(&dir);
    }
    let budget = out.staged("budget.json");
    std::fs::write(&budget, budget_json(o, model) + "\n")
        .with_context(|| format!("writing {}", budget.display()))?;
    staged.push(budget);
    Ok(staged)
}

/// The budgets and counts of the run as JSON (every number SI; masses kg).
fn budget_json(o: &Outputs<'_>, model: &IceModel) -> String {
    let b = &model.budget;
    let pool = model.nodes.pooled() * model.thermo.rho_ice;
    let v = serde_json::json!({
        "units": "kg; energy residual W/m2",
        "model_time_reached_utc": format_utc(o.reached_s),
        "initial_mass": b.initial,
        "mass": model.particles.total_mass(),
        "frazil_pool": pool,
        "basal_growth_net": b.basal,
        "surface_melt": b.surface_melt,
        "sublimation_net": b.sublimation,
        "new_ice": b.new_ice,
        "outflow": b.outflow,
        "mass_residual_relative": b.residual(model.particles.total_mass(), pool),
        "largest_interval_mass_residual_relative": o.worst_mass,
        "largest_column_energy_residual_w_m2": o.worst_energy,
        "particles": model.particles.len(),
        "particles_formed_from_frazil": o.new_particles,
        "dynamics_substeps": o.substeps,
    });
    serde_json::to_string_pretty(&v).unwrap_or_default()
}

fn secs(d: Duration) -> f64 {
    d.as_secs_f64()
}

/// The line names of the closing time breakdown, as [`report`] prints them and the studies
/// and benchmarks read them back ([`breakdown_seconds`]).
pub mod line {
    /// The SPH dynamics (its stages follow, indented: [`stage`]).
    pub const DYNAMICS: &str = "dynamics (SPH)";
    /// The column thermodynamics.
    pub const THERMODYNAMICS: &str = "thermodynamics (columns)";
    /// New ice.
    pub const NEW_ICE: &str = "new ice";
    /// Regridding between the particles and the peers' grids.
    pub const REGRIDDING: &str = "regridding";
    /// The coupling's parts: encode, transport, wait, decode, liveness and checks.
    pub const COUPLING: [&str; 5] = [
        "coupling: encode",
        "coupling: transport (send + take)",
        "coupling: wait for the peers",
        "coupling: decode",
        "coupling: peer liveness and message checks",
    ];
    /// Snapshots written during the run.
    pub const SNAPSHOTS: &str = "output: snapshots during the run";
    /// The files written at the end.
    pub const FILES: &str = "output: files at the end (NetCDF, figures)";
    /// The rest of the wall time.
    pub const OTHER: &str = "other (start-up, handshakes)";

    /// The line of one SPH stage ([`crate::pipeline::STAGE_NAMES`]).
    pub fn stage(name: &str) -> String {
        format!("dynamics: {name}")
    }

    /// What ends the neighbours' stage line: the rebuilds of the pair list.
    pub fn rebuilds_note(n: usize) -> String {
        format!("  ({n} rebuilds)")
    }
}

/// The breakdown line of `text` named `name`, after the name.
fn breakdown_line<'a>(text: &'a str, name: &str) -> Option<&'a str> {
    text.lines()
        .map(str::trim_start)
        .find(|l| l.starts_with(name))
        .map(|l| &l[name.len()..])
}

/// The seconds on the breakdown line of `text` named `name` (the first number after it).
pub fn breakdown_seconds(text: &str, name: &str) -> Option<f64> {
    breakdown_line(text, name)?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// The neighbour-list rebuilds the breakdown's neighbours line gives ([`line::rebuilds_note`]),
/// if it does.
pub fn breakdown_rebuilds(text: &str) -> Option<u64> {
    breakdown_line(text, &line::stage(crate::pipeline::STAGE_NAMES[0]))?
        .rsplit_once('(')?
        .1
        .strip_suffix(" rebuilds)")?
        .parse()
        .ok()
}

/// Prints the time breakdown and the budgets.
fn report(o: &Outputs<'_>, model: &IceModel, s: &CoupledSummary, wall: f64, out_s: f64) {
    let t = &s.times;
    let m = &model.times;
    let w = &t.wire;
    let calls = t.calls.max(w.total());
    let coupling = secs(calls);
    let pct = |x: f64| 100.0 * x / wall.max(1e-9);
    let rows = [
        (line::DYNAMICS, secs(m.dynamics)),
        (line::THERMODYNAMICS, secs(m.thermodynamics)),
        (line::NEW_ICE, secs(m.new_ice)),
        (line::REGRIDDING, secs(t.regrid)),
        (line::COUPLING[0], secs(w.encode)),
        (line::COUPLING[1], secs(w.transport())),
        (line::COUPLING[2], secs(w.wait)),
        (line::COUPLING[3], secs(w.decode)),
        (line::COUPLING[4], secs(calls - w.total())),
        (line::SNAPSHOTS, secs(t.output)),
        (line::FILES, out_s),
    ];
    println!(
        "ice: {} coupling steps with {} in {wall:.2} s wall ({:.1} model h per wall s)",
        s.steps,
        s.peers.join(" and "),
        s.steps as f64 * o.scene.coupling_interval_s / 3600.0 / wall.max(1e-9)
    );
    println!("time breakdown:");
    for (name, v) in rows {
        println!("  {name:<46} {v:9.4} s  {:5.1} %", pct(v));
        if name == line::DYNAMICS && v > 0.0 {
            // Its stages, as the pipeline times them (their sum is inside the line above);
            // the first, the neighbours, with the rebuilds of the pair list.
            for (k, (stage, d)) in crate::pipeline::STAGE_NAMES
                .iter()
                .zip(model.dynamics.stage_times)
                .enumerate()
            {
                let label = line::stage(stage);
                let note = if k == 0 {
                    line::rebuilds_note(model.dynamics.rebuilds())
                } else {
                    String::new()
                };
                println!(
                    "    {label:<44} {:9.4} s  {:5.1} %{note}",
                    secs(d),
                    pct(secs(d))
                );
            }
        }
    }
    let accounted: f64 = rows.iter().map(|r| r.1).sum();
    println!(
        "  {:<46} {:9.4} s  {:5.1} %",
        line::OTHER,
        (wall - accounted).max(0.0),
        pct((wall - accounted).max(0.0))
    );
    println!(
        "  coupling in all (its calls to the bus, timed around them): {coupling:.4} s = {:.2} % of the wall time; without the wait {:.4} s; {:.1} MB in, {:.1} MB out",
        pct(coupling),
        secs(calls - w.wait),
        t.bytes_in as f64 / 1e6,
        t.bytes_out as f64 / 1e6
    );
    let b = &model.budget;
    let pool = model.nodes.pooled() * model.thermo.rho_ice;
    println!(
        "mass budget (kg): initial {:.6e} → ice {:.6e} + frazil pool {:.3e}; gained by basal growth {:+.4e} and new ice {:+.4e}; lost to surface melt {:.4e}, net sublimation {:+.4e} and outflow {:.4e}; residual {:.1e} (relative; largest after any interval {:.1e}, bar 1e-10)",
        b.initial,
        model.particles.total_mass(),
        pool,
        b.basal,
        b.new_ice,
        b.surface_melt,
        b.sublimation,
        b.outflow,
        b.residual(model.particles.total_mass(), pool),
        o.worst_mass
    );
    println!(
        "energy: largest column energy residual of any step {:.1e} W/m² (bar 1e-3); {} particles at the end, {} formed from frazil",
        o.worst_energy,
        model.particles.len(),
        o.new_particles
    );
    if let (Some(st), Some(a), Some(z)) = (&o.scene.station, o.station.first(), o.station.last()) {
        println!(
            "station {}: thickness {:.4} m → {:.4} m, surface {:.2} K at the end",
            st.name,
            a.h,
            z.h,
            z.t_surface_c + KELVIN
        );
    }
}

/// The checkpoint at `restart`, checked against `scene` (whose text hash is `hash`: see
/// [`super::record::scene_file_hash`]), its schedule and its steps.
pub fn read_restart(restart: &Path, scene: &CoupledScene, hash: &str) -> Result<Checkpoint> {
    let ck = super::checkpoint::read(restart)?;
    super::checkpoint::check_fits(
        &ck,
        restart,
        super::checkpoint::SceneKey {
            path: &scene.path,
            hash,
            start_s: scene.start_s,
            interval_s: scene.coupling_interval_s,
            steps: scene.steps(),
        },
    )?;
    Ok(ck)
}

/// Refuses a restart whose checkpoint lies in the output folder that `--force` would empty.
fn refuse_restart_in_forced(restart: &Path, out: &Path, force: bool) -> Result<()> {
    let within = |p: &Path| std::fs::canonicalize(p).ok();
    if force
        && let (Some(ck_dir), Some(out_dir)) = (within(restart), within(out))
        && ck_dir.starts_with(out_dir.join(CHECKPOINTS))
    {
        bail!(
            "--restart {} lies in the output folder {} that --force would empty: restart into another folder (--out)",
            restart.display(),
            out.display()
        );
    }
    Ok(())
}

/// `seaice ice --scene SCENE [--restart CHECKPOINT]`: the ice of a coupled scene, its outputs
/// in `out`; from a checkpoint, it continues from the checkpoint's step.
pub fn run_ice_role(
    path: &Path,
    bus: &BusChoice,
    out: &OutChoice,
    steps: Option<u64>,
    restart: Option<&Path>,
) -> Result<()> {
    let scene = load(path, steps)?;
    let mut model = build_model(&scene)?;
    let dir = out.dir.clone().unwrap_or_else(|| fresh_out(path));
    let hash = super::record::scene_file_hash(path)?;
    // Read (and checked) before the output folder is made: --force may empty it.
    let restart = match restart {
        Some(r) => {
            let ck = read_restart(r, &scene, &hash)?;
            refuse_restart_in_forced(r, &dir, out.force)?;
            model.restore(ck.model).with_context(|| {
                format!("{} does not fit the scene {}", r.display(), path.display())
            })?;
            Some((r.to_path_buf(), ck.step, ck.time_s, ck.outputs))
        }
        None => None,
    };
    let mut output = RunOutput::create(
        &dir,
        out.force,
        Manifest::start(
            path,
            &scene.name,
            "coupled",
            scene.start_s,
            scene.start_s + scene.duration_s,
        ),
    )?;
    interfaces::signals::install();
    let mut t = bus.open(ComponentName::ice())?;
    let bar = indicatif::ProgressBar::new(scene.steps());
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} h · ETA {eta} · {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let wall = Instant::now();
    let mut obs = Outputs {
        scene: &scene,
        snaps: Vec::new(),
        station: Vec::new(),
        bar,
        wall,
        reached_s: scene.start_s,
        worst_energy: 0.0,
        worst_mass: 0.0,
        substeps: 0,
        new_particles: 0,
        particles: 0,
        checkpoints: scene.checkpoint_every.map(|every| Checkpoints {
            dir: dir.join(CHECKPOINTS),
            every,
            scene_hash: hash,
        }),
    };
    let mut first_step = 0;
    let mut restarted_from = None;
    if let Some((r, step, time_s, outputs)) = restart {
        obs.restore(outputs);
        first_step = step;
        obs.bar.set_position(first_step);
        eprintln!(
            "ice: restarting from {} at step {step} ({})",
            r.display(),
            format_utc(time_s)
        );
        restarted_from = Some(format!("{} (step {step})", r.display()));
    }
    let result = run_coupled_ice(
        t.as_mut(),
        &scene,
        &mut model,
        &mut obs,
        CouplingOptions {
            timeout: bus.timeout,
            recorded: bus.recorded,
            first_step,
        },
    );
    obs.bar.finish_and_clear();
    if let Err(e) = &result {
        // Said at once (the outputs are written next), so a supervisor or a test sees it.
        eprintln!("ice: stopping at {}: {e}", format_utc(obs.reached_s));
    }
    drop(t);
    let clock = Instant::now();
    let staged = match write_outputs(&output, &obs, &model) {
        Ok(s) => s,
        Err(e) => return Err(mark_failed(output, scene.start_s, e)),
    };
    let written = output.commit(&staged)?;
    output.note_checkpoints(restarted_from);
    let out_s = clock.elapsed().as_secs_f64();
    let wall_s = wall.elapsed().as_secs_f64();
    let reason = match &result {
        Ok(s) => {
            report(&obs, &model, s, wall_s, out_s);
            None
        }
        Err(e) => Some(e.to_string()),
    };
    finish(output, obs.reached_s, reason, &written)
}

/// `seaice check` of a coupled scene: what it models, which processes it starts and which
/// fields it asks of each, the grids, and the dynamics' time-step limits at the start.
pub fn check_coupled(path: &Path) -> Result<()> {
    let scene = load(path, None)?;
    super::forcing_roles::validate_peers(&scene)?;
    let s = &scene.settings;
    println!("{}: {} (coupled scene)", path.display(), scene.name);
    let physics: Vec<&str> = [
        (s.dynamics, "SPH dynamics"),
        (s.thermodynamics, "column thermodynamics"),
        (s.new_ice.enabled, "new ice in open water"),
    ]
    .iter()
    .filter(|p| p.0)
    .map(|p| p.1)
    .collect();
    println!(
        "  models: {}; {} particles of {} m, {} layers per column, {} open-water nodes",
        physics.join(", "),
        scene.particles.len(),
        s.spacing_m,
        scene.thermo.layers,
        scene.nodes.x.len()
    );
    match &scene.preset {
        Some(p) => println!("  {}", p.describe()),
        None => println!("  preset: none (every numerical choice is the scene's own)"),
    }
    println!(
        "  time: {} for {} h, dt {} s, thermodynamics every {} s, coupling every {} s, output every {} s",
        format_utc(scene.start_s),
        scene.duration_s / 3600.0,
        s.dt_s,
        s.thermo_dt_s,
        scene.coupling_interval_s,
        scene.output_interval_s
    );
    println!("  processes: ice");
    for need in needs(s) {
        let g = super::forcing_roles::grid_of(&scene, need.role)?;
        let (nx, ny) = g.shape();
        println!(
            "  processes: {} on a {nx}×{ny} grid; the ice asks it for {}",
            need.role.subcommand(),
            need.fields.join(", ")
        );
    }
    if let Some(q) = s.ocean_heat_flux {
        println!("  ocean heat flux: {q} W/m² from the scene (no ocean field)");
    }
    if s.dynamics {
        let lim = crate::dynamics::timestep::limits(
            &scene.dyn_params,
            &scene.particles,
            scene.domain.mask.as_ref().map(|m| m.cell()),
        );
        let (name, max_dt) = lim.governing();
        println!(
            "  dynamics step {} s against the limits at rest: the {name} limit is {max_dt:.3} s{}",
            s.dt_s,
            if max_dt < s.dt_s { " (sub-cycled)" } else { "" }
        );
    }
    Ok(())
}
