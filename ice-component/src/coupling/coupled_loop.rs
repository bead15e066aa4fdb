//! The ice's coupling loop with every peer its scene needs ([`super::peers`]), lagged and
//! sequential:
//!
//! 1. read each peer's handshake and check it: it provides every field the ice asks of it with
//!    the catalogue's unit, announces a grid the ice can use, and runs the scene's schedule
//!    (coupling interval, start and end); then announce the ice's own
//!    handshake (what it provides to each peer, exactly the fields it needs, its output grid,
//!    the scene's schedule);
//! 2. for every step k: receive each peer's fields of t_k (in [`Role::ALL`] order), check them
//!    (step, model time, the peer's grid), regrid them onto the plane, advance the model
//!    t_k → t_k+1, project the feedback onto each peer's grid and publish it;
//! 3. after the last step each peer sends `Finish`; the ice answers with its own and waits for
//!    them to leave.
//!
//! A restarted ice (from a checkpoint after step K − 1) begins at step `first_step` = K: every
//! handshake's header carries the step its sender exchanges first (0 in a fresh run) and the
//! ice refuses a peer that starts elsewhere; steps keep their numbers and model times.
//!
//! In a recorded run (`recorded`), every publisher also waits for the recorder's subscription
//! before its first message, and the ice stays until the recorder has left (see
//! `recorder::record`).
//!
//! Any error is sent to the peers as `Abort { reason }` first (unless the peer that failed
//! aborted itself or is gone). Nothing here writes files: an [`Observer`] is told about every
//! interval and decides what to write.

use std::time::{Duration, Instant};

use interfaces::protocol::{ProtocolError, Schedule, check_model_time, check_step_message};
use interfaces::transport::timing::{self, WireTimes};
use interfaces::transport::{
    ABORT_LINGER, publish_abort, receive_first_from, receive_from, wait_for_subscribers_of,
    wait_until_gone,
};
use interfaces::{
    Body, ComponentName, Control, Field, FieldSet, FieldSpec, Grid, Handshake, Message, PeerState,
    Publisher, Stream, Subscriber, Topic, Transport, TransportError, catalogue,
};

use super::peers::{PeerNeed, Role, needs};
use super::regrid::{Deposit, PeerGrid, RegridError};
use crate::dynamics::forcing::DynForcing;
use crate::model::{Forcing, IceModel, IntervalReport, ModelError};
use crate::scene::coupled::CoupledScene;
use crate::thermo::radiation::KELVIN;

