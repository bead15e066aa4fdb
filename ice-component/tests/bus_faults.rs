//! Faults of the roles of a coupled scene run by hand (`seaice ice|ocean|atmosphere --scene`),
//! without a supervisor, over each transport (the `bus_faults!` block at the bottom instantiates
//! every test once per backend):
//!
//! - a peer killed with SIGKILL mid-run is reported by the other within [`DETECT_BOUND`], naming
//!   the dead peer (the measured time is printed: run with `--nocapture`);
//! - a message the ice rejects (NaN) makes it send `Abort`, so the ocean stops at once with the
//!   ice's reason;
//! - forcing of the wrong step, at the wrong model time or on another grid is rejected by the
//!   ice naming expected and received, and the peer gets `Abort`; the same for the feedback on
//!   the ocean's side;
//! - a second process with the run id and component of a live one is refused;
//! - (iceoryx2) a process killed during start-up leaves nothing that a fresh start cannot clean.
//!
//! The scene is the default Liaodong Bay case (48 hourly steps). The test itself plays the
//! ocean or the ice where it must send a faulty message, with the scene's own grids and fields.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use ice_component::app::coupled_run::load;
use ice_component::app::forcing_roles::{grid_of, ocean_of};
use ice_component::coupling::peers::Role;
use ice_component::scene::coupled::CoupledScene;
use interfaces::protocol::describe_grid;
use interfaces::transport::{self, TransportConfig, zenoh::ZenohConfig};
use interfaces::{
    Backend, Body, ComponentName, Control, Direction, Field, FieldSet, FieldSpec, Grid, Handshake,
    Message, Publisher, RunId, Stream, Subscriber, Topic, Transport, catalogue, codec,
};
use seaice_tests::{Proc, testkit, unique_run_id};

mod common;

const SEAICE: &str = env!("CARGO_BIN_EXE_seaice");
/// Longest wait for anything that must happen (start-up on a loaded 2-core machine included).
const T: Duration = Duration::from_secs(60);
/// A dead peer or an `Abort` must be acted on within this time.
const DETECT_BOUND: Duration = Duration::from_secs(2);
/// Logging that shows every ice step (so a test knows the loop runs).
const STEP_LOG: (&str, &str) = ("RUST_LOG", "info,zenoh=warn,ice_component::coupling=debug");

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free loopback port")
}

fn scene_path() -> PathBuf {
    common::repo().join("scenes/liaodong-bay.toml")
}

fn scene() -> CoupledScene {
    load(&scene_path(), None).expect("the default scene loads")
}

/// One run of one backend: its run id, for zenoh the endpoint the listening side uses, and
/// the ice's output folder.
struct Bus {
    backend: Backend,
    run: String,
    endpoint: String,
    out: PathBuf,
}

impl Bus {
    fn new(backend: Backend, tag: &str) -> Self {
        let run = unique_run_id(tag);
        let out = std::env::temp_dir().join(format!("{run}-out"));
        Self {
            backend,
            run,
            endpoint: format!("tcp/127.0.0.1:{}", free_port()),
            out,
        }
    }

    /// Command-line arguments of a `seaice` role of the scene that listens (zenoh) or connects.
    fn args(&self, role: &str, listen: bool) -> Vec<String> {
        let mut v: Vec<String> = [role, "--scene"].map(String::from).to_vec();
        v.push(scene_path().display().to_string());
        v.extend(["--transport", self.backend.as_str(), "--run-id"].map(String::from));
        v.push(self.run.clone());
        if self.backend == Backend::Zenoh {
            v.push(if listen { "--listen" } else { "--connect" }.into());
            v.push(self.endpoint.clone());
        }
        v.extend(["--timeout".into(), "60".into()]);
        v
    }

    /// The ice listens; its outputs go to a fresh folder (`k` tells a second ice's apart).
    fn ice_args(&self, listen: bool, k: usize) -> Vec<String> {
        let mut v = self.args("ice", listen);
        v.push("--out".into());
        v.push(self.out.join(k.to_string()).display().to_string());
        v
    }

