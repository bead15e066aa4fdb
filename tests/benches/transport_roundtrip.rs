//! Round-trip latency and throughput of each transport backend, encode and decode included,
//! against a `memcpy` of the same bytes measured in the same run.
//!
//! A round trip: this process encodes and publishes an ocean message with one field of the given
//! payload size; a `bus-peer echo` process (a separate OS process; for the in-process backend a
//! thread) receives and decodes it, re-encodes it under its own name and publishes it back; this
//! process receives and decodes it. So a round trip moves the payload twice and runs two encodes
//! and two decodes. The floor is two `memcpy`s of the payload (there and back). The "borrowed
//! views" rows decode into a [`interfaces::MessageView`] of the received bytes (the
//! shared-memory sample for iceoryx2) instead of an owned message, and the echo forwards the
//! view.
//!
//! Run: `cargo bench -p seaice-tests --bench transport_roundtrip` (add `-- --quick` for fewer
//! iterations). Prints a Markdown table.

use std::path::Path;
use std::time::{Duration, Instant};

use interfaces::transport::{self, TransportConfig, zenoh::ZenohConfig};
use interfaces::{Backend, ComponentName, Message, RunId, Stream, Topic, codec};
use seaice_tests::bus::{Peer, free_port};
use seaice_tests::testkit;

const T: Duration = Duration::from_secs(60);

struct Size {
    label: &'static str,
    nx: u32,
    ny: u32,
    iters: usize,
}

const SIZES: [Size; 4] = [
    Size {
        label: "8 B",
        nx: 1,
        ny: 1,
        iters: 3000,
    },
    Size {
        label: "80 KB",
        nx: 100,
        ny: 100,
        iters: 1000,
    },
    Size {
        label: "1 MB",
        nx: 512,
        ny: 256,
        iters: 200,
    },
    Size {
        label: "8 MB",
        nx: 1024,
        ny: 1024,
        iters: 60,
    },
];

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn p90(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[(v.len() * 9) / 10]
}

fn message(run: &RunId, s: &Size, step: u64) -> Message {
    testkit::ocean_message(run, &testkit::cartesian_grid(s.nx, s.ny), 1, step, 5)
}

fn memcpy_seconds(bytes: usize, iters: usize) -> f64 {
    let src = vec![1u8; bytes];
    let mut dst = vec![0u8; bytes];
    let mut t = Vec::with_capacity(iters);
    for _ in 0..iters.max(20) {
        let t0 = Instant::now();
        dst.copy_from_slice(std::hint::black_box(&src));
        std::hint::black_box(&mut dst);
        t.push(t0.elapsed().as_secs_f64());
    }
    median(&mut t)
}

/// Median seconds of: bincode's encode (validate, then write), the transports' writer (check
/// while copying), the owned decode (copy, then check) and the view decode (check in place).
fn codec_seconds(msg: &Message, iters: usize) -> [f64; 4] {
    use codec::Encode;
    let bytes = codec::encode_to_vec(msg).unwrap();
    let mut buf = vec![0u8; bytes.len()];
    let mut uninit: Vec<u8> = Vec::with_capacity(bytes.len());
    let mut t: [Vec<f64>; 4] = Default::default();
    for _ in 0..iters.max(20) {
        let t0 = Instant::now();
        codec::encode_into(msg, &mut buf).unwrap();
        t[0].push(t0.elapsed().as_secs_f64());
        let t0 = Instant::now();
        let len = msg.structure_len().unwrap();
        let n = msg
            .write_checked_into(
                &mut uninit.spare_capacity_mut()[..len],
                codec::Values::Checked,
            )
            .unwrap();
        std::hint::black_box(n);
        t[1].push(t0.elapsed().as_secs_f64());
        let t0 = Instant::now();
        std::hint::black_box(codec::decode(&bytes).unwrap());
        t[2].push(t0.elapsed().as_secs_f64());
        let t0 = Instant::now();
        std::hint::black_box(interfaces::view::decode_view(&bytes).unwrap());
        t[3].push(t0.elapsed().as_secs_f64());
    }
    t.map(|mut v| median(&mut v))
}

