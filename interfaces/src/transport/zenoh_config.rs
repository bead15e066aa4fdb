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
    /// `Transport::endpoints`, which gives it resolved). Empty with `connect` given: client mode.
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

/// The parts of an endpoint `proto/host:port[#options]`: `(protocol, host, port, suffix)`, the
/// suffix being `#…` or `?…` (or empty). An IPv6 host must be in brackets (`tcp/[::1]:7447`).
fn split_endpoint(e: &str) -> Result<(&str, &str, u16, &str), TransportError> {
    let bad = |why: &str| TransportError::Config(format!("zenoh endpoint {e:?}: {why}"));
    let (proto, rest) = e
        .split_once('/')
        .ok_or_else(|| bad("expected PROTOCOL/HOST:PORT, e.g. tcp/127.0.0.1:7447"))?;
    let cut = rest.find(['#', '?']).unwrap_or(rest.len());
    let (addr, suffix) = rest.split_at(cut);
    let (host, port) = if let Some(inner) = addr.strip_prefix('[') {
        let (h, after) = inner
            .split_once(']')
            .ok_or_else(|| bad("an IPv6 host opened with [ is not closed with ]"))?;
        let port = after
            .strip_prefix(':')
            .ok_or_else(|| bad("no :PORT after the host"))?;
        (&addr[..h.len() + 2], port)
    } else {
        let (h, port) = addr
            .rsplit_once(':')
            .ok_or_else(|| bad("no :PORT after the host"))?;
        if h.contains(':') {
            return Err(bad("an IPv6 host must be in brackets, e.g. tcp/[::1]:7447"));
        }
        (h, port)
    };
    let port = port
        .parse::<u16>()
        .map_err(|_| bad("the port is not a number in 0..=65535"))?;
    if host.is_empty() || host == "[]" {
        return Err(bad("no host"));
    }
    Ok((proto, host, port, suffix))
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
            let (proto, host, _, _) = split_endpoint(e)?;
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
        if self.tls.is_some()
            && !self
                .listen
                .iter()
                .chain(&self.connect)
                .any(|e| e.starts_with("tls/"))
        {
            return Err(TransportError::Config(
                "zenoh: TLS certificates given but no tls/ endpoint: the links would not be encrypted; use tls/HOST:PORT".into(),
            ));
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

    /// The listen endpoints with every port 0 replaced by a free port of that host (options after
    /// `#` kept), so that the endpoint can be printed and given to other processes. The port is
    /// released before zenoh binds it: [`Self::has_ephemeral`] tells the caller to retry if it
    /// was taken in between.
    pub fn resolve_ports(&self) -> Result<Self, TransportError> {
        let mut z = self.clone();
        for e in &mut z.listen {
            let (proto, host, port, suffix) = split_endpoint(e)?;
            if port == 0 {
                let bare = host.trim_start_matches('[').trim_end_matches(']');
                let l = std::net::TcpListener::bind((bare, 0)).map_err(|err| {
                    TransportError::Config(format!("zenoh endpoint {e}: cannot bind {host}: {err}"))
                })?;
                let p = l
                    .local_addr()
                    .map_err(|err| TransportError::Config(format!("zenoh endpoint {e}: {err}")))?
                    .port();
                *e = format!("{proto}/{host}:{p}{suffix}");
            }
        }
        Ok(z)
    }

    /// Whether a listen endpoint asks for a free port (port 0).
    pub fn has_ephemeral(&self) -> bool {
        self.listen
            .iter()
            .any(|e| split_endpoint(e).is_ok_and(|(_, _, port, _)| port == 0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refused(z: &ZenohConfig) -> String {
        match z.check() {
            Err(TransportError::Config(why)) => why,
            other => panic!("{z:?} accepted: {other:?}"),
        }
    }

    #[test]
    fn endpoints_split_with_ipv6_brackets_and_options() {
        assert_eq!(
            split_endpoint("tcp/127.0.0.1:7447").unwrap(),
            ("tcp", "127.0.0.1", 7447, "")
        );
        assert_eq!(
            split_endpoint("tls/[::1]:0#iface=lo").unwrap(),
            ("tls", "[::1]", 0, "#iface=lo")
        );
        assert_eq!(
            split_endpoint("tcp/host.example:80?x=1").unwrap(),
            ("tcp", "host.example", 80, "?x=1")
        );
        for (bad, why) in [
            ("tcp/::1:7447", "must be in brackets"),
            ("tcp/[::1]", "no :PORT"),
            ("tcp/[::1:7447", "not closed"),
            ("tcp/127.0.0.1", "no :PORT"),
            ("tcp/127.0.0.1:70000", "not a number"),
            ("127.0.0.1:7447", "PROTOCOL/HOST:PORT"),
            ("tcp/:7447", "no host"),
        ] {
            match split_endpoint(bad) {
                Err(TransportError::Config(m)) => assert!(m.contains(why), "{bad}: {m}"),
                other => panic!("{bad}: {other:?}"),
            }
        }
    }

    #[test]
    fn plain_tcp_off_loopback_is_refused_unless_insecure_and_tls_needs_certificates() {
        let ok = |listen: &[&str], connect: &[&str]| {
            let l: Vec<String> = listen.iter().map(|s| s.to_string()).collect();
            let c: Vec<String> = connect.iter().map(|s| s.to_string()).collect();
            ZenohConfig::from_endpoints(&l, &c)
        };
        for z in [
            ok(&["tcp/127.0.0.1:0"], &[]),
            ok(&["tcp/[::1]:7447"], &[]),
            ok(&["tcp/localhost:7447"], &[]),
            ok(&[], &["tcp/127.0.0.5:7447"]),
        ] {
            z.check().unwrap();
        }
        for z in [
            ok(&["tcp/0.0.0.0:7447"], &[]),
            ok(&["tcp/10.1.2.3:7447"], &[]),
            ok(&[], &["tcp/192.168.1.9:7447"]),
            ok(&["tcp/[fe80::1]:7447"], &[]),
        ] {
            let why = refused(&z);
            assert!(
                why.contains("plain TCP off the loopback interface") && why.contains("--insecure"),
                "{why}"
            );
            let mut z = z.clone();
            z.insecure = true;
            z.check().unwrap();
        }
        assert!(refused(&ok(&["tls/10.1.2.3:7447"], &[])).contains("tls needs certificates"));
        assert!(refused(&ok(&["udp/127.0.0.1:7447"], &[])).contains("not supported"));
        let mut z = ok(&["tls/10.1.2.3:7447"], &[]);
        z.tls = Some(TlsFiles {
            ca: "/nonexistent/ca.pem".into(),
            cert: "/nonexistent/c.pem".into(),
            key: "/nonexistent/k.pem".into(),
        });
        assert!(refused(&z).contains("no such file"));
        let mut z = ok(&["tcp/127.0.0.1:7447"], &[]);
        z.tls = Some(TlsFiles {
            ca: "/nonexistent/ca.pem".into(),
            cert: "/nonexistent/c.pem".into(),
            key: "/nonexistent/k.pem".into(),
        });
        assert!(refused(&z).contains("no tls/ endpoint"), "{}", refused(&z));
    }

    #[test]
    fn modes_defaults_and_free_ports() {
        let d = ZenohConfig::default();
        assert!(!d.gossip && !d.insecure && !d.is_client());
        assert_eq!(d.listen, vec!["tcp/127.0.0.1:0".to_owned()]);
        let spoke = ZenohConfig::spoke("tcp/127.0.0.1:7447");
        assert!(spoke.is_client() && spoke.listen.is_empty());
        assert!(!ZenohConfig::hub("tcp/127.0.0.1:7447").is_client());
        let z = ZenohConfig::from_endpoints(&["tcp/127.0.0.1:0#iface=lo".into()], &[]);
        assert!(z.has_ephemeral());
        let r = z.resolve_ports().unwrap();
        assert!(!r.has_ephemeral());
        let (proto, host, port, suffix) = split_endpoint(&r.listen[0]).unwrap();
        assert_eq!((proto, host, suffix), ("tcp", "127.0.0.1", "#iface=lo"));
        assert!(port > 0);
    }
}
