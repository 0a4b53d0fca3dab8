//! The feedback mode: which signals travel and how the master computes its force
//! (docs/ARCHITECTURE.md#what-travels-per-mode).

use crate::error::ParseModeError;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// How force feedback is produced; chosen at start-up and switchable at run time with
/// [`ModeSwitch`](crate::ModeSwitch).
///
/// The lower-case names (`direct`, `spring`, `kv`, `hc`, `wave`, `auto`) are used on the
/// command line, in configuration files, in JSON recordings and by [`FromStr`]/[`Display`](fmt::Display).
/// On the wire the mode is its variant index, in the order declared here.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Direct force feedback: the master renders the slave's measured force (eq. 5.1).
    Direct,
    /// The spring adaptor: slave force plus a spring on the position mismatch (eq. 5.2–5.3).
    Spring,
    /// Model-mediated with Kelvin-Voigt parameters (eq. 5.4).
    Kv,
    /// Model-mediated with Hunt-Crossley parameters (eq. 5.5).
    Hc,
    /// Wave variables (Niemeyer–Slotine), passive for any constant delay.
    Wave,
    /// Hunt-Crossley with confidence, blended into wave variables while the model is not
    /// trusted. The default.
    #[default]
    Auto,
}

impl Mode {
    /// Every mode, in wire order.
    pub const ALL: [Mode; 6] = [
        Mode::Direct,
        Mode::Spring,
        Mode::Kv,
        Mode::Hc,
        Mode::Wave,
        Mode::Auto,
    ];

    /// The lower-case name: `direct`, `spring`, `kv`, `hc`, `wave` or `auto`.
    pub const fn name(self) -> &'static str {
        match self {
            Mode::Direct => "direct",
            Mode::Spring => "spring",
            Mode::Kv => "kv",
            Mode::Hc => "hc",
            Mode::Wave => "wave",
            Mode::Auto => "auto",
        }
    }
}

impl fmt::Display for Mode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Mode {
    type Err = ParseModeError;

    /// Parses a lower-case mode name exactly as [`Mode::name`] spells it.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Mode::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| ParseModeError { got: s.to_owned() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_are_the_documented_ones() {
        let names: Vec<String> = Mode::ALL.iter().map(Mode::to_string).collect();
        assert_eq!(names, ["direct", "spring", "kv", "hc", "wave", "auto"]);
        for m in Mode::ALL {
            assert_eq!(m.name().parse::<Mode>(), Ok(m));
        }
    }

    #[test]
    fn default_is_auto() {
        assert_eq!(Mode::default(), Mode::Auto);
    }

    #[test]
    fn unknown_names_are_rejected_with_the_name_and_the_choices() {
        for bad in ["", "Auto", "KV", "hunt-crossley", " wave", "wave "] {
            let err = bad.parse::<Mode>().unwrap_err();
            assert_eq!(err.got, bad);
            let msg = err.to_string();
            assert!(msg.contains(&format!("'{bad}'")), "{msg}");
            assert!(msg.contains("direct, spring, kv, hc, wave, auto"), "{msg}");
        }
    }
}
