//! Settings of the zenoh backend, without zenoh itself (so a build without the `zenoh` feature
//! still has them in [`super::TransportConfig`]).

use std::path::PathBuf;
use std::time::Duration;

use super::TransportError;

/// Certificates of a TLS link (PEM files): zenoh's `transport_tls` with mutual authentication,
/// so that only holders of a certificate signed by `ca` can join.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TlsFiles {
    /// The certificate authority every peer's certificate must be signed by.
    pub ca: PathBuf,
    /// This process's certificate (signed by `ca`).
    pub cert: PathBuf,
    /// This process's private key.
    pub key: PathBuf,
}

/// How a process reaches a zenoh network.
///
/// - **Peer mode** when it listens (the ice: it routes for its clients); **client mode** when it
///   only connects (the forcing peers, the recorder, an outside model): everything then goes
///   through the peer it connects to, which is what lets a recorder see every component's
///   messages without gossip.
/// - Multicast scouting is always off; gossip (peers telling each other of more peers) only with
///   [`ZenohConfig::gossip`].
/// - Endpoints are `tcp/HOST:PORT` or `tls/HOST:PORT`. A TCP endpoint off the loopback
///   interface is refused unless [`ZenohConfig::insecure`]: on an open link any process that
///   reaches it can read the run and stop it with an injected `Abort`. `tls/` needs
///   [`ZenohConfig::tls`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ZenohConfig {
    /// Endpoints to listen on, e.g. `tcp/127.0.0.1:7447`; port 0 picks a free port (see
    /// [`ZenohTransport::endpoints`]). Empty with `connect` given: client mode.
    pub listen: Vec<String>,
    /// Endpoints to connect to (retried until they appear, within the connect timeout).
    pub connect: Vec<String>,
    /// Let peers tell each other of further peers (zenoh gossip scouting). Off by default: a
    /// process links only to the endpoints it is given.
    pub gossip: bool,
    /// TLS certificates for `tls/` endpoints (mutual authentication).
    pub tls: Option<TlsFiles>,
    /// Allow `tcp/` endpoints off the loopback interface (no encryption, no authentication).
    pub insecure: bool,
    /// A zenoh configuration file (JSON5) to start from, e.g. with an `access_control` section;
    /// the settings above override its mode, scouting, endpoints and TLS keys.
    pub config_file: Option<PathBuf>,
    /// How long a client keeps trying to reach its endpoints.
    pub connect_timeout: Duration,
}

impl Default for ZenohConfig {
    /// Listen on an ephemeral loopback port, connect to nobody.
    fn default() -> Self {
        Self {
            listen: vec!["tcp/127.0.0.1:0".into()],
            connect: Vec::new(),
            gossip: false,
            tls: None,
            insecure: false,
            config_file: None,
            connect_timeout: Duration::from_secs(60),
        }
    }
}

/// Whether `host` (of an endpoint `proto/host:port`) is the loopback interface.
fn is_loopback(host: &str) -> bool {
    let h = host.trim_start_matches('[').trim_end_matches(']');
    h == "localhost"
        || h.parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

/// `(protocol, host, port)` of an endpoint `proto/host:port[#...]`.
fn split_endpoint(e: &str) -> Result<(&str, &str, u16), TransportError> {
    let bad = |why: &str| TransportError::Config(format!("zenoh endpoint {e:?}: {why}"));
    let (proto, rest) = e
        .split_once('/')
        .ok_or_else(|| bad("expected PROTOCOL/HOST:PORT, e.g. tcp/127.0.0.1:7447"))?;
    let addr = rest.split(['#', '?']).next().unwrap_or(rest);
    let (host, port) = addr
        .rsplit_once(':')
        .ok_or_else(|| bad("no :PORT after the host"))?;
    let port = port
        .parse::<u16>()
        .map_err(|_| bad("the port is not a number in 0..=65535"))?;
    if host.is_empty() {
        return Err(bad("no host"));
    }
    Ok((proto, host, port))
}

impl ZenohConfig {
    /// Listen on `listen` and connect to `connect`, as given on a command line: with neither,
    /// the default ephemeral loopback port; with `connect` alone, a client that listens nowhere.
    pub fn from_endpoints(listen: &[String], connect: &[String]) -> Self {
        let mut z = Self::default();
        if !listen.is_empty() || !connect.is_empty() {
            z.listen = listen.to_vec();
        }
        z.connect = connect.to_vec();
        z
    }

    /// A hub on `endpoint`: listens there.
    pub fn hub(endpoint: &str) -> Self {
        Self::from_endpoints(&[endpoint.to_owned()], &[])
    }
    /// A spoke: a client of the hub at `endpoint`.
    pub fn spoke(endpoint: &str) -> Self {
        Self::from_endpoints(&[], &[endpoint.to_owned()])
    }

    /// Client mode: connects, listens nowhere.
    pub fn is_client(&self) -> bool {
        self.listen.is_empty() && !self.connect.is_empty()
    }

    /// Checks every endpoint: protocol `tcp` or `tls`, `tls` only with certificates, `tcp` off
    /// loopback only when [`Self::insecure`]; and that the certificate files exist.
    pub fn check(&self) -> Result<(), TransportError> {
        if self.listen.is_empty() && self.connect.is_empty() {
            return Err(TransportError::Config(
                "zenoh: neither an endpoint to listen on nor one to connect to".into(),
            ));
        }
        for e in self.listen.iter().chain(&self.connect) {
            let (proto, host, _) = split_endpoint(e)?;
            match proto {
                "tcp" if !self.insecure && !is_loopback(host) => {
                    return Err(TransportError::Config(format!(
                        "zenoh endpoint {e}: plain TCP off the loopback interface lets anyone who reaches it read the run and stop it with an injected Abort; use tls/{host}:PORT with certificates (--tls-ca, --tls-cert, --tls-key; docs/protocol.md, \"Security\") or pass --insecure"
                    )));
                }
                "tcp" => {}
                "tls" if self.tls.is_none() => {
                    return Err(TransportError::Config(format!(
                        "zenoh endpoint {e}: tls needs certificates (--tls-ca, --tls-cert, --tls-key)"
                    )));
                }
                "tls" => {}
                other => {
                    return Err(TransportError::Config(format!(
                        "zenoh endpoint {e}: protocol {other:?} is not supported; use tcp or tls"
                    )));
                }
            }
        }
        if let Some(t) = &self.tls {
            for (what, p) in [
                ("CA certificate", &t.ca),
                ("certificate", &t.cert),
                ("key", &t.key),
            ] {
                if !p.is_file() {
                    return Err(TransportError::Config(format!(
                        "zenoh TLS {what} {}: no such file",
                        p.display()
                    )));
                }
            }
        }
        Ok(())
    }

    /// The listen endpoints with every port 0 replaced by a free port of that host, so that
    /// the endpoint can be printed and given to other processes.
    pub fn resolve_ports(&self) -> Result<Self, TransportError> {
        let mut z = self.clone();
        for e in &mut z.listen {
            let (proto, host, port) = split_endpoint(e)?;
            if port == 0 {
                let bare = host.trim_start_matches('[').trim_end_matches(']');
                let l = std::net::TcpListener::bind((bare, 0)).map_err(|err| {
                    TransportError::Config(format!("zenoh endpoint {e}: cannot bind {host}: {err}"))
                })?;
                let p = l
                    .local_addr()
                    .map_err(|err| TransportError::Config(format!("zenoh endpoint {e}: {err}")))?
                    .port();
                *e = format!("{proto}/{host}:{p}");
            }
        }
        Ok(z)
    }
}
