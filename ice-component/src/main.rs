//! `seaice` — the sea-ice component and its supervisor.
//!
//! `seaice run` starts the coupled run: the ocean and the ice as separate processes (this same
//! executable, with the `ocean` and `ice` subcommands), supervised until both finish; a process
//! that fails or dies stops the run with its reason. Each role can also be started alone, so an
//! external model can take the place of the mock.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use forcing_mock::driver::{ForcingPlan, run_forcing};
use forcing_mock::ocean::{OceanParams, ocean_fields};
use ice_component::coupling::ice_loop::run_ice_loop;
use ice_component::driver::column::run_column;
use ice_component::driver::dynamics::run_dynamics;
use ice_component::output::csv::write_column_csv;
use ice_component::scene::column::{ColumnForcingSeries, load_column_scene};
use ice_component::scene::dynamics::{DynScene, load_dynamics_scene};
use ice_component::scene::scene_kind;
use ice_component::scene::time::format_utc;
use interfaces::transport::{self, TransportConfig, zenoh::ZenohConfig};
use interfaces::{Backend, ComponentName, Direction, RunId, testkit};

#[derive(Parser, Debug)]
#[command(
    version,
    about = "SPH sea-ice model (Wang et al. 2007) as a coupled component"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Args, Debug, Clone)]
struct Bus {
    /// Transport: iceoryx2 (shared memory, one host; default) or zenoh (TCP, many hosts).
    #[arg(long, default_value = "iceoryx2")]
    transport: Backend,
    /// Run id (default: `seaice-<pid>`). Topics are `seaice/<run>/<component>/<stream>`.
    #[arg(long)]
    run_id: Option<RunId>,
    /// zenoh: endpoints to listen on (default: an ephemeral loopback port).
    #[arg(long)]
    listen: Vec<String>,
    /// zenoh: endpoints to connect to.
    #[arg(long)]
    connect: Vec<String>,
    /// Longest wait for any message, seconds.
    #[arg(long, default_value_t = 60.0)]
    timeout: f64,
}

impl Bus {
    fn open(&self, run: &RunId, component: ComponentName) -> Result<Box<dyn transport::Transport>> {
        let mut cfg = TransportConfig::new(self.transport, run.clone(), component);
        cfg.zenoh = ZenohConfig::from_endpoints(&self.listen, &self.connect);
        transport::open(&cfg).context("opening the transport")
    }
    fn run(&self) -> RunId {
        self.run_id
            .clone()
            .unwrap_or_else(|| RunId::new(format!("seaice-{}", std::process::id())).expect("valid"))
    }
    fn timeout(&self) -> Duration {
        Duration::from_secs_f64(self.timeout)
    }
}

