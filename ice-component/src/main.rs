//! `seaice` — the sea-ice component and its supervisor.
//!
//! This file only parses the command line (every value checked against a named range, so a
//! bad flag is a usage error, never a panic) and calls the library's [`ice_component::app`].

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Result, bail};
use clap::{Args, Parser, Subcommand};
use ice_component::app::coupled::{BusChoice, DEFAULT_TIMEOUT_S, ZenohSecurity};
use ice_component::app::coupled_run::{default_scene, launch, run_ice_role};
use ice_component::app::forcing_roles::run_role;
use ice_component::app::inspect::run_inspect;
use ice_component::app::record::run_recorder;
use ice_component::app::replay::{ReplayChoice, run_replay};
use ice_component::app::scene_run::{OutChoice, check_scene, run_scene};
use ice_component::coupling::peers::Role;
use interfaces::transport::TlsFiles;
use interfaces::{Backend, RunId};

#[derive(Parser, Debug)]
#[command(
    version,
    about = "SPH sea-ice model (Wang et al. 2007) as a coupled component"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

/// Longest accepted `--timeout`, s (a day).
const MAX_TIMEOUT_S: f64 = 86_400.0;
/// Most coupling steps accepted by `--steps`.
const MAX_STEPS: u64 = 1_000_000;

/// A number of seconds in `[lo, hi]`, finite.
fn seconds_in(s: &str, lo: f64, hi: f64) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number of seconds"))?;
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{v} s is outside the allowed range [{lo}, {hi}] s"))
    }
}

fn parse_timeout(s: &str) -> Result<f64, String> {
    seconds_in(s, 0.1, MAX_TIMEOUT_S)
}

fn parse_steps(s: &str) -> Result<u64, String> {
    let v: u64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a whole number of steps"))?;
    if (1..=MAX_STEPS).contains(&v) {
        Ok(v)
    } else {
        Err(format!(
            "{v} is outside the allowed range [1, {MAX_STEPS}] steps"
        ))
    }
}

#[derive(Args, Debug, Clone)]
struct Bus {
    /// Transport: iceoryx2 (shared memory, one host; default) or zenoh (TCP, many hosts).
    #[arg(long)]
    transport: Option<Backend>,
    /// Run id (default: `seaice-<pid>`). Topics are `seaice/<run>/<component>/<stream>`.
    #[arg(long)]
    run_id: Option<RunId>,
    /// zenoh: endpoints to listen on (default: an ephemeral loopback port).
    #[arg(long)]
    listen: Vec<String>,
    /// zenoh: endpoints to connect to (with no --listen: client mode, routed by that peer).
    #[arg(long)]
    connect: Vec<String>,
    /// zenoh TLS: the certificate authority (PEM) every process's certificate is signed by.
    #[arg(long, requires_all = ["tls_cert", "tls_key"])]
    tls_ca: Option<PathBuf>,
    /// zenoh TLS: this process's certificate (PEM).
    #[arg(long, requires_all = ["tls_ca", "tls_key"])]
    tls_cert: Option<PathBuf>,
    /// zenoh TLS: this process's private key (PEM).
    #[arg(long, requires_all = ["tls_ca", "tls_cert"])]
    tls_key: Option<PathBuf>,
    /// zenoh: allow plain TCP endpoints off the loopback interface (no encryption, no
    /// authentication: anyone who reaches the port can stop the run).
    #[arg(long)]
    insecure: bool,
    /// zenoh: let peers tell each other of further peers (gossip scouting; off by default).
    #[arg(long)]
    gossip: bool,
    /// zenoh: a configuration file (JSON5) to start from, e.g. with access control rules.
    #[arg(long)]
    zenoh_config: Option<PathBuf>,
    /// Longest wait for any message, seconds (0.1 to 86400; default 60).
    #[arg(long, value_parser = parse_timeout)]
    timeout: Option<f64>,
}

impl Bus {
    fn choice(&self) -> Result<BusChoice> {
        let run = match &self.run_id {
            Some(r) => r.clone(),
            None => RunId::new(format!("seaice-{}", std::process::id()))?,
        };
        Ok(BusChoice {
            transport: self.transport.unwrap_or(Backend::Iceoryx2),
            run,
            listen: self.listen.clone(),
            connect: self.connect.clone(),
            security: ZenohSecurity {
                tls: match (&self.tls_ca, &self.tls_cert, &self.tls_key) {
                    (Some(ca), Some(cert), Some(key)) => Some(TlsFiles {
                        ca: ca.clone(),
                        cert: cert.clone(),
                        key: key.clone(),
                    }),
                    _ => None,
                },
                insecure: self.insecure,
                gossip: self.gossip,
                config_file: self.zenoh_config.clone(),
            },
            timeout: Duration::from_secs_f64(self.timeout.unwrap_or(DEFAULT_TIMEOUT_S)),
            recorded: false,
        })
    }