/// Measures round trips; returns per-iteration seconds.
fn round_trips(
    backend: Backend,
    spin: Duration,
    values: codec::Values,
    views: bool,
    s: &Size,
    warm: usize,
) -> Vec<f64> {
    let run = RunId::new(format!(
        "bench-{}-{}-{}",
        backend.as_str(),
        s.nx,
        std::process::id()
    ))
    .unwrap();
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut cfg = TransportConfig::new(backend, run.clone(), ComponentName::ocean());
    cfg.zenoh = ZenohConfig::hub(&endpoint);
    cfg.receive_spin = spin;
    cfg.send_values = values;
    let mut me = transport::open(&cfg).unwrap();
    let mut publisher = me
        .publisher(&Topic::new(&run, &ComponentName::ocean(), Stream::ToIce))
        .unwrap();
    let echo = ComponentName::new("echo").unwrap();
    let mut back = me
        .subscriber(&Topic::new(&run, &echo, Stream::ToIce))
        .unwrap();
    let total = warm + s.iters;

    let mut _guard = None;
    let mut thread = None;
    if backend == Backend::InProcess {
        let run2 = run.clone();
        thread = Some(std::thread::spawn(move || {
            let mut cfg = TransportConfig::new(
                Backend::InProcess,
                run2.clone(),
                ComponentName::new("echo").unwrap(),
            );
            cfg.receive_spin = spin;
            cfg.send_values = values;
            let mut t = transport::open(&cfg).unwrap();
            let mut sub = t
                .subscriber(&Topic::new(&run2, &ComponentName::ocean(), Stream::ToIce))
                .unwrap();
            let echo = ComponentName::new("echo").unwrap();
            let mut p = t
                .publisher(&Topic::new(&run2, &echo, Stream::ToIce))
                .unwrap();
            p.wait_for_subscribers(1, T).unwrap();
            for _ in 0..total {
                let mut m = sub.receive(T).unwrap();
                m.header.producer = echo.clone();
                p.publish(&m).unwrap();
            }
        }));
    } else {
        let mut args: Vec<String> = [
            "echo",
            "--backend",
            backend.as_str(),
            "--run",
            run.as_str(),
            "--name",
            "echo",
            "--from",
            "ocean",
            "--quiet",
        ]
        .map(String::from)
        .to_vec();
        args.extend(["--count".into(), total.to_string()]);
        args.extend(["--spin-us".into(), spin.as_micros().to_string()]);
        if backend == Backend::Zenoh {
            args.extend(["--connect".into(), endpoint.clone()]);
        }
        if values == codec::Values::LeftToReceiver {
            args.push("--values-at-receiver".into());
        }
        if views {
            args.push("--view".into());
        }
        let peer = Peer::spawn(Path::new(env!("CARGO_BIN_EXE_bus-peer")), &args);
        assert_eq!(peer.line(T), "ready");
        _guard = Some(peer);
    }
    publisher.wait_for_subscribers(1, T).unwrap();
    let msgs: Vec<Message> = (0..2).map(|k| message(&run, s, k)).collect();
    let mut times = Vec::with_capacity(s.iters);
    for i in 0..total {
        let m = &msgs[i % 2];
        let t0 = Instant::now();
        publisher.publish(m).unwrap();
        let step = if views {
            let mut step = None;
            back.receive_view(T, &mut |v| step = Some(v.header.step))
                .unwrap();
            step
        } else {
            Some(back.receive(T).unwrap().header.step)
        };
        let dt = t0.elapsed().as_secs_f64();
        assert_eq!(step, Some(m.header.step));
        if i >= warm {
            times.push(dt);
        }
    }
    if let Some(t) = thread {
        t.join().unwrap();
    }
    times
}

fn fmt_time(s: f64) -> String {
    if s < 1e-3 {
        format!("{:.1} µs", s * 1e6)
    } else {
        format!("{:.2} ms", s * 1e3)
    }
}

fn main() {
    interfaces::alloc::keep_freed_memory();
    let quick = std::env::args().any(|a| a == "--quick");
    // Only the codec table (no transports): TRANSPORT_BENCH_CODEC_ONLY=1.
    let codec_only = std::env::var_os("TRANSPORT_BENCH_CODEC_ONLY").is_some();
    println!(
        "| backend | payload | round trip (median) | p90 | throughput (2×payload / RTT) | 2×memcpy floor | RTT / floor |"
    );
    println!("|---|---|---|---|---|---|---|");
    let mut codec_rows = Vec::new();
    for s in &SIZES {
        let s = Size {
            iters: if quick { s.iters / 10 + 5 } else { s.iters },
            ..*s
        };
        let payload = s.nx as usize * s.ny as usize * 8;
        let floor = 2.0 * memcpy_seconds(payload, s.iters * 5);
        let run = RunId::new("bench").unwrap();
        let times = codec_seconds(&message(&run, &s, 0), s.iters);
        codec_rows.push((s.label, times, floor / 2.0));
        let spin = interfaces::transport::DEFAULT_RECEIVE_SPIN;
        let (both, recv) = (codec::Values::Checked, codec::Values::LeftToReceiver);
        let rows: [(Backend, Duration, codec::Values, bool, &str); 8] = [
            (Backend::InProcess, spin, both, false, "inproc"),
            (Backend::Iceoryx2, spin, both, false, "iceoryx2"),
            (
                Backend::Iceoryx2,
                spin,
                recv,
                false,
                "iceoryx2, values checked at the receiver only",
            ),
            (
                Backend::Iceoryx2,
                spin,
                both,
                true,
                "iceoryx2, borrowed views",
            ),
            (
                Backend::Iceoryx2,
                Duration::ZERO,
                both,
                false,
                "iceoryx2, event only",
            ),
            (Backend::Zenoh, spin, both, false, "zenoh"),
            (
                Backend::Zenoh,
                spin,
                recv,
                false,
                "zenoh, values checked at the receiver only",
            ),
            (Backend::Zenoh, spin, both, true, "zenoh, borrowed views"),
        ];
        for (backend, spin, values, views, label) in rows {
            if codec_only {
                break;
            }
            let mut t = round_trips(backend, spin, values, views, &s, (s.iters / 10).max(5));
            let med = median(&mut t);
            let p = p90(&mut t);
            println!(
                "| {} | {} | {} | {} | {:.2} GB/s | {} | {:.1}× |",
                label,
                s.label,
                fmt_time(med),
                fmt_time(p),
                2.0 * payload as f64 / med / 1e9,
                fmt_time(floor),
                med / floor
            );
        }
    }
    println!();
    println!(
        "| payload | encode, bincode (validate, then write) | encode, transports' writer (check while copying) | decode, owned (copy, then check) | decode, view (check in place) | memcpy |"
    );
    println!("|---|---|---|---|---|---|");
    for (label, [e, w, d, v], m) in codec_rows {
        println!(
            "| {label} | {} | {} | {} | {} | {} |",
            fmt_time(e),
            fmt_time(w),
            fmt_time(d),
            fmt_time(v),
            fmt_time(m)
        );
    }
}