/// Why the coupled run stopped early.
#[derive(Debug, thiserror::Error)]
pub enum CoupledError {
    /// The bus failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// A peer does not provide a field the ice needs.
    #[error("the {peer}'s handshake does not provide {field:?}, which the ice needs")]
    MissingField {
        /// Peer.
        peer: ComponentName,
        /// Field.
        field: String,
    },
    /// A peer's field has another unit than the catalogue's.
    #[error("the {peer} provides {field:?} in {unit:?}; the contract's unit is {expected:?}")]
    Unit {
        /// Peer.
        peer: ComponentName,
        /// Field.
        field: String,
        /// Its unit.
        unit: String,
        /// The catalogue's.
        expected: &'static str,
    },
    /// A peer's handshake announces no grid.
    #[error("the {0}'s handshake announces no grid for its fields")]
    NoGrid(ComponentName),
    /// A peer's grid cannot be used.
    #[error("the {peer}'s grid: {source}")]
    Grid {
        /// Peer.
        peer: ComponentName,
        /// Why.
        source: RegridError,
    },
    /// A peer runs another schedule.
    #[error("the {peer}'s handshake gives {what} = {found}; the scene needs {expected}")]
    Schedule {
        /// Peer.
        peer: ComponentName,
        /// Which term.
        what: &'static str,
        /// The peer's.
        found: f64,
        /// The scene's.
        expected: f64,
    },
    /// A peer starts at another step than the ice (a restart needs every component to
    /// continue from the same step).
    #[error(
        "the {peer}'s handshake starts at step {found}; the ice {}",
        if *expected == 0 { "starts at step 0 (a fresh run): start the peer from the beginning".to_owned() } else { format!("restarts at step {expected}: start the peer at that step (seaice: --start-step {expected})") }
    )]
    FirstStep {
        /// Peer.
        peer: ComponentName,
        /// The step its handshake gives.
        found: u64,
        /// The ice's first step.
        expected: u64,
    },
    /// Nothing came from a peer for the whole timeout (and it was not seen to die).
    #[error(
        "nothing from the {peer} on {topic} within {timeout:?} (waiting for {waiting_for}): is it running with this run id? If it is, it stalled or its message was lost (publish with reliable delivery and congestion control Block; docs/protocol.md)"
    )]
    Silent {
        /// Peer.
        peer: ComponentName,
        /// The topic(s) waited on.
        topic: String,
        /// What the ice waited for.
        waiting_for: String,
        /// How long.
        timeout: Duration,
    },
    /// A peer aborted.
    #[error("the {peer} aborted the run: {reason}")]
    Aborted {
        /// Peer.
        peer: ComponentName,
        /// Its reason.
        reason: String,
    },
    /// A peer died.
    #[error("the {peer} process is gone (waiting for {waiting_for})")]
    PeerGone {
        /// Peer.
        peer: ComponentName,
        /// What the ice waited for.
        waiting_for: String,
    },
    /// A message could not be decoded or is invalid.
    #[error("the ice rejected the {peer}'s message (waiting for {waiting_for}): {source}")]
    Rejected {
        /// Peer.
        peer: ComponentName,
        /// What the ice waited for.
        waiting_for: String,
        /// Why.
        source: Box<TransportError>,
    },
    /// A valid message that is not the one expected now.
    #[error("the ice rejected the {peer}'s forcing: {source}")]
    Protocol {
        /// Peer.
        peer: ComponentName,
        /// Why.
        source: ProtocolError,
    },
    /// A peer's message lacks a field it announced and the ice needs.
    #[error(
        "step {step}: the {peer}'s forcing lacks {field:?}, which its handshake provides and the ice needs"
    )]
    FieldAbsent {
        /// Peer.
        peer: ComponentName,
        /// Field.
        field: String,
        /// Step.
        step: u64,
    },
    /// A peer finished before the scene's end.
    #[error("the {peer} finished at step {step}; the scene runs {steps} steps")]
    EarlyFinish {
        /// Peer.
        peer: ComponentName,
        /// Its step.
        step: u64,
        /// The scene's.
        steps: u64,
    },
    /// The model failed.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The observer (outputs) failed.
    #[error("output: {0}")]
    Output(String),
}

impl CoupledError {
    /// The peer that stopped the run itself (aborted or died): it is not told.
    fn culprit(&self) -> Option<&ComponentName> {
        match self {
            CoupledError::Aborted { peer, .. } | CoupledError::PeerGone { peer, .. } => Some(peer),
            _ => None,
        }
    }

    fn waiting(e: TransportError, peer: &ComponentName, waiting_for: String) -> Self {
        match e {
            TransportError::PeerGone { .. } => CoupledError::PeerGone {
                peer: peer.clone(),
                waiting_for,
            },
            e @ TransportError::Decode { .. } => CoupledError::Rejected {
                peer: peer.clone(),
                waiting_for,
                source: Box::new(e),
            },
            TransportError::Timeout { timeout, topic } => CoupledError::Silent {
                peer: peer.clone(),
                topic,
                waiting_for,
                timeout,
            },
            e => CoupledError::Transport(e),
        }
    }
}

/// Told about the run as it goes (the app writes outputs from it).
pub trait Observer {
    /// Before the first step, with the initial state.
    fn start(&mut self, model: &IceModel, t0: f64) -> Result<(), String>;
    /// After interval `k` (ending at `t1`) with the forcing it used.
    fn interval(
        &mut self,
        model: &IceModel,
        report: &IntervalReport,
        k: u64,
        t1: f64,
        forcing: &Forcing,
    ) -> Result<(), String>;
}