    /// A transport of this run inside the test, as `component`; for zenoh it listens on the
    /// run's endpoint if `listen`, else connects to it.
    fn open(&self, component: &str, listen: bool) -> Box<dyn Transport> {
        let mut cfg = TransportConfig::new(
            self.backend,
            RunId::new(self.run.clone()).unwrap(),
            ComponentName::new(component).unwrap(),
        );
        cfg.zenoh = if listen {
            ZenohConfig::hub(&self.endpoint)
        } else {
            ZenohConfig::spoke(&self.endpoint)
        };
        cfg.send_timeout = Duration::from_secs(10);
        transport::open(&cfg).unwrap_or_else(|e| panic!("open {component}: {e}"))
    }

    fn run_id(&self) -> RunId {
        RunId::new(self.run.clone()).unwrap()
    }
}

impl Drop for Bus {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.out);
    }
}

fn spawn(args: &[String]) -> Proc {
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    Proc::spawn_env(SEAICE, &a, &[STEP_LOG]).expect("spawn seaice")
}

/// Starts the scene's ice, ocean and atmosphere and waits until the ice has done a step.
fn running_trio(bus: &Bus) -> (Proc, Proc, Proc) {
    let mut ice = spawn(&bus.ice_args(true, 0));
    let ocean = spawn(&bus.args("ocean", false));
    let atmosphere = spawn(&bus.args("atmosphere", false));
    ice.wait_line("ice: step done", T);
    (ice, ocean, atmosphere)
}

/// Waits for `p` to exit within `bound` of `t0`; returns the output and the time it took.
fn exit_after(p: &mut Proc, t0: Instant, bound: Duration, what: &str) -> (String, Duration) {
    let Some((status, at)) = p.exit_within(T) else {
        p.kill();
        panic!("{what}: no exit within {T:?}:\n{}", p.output().join("\n"));
    };
    let dt = at - t0;
    let text = p.output().join("\n");
    assert!(!status.success(), "{what}: exited successfully:\n{text}");
    assert!(!text.contains("panicked"), "{what}: {text}");
    assert!(dt < bound, "{what}: took {dt:?} (bound {bound:?}):\n{text}");
    (text, dt)
}

/// The ice must stop within [`DETECT_BOUND`] of `t0` (its "ice: stopping …" line, printed
/// before it writes its outputs so far) and then exit non-zero; returns its output and the
/// time to the stop.
fn ice_stops(ice: &mut Proc, t0: Instant, what: &str) -> (String, Duration) {
    let line = ice.wait_line("ice: stopping", T);
    let dt = t0.elapsed();
    let Some((status, _)) = ice.exit_within(T) else {
        ice.kill();
        panic!("{what}: no exit within {T:?}:\n{}", ice.output().join("\n"));
    };
    let text = ice.output().join("\n");
    assert!(!status.success(), "{what}: exited successfully:\n{text}");
    assert!(!text.contains("panicked"), "{what}: {text}");
    assert!(
        dt < DETECT_BOUND,
        "{what}: stopped after {dt:?} (bound {DETECT_BOUND:?}): {line}\n{text}"
    );
    (text, dt)
}

/// SIGKILL of the ocean: the ice exits non-zero within [`DETECT_BOUND`], naming the ocean and
/// the step it waited for.
pub fn killed_ocean_is_reported_by_the_ice(backend: Backend) {
    let bus = Bus::new(backend, "kill-ocean");
    let (mut ice, mut ocean, mut atmosphere) = running_trio(&bus);
    ocean.kill();
    let t0 = Instant::now();
    let (text, dt) = ice_stops(&mut ice, t0, "ice after the ocean's SIGKILL");
    assert!(
        text.contains("the ocean process is gone (waiting for the ocean's forcing of step"),
        "{text}"
    );
    // The ice's Abort names the dead ocean; the atmosphere stops with that reason.
    let (text, _) = exit_after(
        &mut atmosphere,
        t0,
        2 * DETECT_BOUND,
        "atmosphere after the ice's Abort",
    );
    assert!(
        text.contains("the ice aborted the run") && text.contains("the ocean process is gone"),
        "{text}"
    );
    eprintln!("{backend:?}: ice reported the killed ocean after {dt:?}");
}

