//! A trial's figures, computed from its records.

use super::config::TrialConfig;
use super::harness::TrialOutput;
use crate::summary::TrialSummary;
use teleop_control::metrics::prediction::{prediction_error, DEFAULT_WINDOW_S};
use teleop_control::metrics::rmse;
use teleop_control::record::Record;

/// The summary of a trial (everything but `wall_ms`, which the caller measures).
pub fn summarize(cfg: &TrialConfig, out: &TrialOutput, wall_ms: f64) -> TrialSummary {
    let r = &out.records;
    let (from, to) = out.palpation_s.unwrap_or((0.0, cfg.duration_s));
    let in_palpation = |t: f64| t >= from && t <= to;
    let slave: Vec<Record> = r
        .slave
        .iter()
        .filter(|s| in_palpation(s.time_s))
        .map(|s| Record {
            time_s: s.time_s,
            x_mm: s.x_mm,
            xdot_mm_s: s.xdot_mm_s,
            force_n: s.force_n,
        })
        .collect();
    let master: Vec<Record> = r
        .master
        .iter()
        .map(|m| Record {
            time_s: m.time_s,
            x_mm: m.x_mm,
            xdot_mm_s: m.xdot_mm_s,
            force_n: m.force_n,
        })
        .collect();
    let pred = prediction_error(&slave, &master, from, DEFAULT_WINDOW_S);
    TrialSummary {
        mode: cfg.mode.to_string(),
        delay_ms: cfg.delay_ms,
        seed: cfg.seed,
        env: cfg.env.name.clone(),
        prediction_rmse_n: pred.rmse_n,
        estimation_rmse_n: rmse(r.params.iter().filter(|p| p.updated).map(|p| p.e_est_n)),
        max_force_n: r.slave.iter().map(|s| s.force_n).fold(0.0, f64::max),
        rms_speed_mm_s: rmse(slave.iter().map(|s| s.xdot_mm_s)),
        energy_absorbed_mj: out.energy_mj,
        passivity_min_mj: out.energy_min_mj,
        uplink_packets_per_s: out.uplink_datagrams as f64 / cfg.duration_s,
        wall_ms,
    }
}
