//! Aggregation over seeds: the metrics of a trial, mean ± sample standard deviation, and the
//! (env, mode, delay) cells of a sweep in canonical order.

use super::order::{cmp_delays, cmp_trials};
use crate::summary::TrialSummary;
use std::cmp::Ordering;

/// A per-trial figure of `results.csv` that reports aggregate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Metric {
    /// `prediction_rmse_palpation_n`, N.
    PredictionRmse,
    /// `estimation_rmse_n`, N.
    EstimationRmse,
    /// `max_force_n`, N.
    MaxForce,
    /// `rms_speed_mm_s`, mm/s.
    RmsSpeed,
    /// `energy_absorbed_mj`, mJ.
    EnergyAbsorbed,
    /// `passivity_min_mj`, mJ.
    PassivityMin,
    /// `uplink_packets_per_s`, 1/s.
    UplinkRate,
}

impl Metric {
    /// The metrics tabulated in `report.md`, in column order.
    pub const REPORTED: [Metric; 5] = [
        Metric::PredictionRmse,
        Metric::EstimationRmse,
        Metric::MaxForce,
        Metric::PassivityMin,
        Metric::UplinkRate,
    ];

    /// The `results.csv` column.
    pub fn column(self) -> &'static str {
        match self {
            Metric::PredictionRmse => "prediction_rmse_palpation_n",
            Metric::EstimationRmse => "estimation_rmse_n",
            Metric::MaxForce => "max_force_n",
            Metric::RmsSpeed => "rms_speed_mm_s",
            Metric::EnergyAbsorbed => "energy_absorbed_mj",
            Metric::PassivityMin => "passivity_min_mj",
            Metric::UplinkRate => "uplink_packets_per_s",
        }
    }

    /// A human name, without the unit.
    pub fn label(self) -> &'static str {
        match self {
            Metric::PredictionRmse => "prediction RMSE",
            Metric::EstimationRmse => "estimation RMSE",
            Metric::MaxForce => "max force",
            Metric::RmsSpeed => "RMS speed",
            Metric::EnergyAbsorbed => "energy absorbed",
            Metric::PassivityMin => "passivity min E(t)",
            Metric::UplinkRate => "uplink rate",
        }
    }

    /// The unit.
    pub fn unit(self) -> &'static str {
        match self {
            Metric::PredictionRmse | Metric::EstimationRmse | Metric::MaxForce => "N",
            Metric::RmsSpeed => "mm/s",
            Metric::EnergyAbsorbed | Metric::PassivityMin => "mJ",
            Metric::UplinkRate => "packets/s",
        }
    }

    /// The trial's value of this metric.
    pub fn of(self, t: &TrialSummary) -> f64 {
        match self {
            Metric::PredictionRmse => t.prediction_rmse_palpation_n,
            Metric::EstimationRmse => t.estimation_rmse_n,
            Metric::MaxForce => t.max_force_n,
            Metric::RmsSpeed => t.rms_speed_mm_s,
            Metric::EnergyAbsorbed => t.energy_absorbed_mj,
            Metric::PassivityMin => t.passivity_min_mj,
            Metric::UplinkRate => t.uplink_packets_per_s,
        }
    }
}

/// Mean and spread of one metric over the seeds of a cell. Non-finite values (NaN: "could not
/// be computed") are left out of `mean` and `std` but counted, so a report can say so.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stats {
    /// Values given.
    pub n: usize,
    /// Finite values among them, the ones `mean` and `std` use.
    pub finite: usize,
    /// Mean of the finite values; NaN when there are none.
    pub mean: f64,
    /// Sample standard deviation (n − 1) of the finite values; NaN when fewer than two.
    pub std: f64,
}

impl Stats {
    /// The statistics of `values`.
    pub fn of(values: impl IntoIterator<Item = f64>) -> Stats {
        let mut n = 0;
        let mut good = Vec::new();
        for v in values {
            n += 1;
            if v.is_finite() {
                good.push(v);
            }
        }
        let k = good.len();
        let mean = if k == 0 {
            f64::NAN
        } else {
            good.iter().sum::<f64>() / k as f64
        };
        let std = if k < 2 {
            f64::NAN
        } else {
            (good.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (k - 1) as f64).sqrt()
        };
        Stats {
            n,
            finite: k,
            mean,
            std,
        }
    }
}