/// SIGKILL of the ice: the ocean exits non-zero within [`DETECT_BOUND`], naming the ice and the
/// step it waited for.
pub fn killed_ice_is_reported_by_the_ocean(backend: Backend) {
    let bus = Bus::new(backend, "kill-ice");
    let (mut ice, mut ocean, mut atmosphere) = running_trio(&bus);
    ice.kill();
    let t0 = Instant::now();
    let (text, dt) = exit_after(
        &mut ocean,
        t0,
        DETECT_BOUND,
        "ocean after the ice's SIGKILL",
    );
    assert!(
        text.contains("the ice process is gone (waiting for the feedback of step"),
        "{text}"
    );
    let (text, _) = exit_after(
        &mut atmosphere,
        t0,
        DETECT_BOUND,
        "atmosphere after the ice's SIGKILL",
    );
    assert!(text.contains("the ice process is gone"), "{text}");
    eprintln!("{backend:?}: ocean reported the killed ice after {dt:?}");
}

/// Encoded bytes of a valid ocean→ice message with its first value replaced by NaN (which no
/// publisher would send: the test uses `publish_unchecked`).
fn nan_forcing(run: &RunId) -> Vec<u8> {
    const MARK: f64 = 0.123_456_789_012_345_6;
    let mut msg = testkit::ocean_message(run, &testkit::cartesian_grid(4, 4), 3, 0, 1);
    if let Body::OceanToIce(set) = &mut msg.body {
        set.fields[0].data[0] = MARK;
    }
    let mut bytes = codec::encode_to_vec(&msg).unwrap();
    let mark = MARK.to_le_bytes();
    let at = bytes
        .windows(8)
        .position(|w| w == mark)
        .expect("the marked value in the encoding");
    bytes[at..at + 8].copy_from_slice(&f64::NAN.to_le_bytes());
    assert!(codec::decode(&bytes).is_err(), "the bytes must be invalid");
    bytes
}

/// Sends `signal` (e.g. "STOP", "CONT") to the process `p`.
fn signal(p: &Proc, signal: &str) {
    let ok = std::process::Command::new("kill")
        .args([format!("-{signal}"), p.id().to_string()])
        .status()
        .is_ok_and(|s| s.success());
    assert!(ok, "kill -{signal} {}", p.id());
}

/// A NaN in the forcing: the ice rejects it, sends `Abort` with its reason, and the ocean stops
/// within [`DETECT_BOUND`] with that reason.
///
/// The ocean is paused (SIGSTOP) while the bad message goes in, so that it is the only message
/// the ice can take: a subscriber takes the samples of its publishers in a fixed order, and the
/// lagged ocean always has its next step ready when the ice asks, so a message from another
/// publisher would wait until the ocean's Finish.
pub fn rejected_message_aborts_the_ocean(backend: Backend) {
    let bus = Bus::new(backend, "bad-msg");
    let (mut ice, mut ocean, mut atmosphere) = running_trio(&bus);
    let run = bus.run_id();
    let mut injector = bus.open("injector", false);
    let mut p = injector
        .publisher(&Topic::new(&run, &ComponentName::ocean(), Stream::ToIce))
        .unwrap();
    p.wait_for_subscribers(1, T).unwrap();
    signal(&ocean, "STOP");
    // The ice takes what the ocean sent before it stopped and waits for its next step.
    std::thread::sleep(Duration::from_millis(1500));
    p.publish_unchecked(&nan_forcing(&run)).unwrap();
    let t0 = Instant::now();
    // The ice's Abort (it then waits, up to a bound, for its peers to leave: the paused ocean
    // cannot until it is resumed).
    let line = ice.wait_line("sent Abort on", T);
    let dt = t0.elapsed();
    signal(&ocean, "CONT");
    assert!(dt < DETECT_BOUND, "ice aborted after {dt:?}: {line}");
    let t0 = Instant::now();
    let (ice_text, _) = ice_stops(&mut ice, t0, "ice after the bad message");
    assert!(
        ice_text.contains("the ice rejected the ocean's message") && ice_text.contains("value NaN"),
        "{ice_text}"
    );
    let (text, dt) = exit_after(&mut ocean, t0, DETECT_BOUND, "ocean after the ice's Abort");
    assert!(
        text.contains("the ice aborted the run: the ice rejected the ocean's message")
            && text.contains("value NaN"),
        "{text}"
    );
    let (text, _) = exit_after(
        &mut atmosphere,
        t0,
        DETECT_BOUND,
        "atmosphere after the ice's Abort",
    );
    assert!(text.contains("the ice aborted the run"), "{text}");
    eprintln!("{backend:?}: ocean stopped with the ice's reason {dt:?} after the bad message");
}

