//! `tgrasp-bridge`: one host's bridge to the other hosts of its pipeline (iceoryx2's zenoh
//! tunnel); the launcher starts it with `tgrasp run --host NAME` from the `[hosts.NAME]`
//! table of the pipeline config. SIGTERM or SIGINT stop it with exit code 0.

use bridge::{BridgeOptions, Endpoints, TlsFiles};
use clap::Parser;
use std::path::PathBuf;
use std::time::Duration;

#[derive(Parser, Debug)]
#[command(
    name = "tgrasp-bridge",
    about = "Relays the pipeline's services between hosts over zenoh (scouting off, explicit endpoints, optional TLS)"
)]
struct Args {
    /// `<pipeline>@<host>` (the launcher's `--prefix` for a host's share).
    #[command(flatten)]
    service: pipeline_process::ServiceArgs,
    /// zenoh endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    listen: Vec<String>,
    /// zenoh endpoint of another host's bridge, e.g. tcp/server.lab:7447 (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    connect: Vec<String>,
    /// PEM certificate authority both sides trust (with --tls-certificate and --tls-private-key).
    #[arg(long, value_name = "FILE", requires_all = ["tls_certificate", "tls_private_key"])]
    tls_root_ca: Option<PathBuf>,
    /// PEM certificate of this host.
    #[arg(long, value_name = "FILE", requires = "tls_root_ca")]
    tls_certificate: Option<PathBuf>,
    /// PEM private key of this host.
    #[arg(long, value_name = "FILE", requires = "tls_root_ca")]
    tls_private_key: Option<PathBuf>,
    /// Milliseconds between looks for services that appeared or went, on either side.
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u64).range(1..=60_000))]
    discovery_ms: u64,
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    let tls = match (args.tls_root_ca, args.tls_certificate, args.tls_private_key) {
        (Some(root_ca), Some(certificate), Some(private_key)) => Some(TlsFiles {
            root_ca,
            certificate,
            private_key,
        }),
        _ => None,
    };
    let options = BridgeOptions {
        prefix: args.service.prefix,
        endpoints: Endpoints {
            listen: args.listen,
            connect: args.connect,
            tls,
        },
        discovery: Duration::from_millis(args.discovery_ms),
    };
    pipeline_process::main("tgrasp-bridge", || {
        let counts = bridge::run(&options)?;
        tracing::info!(
            cycles = counts.cycles,
            peers_joined = counts.peers_joined,
            failed_cycles = counts.failed_cycles,
            "bridge stopping"
        );
        Ok::<(), bridge::BridgeError>(())
    })
}
