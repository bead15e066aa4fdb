//! The coupled run without a scene (for now the analytic ocean against the ice side of the
//! coupling loop on the 600×480 Bohai grid), and each role started alone.

use std::ffi::OsString;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use forcing_mock::driver::{ForcingPlan, run_forcing};
use forcing_mock::ocean::{OceanParams, ocean_fields};
use interfaces::transport::{self, TransportConfig, zenoh::ZenohConfig};
use interfaces::{Backend, ComponentName, Direction, RunId, testkit};

use super::supervise::{Supervised, watch};
use crate::coupling::ice_loop::run_ice_loop;

/// Default longest wait for any message, s.
pub const DEFAULT_TIMEOUT_S: f64 = 60.0;
/// Default number of coupling steps.
pub const DEFAULT_STEPS: u64 = 48;
/// Default coupling interval, s.
pub const DEFAULT_INTERVAL_S: f64 = 3600.0;

/// How a process reaches the bus.
#[derive(Clone, Debug)]
pub struct BusChoice {
    /// Transport.
    pub transport: Backend,
    /// Run id.
    pub run: RunId,
    /// zenoh endpoints to listen on.
    pub listen: Vec<String>,
    /// zenoh endpoints to connect to.
    pub connect: Vec<String>,
    /// Longest wait for any message.
    pub timeout: Duration,
}

impl BusChoice {
    /// Opens this choice's transport as `component`.
    pub fn open(&self, component: ComponentName) -> Result<Box<dyn transport::Transport>> {
        let mut cfg = TransportConfig::new(self.transport, self.run.clone(), component);
        cfg.zenoh = ZenohConfig::from_endpoints(&self.listen, &self.connect);
        transport::open(&cfg).context("opening the transport")
    }
}

/// The forcing plan of the analytic ocean.
#[derive(Clone, Copy, Debug)]
pub struct PlanChoice {
    /// Coupling steps.
    pub steps: u64,
    /// Coupling interval, s.
    pub interval_s: f64,
}

fn free_port() -> Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

/// `seaice run` without a scene: ocean and ice as supervised processes.
pub fn run_coupled(bus: &BusChoice, plan: &PlanChoice) -> Result<()> {
    let exe = std::env::current_exe().context("locating the seaice executable")?;
    let common = |role: &str| -> Vec<OsString> {
        [
            role,
            "--transport",
            bus.transport.as_str(),
            "--run-id",
            bus.run.as_str(),
            "--timeout",
            &bus.timeout.as_secs_f64().to_string(),
        ]
        .iter()
        .map(OsString::from)
        .collect()
    };
    let (mut ice_args, mut ocean_args) = (common("ice"), common("ocean"));
    ocean_args.extend(
        [
            "--steps".to_owned(),
            plan.steps.to_string(),
            "--interval".into(),
            plan.interval_s.to_string(),
        ]
        .map(OsString::from),
    );
    if bus.transport == Backend::Zenoh {
        // The ice listens (on --listen if given, else a free loopback port); the ocean connects.
        let hub = match bus.listen.first() {
            Some(e) => e.clone(),
            None => format!("tcp/127.0.0.1:{}", free_port()?),
        };
        ice_args.extend(["--listen".into(), OsString::from(&hub)]);
        ocean_args.extend(["--connect".into(), OsString::from(hub)]);
    }
    eprintln!(
        "seaice run: run id {}, transport {}, {} coupling steps of {} s (ocean ⇄ ice on the 600×480 Bohai grid)",
        bus.run,
        bus.transport.as_str(),
        plan.steps,
        plan.interval_s
    );
    let t0 = Instant::now();
    let mut procs = vec![
        Supervised::spawn("ice", &exe, &ice_args)?,
        Supervised::spawn("ocean", &exe, &ocean_args)?,
    ];
    eprintln!(
        "seaice run: started {}",
        procs
            .iter()
            .map(|p| format!("{} (pid {})", p.name, p.pid()))
            .collect::<Vec<_>>()
            .join(", ")
    );
    // Every step may take up to the timeout; the whole run gets the start-up and the end on top.
    let limit = bus.timeout * 2
        + bus
            .timeout
            .saturating_mul(plan.steps.min(u32::MAX as u64) as u32);
    watch(&mut procs, limit)?;
    eprintln!(
        "seaice run: finished in {:.2} s",
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

/// `seaice ice`: the ice component alone.
pub fn run_ice(bus: &BusChoice) -> Result<()> {
    let mut t = bus.open(ComponentName::ice())?;
    let s = run_ice_loop(t.as_mut(), bus.timeout)?;
    println!(
        "ice: {} steps, {:.1} MB of forcing received, {:.2} ms per step",
        s.steps,
        s.forcing_bytes as f64 / 1e6,
        s.mean_step_s * 1e3
    );
    Ok(())
}

/// `seaice ocean`: the analytic ocean alone.
pub fn run_ocean(bus: &BusChoice, plan: &PlanChoice) -> Result<()> {
    let mut t = bus.open(ComponentName::ocean())?;
    let p = OceanParams {
        tide_phase_time_s: testkit::CASE_START_S,
        ..OceanParams::default()
    };
    let grid = testkit::bohai_grid();
    let fp = ForcingPlan {
        provides: Direction::OceanToIce,
        feedback: Direction::IceToOcean,
        grid: grid.clone(),
        start_time_s: testkit::CASE_START_S,
        interval_s: plan.interval_s,
        steps: plan.steps,
        timeout: bus.timeout,
    };
    let s = run_forcing(t.as_mut(), &fp, &mut |t_s| ocean_fields(&p, &grid, t_s))?;
    println!(
        "ocean: {} steps, feedback fingerprint {:.6e}",
        s.steps, s.feedback_fingerprint
    );
    Ok(())
}
