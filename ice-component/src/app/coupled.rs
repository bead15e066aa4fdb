//! How a process reaches the bus ([`BusChoice`]), and the ocean-only diagnostic roles
//! (`seaice ice` / `seaice ocean` without `--scene`: the uniform M2 ocean on the 600×480 Bohai
//! mask grid against the ice-at-rest feedback), which the bus-fault tests drive. The coupled
//! run itself is [`super::coupled_run`].

use std::time::Duration;

use anyhow::{Context, Result};
use forcing_mock::driver::{ForcingPlan, run_forcing};
use forcing_mock::ocean::{OceanParams, ocean_fields};
use interfaces::transport::{self, TransportConfig, zenoh::ZenohConfig};
use interfaces::{Backend, ComponentName, Direction, RunId};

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

/// `seaice ice` without a scene: the ocean-only diagnostic loop (ice at rest).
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

/// `seaice ocean` without a scene: the uniform M2 diagnostic ocean.
pub fn run_ocean(bus: &BusChoice, plan: &PlanChoice) -> Result<()> {
    let mut t = bus.open(ComponentName::ocean())?;
    let p = OceanParams {
        tide_phase_time_s: forcing_mock::ocean::CASE_START_S,
        ..OceanParams::default()
    };
    let grid = forcing_mock::ocean::bohai_mask_grid();
    let fp = ForcingPlan {
        provides: Direction::OceanToIce,
        feedback: Direction::IceToOcean,
        grid: grid.clone(),
        start_time_s: forcing_mock::ocean::CASE_START_S,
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