/// The test's end of a coupling: subscribers and publishers of the peer's and its own streams.
struct Fake {
    t: Box<dyn Transport>,
    handshake_in: Box<dyn Subscriber>,
    data_in: Box<dyn Subscriber>,
    control_in: Box<dyn Subscriber>,
    handshake_out: Box<dyn Publisher>,
    data_out: Box<dyn Publisher>,
    control_out: Box<dyn Publisher>,
}

impl Fake {
    fn new(bus: &Bus, me: &str, peer: &str, listen: bool) -> Self {
        let mut t = bus.open(me, listen);
        let run = bus.run_id();
        let (me_c, peer_c) = (
            ComponentName::new(me).unwrap(),
            ComponentName::new(peer).unwrap(),
        );
        let (data_in, data_out) = if me == "ocean" {
            (Stream::ToOcean, Stream::ToIce)
        } else {
            (Stream::ToIce, Stream::ToOcean)
        };
        let mut sub = |c: &ComponentName, s| t.subscriber(&Topic::new(&run, c, s)).unwrap();
        let handshake_in = sub(&peer_c, Stream::Handshake);
        let data_in = sub(&peer_c, data_in);
        let control_in = sub(&peer_c, Stream::Control);
        let mut publ = |s| t.publisher(&Topic::new(&run, &me_c, s)).unwrap();
        let handshake_out = publ(Stream::Handshake);
        let data_out = publ(data_out);
        let control_out = publ(Stream::Control);
        Self {
            t,
            handshake_in,
            data_in,
            control_in,
            handshake_out,
            data_out,
            control_out,
        }
    }

    fn msg(&self, step: u64, time: f64, body: Body) -> Message {
        Message::new(self.t.run(), self.t.component(), step, time, body)
    }

    /// Waits for the peer's `Abort` on its control stream and returns the reason.
    fn abort_reason(&mut self) -> String {
        let got = self.control_in.receive(DETECT_BOUND);
        match got.map(|m| m.body) {
            Ok(Body::Control(Control::Abort { reason })) => reason,
            other => panic!("expected the peer's Abort within {DETECT_BOUND:?}, got {other:?}"),
        }
    }
}

/// What the test's ocean does wrong in its first forcing message.
#[derive(Clone, Copy, Debug)]
enum Fault {
    /// Sends step 1 first.
    Step,
    /// Sends step 0 one second late.
    Time,
    /// Sends step 0 on a grid one row taller than the handshake's.
    Grid,
}

/// A lon/lat grid one row taller than `g`.
fn taller(g: &Grid) -> Grid {
    let mut g = g.clone();
    let Grid::LonLat { ny, .. } = &mut g else {
        panic!("the scene's ocean grid is lon/lat, not {g:?}")
    };
    *ny += 1;
    g
}

