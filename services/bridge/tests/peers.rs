//! Real `tgrasp-bridge` processes on loopback: two bridges of one pipeline given each other's
//! endpoint meet, over TCP or mutual TLS; a third on another port, with scouting off, meets
//! no one; a peer of another pipeline is refused, both named.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

const BRIDGE: &str = env!("CARGO_BIN_EXE_tgrasp-bridge");

/// A free loopback port (the OS's choice; released for the bridge to take).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A bridge whose stderr lines arrive on `lines`; killed and cleaned up on drop.
struct Bridge {
    child: Child,
    prefix: String,
    lines: mpsc::Receiver<String>,
    seen: Vec<String>,
}

impl Bridge {
    fn start(prefix: &str, args: &[&str]) -> Bridge {
        let mut child = Command::new(BRIDGE)
            .args(["--prefix", prefix])
            .args(args)
            .env("RUST_LOG", "info")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let (tx, lines) = mpsc::channel();
        let err = child.stderr.take().unwrap();
        std::thread::spawn(move || {
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        let mut first = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut first)
            .unwrap();
        Bridge {
            child,
            prefix: prefix.to_string(),
            lines,
            seen: Vec::new(),
        }
        .ready(&first)
    }

    fn ready(self, first: &str) -> Bridge {
        assert_eq!(first.trim(), "ready", "{}: {:?}", self.prefix, self.seen);
        self
    }

    /// Waits (up to a deadline) for a stderr line containing every word.
    fn wait_for(&mut self, words: &[&str]) -> String {
        let deadline = std::time::Instant::now() + Duration::from_secs(20);
        loop {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) => {
                    self.seen.push(line.clone());
                    if words.iter().all(|w| line.contains(w)) {
                        return line;
                    }
                }
                Err(_) => panic!(
                    "{}: no line with {words:?} in 20 s; it said {:#?}",
                    self.prefix, self.seen
                ),
            }
        }
    }

    /// SIGTERM, the exit code, and everything it said.
    fn stop(mut self) -> (Option<i32>, Vec<String>) {
        Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status()
            .unwrap();
        let code = self.child.wait().unwrap().code();
        self.seen.extend(self.lines.try_iter());
        (code, std::mem::take(&mut self.seen))
    }
}

impl Drop for Bridge {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = ipc::remove_pipeline_files(std::path::Path::new("/dev/shm"), &self.prefix);
    }
}

#[test]
fn bridges_meet_only_the_endpoints_they_are_given() {
    let pipeline = ipc::testing::unique_prefix("bridge_peers");
    let (port, other_port) = (free_port(), free_port());
    let listen = format!("tcp/127.0.0.1:{port}");
    // On the same machine and network, listening on a port no one is told of.
    let loner = Bridge::start(
        &format!("{pipeline}@loner"),
        &["--listen", &format!("tcp/127.0.0.1:{other_port}")],
    );
    let mut server = Bridge::start(&format!("{pipeline}@server"), &["--listen", &listen]);
    let mut robot = Bridge::start(&format!("{pipeline}@robot"), &["--connect", &listen]);
    robot.wait_for(&["peer joined", "host=server"]);
    server.wait_for(&["peer joined", "host=robot"]);
    let (code, said) = robot.stop();
    assert_eq!(code, Some(0), "{said:#?}");
    assert!(
        said.iter()
            .any(|l| l.contains("bridge stopping") && l.contains("peers_joined=1")),
        "{said:#?}"
    );
    server.wait_for(&["peer left", "host=robot"]);
    let (code, said) = loner.stop();
    assert_eq!(code, Some(0), "{said:#?}");
    assert!(
        said.iter()
            .any(|l| l.contains("bridge stopping") && l.contains("peers_joined=0")),
        "the loner met someone: {said:#?}"
    );
    assert!(!said.iter().any(|l| l.contains("peer joined")), "{said:#?}");
    assert_eq!(server.stop().0, Some(0));
}

