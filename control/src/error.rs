//! Typed errors for invalid configuration of the control primitives.

use thiserror::Error;

/// A configuration value outside its valid range. Names the parameter, the value and the range.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{name} = {value} is invalid: expected {expected}")]
pub struct ConfigError {
    /// The parameter's name, as in the config or CLI (`lambda`, `e_max`, `fc_hz`, …).
    pub name: &'static str,
    /// The rejected value.
    pub value: f64,
    /// What would have been accepted, in words.
    pub expected: &'static str,
}

impl ConfigError {
    /// Returns `Ok(value)` when `ok` holds and `value` is finite, otherwise a [`ConfigError`].
    pub fn check(
        name: &'static str,
        value: f64,
        ok: bool,
        expected: &'static str,
    ) -> Result<f64, ConfigError> {
        if ok && value.is_finite() {
            Ok(value)
        } else {
            Err(ConfigError {
                name,
                value,
                expected,
            })
        }
    }
}
