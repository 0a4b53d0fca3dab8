//! The canonical order of trials: by environment, then mode (direct, spring, kv, hc, wave, auto),
//! then delay, then seed.

use crate::summary::TrialSummary;
use std::cmp::Ordering;

/// The feedback modes, in the order reports list them (docs/ARCHITECTURE.md#what-travels-per-mode).
pub const MODES: [&str; 6] = ["direct", "spring", "kv", "hc", "wave", "auto"];

/// A mode's position in [`MODES`]; unknown modes sort after all known ones.
pub fn mode_rank(mode: &str) -> usize {
    MODES.iter().position(|m| *m == mode).unwrap_or(MODES.len())
}

/// Compares two modes: known modes in [`MODES`] order, then unknown ones by name.
pub fn cmp_modes(a: &str, b: &str) -> Ordering {
    mode_rank(a).cmp(&mode_rank(b)).then_with(|| a.cmp(b))
}

/// Compares two delays numerically, with -0 equal to +0 (NaN last, as `total_cmp` puts it).
pub fn cmp_delays(a: f64, b: f64) -> Ordering {
    (a + 0.0).total_cmp(&(b + 0.0))
}

/// The canonical row order: (env, mode, delay_ms, seed).
pub fn cmp_trials(a: &TrialSummary, b: &TrialSummary) -> Ordering {
    a.env
        .cmp(&b.env)
        .then_with(|| cmp_modes(&a.mode, &b.mode))
        .then_with(|| cmp_delays(a.delay_ms, b.delay_ms))
        .then_with(|| a.seed.cmp(&b.seed))
}

/// Sorts rows into the canonical order (stable, so exact ties keep their input order).
pub fn sort_trials(rows: &mut [TrialSummary]) {
    rows.sort_by(cmp_trials);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn modes_sort_in_design_order_then_unknown_by_name() {
        let mut m = vec![
            "auto", "zeta", "wave", "alpha", "hc", "kv", "spring", "direct",
        ];
        m.sort_by(|a, b| cmp_modes(a, b));
        assert_eq!(
            m,
            ["direct", "spring", "kv", "hc", "wave", "auto", "alpha", "zeta"]
        );
    }

    #[test]
    fn delays_compare_numerically_and_signed_zeros_are_equal() {
        assert_eq!(cmp_delays(50.0, 150.0), Ordering::Less);
        assert_eq!(cmp_delays(1000.0, 150.0), Ordering::Greater);
        assert_eq!(cmp_delays(-0.0, 0.0), Ordering::Equal);
    }
}
