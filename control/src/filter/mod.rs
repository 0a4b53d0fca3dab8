//! Low-pass filtering of the control signals (thesis §4.3.2, Table 6.2).
//!
//! The thesis's central filtering finding: filter x, ẋ and F *alike*. Filtering only ẋ and F
//! delays them against x, and the estimator attributes the phase lag to the damping term, which
//! goes negative (§4.3.2, Fig. 4.6–4.9). [`FilterBank`] applies one filter to all three.

mod bank;
mod butterworth;

pub use bank::FilterBank;
pub use butterworth::Butterworth1;
