//! Scale-out over zenoh with TLS: the ice, the ocean and the atmosphere each in its own Linux
//! network namespace (three "hosts" joined by veth links, as in `docs/protocol.md`'s multi-host
//! recipe), mutually authenticated with certificates of one CA, give the same bits as the
//! one-host run over iceoryx2. A process whose certificate another CA signed cannot join, and a
//! plain-TCP listen off loopback is refused without `--insecure`.
//!
//! And zenoh's access control from a `--zenoh-config` file (the recipe of `docs/protocol.md`):
//! a process holding a valid certificate of the run's own CA, but not named in the ice's ACL,
//! can neither take a role nor disturb the run.
//!
//! Needs root (network namespaces) and `ip` (iproute2) and `openssl`, which CI has.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use seaice_tests::Proc;

const SEAICE: &str = env!("CARGO_BIN_EXE_seaice");
const WAIT: Duration = Duration::from_secs(180);
const STEPS: &str = "3";

fn sh(cmd: &[&str]) {
    let out = Command::new(cmd[0])
        .args(&cmd[1..])
        .output()
        .unwrap_or_else(|e| panic!("{}: {e} (the test needs iproute2 and openssl)", cmd[0]));
    assert!(
        out.status.success(),
        "{cmd:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Three namespaces `<tag>i` (ice), `<tag>o`, `<tag>a`; the ice reaches the ocean on
/// 10.<n>.1.0/24 and the atmosphere on 10.<n>.2.0/24. Removed on drop.
struct Hosts {
    tag: String,
    net: u8,
}

impl Hosts {
    fn new() -> Hosts {
        let pid = std::process::id();
        let h = Hosts {
            tag: format!("sx{}", pid % 100_000),
            net: 100 + (pid % 100) as u8,
        };
        for ns in ["i", "o", "a"] {
            let _ = Command::new("ip")
                .args(["netns", "del", &h.ns(ns)])
                .output();
            sh(&["ip", "netns", "add", &h.ns(ns)]);
        }
        for (k, peer) in [(1, "o"), (2, "a")] {
            let (a, b) = (format!("{}i{k}", h.tag), format!("{}{peer}{k}", h.tag));
            // Created inside the namespaces, so nothing is left in the root namespace when a
            // step fails (deleting a namespace deletes its links).
            sh(&[
                "ip",
                "-n",
                &h.ns("i"),
                "link",
                "add",
                &a,
                "type",
                "veth",
                "peer",
                "name",
                &b,
                "netns",
                &h.ns(peer),
            ]);
            for (ns, dev, host) in [("i", &a, 1), (peer, &b, 2)] {
                let addr = format!("{}/24", h.addr(k, host));
                sh(&["ip", "-n", &h.ns(ns), "addr", "add", &addr, "dev", dev]);
                sh(&["ip", "-n", &h.ns(ns), "link", "set", dev, "up"]);
                sh(&["ip", "-n", &h.ns(ns), "link", "set", "lo", "up"]);
            }
        }
        h
    }
    fn ns(&self, which: &str) -> String {
        format!("{}{which}", self.tag)
    }
    fn addr(&self, link: u8, host: u8) -> String {
        format!("10.{}.{link}.{host}", self.net)
    }
    /// `seaice ARGS` inside namespace `which`.
    fn seaice(&self, which: &str, args: &[&str]) -> Proc {
        let ns = self.ns(which);
        let mut all = vec!["netns", "exec", ns.as_str(), SEAICE];
        all.extend_from_slice(args);
        Proc::spawn("ip", &all).expect("ip netns exec runs")
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for ns in ["i", "o", "a"] {
            let _ = Command::new("ip")
                .args(["netns", "del", &self.ns(ns)])
                .output();
        }
    }
}

/// A CA and a certificate it signs for `ips` (subjectAltName), in `dir`: (ca, cert, key).
fn certificates(dir: &Path, name: &str, ips: &[String]) -> (PathBuf, PathBuf, PathBuf) {
    let p = |f: &str| dir.join(format!("{name}-{f}"));
    let s = |p: &PathBuf| p.to_str().unwrap().to_owned();
    let (ca_key, ca) = (p("ca.key"), p("ca.pem"));
    let subj = format!("/CN={name}-ca");
    sh(&[
        "openssl",
        "req",
        "-x509",
        "-newkey",
        "rsa:2048",
        "-nodes",
        "-keyout",
        &s(&ca_key),
        "-out",
        &s(&ca),
        "-days",
        "2",
        "-subj",
        &subj,
    ]);
    let (cert, key) = sign(dir, &(ca.clone(), ca_key), &format!("{name}-node"), ips);
    (ca, cert, key)
}

/// A certificate with common name `cn` for `ips`, signed by the CA `(ca.pem, ca.key)`:
/// (cert, key).
fn sign(dir: &Path, ca: &(PathBuf, PathBuf), cn: &str, ips: &[String]) -> (PathBuf, PathBuf) {
    let p = |f: &str| dir.join(format!("{cn}-{f}"));
    let s = |p: &PathBuf| p.to_str().unwrap().to_owned();
    let (key, csr, cert, ext) = (p("key.pem"), p("csr"), p("cert.pem"), p("ext"));
    let subj = format!("/CN={cn}");
    sh(&[
        "openssl",
        "req",
        "-newkey",
        "rsa:2048",
        "-nodes",
        "-keyout",
        &s(&key),
        "-out",
        &s(&csr),
        "-subj",
        &subj,
    ]);
    let san: Vec<String> = ips.iter().map(|ip| format!("IP:{ip}")).collect();
    std::fs::write(
        &ext,
        format!(
            "subjectAltName={}\nbasicConstraints=CA:FALSE\n",
            san.join(",")
        ),
    )
    .unwrap();
    sh(&[
        "openssl",
        "x509",
        "-req",
        "-in",
        &s(&csr),
        "-CA",
        &s(&ca.0),
        "-CAkey",
        &s(&ca.1),
        "-CAcreateserial",
        "-out",
        &s(&cert),
        "-days",
        "2",
        "-extfile",
        &s(&ext),
    ]);
    (cert, key)
}

fn tls_args(c: &(PathBuf, PathBuf, PathBuf)) -> Vec<String> {
    vec![
        "--tls-ca".into(),
        c.0.to_str().unwrap().into(),
        "--tls-cert".into(),
        c.1.to_str().unwrap().into(),
        "--tls-key".into(),
        c.2.to_str().unwrap().into(),
    ]
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

#[test]
fn three_hosts_over_zenoh_with_tls_give_the_bits_of_one_host() {
    let dir = common::tmp("scale-out");
    let scene = common::repo().join("scenes/liaodong-bay.toml");
    let scene = scene.to_str().unwrap();
    // The reference: one host, iceoryx2.
    let one = dir.join("one-host");
    let mut p = Proc::spawn(
        SEAICE,
        &[
            "run",
            scene,
            "--steps",
            STEPS,
            "--no-record",
            "--out",
            one.to_str().unwrap(),
        ],
    )
    .unwrap();
    let (status, lines) = p.wait_exit(WAIT);
    assert!(status.success(), "{}", lines.join("\n"));

    let hosts = Hosts::new();
    let (to_ocean, to_atmosphere) = (hosts.addr(1, 1), hosts.addr(2, 1));
    let certs = certificates(
        &dir,
        "run",
        &[
            to_ocean.clone(),
            to_atmosphere.clone(),
            hosts.addr(1, 2),
            hosts.addr(2, 2),
        ],
    );
    let foreign = certificates(&dir, "foreign", &[hosts.addr(1, 2)]);
    let tls = tls_args(&certs);
    let run = seaice_tests::unique_run_id("scale");
    let three = dir.join("three-hosts");
    let mut common_args: Vec<String> = vec![
        "--scene".into(),
        scene.into(),
        "--steps".into(),
        STEPS.into(),
        "--transport".into(),
        "zenoh".into(),
        "--run-id".into(),
        run.clone(),
        "--timeout".into(),
        "30".into(),
    ];
    common_args.extend(tls.iter().cloned());

    // Plain TCP off loopback is refused, naming the way out.
    let mut a = vec![
        "ice".to_owned(),
        "--listen".into(),
        format!("tcp/{to_ocean}:7447"),
    ];
    a.extend(common_args.iter().cloned());
    a.extend(["--out".into(), dir.join("refused").to_str().unwrap().into()]);
    let (status, lines) = hosts.seaice("i", &strs(&a)).wait_exit(WAIT);
    let text = lines.join("\n");
    assert!(
        !status.success()
            && text.contains("plain TCP off the loopback interface")
            && text.contains("--insecure"),
        "{text}"
    );

    // The ice listens on both links; each peer connects over its own.
    let mut a = vec![
        "ice".to_owned(),
        "--listen".into(),
        format!("tls/{to_ocean}:7447"),
        "--listen".into(),
        format!("tls/{to_atmosphere}:7447"),
        "--out".into(),
        three.to_str().unwrap().into(),
    ];
    a.extend(common_args.iter().cloned());
    let mut ice = hosts.seaice("i", &strs(&a));
    ice.wait_line("listening: tls/", Duration::from_secs(30));

    // An intruder in the ocean's namespace that trusts the run's CA (so it accepts the ice's
    // certificate) but holds a certificate of another CA cannot join: the ice authenticates
    // its clients (mutual TLS).
    let mut a = vec![
        "ocean".to_owned(),
        "--connect".into(),
        format!("tls/{to_ocean}:7447"),
        "--scene".into(),
        scene.into(),
        "--transport".into(),
        "zenoh".into(),
        "--run-id".into(),
        run.clone(),
        "--timeout".into(),
        "3".into(),
    ];
    a.extend(tls_args(&(
        certs.0.clone(),
        foreign.1.clone(),
        foreign.2.clone(),
    )));
    let (status, lines) = hosts.seaice("o", &strs(&a)).wait_exit(WAIT);
    assert!(!status.success(), "{}", lines.join("\n"));
    assert!(
        lines.join("\n").contains("opening the transport"),
        "{}",
        lines.join("\n")
    );

    let peer = |role: &str, ns: &str, ep: &str| {
        let mut a = vec![
            role.to_owned(),
            "--connect".into(),
            format!("tls/{ep}:7447"),
        ];
        a.extend(common_args.iter().cloned());
        hosts.seaice(ns, &strs(&a))
    };
    let mut ocean = peer("ocean", "o", &to_ocean);
    let mut atmosphere = peer("atmosphere", "a", &to_atmosphere);
    let (o, o_lines) = ocean.wait_exit(WAIT);
    let (at, a_lines) = atmosphere.wait_exit(WAIT);
    let (i, i_lines) = ice.wait_exit(WAIT);
    assert!(
        o.success() && at.success() && i.success(),
        "ice:\n{}\nocean:\n{}\natmosphere:\n{}",
        i_lines.join("\n"),
        o_lines.join("\n"),
        a_lines.join("\n")
    );
    for f in ["ice.nc", "particles.nc", "station-jz202.nc", "budget.json"] {
        let (x, y) = (
            std::fs::read(one.join(f)).unwrap(),
            std::fs::read(three.join(f)).unwrap(),
        );
        assert!(x == y, "{f} differs between one host and three");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The ACL file of `docs/protocol.md` (its `json5` block in section 10), as a user copies it:
/// everything denied but the run's messages between processes whose certificate names `member`.
fn acl_config() -> String {
    let doc = std::fs::read_to_string(common::repo().join("docs/protocol.md")).unwrap();
    let security = &doc[doc
        .find("## 10. Security")
        .expect("protocol.md has section 10")..];
    let start = security
        .find("```json5\n")
        .expect("section 10 shows the ACL file")
        + 9;
    let end = start + security[start..].find("```").expect("the block ends");
    let block = &security[start..end];
    assert!(
        block.contains("access_control") && block.contains("\"member\""),
        "{block}"
    );
    block.to_owned()
}

#[test]
fn a_certificate_of_the_run_ca_not_named_in_the_acl_cannot_take_part() {
    let dir = common::tmp("acl");
    let scene = common::repo().join("scenes/liaodong-bay.toml");
    let scene = scene.to_str().unwrap();
    let lo = vec!["127.0.0.1".to_owned()];
    let ca = certificates(&dir, "acl", &lo);
    let ca_pair = (ca.0.clone(), dir.join("acl-ca.key"));
    let member = sign(&dir, &ca_pair, "member", &lo);
    let intruder = sign(&dir, &ca_pair, "intruder", &lo);
    let acl = dir.join("acl.json5");
    std::fs::write(&acl, acl_config()).unwrap();
    let with =
        |cert: &(PathBuf, PathBuf)| tls_args(&(ca.0.clone(), cert.0.clone(), cert.1.clone()));
    let run = seaice_tests::unique_run_id("acl");
    let out = dir.join("out");
    let common_args = |timeout: &str| -> Vec<String> {
        [
            "--scene",
            scene,
            "--steps",
            "2",
            "--transport",
            "zenoh",
            "--run-id",
            &run,
            "--timeout",
            timeout,
        ]
        .map(String::from)
        .to_vec()
    };

    let mut a = vec![
        "ice".to_owned(),
        "--listen".into(),
        "tls/127.0.0.1:0".into(),
        "--zenoh-config".into(),
        acl.to_str().unwrap().into(),
        "--out".into(),
        out.to_str().unwrap().into(),
    ];
    a.extend(common_args("60"));
    a.extend(with(&member));
    let mut ice = Proc::spawn(SEAICE, &strs(&a)).unwrap();
    let line = ice.wait_line("listening: tls/", Duration::from_secs(30));
    let endpoint = line
        .split_whitespace()
        .nth(1)
        .expect("listening: ENDPOINT")
        .to_owned();

    // The intruder: the run's CA trusts its certificate, so TLS lets it connect; the ACL names
    // only "member", so it sees nothing of the run (not even the ice's handshake) and nothing it
    // sends (its liveliness, its handshake, its Abort when it gives up) reaches the ice. Were
    // the ACL ignored, it would simply be the ocean of the run and succeed.
    let mut a = vec!["ocean".to_owned(), "--connect".into(), endpoint.clone()];
    a.extend(common_args("4"));
    a.extend(with(&intruder));
    let (status, lines) = Proc::spawn(SEAICE, &strs(&a)).unwrap().wait_exit(WAIT);
    let text = lines.join("\n");
    assert!(!status.success(), "the intruder took part:\n{text}");
    assert!(text.contains("handshake"), "{text}");

    // The members run the case to its end, undisturbed.
    let peer = |role: &str| {
        let mut a = vec![role.to_owned(), "--connect".into(), endpoint.clone()];
        a.extend(common_args("60"));
        a.extend(with(&member));
        Proc::spawn(SEAICE, &strs(&a)).unwrap()
    };
    let (mut ocean, mut atmosphere) = (peer("ocean"), peer("atmosphere"));
    let (o, o_lines) = ocean.wait_exit(WAIT);
    let (at, a_lines) = atmosphere.wait_exit(WAIT);
    let (i, i_lines) = ice.wait_exit(WAIT);
    assert!(
        o.success() && at.success() && i.success(),
        "ice:\n{}\nocean:\n{}\natmosphere:\n{}",
        i_lines.join("\n"),
        o_lines.join("\n"),
        a_lines.join("\n")
    );
    assert!(out.join("budget.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