/// The test plays the scene's ocean (its grid, fields and schedule) against a real
/// `seaice ice` and atmosphere, and sends a forcing message with `fault`: the ice exits naming
/// expected and received, and the test and the atmosphere receive its `Abort` with the same.
fn ice_rejects_forcing(backend: Backend, fault: Fault, expected: &dyn Fn(&Grid) -> String) {
    let bus = Bus::new(backend, "bad-forcing");
    let s = scene();
    let grid = grid_of(&s, Role::Ocean).unwrap();
    let ocean = ocean_of(&s).unwrap();
    let expected = expected(&grid);
    let mut ice = spawn(&bus.ice_args(true, 0));
    let mut atmosphere = spawn(&bus.args("atmosphere", false));
    let mut o = Fake::new(&bus, "ocean", "ice", false);
    let provides: Vec<FieldSpec> = ocean
        .provides()
        .iter()
        .map(|n| FieldSpec::of(catalogue::lookup(Direction::OceanToIce, n).unwrap()))
        .collect();
    let (start, interval) = (s.start_s, s.coupling_interval_s);
    let hs = o.msg(
        0,
        start,
        Body::Handshake(Handshake {
            provides,
            needs: vec![],
            grid: Some(grid.clone()),
            coupling_interval_s: interval,
            start_time_s: start,
            end_time_s: start + s.duration_s,
        }),
    );
    for p in [&mut o.handshake_out, &mut o.data_out, &mut o.control_out] {
        p.wait_for_subscribers(1, T).unwrap();
    }
    o.handshake_out.publish(&hs).unwrap();
    o.handshake_in.receive(T).expect("the ice's handshake");
    let (step, time, on) = match fault {
        Fault::Step => (1, start + interval, grid.clone()),
        Fault::Time => (0, start + 1.0, grid.clone()),
        Fault::Grid => (0, start, taller(&grid)),
    };
    let land = vec![false; on.len()];
    let forcing = o.msg(step, time, Body::OceanToIce(ocean.fields(&on, &land, time)));
    o.data_out.publish(&forcing).unwrap();
    let t0 = Instant::now();
    let reason = o.abort_reason();
    assert!(
        reason.contains(&expected),
        "{fault:?}: Abort reason: {reason}\nexpected: {expected}"
    );
    // Leave, as a peer does on Abort (the ice stays until then, so that its Abort arrives).
    drop(o);
    let (text, _) = ice_stops(&mut ice, t0, "ice after the faulty forcing");
    assert!(text.contains(&expected), "{fault:?}: {text}");
    let (text, _) = exit_after(
        &mut atmosphere,
        t0,
        DETECT_BOUND,
        "atmosphere after the ice's Abort",
    );
    assert!(text.contains(&expected), "{fault:?}: {text}");
}

pub fn forcing_of_the_wrong_step_is_rejected(backend: Backend) {
    ice_rejects_forcing(backend, Fault::Step, &|_| {
        "step 0 was lost: received step 1 while waiting for it".into()
    });
}

pub fn forcing_at_the_wrong_model_time_is_rejected(backend: Backend) {
    ice_rejects_forcing(backend, Fault::Time, &|_| late_by_a_second());
}

pub fn forcing_on_another_grid_is_rejected(backend: Backend) {
    ice_rejects_forcing(backend, Fault::Grid, &|g| {
        format!(
            "expected fields on the handshake's grid {}, received {}",
            describe_grid(g),
            describe_grid(&taller(g))
        )
    });
}

/// "step 0: expected model time t_0 s …, received t_0 + 1 s" for the scene's start t_0.
fn late_by_a_second() -> String {
    let t0 = scene().start_s;
    format!(
        "step 0: expected model time {t0} s (start + step × interval), received {} s",
        t0 + 1.0
    )
}

/// Feedback to the ocean with every field of the catalogue (zero but the concentration).
fn feedback_on(grid: &Grid) -> FieldSet {
    let n = grid.len();
    FieldSet {
        grid: grid.clone(),
        fields: catalogue::fields_of(Direction::IceToOcean)
            .map(|q| Field {
                name: q.name.to_owned(),
                unit: q.unit.to_owned(),
                data: vec![
                    if q.name == "ice_concentration" {
                        0.5
                    } else {
                        0.0
                    };
                    n
                ],
            })
            .collect(),
    }
}

