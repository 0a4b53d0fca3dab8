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
    /// Prediction RMSE over the palpation phase (docs/ESTIMATION.md), N, scored delay-aware: the
    /// slave samples of the phase shifted by the one-way delay D, searched back
    /// max(2 s, 2D + 0.5 s) (`teleop_control::metrics::prediction::Scoring`; the reference at
    /// 0 ms); NaN when nothing matched.
    pub prediction_rmse_palpation_n: f64,
    /// The mean signed prediction error over the same samples, scored as
    /// `prediction_rmse_palpation_n` is, N: > 0 when the master renders the material stiffer
    /// than the slave meets it; NaN when nothing matched.
    pub prediction_bias_palpation_n: f64,
    /// Prediction RMSE over every slave sample of the trial, the first contact included,
    /// scored as `prediction_rmse_palpation_n` is, N; NaN when nothing matched.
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
    /// The first contact, apart from the palpation RMSE (issue 14, part 1).
    #[serde(flatten)]
    pub first_contact: FirstContact,
    /// Wall-clock time the trial took, ms (the only non-deterministic field).
    pub wall_ms: f64,
}

/// The first contact's figures (NaN where a trial has no such moment). Slave times are put on
/// the master's by the one-way delay D where they are compared: the slave hears of a model D
/// after the master renders it, and palpates D after the operator began.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FirstContact {
    /// Largest slave force while the master rendered no model yet (slave samples before the
    /// master's first rendered model + D), N.
    pub unmodelled_peak_n: f64,
    /// Largest slave force from the start to the slave's palpation (the operator's palpation
    /// start + D), N.
    pub first_contact_peak_n: f64,
    /// How far the slave went past the depth it started palpating at (the deepest slave
    /// penetration up to its palpation, less the penetration then), mm.
    pub overshoot_mm: f64,
    /// From the slave's first detected contact to the first force the hand felt (> 0.05 N), s.
    pub felt_after_s: f64,
    /// |the rendered surface − the true one| when the palpation began, mm, in the tissue frame
    /// (the rendered surface less the master's position offset, i.e. where the slave is put).
    pub palpation_surface_error_mm: f64,
    /// The master's position offset when the palpation began, mm (master − tissue frame).
    pub palpation_offset_mm: f64,
    /// Largest |e_est| of the slave's estimator up to its palpation, N.
    pub insertion_e_est_max_n: f64,
}

impl Default for FirstContact {
    /// All NaN: not measured.
    fn default() -> Self {
        FirstContact {
            unmodelled_peak_n: f64::NAN,
            first_contact_peak_n: f64::NAN,
            overshoot_mm: f64::NAN,
            felt_after_s: f64::NAN,
            palpation_surface_error_mm: f64::NAN,
            palpation_offset_mm: f64::NAN,
            insertion_e_est_max_n: f64::NAN,
        }
    }
}

/// The `results.csv` header.
pub const RESULTS_HEADER: &str = "mode,delay_ms,seed,env,prediction_rmse_palpation_n,prediction_bias_palpation_n,prediction_rmse_all_n,estimation_rmse_n,max_force_n,rms_speed_mm_s,energy_absorbed_mj,passivity_min_mj,uplink_packets_per_s,unmodelled_peak_n,first_contact_peak_n,overshoot_mm,felt_after_s,palpation_surface_error_mm,palpation_offset_mm,insertion_e_est_max_n,wall_ms";
