//! The master's part of the command line: `--connect`, `--operator`, and its `--help`
//! texts (the shared flags are in [`crate::cli`]).
//!
//! The texts below are the `--help` text, so `[station] mode` names a file section, not a
//! Rust item.
#![allow(rustdoc::broken_intra_doc_links)]

use super::config_file::MasterFile;
use crate::role::{Help, RoleFlags};
use clap::Args;
use teleop_sim::operator::OperatorKind;

/// The command line of `master-station`.
pub type Cli = crate::cli::Cli<MasterFlags>;

/// The master's own flags.
#[derive(Debug, Args)]
pub struct MasterFlags {
    /// The slave's address, host:port. Overrides [network] connect (default 127.0.0.1:4433).
    #[arg(long, value_name = "ADDR")]
    pub connect: Option<String>,
    /// The simulated operator: palpation, sine or hold. Overrides [operator] kind.
    #[arg(long, value_name = "KIND")]
    pub operator: Option<OperatorKind>,
}

impl RoleFlags for MasterFlags {
    type File = MasterFile;
    const HELP: Help = HELP;

    fn apply(&self, seed: Option<u64>, file: &mut MasterFile) {
        if let Some(addr) = &self.connect {
            file.network.connect = addr.clone();
        }
        if let Some(kind) = self.operator {
            file.operator.kind = kind;
        }
        if let Some(seed) = seed {
            file.operator.seed = seed;
        }
    }
}

/// `master-station --help`.
pub const HELP: Help = Help {
    about: "master-station: the surgeon's side of the teleop haptic-teleoperation service.",
    long_about: "\
Runs the 1 kHz haptic loop on a dedicated thread (absolute deadlines: sleep, then spin the
last 150 µs) with a simulated surgeon palpating through a simulated Phantom Omni, and
connects to a slave-station over QUIC with mutual TLS. It sends position commands
downstream and renders the force from what comes back — in the model-mediated modes (kv,
hc, auto) from the contact parameters the slave estimates, so the surgeon feels the tissue
without the network delay.

The master connects with a backoff and, if the link drops, reconnects with a fresh
session; meanwhile the force fades out and the slave's watchdog holds, then retracts the
tool. A certificate the slave refuses (or a slave whose certificate our CA did not sign)
ends the program with an error: retrying cannot fix it.

While running, lines on stdin (a terminal or a pipe) steer it:

  mode NAME   switch the feedback mode (direct, spring, kv, hc, wave, auto)
  estop       latch the e-stop on both stations
  reset       clear it

Logs go to stderr (RUST_LOG, default info), with a status line every second. Settings come
from --config FILE (see --print-default-config for every key, with units and defaults);
the flags below override the file.",
    examples: "\
Examples:
  master-station --connect 127.0.0.1:4433 --certs certs
  master-station --config master.toml --mode auto --duration-s 60
  master-station --connect 127.0.0.1:4433 --certs certs --record master.mcap
  master-station --print-default-config > master.toml
  master-station --connect 127.0.0.1:4433 --certs certs --http 127.0.0.1:0 --api-token-file token
  printf 'mode kv\\n' | master-station --connect slave.lab:4433 --certs certs",
    flags: &[
        (
            "mode",
            "Feedback mode at start-up: direct, spring, kv, hc, wave or auto. Overrides \
             [station] mode (default hc)",
        ),
        (
            "seed",
            "Seed of the simulated operator and the reconnect jitter. Overrides [operator] seed",
        ),
        (
            "device",
            "The haptic device: sim (the simulated surgeon and Omni) or udp (an external device \
             process over the bridge, [devices.udp], docs/BRIDGE.md). Overrides [devices] kind",
        ),
    ],
};