/// A certificate authority and a certificate for "localhost" signed by it, as PEM files in
/// a fresh folder: (root_ca, certificate, private_key).
fn certificates(tag: &str) -> [String; 3] {
    let dir = std::env::temp_dir().join(format!("{tag}_tls"));
    std::fs::create_dir_all(&dir).unwrap();
    let mut ca_params = rcgen::CertificateParams::new(Vec::<String>::new()).unwrap();
    ca_params.is_ca = rcgen::IsCa::Ca(rcgen::BasicConstraints::Unconstrained);
    let ca = rcgen::CertifiedIssuer::self_signed(ca_params, rcgen::KeyPair::generate().unwrap())
        .unwrap();
    let key = rcgen::KeyPair::generate().unwrap();
    let cert = rcgen::CertificateParams::new(vec!["localhost".to_string()])
        .unwrap()
        .signed_by(&key, &ca)
        .unwrap();
    let files = [
        ("ca.pem", ca.pem()),
        ("host.pem", cert.pem()),
        ("host-key.pem", key.serialize_pem()),
    ];
    files.map(|(name, text)| {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path.display().to_string()
    })
}

#[test]
fn bridges_meet_over_mutual_tls_with_the_configured_certificates() {
    let pipeline = ipc::testing::unique_prefix("bridge_tls");
    let [ca, cert, key] = certificates(&pipeline);
    let endpoint = format!("tls/localhost:{}", free_port());
    let tls = [
        "--tls-root-ca",
        ca.as_str(),
        "--tls-certificate",
        cert.as_str(),
        "--tls-private-key",
        key.as_str(),
    ];
    let with = |how: &'static str| [&[how, endpoint.as_str()][..], &tls[..]].concat();
    let mut server = Bridge::start(&format!("{pipeline}@server"), &with("--listen"));
    let mut robot = Bridge::start(&format!("{pipeline}@robot"), &with("--connect"));
    robot.wait_for(&["peer joined", "host=server"]);
    server.wait_for(&["peer joined", "host=robot"]);
    assert!(
        robot.seen.iter().any(|l| l.contains("tls=true")),
        "{:#?}",
        robot.seen
    );
    assert_eq!(robot.stop().0, Some(0));
    assert_eq!(server.stop().0, Some(0));
    // A missing certificate file is named before anything opens.
    let out = Command::new(BRIDGE)
        .args(["--prefix", &format!("{pipeline}@x"), "--listen", &endpoint])
        .args([
            "--tls-root-ca",
            "/nonexistent/ca.pem",
            "--tls-certificate",
            &cert,
        ])
        .args(["--tls-private-key", &key])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("TLS file /nonexistent/ca.pem"), "{stderr}");
    let _ = std::fs::remove_dir_all(std::path::Path::new(&ca).parent().unwrap());
}

#[test]
fn a_peer_of_another_pipeline_is_refused_naming_both() {
    let ours = ipc::testing::unique_prefix("bridge_ours");
    let theirs = ipc::testing::unique_prefix("bridge_theirs");
    let listen = format!("tcp/127.0.0.1:{}", free_port());
    let mut server = Bridge::start(&format!("{ours}@server"), &["--listen", &listen]);
    let robot = Bridge::start(&format!("{theirs}@robot"), &["--connect", &listen]);
    // The bridge that was there refuses the newcomer and stops (the newcomer refuses it too
    // when it saw it before it went: `Identity::accepts` is one rule for both sides).
    server.wait_for(&[
        "refuses the peer",
        &format!("(pipeline {ours},"),
        &format!("(pipeline {theirs},"),
        "another pipeline",
    ]);
    assert_eq!(server.child.wait().unwrap().code(), Some(1));
    drop(robot);
}

#[test]
fn a_bridge_without_a_host_or_with_a_bad_endpoint_says_so() {
    for (args, says) in [
        (
            vec!["--prefix", "tgrasp", "--listen", "tcp/127.0.0.1:1"],
            "--prefix <pipeline>@<host>",
        ),
        (
            vec!["--prefix", "tgrasp@a", "--connect", "udp/224.0.0.224:7446"],
            "\"udp/224.0.0.224:7446\"",
        ),
    ] {
        let out = Command::new(BRIDGE).args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{stderr}");
        assert!(stderr.contains(says), "{says:?} not in {stderr}");
    }
}