#[derive(Args, Debug, Clone)]
struct Plan {
    /// Number of coupling steps.
    #[arg(long, default_value_t = 48)]
    steps: u64,
    /// Coupling interval, seconds.
    #[arg(long, default_value_t = 3600.0)]
    interval: f64,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Without SCENE: the coupled run, ocean and ice as separate processes, supervised (for now
    /// the ice side is the ice-at-rest feedback on the 600×480 Bohai grid). With a column scene:
    /// the column thermodynamics alone (no particles, no transport), outputs in --out.
    Run {
        /// Scene file (TOML), e.g. scenes/jz20-2-column.toml.
        scene: Option<PathBuf>,
        /// Output folder (default: `out/<scene file stem>`).
        #[arg(long)]
        out: Option<PathBuf>,
        #[command(flatten)]
        bus: Bus,
        #[command(flatten)]
        plan: Plan,
    },
    /// Validate a scene and print what it models and what forcing it needs.
    Check {
        /// Scene file (TOML).
        scene: PathBuf,
    },
    /// The ice component alone (waits for an ocean on the bus).
    Ice {
        #[command(flatten)]
        bus: Bus,
    },
    /// The analytic ocean alone (M2 tide on the Bohai grid).
    Ocean {
        #[command(flatten)]
        bus: Bus,
        #[command(flatten)]
        plan: Plan,
    },
}

fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,zenoh=warn"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}

fn main() -> Result<()> {
    interfaces::alloc::keep_freed_memory();
    init_logging();
    let cli = Cli::parse();
    match cli.command {
        Cmd::Run {
            scene: Some(scene),
            out,
            ..
        } => match scene_kind(&scene)?.as_str() {
            "dynamics" => run_dynamics_scene(&scene, out),
            _ => run_column_scene(&scene, out),
        },
        Cmd::Run {
            scene: None,
            bus,
            plan,
            ..
        } => supervise(&bus, &plan),
        Cmd::Check { scene } => match scene_kind(&scene)?.as_str() {
            "dynamics" => check_dynamics_scene(&scene),
            _ => check_scene(&scene),
        },
        Cmd::Ice { bus } => {
            let run = bus.run();
            let mut t = bus.open(&run, ComponentName::ice())?;
            let s = run_ice_loop(t.as_mut(), bus.timeout())?;
            println!(
                "ice: {} steps, {:.1} MB of forcing received, {:.2} ms per step",
                s.steps,
                s.forcing_bytes as f64 / 1e6,
                s.mean_step_s * 1e3
            );
            Ok(())
        }
        Cmd::Ocean { bus, plan } => {
            let run = bus.run();
            let mut t = bus.open(&run, ComponentName::ocean())?;
            let p = OceanParams {
                tide_phase_time_s: testkit::CASE_START_S,
                ..OceanParams::default()
            };
            let grid = testkit::bohai_grid();
            let fp = ForcingPlan {
                provides: Direction::OceanToIce,
                feedback: Direction::IceToOcean,
                grid: grid.clone(),
                start_time_s: testkit::CASE_START_S,
                interval_s: plan.interval,
                steps: plan.steps,
                timeout: bus.timeout(),
            };
            let s = run_forcing(t.as_mut(), &fp, &mut |t_s| ocean_fields(&p, &grid, t_s))?;
            println!(
                "ocean: {} steps, feedback fingerprint {:.6e}",
                s.steps, s.feedback_fingerprint
            );
            Ok(())
        }
    }
}

/// A child process killed when dropped (so a failing run leaves nothing behind).
struct Supervised {
    name: &'static str,
    child: Child,
}

impl Drop for Supervised {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

fn free_port() -> Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

fn supervise(bus: &Bus, plan: &Plan) -> Result<()> {
    let exe = std::env::current_exe().context("locating the seaice executable")?;
    let run = bus.run();
    let common = |role: &str| -> Vec<String> {
        vec![
            role.to_owned(),
            "--transport".into(),
            bus.transport.as_str().into(),
            "--run-id".into(),
            run.to_string(),
            "--timeout".into(),
            bus.timeout.to_string(),
        ]
    };
    let (mut ice_args, mut ocean_args) = (common("ice"), common("ocean"));
    ocean_args.extend([
        "--steps".into(),
        plan.steps.to_string(),
        "--interval".into(),
        plan.interval.to_string(),
    ]);
    if bus.transport == Backend::Zenoh {
        // The ice listens (on --listen if given, else a free loopback port); the ocean connects.
        let hub = match bus.listen.first() {
            Some(e) => e.clone(),
            None => format!("tcp/127.0.0.1:{}", free_port()?),
        };
        ice_args.extend(["--listen".into(), hub.clone()]);
        ocean_args.extend(["--connect".into(), hub]);
    }
    eprintln!(
        "seaice run: run id {run}, transport {}, {} coupling steps of {} s (ocean ⇄ ice on the 600×480 Bohai grid)",
        bus.transport.as_str(),
        plan.steps,
        plan.interval
    );
    let t0 = Instant::now();
    let spawn = |name: &'static str, args: &[String]| -> Result<Supervised> {
        let child = Command::new(&exe)
            .args(args)
            .spawn()
            .with_context(|| format!("starting the {name} process"))?;
        Ok(Supervised { name, child })
    };
    let mut procs = [spawn("ice", &ice_args)?, spawn("ocean", &ocean_args)?];
    let limit = bus.timeout() * 2 + Duration::from_secs_f64(plan.steps as f64 * 10.0);
    let mut done: Vec<Option<ExitStatus>> = vec![None; procs.len()];
    while done.iter().any(Option::is_none) {
        for (k, p) in procs.iter_mut().enumerate() {
            if done[k].is_none()
                && let Some(status) = p.child.try_wait()?
            {
                done[k] = Some(status);
                if !status.success() {
                    bail!(
                        "the {} process failed ({status}); the run is stopped",
                        p.name
                    );
                }
            }
        }
        if t0.elapsed() > limit {
            bail!("the run did not finish within {limit:?}; the processes were stopped");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    eprintln!(
        "seaice run: finished in {:.2} s",
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

fn default_out(scene: &Path) -> PathBuf {
    let stem = scene
        .file_stem()
        .map_or_else(|| "run".to_owned(), |s| s.to_string_lossy().into_owned());
    PathBuf::from("out").join(stem)
}

fn run_column_scene(path: &Path, out: Option<PathBuf>) -> Result<()> {
    let scene = load_column_scene(path)?;
    let out = out.unwrap_or_else(|| default_out(path));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    eprintln!(
        "seaice run: {} — one column, {} layers, {} h from {} in steps of {} s",
        scene.name,
        scene.params.layers,
        scene.duration_s / 3600.0,
        format_utc(scene.start_s),
        scene.dt_s
    );
    let t0 = Instant::now();
    let records = run_column(&scene)?;
    let csv = out.join("column.csv");
    let mut w = std::io::BufWriter::new(
        std::fs::File::create(&csv).with_context(|| format!("creating {}", csv.display()))?,
    );
    write_column_csv(&mut w, &records, scene.params.layers)?;
    std::io::Write::flush(&mut w)?;
    let first = &records[0];
    let last = &records[records.len() - 1];
    let worst = records.iter().map(|r| r.max_residual).fold(0.0, f64::max);
    println!(
        "column: thickness {:.4} m → {:.4} m over {} h; largest energy residual {worst:.1e} W/m²; {:.2} s",
        first.h,
        last.h,
        scene.duration_s / 3600.0,
        t0.elapsed().as_secs_f64()
    );
    let nc = out.join("column.nc");
    ice_component::output::netcdf::write_column_netcdf(&nc, &scene, &records)?;
    let figs = ice_component::output::figures::write_column_figures(
        &out,
        &records,
        scene.params.emissivity_ice,
    )?;
    println!(
        "wrote {}, {} and {} figures in {}",
        csv.display(),
        nc.display(),
        figs.len(),
        out.display()
    );
    Ok(())
}

fn check_scene(path: &Path) -> Result<()> {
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
    Ok(())
}

fn run_dynamics_scene(path: &Path, out: Option<PathBuf>) -> Result<()> {
    let scene = load_dynamics_scene(path)?;
    let out = out.unwrap_or_else(|| default_out(path));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    eprintln!("seaice run: {} — SPH dynamics only", scene.name);
    describe_dynamics(&scene);
    let t0 = Instant::now();
    let run = run_dynamics(&scene)?;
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
    let nc = out.join("dynamics.nc");
    ice_component::output::dynamics_netcdf::write_dynamics_netcdf(&nc, &scene, &run)?;
    let png = ice_component::output::dynamics_figure::write_dynamics_figure(&out, &scene, &run)?;
    println!(
        "wrote {} ({} snapshots) and {}",
        nc.display(),
        run.snapshots.len(),
        png.display()
    );
    Ok(())
}
