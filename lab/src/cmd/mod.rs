//! One module per subcommand; each takes its parsed arguments and does the whole job.

pub mod analyze;
pub mod demo;
pub mod estimate;
pub mod export;
pub mod fit;
pub mod keygen;
pub mod merge;
pub mod run;
pub mod soak;
pub mod sweep;
pub mod synth;
pub mod thesis;

use crate::InputError;

/// Checks a numeric argument; `what` says what is expected.
pub(crate) fn check_arg(name: &str, v: f64, ok: bool, what: &str) -> Result<f64, InputError> {
    if ok && v.is_finite() {
        Ok(v)
    } else {
        Err(InputError::whole(name, format!("{v}"), what))
    }
}
