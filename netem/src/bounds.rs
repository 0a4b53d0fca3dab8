//! The range of every impairment value, in one place: [`LinkConfig::validate`] checks them,
//! and the `netem` relay's command line, its TOML file and its HTTP API check each value
//! against the same [`Bound`] before merging it (so a bad value is refused by all three, with
//! the same words).
//!
//! The bounds are what a teleoperation link can sensibly be and what keeps the model from
//! wedging: a delay of at most a minute, a rate of at least 1 kbit/s (at 1e-300 kbit/s one
//! packet would hold the link for longer than the universe has existed), a queue of at most
//! [`MAX_QUEUE_LIMIT_PACKETS`].
//!
//! [`LinkConfig::validate`]: crate::LinkConfig::validate

use crate::error::ConfigError;

/// Largest accepted `delay_ms` and `jitter_ms`, in milliseconds (one minute). A packet's
/// total delay (delay plus jitter) is also clamped to `[0, MAX_DELAY_MS]`.
pub const MAX_DELAY_MS: f64 = 60_000.0;

/// Smallest accepted `rate_kbit`, in kbit/s: a 1500-byte packet then takes 12 s.
pub const MIN_RATE_KBIT: f64 = 1.0;

/// Largest accepted `rate_kbit`, in kbit/s (100 Gbit/s).
pub const MAX_RATE_KBIT: f64 = 100_000_000.0;

/// Largest accepted `queue_limit_packets` (100 s of 1 kHz traffic; at most ~6.5 GB of the
/// largest UDP datagrams, ~150 MB of 1500-byte ones).
pub const MAX_QUEUE_LIMIT_PACKETS: usize = 100_000;

/// A closed or half-open range of one kind of value, with the words that describe it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    lo: f64,
    hi: f64,
    /// Whether `hi` itself is accepted (`lo` always is, except for [`GE_R`]).
    hi_closed: bool,
    lo_closed: bool,
    expected: &'static str,
}

impl Bound {
    /// Whether `v` is in range (never for NaN or an infinity).
    pub fn contains(&self, v: f64) -> bool {
        let above = if self.lo_closed {
            v >= self.lo
        } else {
            v > self.lo
        };
        let below = if self.hi_closed {
            v <= self.hi
        } else {
            v < self.hi
        };
        v.is_finite() && above && below
    }

    /// What is accepted, in words with the unit, e.g. `a finite number in [0, 60000] ms`.
    pub fn expected(&self) -> &'static str {
        self.expected
    }

    /// `v` if in range, else a [`ConfigError`] naming `field`, the value and the range.
    pub fn check(&self, field: &'static str, v: f64) -> Result<f64, ConfigError> {
        if self.contains(v) {
            Ok(v)
        } else {
            Err(ConfigError::OutOfRange {
                field,
                value: v,
                expected: self.expected,
            })
        }
    }
}

const fn closed(lo: f64, hi: f64, expected: &'static str) -> Bound {
    Bound {
        lo,
        hi,
        lo_closed: true,
        hi_closed: true,
        expected,
    }
}

/// `delay_ms` and `jitter_ms`.
pub const DELAY_MS: Bound = closed(0.0, MAX_DELAY_MS, "a finite number in [0, 60000] ms");

/// Every probability (`loss.probability`, `duplicate_probability`, `reorder_probability`,
/// the Gilbert-Elliott `p`, `loss_bad`, `loss_good`).
pub const PROBABILITY: Bound = closed(0.0, 1.0, "a probability in [0, 1]");

/// The Gilbert-Elliott `r` (P(bad → good)): 0 would never leave the bad state.
pub const GE_R: Bound = Bound {
    lo: 0.0,
    hi: 1.0,
    lo_closed: false,
    hi_closed: true,
    expected: "a probability in (0, 1] (r = 0 would never leave the bad state)",
};

/// `jitter_correlation`.
pub const CORRELATION: Bound = Bound {
    lo: 0.0,
    hi: 1.0,
    lo_closed: true,
    hi_closed: false,
    expected: "a number in [0, 1)",
};

/// `rate_kbit` when given (absent: unlimited).
pub const RATE_KBIT: Bound = closed(
    MIN_RATE_KBIT,
    MAX_RATE_KBIT,
    "a rate in [1, 100000000] kbit/s, or none for unlimited",
);

/// `queue_limit_packets`, compared as a number.
pub const QUEUE_LIMIT_PACKETS: Bound = closed(
    1.0,
    MAX_QUEUE_LIMIT_PACKETS as f64,
    "a whole number of packets in [1, 100000]",
);

/// `queue_limit_packets`: `n` if in range, else the error naming the field.
pub fn check_queue_limit(field: &'static str, n: u64) -> Result<usize, ConfigError> {
    // u64 → f64 is exact up to 2^53, far above the bound; beyond it the check still fails.
    QUEUE_LIMIT_PACKETS.check(field, n as f64)?;
    usize::try_from(n).map_err(|_| ConfigError::OutOfRange {
        field,
        value: n as f64,
        expected: QUEUE_LIMIT_PACKETS.expected,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_words_state_the_numbers() {
        assert!(DELAY_MS.expected().contains(&format!("{MAX_DELAY_MS}")));
        assert!(RATE_KBIT
            .expected()
            .contains(&format!("[{MIN_RATE_KBIT}, {MAX_RATE_KBIT}]")));
        assert!(QUEUE_LIMIT_PACKETS
            .expected()
            .contains(&format!("{MAX_QUEUE_LIMIT_PACKETS}")));
    }

    #[test]
    fn ends_are_as_stated_and_nan_and_infinities_never_pass() {
        assert!(DELAY_MS.contains(0.0) && DELAY_MS.contains(MAX_DELAY_MS));
        assert!(!DELAY_MS.contains(MAX_DELAY_MS + 0.001) && !DELAY_MS.contains(-1e-9));
        assert!(RATE_KBIT.contains(1.0) && RATE_KBIT.contains(MAX_RATE_KBIT));
        for tiny in [1e-300, 0.0, -1.0, 0.999] {
            assert!(!RATE_KBIT.contains(tiny), "{tiny}");
        }
        assert!(CORRELATION.contains(0.0) && !CORRELATION.contains(1.0));
        assert!(!GE_R.contains(0.0) && GE_R.contains(1.0));
        for b in [DELAY_MS, PROBABILITY, GE_R, CORRELATION, RATE_KBIT] {
            for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                assert!(!b.contains(v), "{b:?} {v}");
            }
        }
        assert_eq!(check_queue_limit("q", 1), Ok(1));
        assert_eq!(check_queue_limit("q", 100_000), Ok(100_000));
        assert_eq!(check_queue_limit("q", 0).unwrap_err().field(), "q");
        assert!(check_queue_limit("q", 100_001).is_err());
        assert!(check_queue_limit("q", u64::MAX).is_err());
    }
}