    fn choice_recorded(&self, recorded: bool) -> Result<BusChoice> {
        Ok(BusChoice {
            recorded,
            ..self.choice()?
        })
    }

    /// The flags given, by name (for refusing them where they do not apply).
    fn given(&self) -> Vec<&'static str> {
        let mut v = Vec::new();
        if self.transport.is_some() {
            v.push("--transport");
        }
        if self.run_id.is_some() {
            v.push("--run-id");
        }
        if !self.listen.is_empty() {
            v.push("--listen");
        }
        if !self.connect.is_empty() {
            v.push("--connect");
        }
        if self.timeout.is_some() {
            v.push("--timeout");
        }
        for (given, flag) in [
            (self.tls_ca.is_some(), "--tls-ca"),
            (self.tls_cert.is_some(), "--tls-cert"),
            (self.tls_key.is_some(), "--tls-key"),
            (self.insecure, "--insecure"),
            (self.gossip, "--gossip"),
            (self.zenoh_config.is_some(), "--zenoh-config"),
        ] {
            if given {
                v.push(flag);
            }
        }
        v
    }
}

/// What every study takes.
#[derive(Args, Debug)]
struct StudyArgs {
    /// Coupled scene (default: the Liaodong Bay case).
    scene: Option<PathBuf>,
    /// Output folder (must be absent or empty; default a fresh `out/<study>-<UTC time>`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// The reduced study CI runs (speed-accuracy: 10 runs of the first 3 model hours on coarser
    /// lattices; stability: 12 h runs, the 4 km ladder's first three steps; scaling: the two
    /// coarsest lattices).
    #[arg(long)]
    quick: bool,
    /// Each run covers only the first N model hours (1 to 1000000; a whole number of every
    /// run's coupling interval).
    #[arg(long, value_parser = parse_steps)]
    hours: Option<u64>,
    /// Continue a study in --out: runs that finished there with the same scene are kept
    /// (with their measured times), the others run; the tables are rewritten.
    #[arg(long)]
    resume: bool,
}

impl StudyArgs {
    fn options(self, stem: &str, only: Vec<String>) -> ice_component::app::study::StudyOptions {
        ice_component::app::study::StudyOptions {
            scene: self.scene.unwrap_or_else(default_scene),
            out: self
                .out
                .unwrap_or_else(|| ice_component::app::coupled_run::fresh_out_named(stem)),
            quick: self.quick,
            hours: self.hours,
            only,
            resume: self.resume,
        }
    }
}

