//! The transport conformance suite, written once for any backend: the contract of
//! `interfaces::transport` (ordering without loss at any cadence, messages of 16 MB and more,
//! receive timeouts, isolation of runs, a peer killed with SIGKILL reported gone in bounded time,
//! a clean start after a killed process, nothing invalid leaving a publisher).
//!
//! A backend passes it by implementing [`ConformanceHarness`] (how to open two transports that
//! reach each other, and how to start another process that holds a component until killed) and
//! instantiating the suite in a test file:
//!
//! ```ignore
//! seaice_tests::conformance_suite!(my_backend, MyHarness::new());
//! ```
//!
//! `tests/tests/conformance.rs` does so for the in-process, iceoryx2 and zenoh backends.

use std::time::{Duration, Instant};

use interfaces::{
    Body, ComponentName, Control, Message, PeerState, RunId, Stream, Topic, Transport,
    TransportError, codec,
};

use crate::bus::{assert_bits_equal, unique_run, wait_peer_state};
use crate::testkit;

/// A process (or anything) the suite kills to test death detection.
pub trait Killable {
    /// Kills it at once (SIGKILL for a process) and reaps it.
    fn kill(&mut self);
}

/// What the suite needs of a backend. Each test gets a fresh harness from the constructor
/// given to [`conformance_suite!`](crate::conformance_suite).
pub trait ConformanceHarness: Clone + Send + 'static {
    /// The backend's name, for messages.
    fn name(&self) -> String;
    /// True if every transport lives in this process (nothing to kill: the suite drops a
    /// transport instead).
    fn in_process(&self) -> bool;
    /// A transport that others reach (for network backends: it listens). Opened first.
    fn hub(&self, run: &RunId, component: &str) -> Box<dyn Transport>;
    /// A transport that reaches the hub.
    fn spoke(&self, run: &RunId, component: &str) -> Box<dyn Transport>;
    /// Starts another OS process that is `component` of `run` (the hub if `hub`), alive and
    /// publishing ocean messages on its `to-ice` topic until killed; returns once it is alive.
    /// Never called when [`ConformanceHarness::in_process`].
    fn spawn_holder(&self, run: &RunId, component: &str, hub: bool) -> Box<dyn Killable>;
}

/// Instantiates every test of the suite in a module `$name`, each with the harness `$make`
/// (an expression evaluated once per test).
#[macro_export]
macro_rules! conformance_suite {
    ($name:ident, $make:expr) => {
        mod $name {
            #[allow(unused_imports)]
            use super::*;
            #[test]
            fn ordering_without_loss() {
                $crate::conformance::ordering_without_loss($make)
            }
            #[test]
            fn large_messages() {
                $crate::conformance::large_messages($make)
            }
            #[test]
            fn receive_times_out() {
                $crate::conformance::receive_times_out($make)
            }
            #[test]
            fn runs_are_isolated() {
                $crate::conformance::runs_are_isolated($make)
            }
            #[test]
            fn killed_peer_is_reported() {
                $crate::conformance::killed_peer_is_reported($make)
            }
            #[test]
            fn clean_start_after_kill() {
                $crate::conformance::clean_start_after_kill($make)
            }
            #[test]
            fn invalid_messages_are_refused() {
                $crate::conformance::invalid_messages_are_refused($make)
            }
        }
    };
}

const T: Duration = Duration::from_secs(20);
/// Bound within which a SIGKILLed peer must be reported gone.
const DEATH_BOUND: Duration = Duration::from_secs(5);

fn ocean(
    run: &RunId,
    producer: &str,
    nx: u32,
    ny: u32,
    fields: usize,
    step: u64,
    seed: u64,
) -> Message {
    let mut m = testkit::ocean_message(run, &testkit::cartesian_grid(nx, ny), fields, step, seed);
    m.header.producer = ComponentName::new(producer).unwrap();
    m
}

fn to_ice(run: &RunId, producer: &str) -> Topic {
    Topic::new(run, &ComponentName::new(producer).unwrap(), Stream::ToIce)
}

