//! Two real OS processes exchange a realistic coupling-step set of fields — the 6 ocean fields
//! on the 600 × 480 Bohai grid (2.3 MB each way) — over iceoryx2 and over zenoh. The peer
//! (`bus-peer echo`) prints a hash of every field it received and sends the message back; both
//! legs must be bit-identical.

mod common;

use std::time::Duration;

use common::{Harness, Peer, unique_run};
use interfaces::{Backend, ComponentName, Stream, Topic, testkit};

const T: Duration = Duration::from_secs(30);
const STEPS: u64 = 5;

fn exchange(backend: Backend) {
    let h = Harness::new(backend);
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

    let mut args = vec!["echo".to_owned()];
    args.extend(h.peer_args(false));
    args.extend(
        [
            "--run",
            run.as_str(),
            "--name",
            "echo",
            "--from",
            "ocean",
            "--count",
            &STEPS.to_string(),
        ]
        .map(String::from),
    );
    let mut peer = Peer::spawn(&args);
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
        let (_, gs) = got.body.field_set().unwrap();
        assert_eq!(gs.grid, set.grid);
        assert_eq!(gs.fields.len(), 6);
        for (a, b) in gs.fields.iter().zip(&set.fields) {
            assert_eq!(a.name, b.name);
            assert_eq!(a.data.len(), 600 * 480);
            assert!(
                a.data
                    .iter()
                    .zip(&b.data)
                    .all(|(x, y)| x.to_bits() == y.to_bits()),
                "field {} changed on the way back",
                a.name
            );
        }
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
