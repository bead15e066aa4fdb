//! Two real OS processes exchange a realistic coupling-step set of fields — the 6 ocean fields
//! on the 600 × 480 Bohai grid (2.3 MB each way) — over iceoryx2 and over zenoh. The peer
//! (`bus-peer echo`) prints a hash of every field it received and sends the message back; both
//! legs must be bit-identical.

use std::time::Duration;

use interfaces::{Backend, ComponentName, Stream, Topic};
use seaice_tests::bus::{Harness, assert_bits_equal, unique_run};
use seaice_tests::testkit;

const T: Duration = Duration::from_secs(30);
const STEPS: u64 = 5;

/// Arguments of `bus-peer echo` named "echo", echoing `count` messages of "ocean" in `run`.
fn echo_args(h: &Harness, hub: bool, run: &str, count: u64, timeout_s: u64) -> Vec<String> {
    let mut args = vec!["echo".to_owned()];
    args.extend(h.peer_args(hub));
    for a in ["--run", run, "--name", "echo", "--from", "ocean"] {
        args.push(a.to_owned());
    }
    args.extend([
        "--count".to_owned(),
        count.to_string(),
        "--timeout".to_owned(),
        timeout_s.to_string(),
    ]);
    args
}

fn exchange(backend: Backend) {
    let h = Harness::new(backend, env!("CARGO_BIN_EXE_bus-peer"));
    let run = unique_run("xproc");
    let grid = testkit::bohai_grid();
    let mut me = h.hub(&run, "ocean");
    let mut publisher = me
        .publisher(&Topic::new(&run, &ComponentName::ocean(), Stream::ToIce))
        .unwrap();
    let echo = ComponentName::new("echo").unwrap();
    let mut back = me
        .subscriber(&Topic::new(&run, &echo, Stream::ToIce))
        .unwrap();

    let args = echo_args(&h, false, run.as_str(), STEPS, 30);
    let mut peer = h.peer(&args);
    assert_eq!(peer.line(T), "ready");
    publisher.wait_for_subscribers(1, T).unwrap();

    for step in 0..STEPS {
        let sent = testkit::ocean_message(&run, &grid, 6, step, 42);
        publisher.publish(&sent).unwrap();

        // Leg 1: what the other process received, by hash of each field's bits.
        let line = peer.line(T);
        let (_, set) = sent.body.field_set().unwrap();
        let expected = std::iter::once(format!("recv {step}"))
            .chain(
                set.fields
                    .iter()
                    .map(|f| format!("{}={:016x}", f.name, testkit::data_hash(&f.data))),
            )
            .collect::<Vec<_>>()
            .join(" ");
        assert_eq!(line, expected, "payload changed on the way out");

        // Leg 2: the echo, compared bit for bit.
        let got = back.receive(T).unwrap();
        assert_eq!(got.header.producer, echo);
        assert_eq!(got.header.step, step);
        assert_eq!(
            got.header.model_time_s.to_bits(),
            sent.header.model_time_s.to_bits()
        );
        let mut expected = sent.clone();
        expected.header.producer = echo.clone();
        assert_bits_equal(&got, &expected);
        assert_eq!(
            got.body.field_set().unwrap().1.fields[0].data.len(),
            600 * 480
        );
    }
    peer.wait_success(T);
}

#[test]
fn iceoryx2_two_processes_bit_identical() {
    exchange(Backend::Iceoryx2);
}

#[test]
fn zenoh_two_processes_bit_identical() {
    exchange(Backend::Zenoh);
}

/// SIGTERM and SIGINT reach a process blocked in a receive: it stops within a bounded time with
/// the `Interrupted` error, instead of dying mid-message or hanging.
fn termination_interrupts_a_blocked_receive(backend: Backend, signal: i32) {
    use std::io::Read;
    let h = Harness::new(backend, env!("CARGO_BIN_EXE_bus-peer"));
    let run = unique_run("signal");
    let args = echo_args(&h, true, run.as_str(), 1, 60);
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_bus-peer"))
        .args(&args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Wait for "ready": the peer is now waiting for a subscriber of its echo topic.
    let mut out = child.stdout.take().unwrap();
    let mut buf = [0u8; 6];
    out.read_exact(&mut buf).unwrap();
    assert_eq!(&buf, b"ready\n");
    std::thread::sleep(Duration::from_millis(300));
    // SAFETY: sending a signal to our own child process.
    assert_eq!(unsafe { libc::kill(child.id() as i32, signal) }, 0);
    let t0 = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "no exit 5 s after the signal"
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(!status.success());
    assert!(
        status.code().is_some(),
        "killed by the signal instead of handling it: {status}"
    );
    assert!(
        err.contains("interrupted by a termination request"),
        "{err}"
    );
}

#[test]
fn iceoryx2_sigterm_interrupts() {
    termination_interrupts_a_blocked_receive(Backend::Iceoryx2, libc::SIGTERM);
}

#[test]
fn zenoh_sigint_interrupts() {
    termination_interrupts_a_blocked_receive(Backend::Zenoh, libc::SIGINT);
}