/// 300 messages published back to back (far faster than any coupling cadence) arrive complete
/// and in order, although the subscriber buffer holds only a few: publishers block, never drop.
pub fn ordering_without_loss<H: ConformanceHarness>(h: H) {
    let run = unique_run("order");
    let n = 300;
    let mut hub = h.hub(&run, "ice");
    let mut sub = hub.subscriber(&to_ice(&run, "ocean")).unwrap();
    let (h2, run2) = (h.clone(), run.clone());
    let sender = std::thread::spawn(move || {
        let mut t = h2.spoke(&run2, "ocean");
        let mut p = t.publisher(&to_ice(&run2, "ocean")).unwrap();
        p.wait_for_subscribers(1, T).unwrap();
        for step in 0..n {
            p.publish(&ocean(&run2, "ocean", 32, 16, 3, step, 7))
                .unwrap_or_else(|e| panic!("publish {step}: {e}"));
        }
        // Keep the transport until the receiver has everything.
        std::thread::sleep(Duration::from_millis(500));
    });
    // Let the publisher run ahead so the bounded buffers fill.
    std::thread::sleep(Duration::from_millis(200));
    for step in 0..n {
        let got = sub
            .receive(T)
            .unwrap_or_else(|e| panic!("message {step} of {n}: {e}"));
        assert_eq!(got.header.step, step, "out of order or lost");
        assert_bits_equal(&got, &ocean(&run, "ocean", 32, 16, 3, step, 7));
    }
    sender.join().unwrap();
    assert!(matches!(
        sub.receive(Duration::from_millis(200)),
        Err(TransportError::Timeout { .. })
    ));
}

/// Messages larger than 16 MB arrive bit-identical.
pub fn large_messages<H: ConformanceHarness>(h: H) {
    let run = unique_run("large");
    let mut hub = h.hub(&run, "ice");
    let mut sub = hub.subscriber(&to_ice(&run, "ocean")).unwrap();
    let (h2, run2) = (h.clone(), run.clone());
    // 1449 × 1449 points × 1 field = 16.8 MB of values; a second of 2 fields = 33.5 MB.
    let shapes = [(1449u32, 1449u32, 1usize), (1449, 1449, 2), (8, 8, 1)];
    let sender = std::thread::spawn(move || {
        let mut t = h2.spoke(&run2, "ocean");
        let mut p = t.publisher(&to_ice(&run2, "ocean")).unwrap();
        p.wait_for_subscribers(1, T).unwrap();
        for (k, (nx, ny, f)) in shapes.into_iter().enumerate() {
            p.publish(&ocean(&run2, "ocean", nx, ny, f, k as u64, 3))
                .unwrap();
        }
        std::thread::sleep(Duration::from_millis(500));
    });
    for (k, (nx, ny, f)) in shapes.into_iter().enumerate() {
        let got = sub.receive(T).unwrap();
        let want = ocean(&run, "ocean", nx, ny, f, k as u64, 3);
        if k < 2 {
            assert!(codec::encoded_len(&want).unwrap() >= 16 << 20);
        }
        assert_bits_equal(&got, &want);
    }
    sender.join().unwrap();
}

/// A receive with nothing published returns `Timeout` after about its timeout.
pub fn receive_times_out<H: ConformanceHarness>(h: H) {
    let run = unique_run("timeout");
    let mut t = h.hub(&run, "ice");
    let mut sub = t.subscriber(&to_ice(&run, "ocean")).unwrap();
    let t0 = Instant::now();
    let r = sub.receive(Duration::from_millis(300));
    let dt = t0.elapsed();
    assert!(matches!(r, Err(TransportError::Timeout { .. })), "{r:?}");
    assert!(dt >= Duration::from_millis(300), "returned early: {dt:?}");
    assert!(dt < Duration::from_secs(2), "returned late: {dt:?}");
}

/// Two runs with the same components and topics on one host (one zenoh network) never see each
/// other's messages.
pub fn runs_are_isolated<H: ConformanceHarness>(h: H) {
    let (ra, rb) = (unique_run("iso"), unique_run("iso"));
    let mut ice_a = h.hub(&ra, "ice");
    let mut ice_b = h.spoke(&rb, "ice");
    let mut sub_a = ice_a.subscriber(&to_ice(&ra, "ocean")).unwrap();
    let mut sub_b = ice_b.subscriber(&to_ice(&rb, "ocean")).unwrap();
    let mut oc_a = h.spoke(&ra, "ocean");
    let mut oc_b = h.spoke(&rb, "ocean");
    let mut pa = oc_a.publisher(&to_ice(&ra, "ocean")).unwrap();
    let mut pb = oc_b.publisher(&to_ice(&rb, "ocean")).unwrap();
    pa.wait_for_subscribers(1, T).unwrap();
    pb.wait_for_subscribers(1, T).unwrap();
    assert_eq!(
        pa.subscriber_count().unwrap(),
        1,
        "run A's publisher sees run B's subscriber"
    );
    for step in 0..3 {
        pa.publish(&ocean(&ra, "ocean", 4, 4, 1, step, 1)).unwrap();
        pb.publish(&ocean(&rb, "ocean", 4, 4, 1, step, 2)).unwrap();
    }
    for step in 0..3 {
        assert_bits_equal(
            &sub_a.receive(T).unwrap(),
            &ocean(&ra, "ocean", 4, 4, 1, step, 1),
        );
        assert_bits_equal(
            &sub_b.receive(T).unwrap(),
            &ocean(&rb, "ocean", 4, 4, 1, step, 2),
        );
    }
    let quiet = Duration::from_millis(300);
    assert!(matches!(
        sub_a.receive(quiet),
        Err(TransportError::Timeout { .. })
    ));
    assert!(matches!(
        sub_b.receive(quiet),
        Err(TransportError::Timeout { .. })
    ));
}

