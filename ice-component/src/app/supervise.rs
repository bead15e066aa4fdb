//! The supervisor of `seaice run`: starts each role as its own OS process (this executable with
//! the role's subcommand), watches them, and never leaves one behind:
//!
//! - a child that fails or dies stops the run: the others get SIGTERM, a grace period to clean
//!   up (iceoryx2 resources, Abort to their peers), then SIGKILL;
//! - SIGINT/SIGTERM to the supervisor (as a scheduler sends) are forwarded the same way, and
//!   the supervisor waits for its children before it exits;
//! - every child asks the kernel for SIGTERM when the supervisor dies (`PR_SET_PDEATHSIG`), so a
//!   SIGKILLed supervisor leaves no orphan either.

use std::ffi::OsString;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};

/// Time a child gets between SIGTERM and SIGKILL.
pub const GRACE: Duration = Duration::from_secs(10);

/// One supervised child process; stopped (SIGTERM, grace, SIGKILL) when dropped.
#[derive(Debug)]
pub struct Supervised {
    /// Role name (ocean, atmosphere, ice, recorder).
    pub name: &'static str,
    /// Whether its failure stops the run (true, the default). The recorder is not: if it dies,
    /// the run goes on unrecorded from there, and the supervisor says so.
    pub critical: bool,
    /// A non-critical child's failure, once reported.
    reported: bool,
    child: Child,
    status: Option<ExitStatus>,
}

impl Supervised {
    /// Starts `exe args…` as role `name`; the child gets SIGTERM if this process dies.
    pub fn spawn(name: &'static str, exe: &Path, args: &[OsString]) -> Result<Self> {
        let parent = std::process::id() as libc::pid_t;
        let mut cmd = Command::new(exe);
        cmd.args(args);
        // SAFETY: the closure runs in the forked child before exec and calls only
        // async-signal-safe functions (prctl, getppid, _exit).
        unsafe {
            cmd.pre_exec(move || {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                // The parent may have died between fork and prctl: then no signal would come.
                if libc::getppid() != parent {
                    libc::_exit(1);
                }
                Ok(())
            });
        }
        let child = cmd
            .spawn()
            .with_context(|| format!("starting the {name} process"))?;
        Ok(Self {
            name,
            critical: true,
            reported: false,
            child,
            status: None,
        })
    }

    /// Process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// The exit status once the child has ended (reaped), without waiting.
    pub fn poll(&mut self) -> Result<Option<ExitStatus>> {
        if self.status.is_none() {
            self.status = self.child.try_wait()?;
        }
        Ok(self.status)
    }

    fn signal(&self, sig: libc::c_int) {
        // SAFETY: kill(2) with a pid we own (not yet reaped, so it cannot have been reused).
        unsafe {
            libc::kill(self.child.id() as libc::pid_t, sig);
        }
    }
}

/// SIGTERM to every running child, up to [`GRACE`] for them to exit, then SIGKILL; every child
/// is reaped before this returns.
pub fn stop_all(procs: &mut [Supervised]) {
    for p in procs.iter_mut() {
        if matches!(p.poll(), Ok(None)) {
            p.signal(libc::SIGTERM);
        }
    }
    let deadline = Instant::now() + GRACE;
    while Instant::now() < deadline && procs.iter_mut().any(|p| matches!(p.poll(), Ok(None))) {
        std::thread::sleep(Duration::from_millis(10));
    }
    for p in procs.iter_mut() {
        if matches!(p.poll(), Ok(None)) {
            tracing::warn!(
                role = p.name,
                "did not stop within {GRACE:?} of SIGTERM; killed"
            );
            let _ = p.child.kill();
            p.status = p.child.wait().ok();
        }
    }
}

impl Drop for Supervised {
    fn drop(&mut self) {
        if matches!(self.poll(), Ok(None)) {
            stop_all(std::slice::from_mut(self));
        }
    }
}

/// Watches `procs` until all succeed (Ok), one fails or dies (the others are stopped; an error
/// naming it), the supervisor is asked to stop (SIGINT/SIGTERM: forwarded; an error), or
/// `limit` passes.
pub fn watch(procs: &mut [Supervised], limit: Duration) -> Result<()> {
    interfaces::signals::install();
    let t0 = Instant::now();
    loop {
        let mut running = 0;
        for k in 0..procs.len() {
            match procs[k].poll()? {
                None => running += 1,
                Some(status) if status.success() => {}
                Some(status) if !procs[k].critical => {
                    if !procs[k].reported {
                        procs[k].reported = true;
                        eprintln!(
                            "seaice run: warning: the {} process failed ({status}); the run goes on without it",
                            procs[k].name
                        );
                    }
                }
                Some(status) => {
                    let name = procs[k].name;
                    stop_all(procs);
                    bail!("the {name} process failed ({status}); the run is stopped");
                }
            }
        }
        if running == 0 {
            return Ok(());
        }
        if interfaces::signals::termination_requested() {
            stop_all(procs);
            let names: Vec<&str> = procs.iter().map(|p| p.name).collect();
            bail!(
                "interrupted (SIGINT/SIGTERM): the {} processes were stopped",
                names.join(", ")
            );
        }
        if t0.elapsed() > limit {
            stop_all(procs);
            bail!("the run did not finish within {limit:?}; the processes were stopped");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}