/// Wall time of the coupling, summed over the run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CouplingTimes {
    /// The bus from the first step to the end (this thread's part: see
    /// [`interfaces::transport::timing`]): encoding, the transport both ways, waiting for the
    /// peers, decoding.
    pub wire: WireTimes,
    /// The same span measured around the loop's calls to the bus (receive with its peer
    /// liveness checks and message checks, publish, the wait for the peers to leave): at least
    /// `wire.total()`; the rest is liveness and protocol checks.
    pub calls: Duration,
    /// Regridding both ways.
    pub regrid: Duration,
    /// The model's steps.
    pub model: Duration,
    /// The observer (outputs).
    pub output: Duration,
    /// Bytes of field values received.
    pub bytes_in: u64,
    /// Bytes of field values sent.
    pub bytes_out: u64,
}

/// What the coupled run did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CoupledSummary {
    /// Coupling steps completed.
    pub steps: u64,
    /// Timers.
    pub times: CouplingTimes,
    /// The peers it coupled with.
    pub peers: Vec<String>,
}

struct Peer {
    need: PeerNeed,
    name: ComponentName,
    handshake: Box<dyn Subscriber>,
    forcing: Box<dyn Subscriber>,
    control: Box<dyn Subscriber>,
    grid: Option<PeerGrid>,
    schedule: Schedule,
}

struct IcePublishers {
    diagnostics: Box<dyn Publisher>,
    handshake: Box<dyn Publisher>,
    control: Box<dyn Publisher>,
    to_ocean: Box<dyn Publisher>,
    to_atmosphere: Box<dyn Publisher>,
}

/// How the ice couples.
#[derive(Clone, Copy, Debug)]
pub struct CouplingOptions {
    /// Longest wait for any message.
    pub timeout: Duration,
    /// A recorder takes part (see the module's notes).
    pub recorded: bool,
    /// The first step exchanged: 0, or K for a model restored from a checkpoint taken after
    /// step K − 1 (the observer is then not told [`Observer::start`]).
    pub first_step: u64,
}

/// Runs the ice of `scene` coupled with the peers it needs from `opt.first_step` until the
/// scene's end.
pub fn run_coupled_ice(
    t: &mut dyn Transport,
    scene: &CoupledScene,
    model: &mut IceModel,
    observer: &mut dyn Observer,
    opt: CouplingOptions,
) -> Result<CoupledSummary, CoupledError> {
    let CouplingOptions {
        timeout, recorded, ..
    } = opt;
    let run = t.run().clone();
    let ice = t.component().clone();
    let mut peers = Vec::new();
    for need in needs(&model.settings) {
        let name = need.role.component();
        peers.push(Peer {
            handshake: t.subscriber(&Topic::new(&run, &name, Stream::Handshake))?,
            forcing: t.subscriber(&Topic::new(&run, &name, Stream::ToIce))?,
            control: t.subscriber(&Topic::new(&run, &name, Stream::Control))?,
            name,
            need,
            grid: None,
            schedule: Schedule {
                start_s: scene.start_s,
                interval_s: scene.coupling_interval_s,
            },
        });
    }
    let mut pubs = IcePublishers {
        diagnostics: t.publisher(&Topic::new(&run, &ice, Stream::Diagnostics))?,
        handshake: t.publisher(&Topic::new(&run, &ice, Stream::Handshake))?,
        control: t.publisher(&Topic::new(&run, &ice, Stream::Control))?,
        to_ocean: t.publisher(&Topic::new(&run, &ice, Stream::ToOcean))?,
        to_atmosphere: t.publisher(&Topic::new(&run, &ice, Stream::ToAtmosphere))?,
    };
    let mut at = (
        opt.first_step,
        scene.start_s + opt.first_step as f64 * scene.coupling_interval_s,
    );
    let result = coupled_loop(
        t, scene, model, observer, opt, &mut peers, &mut pubs, &mut at,
    );
    if let Err(e) = &result
        && publish_abort(&mut *pubs.control, at.0, at.1, &e.to_string())
    {
        for p in &peers {
            if Some(&p.name) != e.culprit() {
                wait_until_gone(t, &p.name, ABORT_LINGER);
            }
        }
    }
    if recorded {
        // The recorder takes the last messages (a Finish, an Abort) before the ice leaves.
        let bound = if result.is_ok() {
            timeout
        } else {
            ABORT_LINGER
        };
        wait_until_gone(t, &ComponentName::recorder(), bound);
    }
    result
}

