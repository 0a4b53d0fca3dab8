//! The command line of `slave-station`.
//!
//! The doc comments below are the `--help` text, so `[station] mode` names a file section,
//! not a Rust item.
#![allow(rustdoc::broken_intra_doc_links)]

use super::config_file::{EnvironmentSection, SlaveFile};
use clap::Parser;
use std::net::SocketAddr;
use std::path::PathBuf;
use teleop_wire::Mode;

/// slave-station: the robot's side of the teleop haptic-teleoperation service.
///
/// Runs the 200 Hz control and estimation loop on a dedicated thread (absolute deadlines:
/// sleep, then spin the last 150 µs) against a simulated robot whose tool touches simulated
/// tissue through a simulated force sensor (physics at 10 kHz inside the loop, averaged to
/// one reading per tick). It listens for one master-station at a time over QUIC with mutual
/// TLS, follows the master's position commands, estimates the tissue online (EWRLS with
/// adaptive forgetting) and sends only the parameters back.
///
/// Masters whose certificate our CA did not sign are refused, and the log says so. While a
/// master is connected, others are turned away. When the link drops, the watchdog holds the
/// tool after 100 ms and retracts it above the surface after 1 s; a master that reconnects
/// starts a fresh session.
///
/// Prints `listening on ADDR` on stdout once bound (useful with port 0). Logs go to stderr
/// (RUST_LOG, default info), with a status line every second. Settings come from
/// --config FILE (see --print-default-config for every key, with units and defaults); the
/// flags below override the file.
#[derive(Debug, Parser)]
#[command(name = "slave-station", version, about, long_about, verbatim_doc_comment, after_help = EXAMPLES)]
pub struct Cli {
    /// The configuration file (TOML). Without it, the defaults.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Print the default configuration, every key documented, and exit.
    #[arg(long)]
    pub print_default_config: bool,
    /// Listen on this ip:port (port 0: any free port). Overrides [network] listen (default
    /// 127.0.0.1:4433).
    #[arg(long, value_name = "ADDR")]
    pub listen: Option<SocketAddr>,
    /// Certificate directory: ca.pem, slave.pem, slave.key, as `teleop-lab keygen --out DIR`
    /// writes them. Overrides [network] cert_dir (default ./certs).
    #[arg(long, value_name = "DIR")]
    pub certs: Option<PathBuf>,
    /// Mode at start-up, until a master asks for its own: direct, spring, kv, hc, wave or
    /// auto. Overrides [station] mode (default hc).
    #[arg(long, value_name = "MODE")]
    pub mode: Option<Mode>,
    /// The simulated tissue: a preset (foam, tissue, foam-to-tissue) or an environment
    /// FILE.toml. Overrides [environment].
    #[arg(long, value_name = "NAME")]
    pub env: Option<String>,
    /// Seed of the simulated force sensor's noise. Overrides [devices] seed.
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// The robot side: sim (the simulated robot, sensor and tissue) or udp (an external
    /// robot controller over the bridge, [devices.udp], docs/BRIDGE.md). Overrides
    /// [devices] kind.
    #[arg(long, value_name = "KIND")]
    pub device: Option<teleop_wire::bridge::DeviceKind>,
    /// Run this many seconds, then stop and exit 0. Default: until Ctrl-C or SIGTERM.
    #[arg(long, value_name = "T")]
    pub duration_s: Option<f64>,
    /// Record every loop sample and message to this MCAP file. Overrides [record] path.
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Serve the HTTP API (docs/API.md) on this ip:port (port 0: any free port; the log says
    /// `http api listening on ADDR`), or `off`. Overrides [http] listen (default
    /// 127.0.0.1:7081).
    #[arg(long, value_name = "ADDR|off")]
    pub http: Option<String>,
    /// The file holding the API's bearer token. Overrides $TELEOP_API_TOKEN and [http]
    /// token_file; without any of them a token is generated and printed once on stdout.
    #[arg(long, value_name = "PATH")]
    pub api_token_file: Option<PathBuf>,
}

const EXAMPLES: &str = "\
Examples:
  slave-station --listen 0.0.0.0:4433 --certs certs
  slave-station --config slave.toml --env foam-to-tissue
  slave-station --listen 127.0.0.1:4433 --certs certs --record slave.mcap
  slave-station --listen 127.0.0.1:0 --certs certs --duration-s 30
  slave-station --listen 127.0.0.1:0 --certs certs --http 127.0.0.1:0 --api-token-file token
  slave-station --print-default-config > slave.toml";

impl Cli {
    /// The configuration: the file (or the defaults) with the flags applied, validated.
    pub fn settings(&self) -> anyhow::Result<SlaveFile> {
        let mut file = match &self.config {
            Some(path) => SlaveFile::load(path)?,
            None => SlaveFile::default(),
        };
        if let Some(addr) = self.listen {
            file.network.listen = addr;
        }
        if let Some(dir) = &self.certs {
            file.network.cert_dir = dir.clone();
        }
        if let Some(mode) = self.mode {
            file.station.mode = mode;
        }
        if let Some(env) = &self.env {
            file.environment = EnvironmentSection::from_flag(env);
        }
        if let Some(seed) = self.seed {
            file.devices.seed = seed;
        }
        if let Some(kind) = self.device {
            file.devices.kind = kind;
        }
        if let Some(path) = &self.record {
            file.record.path = Some(path.clone());
        }
        if let Some(listen) = &self.http {
            listen
                .parse::<teleop_api::HttpListen>()
                .map_err(|e| anyhow::anyhow!("--http: {e}"))?;
            file.http.listen = listen.clone();
        }
        if let Some(d) = self.duration_s {
            anyhow::ensure!(
                d.is_finite() && d > 0.0,
                "--duration-s {d}: expected seconds > 0"
            );
        }
        file.validate()?;
        Ok(file)
    }
}
