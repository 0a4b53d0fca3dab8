//! Why an e-stop was raised and who raised it: what every e-stop message and latch carries.

use serde::{Deserialize, Serialize};
use std::fmt;

/// Who latched an e-stop, as a core reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EStopOrigin {
    /// This station: its own e-stop (console, HTTP, a button, the device) or, at the slave,
    /// the force limit.
    Local,
    /// The peer said so (its own e-stop, or its latch re-sent on reconnect).
    Peer,
}

/// Why an e-stop was raised. On the wire a `u16` code, so that a code this build does not
/// know still stops the robot (as [`EStopReason::Other`]) instead of failing to decode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(from = "u16", into = "u16")]
pub enum EStopReason {
    /// Code 0: no reason given.
    Unspecified,
    /// Code 1: an operator pressed e-stop (device button, dashboard or HTTP).
    Operator,
    /// Code 2: the slave watchdog saw no valid command for too long.
    Watchdog,
    /// Code 3: a force limit was exceeded.
    ForceLimit,
    /// Code 4: the tool left the permitted workspace.
    WorkspaceLimit,
    /// Code 5: a speed limit was exceeded.
    SpeedLimit,
    /// Code 6: the peer kept sending malformed or invalid messages.
    Protocol,
    /// A code without a name here (7 and up); named codes always decode to their variant.
    Other(u16),
}

impl EStopReason {
    /// The wire code.
    pub const fn code(self) -> u16 {
        match self {
            EStopReason::Unspecified => 0,
            EStopReason::Operator => 1,
            EStopReason::Watchdog => 2,
            EStopReason::ForceLimit => 3,
            EStopReason::WorkspaceLimit => 4,
            EStopReason::SpeedLimit => 5,
            EStopReason::Protocol => 6,
            EStopReason::Other(code) => code,
        }
    }
}

impl From<u16> for EStopReason {
    fn from(code: u16) -> Self {
        match code {
            0 => EStopReason::Unspecified,
            1 => EStopReason::Operator,
            2 => EStopReason::Watchdog,
            3 => EStopReason::ForceLimit,
            4 => EStopReason::WorkspaceLimit,
            5 => EStopReason::SpeedLimit,
            6 => EStopReason::Protocol,
            other => EStopReason::Other(other),
        }
    }
}

impl From<EStopReason> for u16 {
    fn from(reason: EStopReason) -> Self {
        reason.code()
    }
}

impl fmt::Display for EStopReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EStopReason::Unspecified => f.write_str("unspecified"),
            EStopReason::Operator => f.write_str("operator"),
            EStopReason::Watchdog => f.write_str("watchdog"),
            EStopReason::ForceLimit => f.write_str("force limit"),
            EStopReason::WorkspaceLimit => f.write_str("workspace limit"),
            EStopReason::SpeedLimit => f.write_str("speed limit"),
            EStopReason::Protocol => f.write_str("protocol errors"),
            EStopReason::Other(code) => write!(f, "code {code}"),
        }
    }
}
