//! The log lines both stations write on a change of what their core reports — the peer's
//! hello, the mode, the e-stop latches, waiting for alignment, invalid messages — each once per
//! change ([`Watch`]). What
//! else a role logs on a change (the master's fade, the slave's contact and watchdog) stays
//! in the role.

use teleop_wire::{Alignment, DecodeError, Latches, Mode};
use tracing::{info, warn};

/// Remembers what was last logged, to log changes once; reset for a new session.
#[derive(Debug, Default)]
pub struct Watch {
    hello: bool,
    mode: Option<Mode>,
    latches: Latches,
    aligning: bool,
    invalid: u64,
}

impl Watch {
    /// `connected`: the peer (`the slave`, `the master`) said hello on this session.
    pub fn hello(&mut self, connected: bool, peer: &str) {
        if connected && !self.hello {
            info!("{peer} said hello: session established");
        }
        self.hello = connected;
    }

    /// The mode in force; `changed` says so (not logged for the first).
    pub fn mode(&mut self, mode: Mode, changed: &str) {
        if self.mode != Some(mode) {
            if self.mode.is_some() {
                info!(mode = %mode, "{changed}");
            }
            self.mode = Some(mode);
        }
    }

    /// The e-stop latches in force; `latched` is the line when one latches.
    pub fn estop(&mut self, latches: Latches, latched: &str) {
        if latches != self.latches {
            if latches.any() {
                let by: Vec<String> = latches
                    .iter()
                    .map(|(origin, reason)| format!("{origin} ({reason})"))
                    .collect();
                warn!(latches = %by.join(", "), "{latched}");
            } else {
                info!("e-stop cleared");
            }
            self.latches = latches;
        }
    }

    /// Whether the slave waits for alignment (and how far the stylus is when it starts).
    pub fn alignment(&mut self, alignment: Option<Alignment>) {
        if alignment.is_some() != self.aligning {
            match alignment {
                Some(a) => warn!(
                    distance_mm = a.distance_mm.unwrap_or(f64::NAN),
                    align_mm = a.align_mm,
                    "waiting for alignment: the slave holds until the stylus is within align_mm"
                ),
                None => info!("aligned: the slave follows again"),
            }
            self.aligning = alignment.is_some();
        }
    }

    /// The count of invalid messages from `peer`, and the last one's error.
    pub fn invalid(&mut self, invalid: u64, last: Option<&DecodeError>, peer: &str) {
        if invalid > self.invalid {
            if let Some(e) = last {
                warn!(
                    invalid,
                    "dropped invalid messages from {peer}; the last: {e}"
                );
            }
            self.invalid = invalid;
        }
    }
}
