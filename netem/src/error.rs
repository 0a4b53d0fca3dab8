//! Typed configuration errors: which field, what value, what was expected.

/// A [`LinkConfig`](crate::LinkConfig) field holds a value the model cannot use.
///
/// The message names the field (with its path inside the config, e.g. `loss.r`), the value
/// given and the range expected, so a bad config fails at start-up and says where.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// A numeric field is NaN, infinite or outside its range.
    #[error("netem config: `{field}` = {value} is invalid: expected {expected}")]
    OutOfRange {
        /// Path of the field inside the config, e.g. `jitter_correlation` or `loss.p`.
        field: &'static str,
        /// The value given.
        value: f64,
        /// The accepted range, in words, with its unit.
        expected: &'static str,
    },
}

impl ConfigError {
    /// The path of the offending field, e.g. `loss.p`.
    pub fn field(&self) -> &'static str {
        match self {
            ConfigError::OutOfRange { field, .. } => field,
        }
    }
}
