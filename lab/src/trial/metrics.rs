//! A trial's figures, computed from its records.

use super::config::TrialConfig;
use super::harness::TrialOutput;
use super::records::{MasterRow, SlaveRow};
use crate::summary::{FirstContact, TrialSummary};
use teleop_control::metrics::prediction::{PredictionError, Scoring, TissueFrame};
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

/// The whole master record, as records (the predicted force, before saturation), in the
/// tissue frame: the stylus position less the master's position offset
/// ([`MasterRow::offset_mm`]), so that the prediction error compares forces at the same tissue
/// depth once the first contact re-indexed the offset (0 where there is none); the re-index
/// itself is a break, not a crossing ([`TissueFrame`]).
pub fn master_frame(master: &[MasterRow]) -> TissueFrame {
    TissueFrame::new(master.iter().map(|m| {
        (
            Record {
                time_s: m.time_s,
                x_mm: m.x_mm,
                xdot_mm_s: m.xdot_mm_s,
                force_n: m.force_n,
            },
            m.offset_mm,
        )
    }))
}

/// The prediction error (docs/ESTIMATION.md) over the window `from ≤ t ≤ to` of operator time,
/// against the whole master record: the slave samples `scoring` picks for that window
/// ([`Scoring::slave_window`]), searched back `scoring.lookback_s`.
pub fn prediction_over(
    out: &TrialOutput,
    (from, to): (f64, f64),
    scoring: Scoring,
) -> PredictionError {
    let (from, to) = scoring.slave_window((from, to));
    master_frame(&out.records.master).prediction_error(
        &slave_records(out, from, to),
        from,
        scoring.lookback_s,
    )
}

/// The lab's scoring of a trial over a link with `delay_ms` each way: delay-aware
/// ([`Scoring::delay_aware`]; the reference of docs/ESTIMATION.md at 0 ms).
pub fn lab_scoring(delay_ms: f64) -> Scoring {
    Scoring::delay_aware(delay_ms / 1000.0)
}

/// The summary of a trial (everything but `wall_ms`, which the caller measures).
pub fn summarize(cfg: &TrialConfig, out: &TrialOutput, wall_ms: f64) -> TrialSummary {
    let r = &out.records;
    let (from, to) = out.palpation_s.unwrap_or((0.0, cfg.duration_s));
    let pred = prediction_over(out, (from, to), lab_scoring(cfg.delay_ms));
    let all = prediction_over(out, (0.0, cfg.duration_s), lab_scoring(cfg.delay_ms));
    let slave: Vec<Record> = slave_records(out, from, to);
    TrialSummary {
        mode: cfg.mode.to_string(),
        delay_ms: cfg.delay_ms,
        seed: cfg.seed,
        env: cfg.env.name.clone(),
        prediction_rmse_palpation_n: pred.rmse_n,
        prediction_bias_palpation_n: pred.bias_n,
        prediction_rmse_all_n: all.rmse_n,
        estimation_rmse_n: rmse(r.params.iter().filter(|p| p.updated).map(|p| p.e_est_n)),
        max_force_n: r.slave.iter().map(|s| s.force_n).fold(0.0, f64::max),
        rms_speed_mm_s: rmse(slave.iter().map(|s| s.xdot_mm_s)),
        energy_absorbed_mj: out.energy_mj,
        passivity_min_mj: out.energy_min_mj,
        uplink_packets_per_s: out.uplink_datagrams as f64 / cfg.duration_s,
        first_contact: first_contact(out, cfg.delay_ms / 1000.0, cfg.duration_s),
        wall_ms,
    }
}

/// The force the hand must feel for [`FirstContact::felt_after_s`], N.
pub const FELT_N: f64 = 0.05;

