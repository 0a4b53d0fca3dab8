//! Which station is speaking: the master or the slave.

use serde::{Deserialize, Serialize};
use std::fmt;

/// Which station is speaking.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// The surgeon's side: haptic device, renders forces, sends position commands.
    Master,
    /// The robot's side: tool and tissue, estimates the environment.
    Slave,
}

impl Role {
    /// `master` or `slave`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Role::Master => "master",
            Role::Slave => "slave",
        }
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}
