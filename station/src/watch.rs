//! The log lines both stations write on a change of what their core reports — the peer's
//! hello, the mode, the e-stop, invalid messages — each once per change ([`Watch`]). What
//! else a role logs on a change (the master's fade, the slave's contact and watchdog) stays
//! in the role.

use teleop_wire::{DecodeError, EStopReason, Mode};
use tracing::{info, warn};

/// Remembers what was last logged, to log changes once; reset for a new session.
#[derive(Debug, Default)]
pub struct Watch {
    hello: bool,
    mode: Option<Mode>,
    estop: Option<u16>,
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

    /// The e-stop latch (its reason code); `latched` is the line when it latches.
    pub fn estop(&mut self, estop: Option<u16>, latched: &str) {
        if estop != self.estop {
            match estop {
                Some(code) => warn!(reason = %EStopReason::from(code), "{latched}"),
                None => info!("e-stop cleared"),
            }
            self.estop = estop;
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
