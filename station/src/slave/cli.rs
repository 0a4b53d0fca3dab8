//! The slave's part of the command line: `--listen`, `--env`, and its `--help` texts (the
//! shared flags are in [`crate::cli`]).
//!
//! The texts below are the `--help` text, so `[station] mode` names a file section, not a
//! Rust item.
#![allow(rustdoc::broken_intra_doc_links)]

use super::config_file::{EnvironmentSection, SlaveFile};
use crate::role::{Help, RoleFlags};
use clap::Args;
use std::net::SocketAddr;

/// The command line of `slave-station`.
pub type Cli = crate::cli::Cli<SlaveFlags>;

/// The slave's own flags.
#[derive(Debug, Args)]
pub struct SlaveFlags {
    /// Listen on this ip:port (port 0: any free port). Overrides [network] listen (default
    /// 127.0.0.1:4433).
    #[arg(long, value_name = "ADDR")]
    pub listen: Option<SocketAddr>,
    /// The simulated tissue: a preset (foam, tissue, foam-to-tissue) or an environment
    /// FILE.toml. Overrides [environment].
    #[arg(long, value_name = "NAME")]
    pub env: Option<String>,
}

impl RoleFlags for SlaveFlags {
    type File = SlaveFile;
    const HELP: Help = HELP;

    fn apply(&self, seed: Option<u64>, file: &mut SlaveFile) {
        if let Some(addr) = self.listen {
            file.network.listen = addr;
        }
        if let Some(env) = &self.env {
            file.environment = EnvironmentSection::from_flag(env);
        }
        if let Some(seed) = seed {
            file.devices.seed = seed;
        }
    }
}

/// `slave-station --help`.
pub const HELP: Help = Help {
    about: "slave-station: the robot's side of the teleop haptic-teleoperation service.",
    long_about: "\
Runs the 200 Hz control and estimation loop on a dedicated thread (absolute deadlines:
sleep, then spin the last 150 µs) against a simulated robot whose tool touches simulated
tissue through a simulated force sensor (physics at 10 kHz inside the loop, averaged to
one reading per tick). It listens for one master-station at a time over QUIC with mutual
TLS, follows the master's position commands, estimates the tissue online (EWRLS with
adaptive forgetting) and sends only the parameters back.

Masters whose certificate our CA did not sign are refused, and the log says so. While a
master is connected, others are turned away. When the link drops, the watchdog holds the
tool after 100 ms and retracts it above the surface after 1 s; a master that reconnects
starts a fresh session.

Prints `listening on ADDR` on stdout once bound (useful with port 0). Logs go to stderr
(RUST_LOG, default info), with a status line every second. Settings come from
--config FILE (see --print-default-config for every key, with units and defaults); the
flags below override the file.",
    examples: "\
Examples:
  slave-station --listen 0.0.0.0:4433 --certs certs
  slave-station --config slave.toml --env foam-to-tissue
  slave-station --listen 127.0.0.1:4433 --certs certs --record slave.mcap
  slave-station --listen 127.0.0.1:0 --certs certs --duration-s 30
  slave-station --listen 127.0.0.1:0 --certs certs --http 127.0.0.1:0 --api-token-file token
  slave-station --print-default-config > slave.toml",
    flags: &[
        (
            "mode",
            "Mode at start-up, until a master asks for its own: direct, spring, kv, hc, wave or \
             auto. Overrides [station] mode (default hc)",
        ),
        (
            "seed",
            "Seed of the simulated force sensor's noise. Overrides [devices] seed",
        ),
        (
            "device",
            "The robot side: sim (the simulated robot, sensor and tissue) or udp (an external \
             robot controller over the bridge, [devices.udp], docs/BRIDGE.md). Overrides \
             [devices] kind",
        ),
    ],
};