/// Checks a peer's handshake against what the ice needs and the scene's schedule.
fn check_handshake(
    scene: &CoupledScene,
    peer: &Peer,
    hs: &Handshake,
) -> Result<PeerGrid, CoupledError> {
    let name = &peer.name;
    let dir = peer.need.role.provides();
    for field in &peer.need.fields {
        let Some(spec) = hs
            .provides
            .iter()
            .find(|p| p.name == *field && p.direction == dir)
        else {
            return Err(CoupledError::MissingField {
                peer: name.clone(),
                field: (*field).to_owned(),
            });
        };
        let expected = catalogue::lookup(dir, field).map_or("", |q| q.unit);
        if spec.unit != expected {
            return Err(CoupledError::Unit {
                peer: name.clone(),
                field: (*field).to_owned(),
                unit: spec.unit.clone(),
                expected,
            });
        }
    }
    let schedule_err = |what, found, expected| CoupledError::Schedule {
        peer: name.clone(),
        what,
        found,
        expected,
    };
    let tol = 1e-6;
    if (hs.coupling_interval_s - scene.coupling_interval_s).abs() > tol {
        return Err(schedule_err(
            "coupling_interval_s",
            hs.coupling_interval_s,
            scene.coupling_interval_s,
        ));
    }
    if (hs.start_time_s - scene.start_s).abs() > tol {
        return Err(schedule_err("start_time_s", hs.start_time_s, scene.start_s));
    }
    // The ice's scene sets the end; a peer that runs on would send forcing past it.
    let end = scene.start_s + scene.duration_s;
    if (hs.end_time_s - end).abs() > tol {
        return Err(schedule_err("end_time_s", hs.end_time_s, end));
    }
    let grid = hs
        .grid
        .as_ref()
        .ok_or_else(|| CoupledError::NoGrid(name.clone()))?;
    // Ocean fields count on sea nodes only; the atmosphere's everywhere.
    let valid = |lon: f64, lat: f64| match peer.need.role {
        Role::Ocean => !scene.is_land(lon, lat),
        Role::Atmosphere => true,
    };
    PeerGrid::new(grid, &scene.projection, &valid).map_err(|source| CoupledError::Grid {
        peer: name.clone(),
        source,
    })
}

/// The ice's output grid as it announces it.
fn ice_grid(scene: &CoupledScene) -> Grid {
    let g = &scene.output_grid;
    Grid::LonLat {
        lon0_deg: g.lon0,
        lat0_deg: g.lat0,
        dlon_deg: g.dlon,
        dlat_deg: g.dlat,
        nx: g.nx as u32,
        ny: g.ny as u32,
    }
}

