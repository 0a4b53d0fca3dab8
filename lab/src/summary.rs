//! The figures of one trial: the row of `results.csv` and the fields of `summary.json`.

use serde::{Deserialize, Serialize};

/// One trial's figures. Field order is the column order of `results.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialSummary {
    /// Feedback mode: direct, spring, kv, hc, wave or auto.
    pub mode: String,
    /// One-way delay in each direction, ms.
    pub delay_ms: f64,
    /// The trial's seed.
    pub seed: u64,
    /// Environment name (preset or file stem).
    pub env: String,
    /// Prediction RMSE over the slave samples of the operator's palpation phase
    /// (docs/ESTIMATION.md; the thesis's window), N; NaN when nothing matched.
    pub prediction_rmse_palpation_n: f64,
    /// Prediction RMSE over every slave sample of the trial, the first contact included, N;
    /// NaN when nothing matched.
    pub prediction_rmse_all_n: f64,
    /// Estimation RMSE of the slave's estimator over its gated samples, N.
    pub estimation_rmse_n: f64,
    /// Largest measured slave force, N.
    pub max_force_n: f64,
    /// RMS speed of the slave tool during palpation, mm/s.
    pub rms_speed_mm_s: f64,
    /// ∫ F_m ẋ_m dt at the master port with the rendered force, mJ (N·mm).
    pub energy_absorbed_mj: f64,
    /// Running minimum of that energy over the trial, mJ (passive ⇔ ≥ 0).
    pub passivity_min_mj: f64,
    /// Upstream packets per second actually sent by the slave.
    pub uplink_packets_per_s: f64,
    /// Wall-clock time the trial took, ms (the only non-deterministic field).
    pub wall_ms: f64,
}

/// The `results.csv` header.
pub const RESULTS_HEADER: &str = "mode,delay_ms,seed,env,prediction_rmse_palpation_n,prediction_rmse_all_n,estimation_rmse_n,max_force_n,rms_speed_mm_s,energy_absorbed_mj,passivity_min_mj,uplink_packets_per_s,wall_ms";
