//! The backends of `interfaces` as the tests reach them: per-backend transports that reach each
//! other ([`Harness`], a [`ConformanceHarness`]), unique run ids, `bus-peer` processes that are
//! killed when the test ends, waits with timeouts.

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, ChildStdout, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use interfaces::transport::{self, Transport, TransportConfig, zenoh::ZenohConfig};
use interfaces::{Backend, ComponentName, PeerState, RunId};

use crate::conformance::{ConformanceHarness, Killable};

static SEQ: AtomicU32 = AtomicU32::new(0);

/// A run id unique to this test process and call.
pub fn unique_run(tag: &str) -> RunId {
    let n = SEQ.fetch_add(1, Ordering::Relaxed);
    RunId::new(format!("{tag}-{}-{n}", std::process::id())).unwrap()
}

/// A free TCP port on loopback (bound and released; good enough for tests).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Opens transports of one backend that can reach each other: for zenoh, a "hub" listens on a
/// port chosen for this harness and "spokes" connect to it. Other processes are `bus-peer`
/// (a binary of this package: its tests pass `env!("CARGO_BIN_EXE_bus-peer")`).
#[derive(Clone, Debug)]
pub struct Harness {
    /// The backend.
    pub backend: Backend,
    /// The zenoh hub's port.
    pub port: u16,
    /// The `bus-peer` executable.
    pub bus_peer: PathBuf,
}

impl Harness {
    /// A harness of `backend` with a fresh port, starting `bus_peer` for other processes.
    pub fn new(backend: Backend, bus_peer: impl Into<PathBuf>) -> Self {
        Self {
            backend,
            port: free_port(),
            bus_peer: bus_peer.into(),
        }
    }

    /// The hub's zenoh endpoint.
    pub fn endpoint(&self) -> String {
        format!("tcp/127.0.0.1:{}", self.port)
    }

    fn open(&self, run: &RunId, name: &str, zenoh: ZenohConfig) -> Box<dyn Transport> {
        let mut cfg =
            TransportConfig::new(self.backend, run.clone(), ComponentName::new(name).unwrap());
        cfg.zenoh = zenoh;
        cfg.send_timeout = Duration::from_secs(5);
        transport::open(&cfg).unwrap_or_else(|e| panic!("open {name}: {e}"))
    }

    /// The transport that listens (zenoh) — open it first.
    pub fn hub(&self, run: &RunId, name: &str) -> Box<dyn Transport> {
        self.open(run, name, ZenohConfig::hub(&self.endpoint()))
    }

    /// A transport that connects to the hub (zenoh).
    pub fn spoke(&self, run: &RunId, name: &str) -> Box<dyn Transport> {
        self.open(run, name, ZenohConfig::spoke(&self.endpoint()))
    }

    /// Command-line arguments that make a `bus-peer` process a hub or a spoke of this harness.
    pub fn peer_args(&self, hub: bool) -> Vec<String> {
        let mut v = vec!["--backend".to_owned(), self.backend.as_str().to_owned()];
        if self.backend == Backend::Zenoh {
            if hub {
                v.extend(["--listen".to_owned(), self.endpoint()]);
            } else {
                v.extend(["--connect".to_owned(), self.endpoint()]);
            }
        }
        v
    }

    /// Starts `bus-peer` with `args`.
    pub fn peer(&self, args: &[String]) -> Peer {
        Peer::spawn(&self.bus_peer, args)
    }
}

impl ConformanceHarness for Harness {
    fn name(&self) -> String {
        self.backend.as_str().to_owned()
    }
    fn in_process(&self) -> bool {
        self.backend == Backend::InProcess
    }
    fn hub(&self, run: &RunId, component: &str) -> Box<dyn Transport> {
        Harness::hub(self, run, component)
    }
    fn spoke(&self, run: &RunId, component: &str) -> Box<dyn Transport> {
        Harness::spoke(self, run, component)
    }
    fn spawn_holder(&self, run: &RunId, component: &str, hub: bool) -> Box<dyn Killable> {
        let mut args = vec!["hold".to_owned()];
        args.extend(self.peer_args(hub));
        args.extend([
            "--run".into(),
            run.to_string(),
            "--name".into(),
            component.into(),
        ]);
        let peer = self.peer(&args);
        assert_eq!(peer.line(Duration::from_secs(20)), "ready");
        Box::new(peer)
    }
}

/// A child process killed (SIGKILL) and reaped when dropped.
#[derive(Debug)]
pub struct Peer {
    /// The process.
    pub child: Child,
    lines: mpsc::Receiver<String>,
}

impl Killable for Peer {
    fn kill(&mut self) {
        Peer::kill(self);
    }
}

impl Peer {
    /// Starts the `bus-peer` executable `exe` with `args`.
    pub fn spawn(exe: &std::path::Path, args: &[String]) -> Peer {
        let mut child = Command::new(exe)
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("spawn bus-peer");
        let stdout: ChildStdout = child.stdout.take().unwrap();
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Peer { child, lines: rx }
    }

    /// The next line the peer prints, within `timeout`.
    pub fn line(&self, timeout: Duration) -> String {
        self.lines
            .recv_timeout(timeout)
            .unwrap_or_else(|e| panic!("no line from bus-peer within {timeout:?}: {e}"))
    }

    /// Kills with SIGKILL and reaps.
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    /// Waits for a normal exit within `timeout`; panics on timeout or a non-zero status.
    pub fn wait_success(&mut self, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                assert!(status.success(), "bus-peer exited with {status}");
                return;
            }
            assert!(
                Instant::now() < deadline,
                "bus-peer did not exit within {timeout:?}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        self.kill();
    }
}

/// Polls `peer_state` until it equals `want`; returns how long it took, panics after `timeout`.
pub fn wait_peer_state(
    t: &mut dyn Transport,
    peer: &ComponentName,
    want: PeerState,
    timeout: Duration,
) -> Duration {
    let t0 = Instant::now();
    loop {
        let s = t.peer_state(peer).unwrap();
        if s == want {
            return t0.elapsed();
        }
        assert!(
            t0.elapsed() < timeout,
            "peer {peer} still {s:?} (waiting for {want:?}) after {timeout:?}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Asserts that two field messages are equal bit for bit (header, grid, every value).
pub fn assert_bits_equal(a: &interfaces::Message, b: &interfaces::Message) {
    assert_eq!(a.header, b.header);
    let (_, sa) = a.body.field_set().unwrap();
    let (_, sb) = b.body.field_set().unwrap();
    assert_eq!(sa.grid, sb.grid);
    assert_eq!(sa.fields.len(), sb.fields.len());
    for (fa, fb) in sa.fields.iter().zip(&sb.fields) {
        assert_eq!(fa.name, fb.name);
        assert_eq!(fa.data.len(), fb.data.len());
        assert!(
            fa.data
                .iter()
                .zip(&fb.data)
                .all(|(x, y)| x.to_bits() == y.to_bits()),
            "field {} differs",
            fa.name
        );
    }
}