#[allow(clippy::too_many_arguments)] // the loop's state
fn coupled_loop(
    t: &mut dyn Transport,
    scene: &CoupledScene,
    model: &mut IceModel,
    observer: &mut dyn Observer,
    opt: CouplingOptions,
    peers: &mut [Peer],
    pubs: &mut IcePublishers,
    at: &mut (u64, f64),
) -> Result<CoupledSummary, CoupledError> {
    let CouplingOptions {
        timeout,
        recorded,
        first_step: first,
    } = opt;
    let (run, ice) = (t.run().clone(), t.component().clone());
    let mut summary = CoupledSummary {
        peers: peers.iter().map(|p| p.name.to_string()).collect(),
        ..CoupledSummary::default()
    };
    let mut times = CouplingTimes::default();
    // 1. Handshakes.
    let mut ice_needs = Vec::new();
    for peer in peers.iter_mut() {
        tracing::info!(peer = %peer.name, "ice: waiting for the handshake");
        let what = || format!("the {}'s handshake", peer.name);
        let msg = receive_from(t, &peer.name, &what, &mut *peer.handshake, timeout)
            .map_err(|e| CoupledError::waiting(e, &peer.name, what()))?;
        let Body::Handshake(hs) = msg.body else {
            unreachable!("decode_for checks the stream")
        };
        if msg.header.step != first {
            return Err(CoupledError::FirstStep {
                peer: peer.name.clone(),
                found: msg.header.step,
                expected: first,
            });
        }
        peer.grid = Some(check_handshake(scene, peer, &hs)?);
        let dir = peer.need.role.provides();
        ice_needs.extend(
            peer.need
                .fields
                .iter()
                .filter_map(|f| catalogue::lookup(dir, f))
                .map(FieldSpec::of),
        );
    }
    let mut provides = Vec::new();
    for peer in peers.iter() {
        provides.extend(catalogue::fields_of(peer.need.role.feedback()).map(FieldSpec::of));
    }
    for peer in peers.iter() {
        let feedback = match peer.need.role {
            Role::Ocean => &mut pubs.to_ocean,
            Role::Atmosphere => &mut pubs.to_atmosphere,
        };
        for p in [&mut pubs.handshake, &mut pubs.control, feedback] {
            wait_for_subscribers_of(t, &peer.name, &mut **p, 1, timeout)
                .map_err(|e| CoupledError::waiting(e, &peer.name, "its subscribers".into()))?;
        }
    }
    // Every peer subscribes to the handshake and the control stream.
    for p in [&mut pubs.handshake, &mut pubs.control] {
        p.wait_for_subscribers(peers.len(), timeout)?;
    }
    if recorded {
        // And the recorder to every stream.
        let recorder = ComponentName::recorder();
        let n = peers.len() + 1;
        for (p, n) in [(&mut pubs.handshake, n), (&mut pubs.control, n)] {
            wait_for_subscribers_of(t, &recorder, &mut **p, n, timeout)
                .map_err(|e| CoupledError::waiting(e, &recorder, "its subscribers".into()))?;
        }
        for peer in peers.iter() {
            let p = match peer.need.role {
                Role::Ocean => &mut pubs.to_ocean,
                Role::Atmosphere => &mut pubs.to_atmosphere,
            };
            wait_for_subscribers_of(t, &recorder, &mut **p, 2, timeout)
                .map_err(|e| CoupledError::waiting(e, &recorder, "its subscribers".into()))?;
        }
        wait_for_subscribers_of(t, &recorder, &mut *pubs.diagnostics, 1, timeout)
            .map_err(|e| CoupledError::waiting(e, &recorder, "its subscribers".into()))?;
    }
    let steps = scene.steps();
    pubs.handshake.publish(&Message::new(
        &run,
        &ice,
        first,
        at.1,
        Body::Handshake(Handshake {
            provides,
            needs: ice_needs,
            grid: Some(ice_grid(scene)),
            coupling_interval_s: scene.coupling_interval_s,
            start_time_s: scene.start_s,
            end_time_s: scene.start_s + scene.duration_s,
        }),
    ))?;
    let clock = Instant::now();
    if first == 0 {
        observer
            .start(model, scene.start_s)
            .map_err(CoupledError::Output)?;
    }
    times.output += clock.elapsed();

    // 2. Steps.
    let wire = timing::snapshot();
    for k in first..steps {
        let t_k = scene.start_s + k as f64 * scene.coupling_interval_s;
        let t_next = scene.start_s + (k + 1) as f64 * scene.coupling_interval_s;
        *at = (k, t_k);
        let mut forcing = Forcing::default();
        for peer in peers.iter_mut() {
            let clock = Instant::now();
            let msg = receive_step(t, peer, k, steps, timeout)?;
            times.calls += clock.elapsed();
            let Some((_, set)) = msg.body.field_set() else {
                unreachable!("check_step_message checks for fields")
            };
            times.bytes_in += set
                .fields
                .iter()
                .map(|f| 8 * f.data.len() as u64)
                .sum::<u64>();
            let clock = Instant::now();
            let g = peer.grid.as_ref().expect("handshake checked");
            match peer.need.role {
                Role::Ocean => {
                    let o = &mut forcing.ocean;
                    o.u = g.field(set, "u_ocean", 3);
                    o.v = g.field(set, "v_ocean", 3);
                    o.ssh = g.field(set, "ssh", 3);
                    if peer.need.fields.contains(&"q_ocean") {
                        o.q_ocean = g.field(set, "q_ocean", 3);
                    }
                    // Used when present (not required): new ice only where the water is at
                    // its freezing point.
                    o.sst = g.field(set, "sst", 3);
                    o.t_freeze = g.field(set, "t_freeze", 3);
                }
                Role::Atmosphere => {
                    let a = &mut forcing.atmosphere;
                    a.wind_u = g.field(set, "u_wind", 0);
                    a.wind_v = g.field(set, "v_wind", 0);
                    a.t_air_k = g.field(set, "t_air", 0);
                    a.q_air = g.field(set, "q_air", 0);
                    a.cloud = g.field(set, "cloud", 0);
                    a.sw_down = g.field(set, "sw_down", 0);
                    a.lw_down = g.field(set, "lw_down", 0);
                }
            }
            times.regrid += clock.elapsed();
        }
        forcing.seal();
        let clock = Instant::now();
        let report = model.step(&forcing, t_k, t_next)?;
        let step_wall = clock.elapsed();
        times.model += step_wall;
        for peer in peers.iter() {
            let clock = Instant::now();
            let g = peer.grid.as_ref().expect("handshake checked");
            let set = feedback(
                model,
                &forcing,
                peer.need.role,
                g,
                scene.coupling_interval_s,
            );
            times.regrid += clock.elapsed();
            times.bytes_out += set
                .fields
                .iter()
                .map(|f| 8 * f.data.len() as u64)
                .sum::<u64>();
            let publisher = match peer.need.role {
                Role::Ocean => &mut pubs.to_ocean,
                Role::Atmosphere => &mut pubs.to_atmosphere,
            };
            let clock = Instant::now();
            publisher.publish(&Message::new(
                &run,
                &ice,
                k,
                t_k,
                Body::fields(peer.need.role.feedback(), set),
            ))?;
            times.calls += clock.elapsed();
        }
        let clock = Instant::now();
        // Best effort: diagnostics never stop the run.
        if let Err(e) = pubs
            .diagnostics
            .publish_diagnostics(&diagnostics(model, &report, k, t_next, step_wall))
        {
            tracing::warn!("ice: diagnostics of step {k} not sent: {e}");
        }
        times.calls += clock.elapsed();
        let clock = Instant::now();
        observer
            .interval(model, &report, k, t_next, &forcing)
            .map_err(CoupledError::Output)?;
        times.output += clock.elapsed();
        summary.steps = k + 1 - first;
        tracing::debug!(step = k, "ice: step done");
    }
    // 3. Finish.
    *at = (steps, scene.start_s + scene.duration_s);
    let finish = Instant::now();
    let end = scene.start_s + scene.duration_s;
    for peer in peers.iter_mut() {
        match receive_step(t, peer, steps, steps, timeout)? {
            Message {
                header,
                body: Body::Control(Control::Finish),
            } => {
                // Finish carries step N and the end time (docs/protocol.md).
                let topic = peer.control.topic().to_string();
                if header.step != steps {
                    return Err(CoupledError::Protocol {
                        peer: peer.name.clone(),
                        source: ProtocolError::Step {
                            topic,
                            expected: steps,
                            found: header.step,
                        },
                    });
                }
                check_model_time(&topic, steps, end, header.model_time_s).map_err(|source| {
                    CoupledError::Protocol {
                        peer: peer.name.clone(),
                        source,
                    }
                })?;
            }
            other => {
                return Err(CoupledError::Output(format!(
                    "the {} sent {:?} after the last step",
                    peer.name, other.header
                )));
            }
        }
    }
    let (step, time) = (steps, end);
    pubs.control.publish(&Message::new(
        &run,
        &ice,
        step,
        time,
        Body::Control(Control::Finish),
    ))?;
    let deadline = Instant::now() + timeout;
    for peer in peers.iter() {
        while t.peer_state(&peer.name)? == PeerState::Alive && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    times.calls += finish.elapsed();
    times.wire = timing::snapshot().since(&wire);
    summary.times = times;
    Ok(summary)
}

/// The ice's diagnostics record of step `k` (state at `t1`, the end of the step; see
/// `interfaces::diagnostics`): particles, mass, ice area (Σ m/(ρ h)), area-weighted mean and
/// largest thickness, the step's budget residuals, new particles, dynamics sub-steps and the
/// wall time of the model step.
fn diagnostics(
    model: &IceModel,
    report: &IntervalReport,
    k: u64,
    t1: f64,
    step_wall: Duration,
) -> String {
    let p = &model.particles;
    let rho = model.thermo.rho_ice;
    let (mut area, mut thickest) = (0.0, 0.0_f64);
    for i in 0..p.len() {
        area += p.ice_area(i, rho);
        thickest = thickest.max(p.thickness[i]);
    }
    let mass = p.total_mass();
    serde_json::json!({
        "component": "ice",
        "step": k,
        "model_time_s": t1,
        "particles": report.particles,
        "mass_kg": mass,
        "ice_area_m2": area,
        "mean_thickness_m": if area > 0.0 { mass / (rho * area) } else { 0.0 },
        "max_thickness_m": thickest,
        "mass_residual_relative": report.mass_residual,
        "max_energy_residual_w_m2": report.max_energy_residual,
        "new_particles": report.new_particles,
        "substeps": report.substeps,
        "step_wall_s": step_wall.as_secs_f64(),
    })
    .to_string()
}

/// Receives the forcing of step `k` from `peer` (checked), or its `Finish` when `k` is the
/// scene's last step + 1.
fn receive_step(
    t: &mut dyn Transport,
    peer: &mut Peer,
    k: u64,
    steps: u64,
    timeout: Duration,
) -> Result<Message, CoupledError> {
    let what = || {
        if k < steps {
            format!("the {}'s forcing of step {k}", peer.name)
        } else {
            format!("the {}'s Finish", peer.name)
        }
    };
    loop {
        let (which, msg) = receive_first_from(
            t,
            &peer.name,
            &what,
            &mut [&mut *peer.forcing, &mut *peer.control],
            timeout,
        )
        .map_err(|e| CoupledError::waiting(e, &peer.name, what()))?;
        if which == 1 {
            match msg.body {
                Body::Control(Control::Finish) if k >= steps => return Ok(msg),
                Body::Control(Control::Finish) => {
                    return Err(CoupledError::EarlyFinish {
                        peer: peer.name.clone(),
                        step: msg.header.step,
                        steps,
                    });
                }
                Body::Control(Control::Abort { reason }) => {
                    return Err(CoupledError::Aborted {
                        peer: peer.name.clone(),
                        reason,
                    });
                }
                _ => continue,
            }
        }
        let topic = peer.forcing.topic().to_string();
        let grid = &peer.grid.as_ref().expect("handshake checked").wire;
        check_step_message(&msg, &topic, k, &peer.schedule, grid).map_err(|source| {
            CoupledError::Protocol {
                peer: peer.name.clone(),
                source,
            }
        })?;
        return Ok(msg);
    }
}

/// The feedback for a peer of `role` on its grid `g`: the particles projected onto it
/// (conservative deposit), after an interval of `interval_s`.
///
/// Ice → ocean, per unit cell area: `ice_concentration` and the ice-ocean stress
/// τ = N ρ_w c_w |V − V_w| (V − V_w) at the end of the interval; the heat into the ocean (the
/// ocean heat flux the ice took, with opposite sign, plus melt-out heat and shortwave through
/// the ice) and the fresh water (every thermodynamic mass change but sublimation, with
/// opposite sign: negative while freezing), as means over the interval — what the particles
/// exchanged, integrated over their ice area at each step and time, including particles
/// that melted out or left during the interval, so the grid's total is the particles'.
/// Ice → atmosphere: `ice_concentration` (per cell area) and, over the ice-covered part of
/// each cell, surface temperature (at the end), albedo and the upward sensible, latent and
/// longwave fluxes (area- and time-weighted means); where a cell holds no ice, the open
/// water's freezing point, albedo and emission and no turbulent flux.
pub fn feedback(
    model: &IceModel,
    forcing: &Forcing,
    role: Role,
    g: &PeerGrid,
    interval_s: f64,
) -> FieldSet {
    let p = &model.particles;
    let kernel = model.dynamics.kernel.as_ref();
    let dep = Deposit::new(p, kernel, g);
    let mut gone = crate::sph::Particles::default();
    for d in &model.departed {
        gone.push(d.x, d.y, 0.0, 0.0, 0.0, d.sml);
    }
    let dep_gone = Deposit::new(&gone, kernel, g);
    let rho = model.thermo.rho_ice;
    let area: Vec<f64> = (0..p.len()).map(|k| p.ice_area(k, rho)).collect();
    let ice_area = dep.sum(|k| area[k]);
    let conc: Vec<f64> = ice_area
        .iter()
        .map(|a| (a / dep.cell_area).clamp(0.0, 1.0))
        .collect();
    let d = &model.diag;
    let gd = &model.departed;
    // Σ over alive and departed particles of an extensive quantity.
    let total = |q: &dyn Fn(&crate::model::ParticleDiag) -> f64| -> Vec<f64> {
        let a = dep.sum(|k| q(&d[k]));
        let b = dep_gone.sum(|k| q(&gd[k].diag));
        a.iter().zip(&b).map(|(x, y)| x + y).collect()
    };
    let per_cell_rate = |v: Vec<f64>| -> Vec<f64> {
        v.into_iter()
            .map(|x| x / (dep.cell_area * interval_s))
            .collect()
    };
    let t_f = model.thermo.base_temperature + KELVIN;
    let weight = total(&|x| x.area_seconds);
    let over_ice = |q: &dyn Fn(&crate::model::ParticleDiag) -> f64, empty: f64| -> Vec<f64> {
        total(q)
            .iter()
            .zip(&weight)
            .map(|(s, w)| if *w > 0.0 { s / w } else { empty })
            .collect()
    };
    let values = |name: &str| -> Vec<f64> {
        match (role, name) {
            (_, "ice_concentration") => conc.clone(),
            (Role::Ocean, "tau_x_ice_ocean" | "tau_y_ice_ocean") => {
                let c = model.dynamics.params.rho_water * model.dynamics.params.c_water;
                let axis = usize::from(name == "tau_y_ice_ocean");
                dep.sum(|k| {
                    let w = forcing
                        .sample(p.x[k], p.y[k], 0.0)
                        .map_or([0.0; 2], |s| s.current);
                    let (du, dv) = (p.u[k] - w[0], p.v[k] - w[1]);
                    area[k] * c * du.hypot(dv) * [du, dv][axis]
                })
                .into_iter()
                .map(|x| x / dep.cell_area)
                .collect()
            }
            (Role::Ocean, "q_ice_ocean") => per_cell_rate(total(&|x| x.heat_to_ocean)),
            (Role::Ocean, "fw_flux") => per_cell_rate(total(&|x| x.fresh_water)),
            (Role::Atmosphere, "t_surface") => {
                let s = dep.sum(|k| area[k] * (model.columns[k].t_surface + KELVIN));
                s.iter()
                    .zip(&ice_area)
                    .map(|(s, a)| if *a > 0.0 { s / a } else { t_f })
                    .collect()
            }
            (Role::Atmosphere, "albedo") => {
                over_ice(&|x| x.albedo, model.settings.new_ice.albedo_water)
            }
            (Role::Atmosphere, "q_sensible_up") => over_ice(&|x| x.sensible_up, 0.0),
            (Role::Atmosphere, "q_latent_up") => over_ice(&|x| x.latent_up, 0.0),
            (Role::Atmosphere, "lw_up") => over_ice(
                &|x| x.lw_up,
                model.thermo.emissivity_ice * model.thermo.stefan_boltzmann * t_f.powi(4),
            ),
            _ => vec![0.0; dep.nodes],
        }
    };
    FieldSet {
        grid: g.wire.clone(),
        fields: catalogue::fields_of(role.feedback())
            .map(|q| Field {
                name: q.name.into(),
                unit: q.unit.into(),
                data: values(q.name),
            })
            .collect(),
    }
}
