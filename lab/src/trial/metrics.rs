//! A trial's figures, computed from its records.

use super::config::TrialConfig;
use super::harness::TrialOutput;
use super::records::{MasterRow, SlaveRow};
use crate::summary::TrialSummary;
use teleop_control::metrics::prediction::{prediction_error, PredictionError, DEFAULT_WINDOW_S};
use teleop_control::metrics::rmse;
use teleop_control::record::Record;

/// The slave's samples with `from ≤ t ≤ to` as records.
pub fn slave_records(out: &TrialOutput, from: f64, to: f64) -> Vec<Record> {
    slave_records_in(&out.records.slave, (from, to))
}

/// The slave rows with `from ≤ t ≤ to`, as records.
pub fn slave_records_in(slave: &[SlaveRow], (from, to): (f64, f64)) -> Vec<Record> {
    slave
        .iter()
        .filter(|s| s.time_s >= from && s.time_s <= to)
        .map(|s| Record {
            time_s: s.time_s,
            x_mm: s.x_mm,
            xdot_mm_s: s.xdot_mm_s,
            force_n: s.force_n,
        })
        .collect()
}

/// The whole master record, as records (the predicted force, before saturation).
pub fn master_records(master: &[MasterRow]) -> Vec<Record> {
    master
        .iter()
        .map(|m| Record {
            time_s: m.time_s,
            x_mm: m.x_mm,
            xdot_mm_s: m.xdot_mm_s,
            force_n: m.force_n,
        })
        .collect()
}

/// The prediction error (docs/ESTIMATION.md) of the slave samples with `from ≤ t ≤ to` against
/// the whole master record.
pub fn prediction_over(out: &TrialOutput, from: f64, to: f64) -> PredictionError {
    let master = master_records(&out.records.master);
    prediction_error(
        &slave_records(out, from, to),
        &master,
        from,
        DEFAULT_WINDOW_S,
    )
}

/// The summary of a trial (everything but `wall_ms`, which the caller measures).
pub fn summarize(cfg: &TrialConfig, out: &TrialOutput, wall_ms: f64) -> TrialSummary {
    let r = &out.records;
    let (from, to) = out.palpation_s.unwrap_or((0.0, cfg.duration_s));
    let pred = prediction_over(out, from, to);
    let all = prediction_over(out, 0.0, cfg.duration_s);
    let slave: Vec<Record> = slave_records(out, from, to);
    TrialSummary {
        mode: cfg.mode.to_string(),
        delay_ms: cfg.delay_ms,
        seed: cfg.seed,
        env: cfg.env.name.clone(),
        prediction_rmse_palpation_n: pred.rmse_n,
        prediction_rmse_all_n: all.rmse_n,
        estimation_rmse_n: rmse(r.params.iter().filter(|p| p.updated).map(|p| p.e_est_n)),
        max_force_n: r.slave.iter().map(|s| s.force_n).fold(0.0, f64::max),
        rms_speed_mm_s: rmse(slave.iter().map(|s| s.xdot_mm_s)),
        energy_absorbed_mj: out.energy_mj,
        passivity_min_mj: out.energy_min_mj,
        uplink_packets_per_s: out.uplink_datagrams as f64 / cfg.duration_s,
        wall_ms,
    }
}