/// The test plays the ice against a real `seaice ocean` of the scene and answers step 0 with
/// feedback one second late, or on another grid: the ocean exits naming expected and received,
/// and the test receives its `Abort`.
fn ocean_rejects_feedback(backend: Backend, fault: Fault, expected: &dyn Fn(&Grid) -> String) {
    let bus = Bus::new(backend, "bad-feedback");
    let mut i = Fake::new(&bus, "ice", "ocean", true);
    let mut ocean = spawn(&bus.args("ocean", false));
    let theirs = i.handshake_in.receive(T).expect("the ocean's handshake");
    let Body::Handshake(hs) = theirs.body else {
        panic!("not a handshake")
    };
    let grid: Grid = hs.grid.clone().unwrap();
    let expected = expected(&grid);
    let mine = Handshake {
        provides: catalogue::fields_of(Direction::IceToOcean)
            .map(FieldSpec::of)
            .collect(),
        needs: vec![],
        grid: Some(grid.clone()),
        ..hs.clone()
    };
    for p in [&mut i.handshake_out, &mut i.data_out, &mut i.control_out] {
        p.wait_for_subscribers(1, T).unwrap();
    }
    i.handshake_out
        .publish(&i.msg(0, hs.start_time_s, Body::Handshake(mine)))
        .unwrap();
    let forcing = i.data_in.receive(T).expect("the forcing of step 0");
    let (time, on) = match fault {
        Fault::Time => (forcing.header.model_time_s + 1.0, grid),
        Fault::Grid => (forcing.header.model_time_s, taller(&grid)),
        Fault::Step => unreachable!("the ocean's step check has its own tests"),
    };
    i.data_out
        .publish(&i.msg(0, time, Body::IceToOcean(feedback_on(&on))))
        .unwrap();
    let t0 = Instant::now();
    let reason = i.abort_reason();
    assert!(
        reason.contains(&expected),
        "{fault:?}: Abort reason: {reason}\nexpected: {expected}"
    );
    drop(i);
    let (text, _) = exit_after(
        &mut ocean,
        t0,
        DETECT_BOUND,
        "ocean after the faulty feedback",
    );
    assert!(text.contains(&expected), "{fault:?}: {text}");
}

pub fn feedback_at_the_wrong_model_time_is_rejected(backend: Backend) {
    ocean_rejects_feedback(backend, Fault::Time, &|_| late_by_a_second());
}

pub fn feedback_on_another_grid_is_rejected(backend: Backend) {
    ocean_rejects_feedback(backend, Fault::Grid, &|g| {
        format!(
            "expected fields on the handshake's grid {}, received {}",
            describe_grid(g),
            describe_grid(&taller(g))
        )
    });
}

/// A second ice of a run whose ice is alive is refused at once with "run id in use".
pub fn second_ice_of_a_live_run_is_refused(backend: Backend) {
    let bus = Bus::new(backend, "in-use");
    let mut first = spawn(&bus.ice_args(true, 0));
    first.wait_line("waiting for the handshake", T);
    let mut second = spawn(&bus.ice_args(false, 1));
    let t0 = Instant::now();
    let (text, dt) = exit_after(&mut second, t0, T, "second ice");
    assert!(
        text.contains(&format!("run id {:?} is in use", bus.run)),
        "{text}"
    );
    if backend == Backend::Iceoryx2 {
        assert!(text.contains(&format!("(pid {})", first.id())), "{text}");
    }
    assert!(
        first.exit_within(Duration::from_millis(200)).is_none(),
        "the first ice must keep running"
    );
    eprintln!("{backend:?}: second ice refused after {dt:?}");
}