/// A peer killed with SIGKILL (in-process: dropped) is reported `Gone` within [`DEATH_BOUND`].
pub fn killed_peer_is_reported<H: ConformanceHarness>(h: H) {
    let run = unique_run("kill");
    let victim = ComponentName::new("victim").unwrap();
    let mut t = h.hub(&run, "ice");
    assert_eq!(t.peer_state(&victim).unwrap(), PeerState::Unknown);
    let dt = if h.in_process() {
        let v = h.spoke(&run, "victim");
        wait_peer_state(t.as_mut(), &victim, PeerState::Alive, T);
        drop(v);
        wait_peer_state(t.as_mut(), &victim, PeerState::Gone, DEATH_BOUND)
    } else {
        let mut peer = h.spawn_holder(&run, "victim", false);
        wait_peer_state(t.as_mut(), &victim, PeerState::Alive, T);
        peer.kill();
        wait_peer_state(t.as_mut(), &victim, PeerState::Gone, DEATH_BOUND)
    };
    eprintln!("{}: killed peer reported gone after {dt:?}", h.name());
}

/// A process killed while publishing leaves nothing that breaks the next run with the same run
/// id, component names and topics (for zenoh the killed process held the listening port).
pub fn clean_start_after_kill<H: ConformanceHarness>(h: H) {
    let run = unique_run("restart");
    if h.in_process() {
        let mut v = h.hub(&run, "victim");
        let mut p = v.publisher(&to_ice(&run, "victim")).unwrap();
        p.publish(&ocean(&run, "victim", 8, 8, 1, 0, 0)).unwrap();
        drop(p);
        drop(v);
    } else {
        let mut peer = h.spawn_holder(&run, "victim", true);
        std::thread::sleep(Duration::from_millis(100));
        peer.kill();
    }
    let mut ice = h.hub(&run, "ice");
    let mut sub = ice.subscriber(&to_ice(&run, "victim")).unwrap();
    let mut again = h.spoke(&run, "victim");
    let mut p = again.publisher(&to_ice(&run, "victim")).unwrap();
    p.wait_for_subscribers(1, T).unwrap();
    // Fewer messages than any backend buffers: this thread receives only afterwards.
    for step in 0..2 {
        p.publish(&ocean(&run, "victim", 64, 64, 2, step, 5))
            .unwrap();
    }
    for step in 0..2 {
        assert_bits_equal(
            &sub.receive(T).unwrap(),
            &ocean(&run, "victim", 64, 64, 2, step, 5),
        );
    }
}

/// Nothing invalid leaves a publisher: a body on the wrong stream, a message of another run or
/// producer, garbage bytes and NaN values are refused with typed errors.
pub fn invalid_messages_are_refused<H: ConformanceHarness>(h: H) {
    let run = unique_run("invalid");
    let mut t = h.hub(&run, "ocean");
    let mut p = t.publisher(&to_ice(&run, "ocean")).unwrap();
    let control = Message::new(
        &run,
        &ComponentName::ocean(),
        0,
        0.0,
        Body::Control(Control::Finish),
    );
    assert!(matches!(
        p.publish(&control),
        Err(TransportError::WrongTopic(_))
    ));
    let other_run = ocean(&unique_run("other"), "ocean", 4, 4, 1, 0, 0);
    assert!(matches!(
        p.publish(&other_run),
        Err(TransportError::WrongTopic(_))
    ));
    assert!(matches!(
        p.publish_encoded(b"SICE\x01\x00\x00\x00garbage"),
        Err(TransportError::Decode { .. })
    ));
    let mut nan = ocean(&run, "ocean", 4, 4, 1, 0, 0);
    if let Body::OceanToIce(set) = &mut nan.body {
        set.fields[0].data[5] = f64::NAN;
    }
    assert!(matches!(p.publish(&nan), Err(TransportError::Encode(_))));
}
