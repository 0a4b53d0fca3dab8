//! The value checks of the impairment options, for every front end: the command line
//! ([`cli`](crate::cli)), the `--config` file and the HTTP API
//! ([`impairment`](crate::impairment)). The ranges themselves are the model's
//! ([`teleop_netem::Bound`]s, which [`LinkConfig::validate`](teleop_netem::LinkConfig::validate)
//! checks too), so all of them accept and refuse the same values in the same words.
//!
//! Each check takes an already-parsed value and returns it, or says what was expected (the
//! caller adds the option's or field's name and the value). The CLI parses text first (and
//! accepts percentages); the file and the API get numbers. All then run the merged config
//! through [`LinkConfig::validate`](teleop_netem::LinkConfig::validate).

use teleop_netem::{
    Bound, GilbertElliott, CORRELATION, DELAY_MS, GE_R, PROBABILITY, QUEUE_LIMIT_PACKETS, RATE_KBIT,
};

/// `v` if `bound` holds it, else `expected …` in the bound's words.
fn within(bound: Bound, v: f64) -> Result<f64, String> {
    if bound.contains(v) {
        Ok(v)
    } else {
        Err(format!("expected {}", bound.expected()))
    }
}

/// `delay_ms`, `jitter_ms`: milliseconds in `[0, MAX_DELAY_MS]`.
pub(crate) fn check_ms(v: f64) -> Result<f64, String> {
    within(DELAY_MS, v)
}

/// `loss`, `reorder`, `duplicate`: a probability in `[0, 1]`.
pub(crate) fn check_probability(v: f64) -> Result<f64, String> {
    within(PROBABILITY, v)
}

/// `correlation`: in `[0, 1)`.
pub(crate) fn check_correlation(v: f64) -> Result<f64, String> {
    within(CORRELATION, v)
}

/// `rate_kbit`: in `[MIN_RATE_KBIT, MAX_RATE_KBIT]`.
pub(crate) fn check_rate(v: f64) -> Result<f64, String> {
    within(RATE_KBIT, v)
}

/// `queue_limit`: a whole number of packets in `[1, MAX_QUEUE_LIMIT_PACKETS]`.
pub(crate) fn check_queue_limit(n: u64) -> Result<usize, String> {
    teleop_netem::check_queue_limit("queue_limit", n)
        .map_err(|_| format!("expected {}", QUEUE_LIMIT_PACKETS.expected()))
}

/// `gemodel`: each parameter a probability, and `r` > 0; the error names the parameter
/// (`p`, `r`, `loss_bad`, `loss_good`).
pub(crate) fn check_gemodel(ge: GilbertElliott) -> Result<GilbertElliott, (&'static str, String)> {
    for (name, bound, value) in [
        ("p", PROBABILITY, ge.p),
        ("r", GE_R, ge.r),
        ("loss_bad", PROBABILITY, ge.loss_bad),
        ("loss_good", PROBABILITY, ge.loss_good),
    ] {
        within(bound, value).map_err(|err| (name, err))?;
    }
    Ok(ge)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_accept_their_bounds_and_refuse_beyond() {
        use teleop_netem::{MAX_DELAY_MS, MAX_QUEUE_LIMIT_PACKETS, MAX_RATE_KBIT};
        assert_eq!(check_ms(0.0), Ok(0.0));
        assert_eq!(check_ms(MAX_DELAY_MS), Ok(MAX_DELAY_MS));
        assert!(check_ms(-0.1).unwrap_err().contains("[0, 60000]"));
        assert!(check_ms(60_001.0).unwrap_err().contains("[0, 60000]"));
        assert!(check_ms(f64::NAN).is_err());
        assert_eq!(check_probability(1.0), Ok(1.0));
        assert!(check_probability(1.5).unwrap_err().contains("[0, 1]"));
        assert!(check_probability(f64::INFINITY).is_err());
        assert!(check_correlation(1.0).unwrap_err().contains("[0, 1)"));
        assert_eq!(check_correlation(0.99), Ok(0.99));
        for bad in [1e-300, 0.0, -1.0, 0.5, f64::NAN, 1e9] {
            let err = check_rate(bad).unwrap_err();
            assert!(err.contains("[1, 100000000] kbit/s"), "{bad}: {err}");
        }
        assert_eq!(check_rate(1.0), Ok(1.0));
        assert_eq!(check_rate(MAX_RATE_KBIT), Ok(MAX_RATE_KBIT));
        assert!(check_queue_limit(0).is_err());
        assert_eq!(check_queue_limit(1), Ok(1));
        assert_eq!(
            check_queue_limit(MAX_QUEUE_LIMIT_PACKETS as u64),
            Ok(MAX_QUEUE_LIMIT_PACKETS)
        );
        assert!(check_queue_limit(MAX_QUEUE_LIMIT_PACKETS as u64 + 1)
            .unwrap_err()
            .contains("[1, 100000]"));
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
