//! How a process reaches the bus ([`BusChoice`]). The coupled run is [`super::coupled_run`],
//! its forcing roles [`super::forcing_roles`].

use std::time::Duration;

use anyhow::{Context, Result};
use interfaces::transport::{self, TransportConfig, zenoh::ZenohConfig};
use interfaces::{Backend, ComponentName, RunId};

/// Default longest wait for any message, s.
pub const DEFAULT_TIMEOUT_S: f64 = 60.0;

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
    /// A recorder subscribes to the run (`--recorded`): wait for it and stay until it leaves.
    pub recorded: bool,
}

impl BusChoice {
    /// Opens this choice's transport as `component`.
    pub fn open(&self, component: ComponentName) -> Result<Box<dyn transport::Transport>> {
        let mut cfg = TransportConfig::new(self.transport, self.run.clone(), component);
        cfg.zenoh = ZenohConfig::from_endpoints(&self.listen, &self.connect);
        transport::open(&cfg).context("opening the transport")
    }
}
