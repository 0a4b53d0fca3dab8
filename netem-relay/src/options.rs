//! The value ranges of the impairment options, checked in one place for both front ends: the
//! command line ([`cli`](crate::cli)) and the HTTP API ([`impairment`](crate::impairment)).
//!
//! Each check takes an already-parsed value and returns it, or says what was expected (the
//! caller adds the option's or field's name and the value). The CLI parses text first (and
//! accepts percentages); the API gets JSON numbers. Both then run the merged config through
//! [`LinkConfig::validate`](teleop_netem::LinkConfig::validate).

use teleop_netem::{GilbertElliott, MAX_DELAY_MS};

/// What `delay_ms` and `jitter_ms` accept.
pub(crate) const EXPECTED_MS: &str = "milliseconds in [0, 3600000]";
/// What a probability (`loss`, `reorder`, `duplicate`, a `gemodel` parameter) accepts.
pub(crate) const EXPECTED_PROBABILITY: &str = "a probability in [0, 1]";
/// What `correlation` accepts.
pub(crate) const EXPECTED_CORRELATION: &str = "a correlation in [0, 1)";
/// What `rate_kbit` accepts.
pub(crate) const EXPECTED_RATE: &str = "a rate > 0 kbit/s (none for unlimited)";
/// What `queue_limit` accepts.
pub(crate) const EXPECTED_QUEUE_LIMIT: &str = "a whole number of packets ≥ 1";

/// A finite number, else what was expected.
fn finite(v: f64, expected: &str) -> Result<f64, String> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("expected a finite number: {expected}"))
    }
}

/// `delay_ms`, `jitter_ms`: milliseconds in `[0, MAX_DELAY_MS]`.
pub(crate) fn check_ms(v: f64) -> Result<f64, String> {
    let v = finite(v, EXPECTED_MS)?;
    if (0.0..=MAX_DELAY_MS).contains(&v) {
        Ok(v)
    } else {
        Err(format!("expected {EXPECTED_MS}"))
    }
}

/// `loss`, `reorder`, `duplicate`: a probability in `[0, 1]`.
pub(crate) fn check_probability(v: f64) -> Result<f64, String> {
    let v = finite(v, EXPECTED_PROBABILITY)?;
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("expected {EXPECTED_PROBABILITY}"))
    }
}

/// `correlation`: in `[0, 1)`.
pub(crate) fn check_correlation(v: f64) -> Result<f64, String> {
    let v = finite(v, EXPECTED_CORRELATION)?;
    if (0.0..1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("expected {EXPECTED_CORRELATION}"))
    }
}

/// `rate_kbit`: finite and > 0.
pub(crate) fn check_rate(v: f64) -> Result<f64, String> {
    let v = finite(v, EXPECTED_RATE)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!("expected {EXPECTED_RATE}"))
    }
}

/// `queue_limit`: at least one packet.
pub(crate) fn check_queue_limit(n: u64) -> Result<usize, String> {
    match usize::try_from(n) {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err(format!("expected {EXPECTED_QUEUE_LIMIT}")),
    }
}

/// `gemodel`: each parameter a probability, and `r` > 0; the error names the parameter
/// (`p`, `r`, `loss_bad`, `loss_good`).
pub(crate) fn check_gemodel(ge: GilbertElliott) -> Result<GilbertElliott, (&'static str, String)> {
    for (name, value) in [
        ("p", ge.p),
        ("r", ge.r),
        ("loss_bad", ge.loss_bad),
        ("loss_good", ge.loss_good),
    ] {
        check_probability(value).map_err(|err| (name, err))?;
    }
    if ge.r == 0.0 {
        return Err((
            "r",
            "expected r > 0 (r = 0 never leaves the bad state)".to_owned(),
        ));
    }
    Ok(ge)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_accept_their_bounds_and_refuse_beyond() {
        assert_eq!(check_ms(0.0), Ok(0.0));
        assert_eq!(check_ms(MAX_DELAY_MS), Ok(MAX_DELAY_MS));
        assert!(check_ms(-0.1).unwrap_err().contains("[0, 3600000]"));
        assert!(check_ms(f64::NAN).is_err());
        assert_eq!(check_probability(1.0), Ok(1.0));
        assert!(check_probability(1.5).unwrap_err().contains("[0, 1]"));
        assert!(check_probability(f64::INFINITY).is_err());
        assert!(check_correlation(1.0).unwrap_err().contains("[0, 1)"));
        assert_eq!(check_correlation(0.99), Ok(0.99));
        assert!(check_rate(0.0).is_err());
        assert_eq!(check_rate(0.5), Ok(0.5));
        assert!(check_queue_limit(0).is_err());
        assert_eq!(check_queue_limit(1), Ok(1));
    }

    #[test]
    fn gemodel_names_the_bad_parameter() {
        let ok = GilbertElliott::simple(0.01, 0.25);
        assert_eq!(check_gemodel(ok), Ok(ok));
        let bad_r = GilbertElliott::simple(0.01, 0.0);
        assert_eq!(check_gemodel(bad_r).unwrap_err().0, "r");
        let bad_h = GilbertElliott {
            loss_bad: 2.0,
            ..ok
        };
        assert_eq!(check_gemodel(bad_h).unwrap_err().0, "loss_bad");
    }
}