macro_rules! bus_faults {
    ($name:ident, $backend:expr) => {
        mod $name {
            use super::*;
            #[test]
            fn killed_ocean_is_reported_by_the_ice() {
                super::killed_ocean_is_reported_by_the_ice($backend)
            }
            #[test]
            fn killed_ice_is_reported_by_the_ocean() {
                super::killed_ice_is_reported_by_the_ocean($backend)
            }
            #[test]
            fn rejected_message_aborts_the_ocean() {
                super::rejected_message_aborts_the_ocean($backend)
            }
            #[test]
            fn forcing_of_the_wrong_step_is_rejected() {
                super::forcing_of_the_wrong_step_is_rejected($backend)
            }
            #[test]
            fn forcing_at_the_wrong_model_time_is_rejected() {
                super::forcing_at_the_wrong_model_time_is_rejected($backend)
            }
            #[test]
            fn forcing_on_another_grid_is_rejected() {
                super::forcing_on_another_grid_is_rejected($backend)
            }
            #[test]
            fn feedback_at_the_wrong_model_time_is_rejected() {
                super::feedback_at_the_wrong_model_time_is_rejected($backend)
            }
            #[test]
            fn feedback_on_another_grid_is_rejected() {
                super::feedback_on_another_grid_is_rejected($backend)
            }
            #[test]
            fn second_ice_of_a_live_run_is_refused() {
                super::second_ice_of_a_live_run_is_refused($backend)
            }
        }
    };
}

bus_faults!(iceoryx2, Backend::Iceoryx2);
bus_faults!(zenoh, Backend::Zenoh);

/// iceoryx2: processes SIGKILLed during start-up (while they create their services and ports)
/// leave node directories with unfinished files that iceoryx2's own cleanup never removed (every
/// later start logged failed cleanups for ever). A fresh start now reports no failed cleanup,
/// removes every stale node, and does not take the dead ice of its run id for a live one.
#[test]
fn iceoryx2_fresh_start_cleans_nodes_killed_during_start_up() {
    let run = unique_run_id("startup-kill");
    let log = ("RUST_LOG", "info,interfaces::transport::iox=debug");
    let scene = scene_path();
    let out_base = std::env::temp_dir().join(format!("{run}-out"));
    let mut k = 0;
    let mut start = |timeout: &str| {
        k += 1;
        let out = out_base.join(k.to_string());
        let args = [
            "ice",
            "--scene",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--transport",
            "iceoryx2",
            "--run-id",
            &run,
            "--timeout",
            timeout,
        ];
        Proc::spawn_env(SEAICE, &args, &[log]).expect("spawn seaice")
    };
    const MARK: &str = "created iceoryx2 node ";
    let mut ids = Vec::new();
    for k in 0..8 {
        let mut p = start("30");
        let line = p.wait_line(MARK, T);
        let tail = &line[line.find(MARK).unwrap() + MARK.len()..];
        ids.push(
            tail.chars()
                .take_while(char::is_ascii_digit)
                .collect::<String>(),
        );
        // Into the creation of the services and ports (each file written with an fsync).
        std::thread::sleep(Duration::from_millis(2 * k));
        p.kill();
    }
    let mut fresh = start("1");
    let (status, out) = fresh.wait_exit(T);
    let text = out.join("\n");
    assert!(!status.success(), "{text}");
    assert!(
        !text.contains("is in use"),
        "a dead node taken for a live one:\n{text}"
    );
    assert!(
        text.contains(&format!(
            "nothing from the ocean on seaice/{run}/ocean/handshake"
        )),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&out_base);
    for line in out.iter().filter(|l| l.contains("dead iceoryx2 nodes:")) {
        assert!(
            line.ends_with(" 0 failed"),
            "failed cleanups: {line}\n{text}"
        );
    }
    let dir = interfaces::transport::iox::node_directory();
    let left: Vec<&String> = ids.iter().filter(|id| dir.join(id).exists()).collect();
    assert!(
        left.is_empty(),
        "stale node directories remain in {}: {left:?}\n{text}",
        dir.display()
    );
}