#[derive(Subcommand, Debug)]
enum StudyCmd {
    /// Wall time, peak memory and error against a reference run for each choice
    /// (docs/speed-accuracy.md).
    SpeedAccuracy {
        #[command(flatten)]
        args: StudyArgs,
        /// Only the runs whose names contain this (repeatable; the reference always runs).
        #[arg(long)]
        only: Vec<String>,
    },
    /// The coupled run at its extremes: the largest stable step per resolution (no
    /// sub-cycling, limits not enforced) against the computed limit, and a storm, a cold
    /// snap, a warm spell, a 2 m/s tide and a 6 h coupling interval, each ending finite with
    /// closed budgets or with a named error (stability.md, stability.csv).
    Stability {
        #[command(flatten)]
        args: StudyArgs,
    },
    /// The coupled run's cost from 10³ to 10⁶ particles: the scene's whole mask under uniform
    /// ice, lattices of 10 km to 315 m, one 600 s coupling interval each on 1 and 2 threads;
    /// stepping time per model hour, each stage's share, local exponents (scaling.md,
    /// scaling.csv, scaling.png). --hours runs that many model hours instead of one interval.
    Scaling {
        #[command(flatten)]
        args: StudyArgs,
    },
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// The coupled run: without SCENE the embedded Liaodong Bay 48 h case (scenes/liaodong-bay.toml),
    /// or a coupled scene; every role it needs (ice, ocean, atmosphere) as its own process,
    /// supervised, with a progress bar, a time breakdown and the budgets at the end. With a
    /// column or dynamics scene: that physics alone (no transport), outputs in --out.
    Run {
        /// Scene file (TOML), e.g. scenes/jz20-2-column.toml (default: the Liaodong Bay case).
        scene: Option<PathBuf>,
        /// Output folder (default: a fresh `out/<scene>-<UTC time>` for coupled runs,
        /// `out/<scene file stem>` for scene runs); it must be empty or absent.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace the outputs of a previous seaice run in --out (files its manifest lists).
        #[arg(long)]
        force: bool,
        /// Run only the first N coupling steps of a coupled scene (1 to 1000000).
        #[arg(long, value_parser = parse_steps)]
        steps: Option<u64>,
        /// Do not record the run (by default every message goes into `run.mcap` beside the
        /// outputs).
        #[arg(long)]
        no_record: bool,
        /// Continue a coupled run from a checkpoint (`DIR/checkpoints/step-NNNNNN.ckpt`, written
        /// every `[coupling] checkpoint_every` steps) of the same scene: the ice takes up its
        /// state, the ocean and the atmosphere start at its step; the outputs are those of an
        /// uninterrupted run.
        #[arg(long)]
        restart: Option<PathBuf>,
        #[command(flatten)]
        bus: Bus,
    },
    /// Record every message of a run into an MCAP file (what `seaice run` starts by default).
    /// The other roles of the run must be given --recorded.
    Record {
        /// The recording to write; it must not exist.
        #[arg(long)]
        out: PathBuf,
        /// The run's scene, stored in the recording so that `seaice replay` can start the ice.
        #[arg(long)]
        scene: Option<PathBuf>,
        /// The run's --steps, stored in the recording.
        #[arg(long, value_parser = parse_steps)]
        steps: Option<u64>,
        #[command(flatten)]
        bus: Bus,
    },
    /// Replay a recording: the ice of its scene runs again, fed the recorded ocean and
    /// atmosphere messages, paced by its feedback; the new feedback is compared bit for bit
    /// with the recorded one.
    Replay {
        /// The recording (`run.mcap`).
        recording: PathBuf,
        /// Output folder of the new ice (default: a fresh `out/<run folder>-replay-<UTC time>`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace a previous run's outputs in --out.
        #[arg(long)]
        force: bool,
        /// The scene of the new ice (default: the recorded scene, refused if it changed).
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Do not compare the new feedback with the recorded one.
        #[arg(long)]
        no_compare: bool,
        /// Exit with status 1 if the new feedback differs from the recorded one.
        #[arg(long)]
        strict: bool,
        /// Start the ice from a checkpoint of the recorded run and replay from its step.
        #[arg(long)]
        restart: Option<PathBuf>,
        #[command(flatten)]
        bus: Bus,
    },
    /// What a recording holds: channels, message counts, model-time range, gaps and repeated
    /// steps, size, where it breaks. Exit status 1 if it breaks or has gaps.
    Inspect {
        /// The recording.
        recording: PathBuf,
        /// Decode every message with the codec and report the first that does not.
        #[arg(long)]
        verify: bool,
        /// Write one stream's fields as CF NetCDF (with --out), e.g. `ocean/to-ice`,
        /// `atmosphere/to-ice`, `ice/to-ocean`, `ice/to-atmosphere`.
        #[arg(long, requires = "out")]
        export: Option<String>,
        /// The NetCDF file of --export.
        #[arg(long, requires = "export")]
        out: Option<PathBuf>,
    },
    /// Validate a scene and print what it models, what forcing it needs and how its time step
    /// compares with the stability limits.
    Check {
        /// Scene file (TOML).
        scene: PathBuf,
    },
    /// The ice of a coupled scene alone: waits on the bus for the peers the scene needs
    /// (started by hand, or by an outside model), writes the scene's outputs in --out.
    Ice {
        /// Coupled scene file (default: the Liaodong Bay case, scenes/liaodong-bay.toml).
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Output folder (default: a fresh `out/<scene>-<UTC time>`); it must be empty or absent.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace a previous run's outputs in --out.
        #[arg(long)]
        force: bool,
        /// Run only the first N coupling steps of the scene.
        #[arg(long, value_parser = parse_steps)]
        steps: Option<u64>,
        /// A recorder (`seaice record`) subscribes to this run: wait for it on every stream
        /// before the first message, and stay until it has left.
        #[arg(long)]
        recorded: bool,
        /// Continue from a checkpoint of this scene (its peers must start at its step).
        #[arg(long)]
        restart: Option<PathBuf>,
        #[command(flatten)]
        bus: Bus,
    },
    /// The ocean of a coupled scene alone ([ocean]: the M2 + K1 standing-wave tide, the ocean
    /// heat flux and the freezing point on its lon/lat grid).
    Ocean {
        /// Coupled scene file (default: the Liaodong Bay case, scenes/liaodong-bay.toml).
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Run only the first N coupling steps of the scene.
        #[arg(long, value_parser = parse_steps)]
        steps: Option<u64>,
        /// A recorder (`seaice record`) subscribes to this run: wait for it on every stream
        /// before the first message, and stay until it has left.
        #[arg(long)]
        recorded: bool,
        /// The first coupling step to exchange (default 0): the step of the checkpoint a
        /// restarted ice continues from.
        #[arg(long, default_value_t = 0)]
        start_step: u64,
        #[command(flatten)]
        bus: Bus,
    },
    /// Studies of the model: `speed-accuracy` runs the coupled scene over a matrix of
    /// numerical choices (spacing, step, layers, column step, kernel, coupling interval,
    /// moduli, transport, the presets), each as its own `seaice run`, and writes the table
    /// (results.md, results.csv) and the error-against-cost plot (pareto.png) into --out.
    Study {
        #[command(subcommand)]
        study: StudyCmd,
    },
    /// The atmosphere of a coupled scene alone ([atmosphere]: constant, station or analytic
    /// winter weather on its lon/lat grid).
    Atmosphere {
        /// Coupled scene file (default: the Liaodong Bay case, scenes/liaodong-bay.toml).
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Run only the first N coupling steps of the scene.
        #[arg(long, value_parser = parse_steps)]
        steps: Option<u64>,
        /// A recorder (`seaice record`) subscribes to this run: wait for it on every stream
        /// before the first message, and stay until it has left.
        #[arg(long)]
        recorded: bool,
        /// The first coupling step to exchange (default 0): the step of the checkpoint a
        /// restarted ice continues from.
        #[arg(long, default_value_t = 0)]
        start_step: u64,
        #[command(flatten)]
        bus: Bus,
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
            scene,
            out,
            force,
            steps,
            no_record,
            restart,
            bus,
        } => {
            let out = OutChoice { dir: out, force };
            let kind = match &scene {
                Some(p) => ice_component::scene::scene_kind(p)?,
                None => "coupled".to_owned(),
            };
            if kind != "coupled" {
                let scene = scene.unwrap_or_default();
                let mut given = bus.given();
                if steps.is_some() {
                    given.push("--steps");
                }
                if no_record {
                    given.push("--no-record");
                }
                if restart.is_some() {
                    given.push("--restart");
                }
                if !given.is_empty() {
                    bail!(
                        "{} appl{} to coupled runs; {} ({kind} scene) runs without a bus (remove {})",
                        given.join(", "),
                        if given.len() == 1 { "ies" } else { "y" },
                        scene.display(),
                        if given.len() == 1 { "it" } else { "them" }
                    );
                }
                return run_scene(&scene, &out);
            }
            let path = scene.unwrap_or_else(default_scene);
            launch(
                &path,
                &bus.choice()?,
                &out,
                steps,
                !no_record,
                restart.as_deref(),
            )
        }
        Cmd::Record {
            out,
            scene,
            steps,
            bus,
        } => run_recorder(&out, scene.as_deref(), steps, &bus.choice()?),
        Cmd::Replay {
            recording,
            out,
            force,
            scene,
            no_compare,
            strict,
            restart,
            bus,
        } => {
            let mut choice = bus.choice()?;
            if bus.run_id.is_none() {
                choice.run = RunId::new(format!("replay-{}", std::process::id()))?;
            }
            run_replay(
                &ReplayChoice {
                    file: recording,
                    scene,
                    compare: !no_compare,
                    strict,
                    restart,
                },
                &choice,
                &OutChoice { dir: out, force },
            )
        }
        Cmd::Check { scene } => check_scene(&scene),
        Cmd::Inspect {
            recording,
            verify,
            export,
            out,
        } => run_inspect(&recording, verify, export.as_deref().zip(out.as_deref())),
        Cmd::Ice {
            scene,
            out,
            force,
            steps,
            recorded,
            restart,
            bus,
        } => run_ice_role(
            &scene.unwrap_or_else(default_scene),
            &bus.choice_recorded(recorded)?,
            &OutChoice { dir: out, force },
            steps,
            restart.as_deref(),
        ),
        Cmd::Ocean {
            scene,
            steps,
            recorded,
            start_step,
            bus,
        } => run_role(
            Role::Ocean,
            &scene.unwrap_or_else(default_scene),
            &bus.choice_recorded(recorded)?,
            steps,
            start_step,
        ),
        Cmd::Study {
            study: StudyCmd::SpeedAccuracy { args, only },
        } => ice_component::app::study::run_study(&args.options("study", only)).map(|_| ()),
        Cmd::Study {
            study: StudyCmd::Stability { args },
        } => ice_component::app::study::stability::run_stability(
            &args.options("stability", Vec::new()),
        )
        .map(|_| ()),
        Cmd::Study {
            study: StudyCmd::Scaling { args },
        } => ice_component::app::study::scaling::run_scaling(&args.options("scaling", Vec::new()))
            .map(|_| ()),
        Cmd::Atmosphere {
            scene,
            steps,
            recorded,
            start_step,
            bus,
        } => run_role(
            Role::Atmosphere,
            &scene.unwrap_or_else(default_scene),
            &bus.choice_recorded(recorded)?,
            steps,
            start_step,
        ),
    }
}
