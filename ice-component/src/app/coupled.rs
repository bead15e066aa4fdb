//! How a process reaches the bus ([`BusChoice`]). The coupled run is [`super::coupled_run`],
//! its forcing roles [`super::forcing_roles`].

use std::time::Duration;

use anyhow::{Context, Result};
use std::ffi::OsString;
use std::path::PathBuf;

use interfaces::transport::{self, TlsFiles, TransportConfig, ZenohConfig};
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
    /// zenoh TLS, gossip and the insecure opt-in.
    pub security: ZenohSecurity,
    /// Longest wait for any message.
    pub timeout: Duration,
    /// A recorder subscribes to the run (`--recorded`): wait for it and stay until it leaves.
    pub recorded: bool,
}

/// zenoh settings beyond the endpoints (see [`ZenohConfig`]).
#[derive(Clone, Debug, Default)]
pub struct ZenohSecurity {
    /// TLS certificates (mutual authentication) for `tls/` endpoints.
    pub tls: Option<TlsFiles>,
    /// Plain TCP off loopback allowed.
    pub insecure: bool,
    /// Gossip scouting on.
    pub gossip: bool,
    /// A zenoh configuration file to start from (access control).
    pub config_file: Option<PathBuf>,
}

impl ZenohSecurity {
    /// The command-line flags that give these settings to a child process.
    pub fn flags(&self) -> Vec<OsString> {
        let mut v: Vec<OsString> = Vec::new();
        if let Some(t) = &self.tls {
            for (flag, p) in [
                ("--tls-ca", &t.ca),
                ("--tls-cert", &t.cert),
                ("--tls-key", &t.key),
            ] {
                v.extend([flag.into(), p.as_os_str().to_owned()]);
            }
        }
        if self.insecure {
            v.push("--insecure".into());
        }
        if self.gossip {
            v.push("--gossip".into());
        }
        if let Some(p) = &self.config_file {
            v.extend(["--zenoh-config".into(), p.as_os_str().to_owned()]);
        }
        v
    }
}

impl BusChoice {
    /// The zenoh settings of this choice.
    pub fn zenoh(&self) -> ZenohConfig {
        let mut z = ZenohConfig::from_endpoints(&self.listen, &self.connect);
        z.tls = self.security.tls.clone();
        z.insecure = self.security.insecure;
        z.gossip = self.security.gossip;
        z.config_file = self.security.config_file.clone();
        z.connect_timeout = self.timeout;
        z
    }

    /// The endpoint the ice listens on when the launcher starts the roles over zenoh: the
    /// first `--listen`, else a free loopback port (`tls/` when certificates are given).
    pub fn zenoh_hub(&self) -> Result<String> {
        Ok(match self.listen.first() {
            Some(e) => e.clone(),
            None => format!(
                "{}/127.0.0.1:{}",
                if self.security.tls.is_some() {
                    "tls"
                } else {
                    "tcp"
                },
                super::coupled_run::free_port()?
            ),
        })
    }

    /// Opens this choice's transport as `component`. A zenoh transport prints the endpoints it
    /// listens on (`listening: tcp/127.0.0.1:40123`, one line each on stdout), for an outside
    /// model to connect to.
    pub fn open(&self, component: ComponentName) -> Result<Box<dyn transport::Transport>> {
        let mut cfg = TransportConfig::new(self.transport, self.run.clone(), component.clone());
        cfg.zenoh = self.zenoh();
        let t = transport::open(&cfg).context("opening the transport")?;
        for e in t.endpoints() {
            println!("listening: {e} (zenoh; {component} of run {})", self.run);
        }
        use std::io::Write as _;
        let _ = std::io::stdout().flush();
        Ok(t)
    }
}
