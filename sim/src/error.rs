//! The crate's one error type: a configuration value that cannot be used.
//!
//! Every variant names the field (with its path, e.g. `from.layers[1].k`), the offending value
//! and what was expected, so a bad file fails at start-up with a message a user can act on.

use thiserror::Error;

/// A configuration that cannot be used: bad TOML, an unknown or missing key, or a bad value.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ConfigError {
    /// The TOML text does not parse or does not fit the schema. The message comes from the
    /// `toml` crate and names the key, e.g. "unknown field `kk`, expected one of `kind`, …".
    #[error("bad environment TOML: {0}")]
    Toml(String),
    /// A value is out of range or not finite.
    #[error("invalid {field} = {value}: expected {expected}")]
    Invalid {
        /// Field path, e.g. `layers[1].depth_mm`.
        field: String,
        /// The offending value, as written.
        value: String,
        /// What would have been accepted.
        expected: String,
    },
    /// A field the chosen `kind` needs is absent.
    #[error("missing {field}: required for kind = \"{kind}\"")]
    Missing {
        /// Field path.
        field: String,
        /// The environment kind that needs it.
        kind: String,
    },
    /// A field is present that the chosen `kind` does not use (a likely typo or mix-up).
    #[error("{field} is not used by kind = \"{kind}\"")]
    NotAllowed {
        /// Field path.
        field: String,
        /// The environment kind.
        kind: String,
    },
    /// `kind` (or a preset name, or an operator kind) is not one this crate knows.
    #[error("unknown {field} \"{value}\": expected one of {expected}")]
    Unknown {
        /// What was being chosen: `kind`, `preset`, `operator`.
        field: String,
        /// The name given.
        value: String,
        /// The names accepted.
        expected: String,
    },
}

impl ConfigError {
    /// An [`ConfigError::Invalid`] for a floating-point value.
    pub(crate) fn invalid(field: impl Into<String>, value: f64, expected: &str) -> Self {
        ConfigError::Invalid {
            field: field.into(),
            value: format!("{value}"),
            expected: expected.to_string(),
        }
    }
}

/// Check `value` is finite and strictly positive.
pub(crate) fn positive(field: &str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::invalid(field, value, "a finite number > 0"))
    }
}

/// Check `value` is finite and ≥ 0.
pub(crate) fn non_negative(field: &str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::invalid(field, value, "a finite number >= 0"))
    }
}

/// Check `value` is finite.
pub(crate) fn finite(field: &str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(ConfigError::invalid(field, value, "a finite number"))
    }
}

/// Check `lo <= value <= hi` (and finite).
pub(crate) fn in_range(field: &str, value: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            field,
            value,
            &format!("a number in [{lo}, {hi}]"),
        ))
    }
}

/// Check a `[lo, hi]` range field: both finite, `0 < lo <= hi`.
pub(crate) fn positive_range(field: &str, range: [f64; 2]) -> Result<(), ConfigError> {
    positive(&format!("{field}[0]"), range[0])?;
    positive(&format!("{field}[1]"), range[1])?;
    if range[0] <= range[1] {
        Ok(())
    } else {
        Err(ConfigError::Invalid {
            field: field.to_string(),
            value: format!("[{}, {}]", range[0], range[1]),
            expected: "[lo, hi] with lo <= hi".to_string(),
        })
    }
}
