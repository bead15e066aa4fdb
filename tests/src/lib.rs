//! # seaice-tests — test support, kept out of the product's libraries
//!
//! - the process harness of every end-to-end test ([`Proc`], [`unique_run_id`]): processes
//!   killed when a test ends, waits that always have a timeout, unique run ids so tests run in
//!   parallel;
//! - [`testkit`]: synthetic, deterministic coupling messages;
//! - [`conformance`]: the transport conformance suite, for any backend that implements its
//!   harness trait;
//! - [`bus`]: the backends of `interfaces` as tests reach them, and the `bus-peer` process
//!   (`src/bin/bus-peer.rs`: echo, send, hold);
//! - the contract's integration tests (`tests/`) and the transport benchmark (`benches/`).
//!
//! Cargo exposes a package's binaries only to that package's own integration tests
//! (`CARGO_BIN_EXE_<name>`), so the end-to-end tests of `seaice` live in `ice-component/tests/`
//! and those of `bus-peer` here.

pub mod bus;
pub mod conformance;
pub mod testkit;

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

static SEQ: AtomicU32 = AtomicU32::new(0);

/// A run id unique to this test process and call: `<tag>-<pid>-<n>`.
pub fn unique_run_id(tag: &str) -> String {
    format!(
        "{tag}-{}-{}",
        std::process::id(),
        SEQ.fetch_add(1, Ordering::Relaxed)
    )
}

/// A launched process whose stdout and stderr lines are collected; killed (SIGKILL) and reaped
/// when dropped.
#[derive(Debug)]
pub struct Proc {
    child: Child,
    lines: mpsc::Receiver<String>,
    seen: Vec<String>,
}

impl Proc {
    /// Starts `program` with `args`.
    pub fn spawn(program: &str, args: &[&str]) -> std::io::Result<Proc> {
        Self::spawn_env(program, args, &[])
    }

    /// Starts `program` with `args` and the environment variables `env` added.
    pub fn spawn_env(program: &str, args: &[&str], env: &[(&str, &str)]) -> std::io::Result<Proc> {
        let mut child = Command::new(program)
            .args(args)
            .envs(env.iter().copied())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()?;
        let (tx, rx) = mpsc::channel();
        for stream in [
            child
                .stdout
                .take()
                .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
            child
                .stderr
                .take()
                .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
        ]
        .into_iter()
        .flatten()
        {
            let tx = tx.clone();
            std::thread::spawn(move || {
                for line in BufReader::new(stream).lines() {
                    let Ok(line) = line else { break };
                    if tx.send(line).is_err() {
                        break;
                    }
                }
            });
        }
        Ok(Proc {
            child,
            lines: rx,
            seen: Vec::new(),
        })
    }

    /// OS process id.
    pub fn id(&self) -> u32 {
        self.child.id()
    }

    /// Waits until a line containing `needle` was printed; returns it. Panics after `timeout`.
    pub fn wait_line(&mut self, needle: &str, timeout: Duration) -> String {
        if let Some(l) = self.seen.iter().find(|l| l.contains(needle)) {
            return l.clone();
        }
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(l) => {
                    self.seen.push(l.clone());
                    if l.contains(needle) {
                        return l;
                    }
                }
                Err(_) => panic!(
                    "no line containing {needle:?} within {timeout:?}; output so far:\n{}",
                    self.seen.join("\n")
                ),
            }
        }
    }

    /// Waits for the exit within `timeout` and returns the status and the time of the exit (as
    /// seen by a 5 ms poll), or `None` after `timeout` (the process is left running).
    pub fn exit_within(&mut self, timeout: Duration) -> Option<(ExitStatus, Instant)> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Ok(Some(s)) = self.child.try_wait() {
                return Some((s, Instant::now()));
            }
            if Instant::now() >= deadline {
                return None;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Waits for the exit within `timeout` (killing the process if it does not exit) and
    /// returns the status with every line printed.
    pub fn wait_exit(&mut self, timeout: Duration) -> (ExitStatus, Vec<String>) {
        let deadline = Instant::now() + timeout;
        let status = loop {
            if let Some(s) = self.child.try_wait().expect("try_wait") {
                break s;
            }
            if Instant::now() >= deadline {
                self.kill();
                panic!(
                    "process did not exit within {timeout:?}; output:\n{}",
                    self.output().join("\n")
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        (status, self.output())
    }

    /// Every line printed so far (collects what is pending).
    pub fn output(&mut self) -> Vec<String> {
        // Give the reader threads a moment to forward the last lines after an exit.
        while let Ok(l) = self.lines.recv_timeout(Duration::from_millis(100)) {
            self.seen.push(l);
        }
        self.seen.clone()
    }

    /// SIGKILL and reap.
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn collects_lines_and_exit_status() {
        let mut p = Proc::spawn("sh", &["-c", "echo hello; echo oops >&2; exit 3"]).unwrap();
        assert_eq!(p.wait_line("hello", Duration::from_secs(10)), "hello");
        let (status, out) = p.wait_exit(Duration::from_secs(10));
        assert_eq!(status.code(), Some(3));
        assert!(out.iter().any(|l| l == "oops"));
    }

    #[test]
    fn run_ids_are_unique() {
        assert_ne!(unique_run_id("a"), unique_run_id("a"));
    }
}