/// The first contact's figures of a trial over a link with `delay_s` each way
/// ([`FirstContact`]).
pub fn first_contact(out: &TrialOutput, delay_s: f64, duration_s: f64) -> FirstContact {
    let r = &out.records;
    let max = |v: &mut dyn Iterator<Item = f64>| v.fold(f64::NAN, f64::max);
    // The slave hears of the master's first model D later; it palpates D after the operator.
    let t_model = r.master.iter().find(|m| m.model).map(|m| m.time_s);
    let heard_s = t_model.map_or(f64::INFINITY, |t| t + delay_s);
    let palpation = out.palpation_s.map(|(from, _)| from);
    let slave_palpates_s = palpation.map_or(duration_s, |t| t + delay_s);
    let unmodelled_peak_n = max(&mut r
        .slave
        .iter()
        .filter(|s| s.time_s < heard_s)
        .map(|s| s.force_n));
    let insertion = || r.slave.iter().filter(|s| s.time_s <= slave_palpates_s);
    let first_contact_peak_n = max(&mut insertion().map(|s| s.force_n));
    let deepest = max(&mut insertion().map(|s| s.x_mm));
    let overshoot_mm = insertion()
        .next_back()
        .map_or(f64::NAN, |s| (deepest - s.x_mm).max(0.0));
    let contact_s = r.slave.iter().find(|s| s.in_contact).map(|s| s.time_s);
    let felt_after_s = contact_s.map_or(f64::NAN, |c| {
        r.master
            .iter()
            .find(|m| m.time_s >= c && m.rendered_n > FELT_N)
            .map_or(f64::NAN, |m| m.time_s - c)
    });
    let at_palpation = palpation.and_then(|t| r.master.iter().find(|m| m.time_s >= t));
    let insertion_e_est_max_n = max(&mut r
        .params
        .iter()
        .filter(|p| p.time_s <= slave_palpates_s)
        .map(|p| p.e_est_n.abs()));
    FirstContact {
        unmodelled_peak_n,
        first_contact_peak_n,
        overshoot_mm,
        felt_after_s,
        palpation_surface_error_mm: at_palpation.map_or(f64::NAN, |m| m.surface_mm.abs()),
        palpation_offset_mm: at_palpation.map_or(f64::NAN, |m| m.offset_mm),
        insertion_e_est_max_n,
    }
}

/// How still the stylus was while a `hold` operator held it (its palpation phase).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HoldFigures {
    /// Standard deviation of the true stylus position over the hold, mm.
    pub std_mm: f64,
    /// RMS of the stylus motion above 10 Hz over the hold, mm: the position less its 100-ms
    /// moving average (whose first null is at 10 Hz), centred.
    pub above_10_hz_rms_mm: f64,
    /// The master samples the hold spans.
    pub samples: usize,
}

/// The moving-average window of [`HoldFigures::above_10_hz_rms_mm`], s (1 / 10 Hz).
pub const HOLD_HIGH_PASS_WINDOW_S: f64 = 0.1;

/// The figures of a hold over the operator's palpation phase from `settle_s` after its start
/// (the hand and the model settling after the move to the centre), `None` without one.
pub fn hold_figures(out: &TrialOutput, settle_s: f64) -> Option<HoldFigures> {
    let (from, to) = out.palpation_s?;
    let x: Vec<(f64, f64)> = out
        .records
        .master
        .iter()
        .filter(|m| m.time_s >= from + settle_s && m.time_s <= to)
        .map(|m| (m.time_s, m.x_mm))
        .collect();
    if x.len() < 3 {
        return None;
    }
    let n = x.len() as f64;
    let mean = x.iter().map(|p| p.1).sum::<f64>() / n;
    let std_mm = (x.iter().map(|p| (p.1 - mean).powi(2)).sum::<f64>() / n).sqrt();
    // The centred 100-ms moving average, by a running sum over the samples' spacing.
    let dt = (x[x.len() - 1].0 - x[0].0) / (n - 1.0);
    let half = ((HOLD_HIGH_PASS_WINDOW_S / dt / 2.0).round() as usize).max(1);
    let mut prefix = Vec::with_capacity(x.len() + 1);
    prefix.push(0.0);
    for p in &x {
        prefix.push(prefix[prefix.len() - 1] + p.1);
    }
    let high: Vec<f64> = (half..x.len().saturating_sub(half))
        .map(|i| {
            let avg = (prefix[i + half + 1] - prefix[i - half]) / (2 * half + 1) as f64;
            x[i].1 - avg
        })
        .collect();
    let above_10_hz_rms_mm = rmse(high.iter().copied());
    Some(HoldFigures {
        std_mm,
        above_10_hz_rms_mm,
        samples: x.len(),
    })
}
