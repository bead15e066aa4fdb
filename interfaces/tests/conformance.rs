//! The transport conformance suite: written once, instantiated for every backend at the bottom.
//!
//! What each test checks is the contract in `interfaces::transport`: ordering, no loss at
//! coupling cadence, messages of 16 MB and more, receive timeouts, isolation of runs, detection
//! of a peer killed with SIGKILL in bounded time, and a clean start after a killed process.

mod common;

use std::time::{Duration, Instant};

use common::{Harness, Peer, assert_bits_equal, unique_run, wait_peer_state};
use interfaces::{
    Backend, Body, ComponentName, Control, Direction, Message, PeerState, RunId, Stream, Topic,
    TransportError, codec, testkit,
};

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
pub fn ordering_without_loss(backend: Backend) {
    let h = Harness::new(backend);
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
pub fn large_messages(backend: Backend) {
    let h = Harness::new(backend);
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
pub fn receive_times_out(backend: Backend) {
    let h = Harness::new(backend);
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
pub fn runs_are_isolated(backend: Backend) {
    let h = Harness::new(backend);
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
pub fn killed_peer_is_reported(backend: Backend) {
    let h = Harness::new(backend);
    let run = unique_run("kill");
    let victim = ComponentName::new("victim").unwrap();
    let mut t = h.hub(&run, "ice");
    assert_eq!(t.peer_state(&victim).unwrap(), PeerState::Unknown);
    let dt = if backend == Backend::InProcess {
        let v = h.spoke(&run, "victim");
        wait_peer_state(t.as_mut(), &victim, PeerState::Alive, T);
        drop(v);
        wait_peer_state(t.as_mut(), &victim, PeerState::Gone, DEATH_BOUND)
    } else {
        let mut args = vec!["hold".to_owned()];
        args.extend(h.peer_args(false));
        args.extend([
            "--run".into(),
            run.to_string(),
            "--name".into(),
            "victim".into(),
        ]);
        let mut peer = Peer::spawn(&args);
        assert_eq!(peer.line(T), "ready");
        wait_peer_state(t.as_mut(), &victim, PeerState::Alive, T);
        peer.kill();
        wait_peer_state(t.as_mut(), &victim, PeerState::Gone, DEATH_BOUND)
    };
    eprintln!("{backend:?}: killed peer reported gone after {dt:?}");
}

/// A process killed while publishing leaves nothing that breaks the next run with the same run
/// id, component names and topics (for zenoh the killed process held the listening port).
pub fn clean_start_after_kill(backend: Backend) {
    let h = Harness::new(backend);
    let run = unique_run("restart");
    if backend == Backend::InProcess {
        let mut v = h.hub(&run, "victim");
        let mut p = v.publisher(&to_ice(&run, "victim")).unwrap();
        p.publish(&ocean(&run, "victim", 8, 8, 1, 0, 0)).unwrap();
        drop(p);
        drop(v);
    } else {
        let mut args = vec!["hold".to_owned()];
        args.extend(h.peer_args(true));
        args.extend([
            "--run".into(),
            run.to_string(),
            "--name".into(),
            "victim".into(),
        ]);
        let mut peer = Peer::spawn(&args);
        assert_eq!(peer.line(T), "ready");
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
pub fn invalid_messages_are_refused(backend: Backend) {
    let h = Harness::new(backend);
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
    let _ = Direction::OceanToIce;
}

macro_rules! conformance {
    ($name:ident, $backend:expr) => {
        mod $name {
            use super::*;
            #[test]
            fn ordering_without_loss() {
                super::ordering_without_loss($backend)
            }
            #[test]
            fn large_messages() {
                super::large_messages($backend)
            }
            #[test]
            fn receive_times_out() {
                super::receive_times_out($backend)
            }
            #[test]
            fn runs_are_isolated() {
                super::runs_are_isolated($backend)
            }
            #[test]
            fn killed_peer_is_reported() {
                super::killed_peer_is_reported($backend)
            }
            #[test]
            fn clean_start_after_kill() {
                super::clean_start_after_kill($backend)
            }
            #[test]
            fn invalid_messages_are_refused() {
                super::invalid_messages_are_refused($backend)
            }
        }
    };
}

conformance!(inproc, Backend::InProcess);
conformance!(iceoryx2, Backend::Iceoryx2);
conformance!(zenoh, Backend::Zenoh);
