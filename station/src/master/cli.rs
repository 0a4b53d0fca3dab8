//! The command line of `master-station`.
//!
//! The doc comments below are the `--help` text, so `[station] mode` names a file section,
//! not a Rust item.
#![allow(rustdoc::broken_intra_doc_links)]

use super::config_file::MasterFile;
use clap::Parser;
use std::path::PathBuf;
use teleop_sim::operator::OperatorKind;
use teleop_wire::Mode;

/// master-station: the surgeon's side of the teleop haptic-teleoperation service.
///
/// Runs the 1 kHz haptic loop on a dedicated thread (absolute deadlines: sleep, then spin the
/// last 150 µs) with a simulated surgeon palpating through a simulated Phantom Omni, and
/// connects to a slave-station over QUIC with mutual TLS. It sends position commands
/// downstream and renders the force from what comes back — in the model-mediated modes (kv,
/// hc, auto) from the contact parameters the slave estimates, so the surgeon feels the tissue
/// without the network delay.
///
/// The master connects with a backoff and, if the link drops, reconnects with a fresh
/// session; meanwhile the force fades out and the slave's watchdog holds, then retracts the
/// tool. A certificate the slave refuses (or a slave whose certificate our CA did not sign)
/// ends the program with an error: retrying cannot fix it.
///
/// While running, lines on stdin (a terminal or a pipe) steer it:
///
///   mode NAME   switch the feedback mode (direct, spring, kv, hc, wave, auto)
///   estop       latch the e-stop on both stations
///   reset       clear it
///
/// Logs go to stderr (RUST_LOG, default info), with a status line every second. Settings come
/// from --config FILE (see --print-default-config for every key, with units and defaults);
/// the flags below override the file.
#[derive(Debug, Parser)]
#[command(name = "master-station", version, about, long_about, verbatim_doc_comment, after_help = EXAMPLES)]
pub struct Cli {
    /// The configuration file (TOML). Without it, the defaults.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Print the default configuration, every key documented, and exit.
    #[arg(long)]
    pub print_default_config: bool,
    /// The slave's address, host:port. Overrides [network] connect (default 127.0.0.1:4433).
    #[arg(long, value_name = "ADDR")]
    pub connect: Option<String>,
    /// Certificate directory: ca.pem, master.pem, master.key, as `teleop-lab keygen --out DIR`
    /// writes them. Overrides [network] cert_dir (default ./certs).
    #[arg(long, value_name = "DIR")]
    pub certs: Option<PathBuf>,
    /// Feedback mode at start-up: direct, spring, kv, hc, wave or auto. Overrides
    /// [station] mode (default hc).
    #[arg(long, value_name = "MODE")]
    pub mode: Option<Mode>,
    /// The simulated operator: palpation or sine. Overrides [operator] kind.
    #[arg(long, value_name = "KIND")]
    pub operator: Option<OperatorKind>,
    /// Seed of the simulated operator and the reconnect jitter. Overrides [operator] seed.
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// The haptic device: sim (the simulated surgeon and Omni) or udp (an external device
    /// process over the bridge, [devices.udp], docs/BRIDGE.md). Overrides [devices] kind.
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
    /// 127.0.0.1:7080).
    #[arg(long, value_name = "ADDR|off")]
    pub http: Option<String>,
    /// The file holding the API's bearer token. Overrides $TELEOP_API_TOKEN and [http]
    /// token_file; without any of them a token is generated and printed once on stdout.
    #[arg(long, value_name = "PATH")]
    pub api_token_file: Option<PathBuf>,
}

const EXAMPLES: &str = "\
Examples:
  master-station --connect 127.0.0.1:4433 --certs certs
  master-station --config master.toml --mode auto --duration-s 60
  master-station --connect 127.0.0.1:4433 --certs certs --record master.mcap
  master-station --print-default-config > master.toml
  master-station --connect 127.0.0.1:4433 --certs certs --http 127.0.0.1:0 --api-token-file token
  printf 'mode kv\\n' | master-station --connect slave.lab:4433 --certs certs";

impl Cli {
    /// The configuration: the file (or the defaults) with the flags applied, validated.
    pub fn settings(&self) -> anyhow::Result<MasterFile> {
        let mut file = match &self.config {
            Some(path) => MasterFile::load(path)?,
            None => MasterFile::default(),
        };
        if let Some(addr) = &self.connect {
            file.network.connect = addr.clone();
        }
        if let Some(dir) = &self.certs {
            file.network.cert_dir = dir.clone();
        }
        if let Some(mode) = self.mode {
            file.station.mode = mode;
        }
        if let Some(kind) = self.operator {
            file.operator.kind = kind;
        }
        if let Some(seed) = self.seed {
            file.operator.seed = seed;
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