/// The trials of one (env, mode, delay) cell: one per seed.
#[derive(Debug, Clone)]
pub struct Cell<'a> {
    /// Environment.
    pub env: &'a str,
    /// Feedback mode.
    pub mode: &'a str,
    /// One-way delay, ms.
    pub delay_ms: f64,
    /// The cell's trials, by seed.
    pub trials: Vec<&'a TrialSummary>,
}

impl Cell<'_> {
    /// The statistics of `metric` over the cell's seeds.
    pub fn stats(&self, metric: Metric) -> Stats {
        Stats::of(self.trials.iter().map(|t| metric.of(t)))
    }
}

/// Groups `rows` into (env, mode, delay) cells, in canonical order (env, then mode in
/// [`MODES`](super::order::MODES) order, then delay); each cell's trials are sorted by seed.
pub fn cells(rows: &[TrialSummary]) -> Vec<Cell<'_>> {
    let mut sorted: Vec<&TrialSummary> = rows.iter().collect();
    sorted.sort_by(|a, b| cmp_trials(a, b));
    let mut out: Vec<Cell<'_>> = Vec::new();
    for t in sorted {
        match out.last_mut() {
            Some(c)
                if c.env == t.env
                    && c.mode == t.mode
                    && cmp_delays(c.delay_ms, t.delay_ms) == Ordering::Equal =>
            {
                c.trials.push(t)
            }
            _ => out.push(Cell {
                env: &t.env,
                mode: &t.mode,
                delay_ms: t.delay_ms + 0.0,
                trials: vec![t],
            }),
        }
    }
    out
}

/// The distinct environments of `rows`, sorted.
pub fn envs(rows: &[TrialSummary]) -> Vec<&str> {
    let mut v: Vec<&str> = rows.iter().map(|t| t.env.as_str()).collect();
    v.sort_unstable();
    v.dedup();
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::testutil::trial;
    use approx::assert_relative_eq;

    #[test]
    fn mean_and_sample_std_skip_non_finite_values_but_count_them() {
        let s = Stats::of([1.0, 2.0, f64::NAN, 4.0, f64::INFINITY]);
        assert_eq!((s.n, s.finite), (5, 3));
        assert_relative_eq!(s.mean, 7.0 / 3.0, epsilon = 1e-15);
        // Sample variance of 1, 2, 4: ((4/3)² + (1/3)² + (5/3)²) / 2 = 7/3.
        assert_relative_eq!(s.std, (7.0f64 / 3.0).sqrt(), epsilon = 1e-15);

        let one = Stats::of([5.0]);
        assert_eq!((one.mean, one.finite), (5.0, 1));
        assert!(one.std.is_nan());
        let none = Stats::of([f64::NAN]);
        assert!(none.mean.is_nan() && none.std.is_nan());
        assert_eq!((none.n, none.finite), (1, 0));
    }

    #[test]
    fn cells_group_by_env_mode_delay_in_canonical_order() {
        let rows = vec![
            trial("wave", 150.0, 2, "foam"),
            trial("direct", 150.0, 1, "foam"),
            trial("wave", 150.0, 1, "foam"),
            trial("wave", 50.0, 1, "foam"),
            trial("direct", 0.0, 1, "tissue"),
            trial("direct", -0.0, 2, "tissue"),
        ];
        let c = cells(&rows);
        let keys: Vec<(&str, &str, f64, Vec<u64>)> = c
            .iter()
            .map(|c| {
                let seeds = c.trials.iter().map(|t| t.seed).collect();
                (c.env, c.mode, c.delay_ms, seeds)
            })
            .collect();
        assert_eq!(
            keys,
            vec![
                ("foam", "direct", 150.0, vec![1]),
                ("foam", "wave", 50.0, vec![1]),
                ("foam", "wave", 150.0, vec![1, 2]),
                ("tissue", "direct", 0.0, vec![1, 2]),
            ]
        );
        assert_eq!(envs(&rows), ["foam", "tissue"]);
    }
}
