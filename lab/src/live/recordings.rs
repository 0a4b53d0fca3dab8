//! A live run's two MCAP recordings turned into the virtual-time lab's [`TrialOutput`], so
//! that [`crate::trial::summarize`] — the lab's own metric code — computes a live trial's
//! row of `results.csv`, and lab and live rows compare like for like.
//!
//! The lab's trial clock is *operator time*: 0 is when the simulated surgeon starts to move.
//! The live master's operator rests until the master first connects, then starts; the
//! recording does not mark that tick, nor the protocol phase. Both are recovered by replaying
//! the operator: the master's manifest holds its configuration (operator kind, seed and
//! parameters, the device, the loop rate), and the operator is a deterministic function of
//! the force it felt, which is recorded (`rendered_n`) tick by tick. The start tick is the
//! one from which the replayed stylus readings match the recorded ones (searched over the
//! ticks before the first recorded movement); the replay from there gives the palpation
//! phase in operator time, exactly as the harness marks it.
//!
//! Then, on the master's clock shifted to operator time:
//! - master rows: the stylus reading (x less the true surface the slave recorded nearest in
//!   time), the predicted force, the rendered force, the energy at the master port
//!   (Σ F_rendered(k−1) · (x(k) − x(k−1)), the harness's sum, over the stylus *reading*,
//!   where the harness uses the true hand position) and the auto blend weight;
//! - slave rows: the slave samples put on the master's clock with the median clock offset the
//!   master measured from the heartbeats (as `teleop-lab analyze --slave-mcap` does);
//! - estimator rows: the in-contact slave samples with a finite K, `updated` where the
//!   recorded model version grew;
//! - uplink datagrams: the slave's sent messages (`/messages/sent`, which also holds the few
//!   control-stream messages) per second of the master's connected recording, times the
//!   trial's duration.
//!
//! Rows after `duration_s` of operator time are left out, so a live trial covers the same
//! operator time as the lab trial of the same duration.

use crate::mcap_read::median_offset_us;
use crate::mcap_read::{read_station_log, StationLog};
use crate::trial::{params_rows, MasterRow, ParamsRow, Records, SlaveRow, TrialOutput};
use anyhow::{bail, Context};
use std::path::Path;
use teleop_control::energy::EnergyObserver;
use teleop_record::{MasterSample, TOPIC_SENT};
use teleop_sim::device::HapticDevice;
use teleop_sim::operator::{Operator, Phase};
use teleop_station::master::config_file::MasterFile;

/// Ticks before the first recorded movement among which the start is searched.
const START_SEARCH_TICKS: usize = 400;
/// Ticks over which a candidate start's replay is compared with the recording.
const MATCH_TICKS: usize = 2_000;

/// Where the operator started, as recovered from the master's recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatorStart {
    /// Index of the first master sample with the operator moving.
    pub index: usize,
    /// Operator time 0 on the master's clock, µs (one tick before that sample).
    pub t0_us: u64,
    /// Mean |replayed − recorded| stylus reading over the compared ticks, mm (0 when the
    /// replay reproduces the recording exactly).
    pub mismatch_mm: f64,
}

/// A live run as the lab's trial output, with how it was aligned.
#[derive(Debug, Clone)]
pub struct LiveRecords {
    /// The records in operator time, the palpation phase, the uplink count and the energy.
    pub output: TrialOutput,
    /// The operator's start.
    pub start: OperatorStart,
    /// Slave clock − master clock, µs (median of the master's heartbeat samples).
    pub clock_offset_us: i64,
    /// The same from the manifests' clock epochs (both stations on one machine share the
    /// wall clock), µs; a check on the heartbeat figure, not used.
    pub epoch_offset_us: Option<i64>,
    /// Operator time covered by the master's recording, s (before the cut at the duration).
    pub covered_s: f64,
    /// The slave's sent messages in its whole recording.
    pub slave_sent: u64,
}

/// Reads both recordings and builds the lab's trial output over the first `duration_s` s of
/// operator time (all of it when `None`).
pub fn live_records(
    slave: &Path,
    master: &Path,
    duration_s: Option<f64>,
) -> anyhow::Result<LiveRecords> {
    let s = read_station_log(slave)?;
    let m = read_station_log(master)?;
    if s.role != "slave" {
        bail!(
            "{}: a {} recording, expected the slave's",
            slave.display(),
            s.role
        );
    }
    if m.role != "master" {
        bail!(
            "{}: a {} recording, expected the master's",
            master.display(),
            m.role
        );
    }
    from_logs(&s, &m, duration_s)
        .with_context(|| format!("aligning {} with {}", slave.display(), master.display()))
}

/// [`live_records`] on recordings already read.
pub fn from_logs(
    s: &StationLog,
    m: &StationLog,
    duration_s: Option<f64>,
) -> anyhow::Result<LiveRecords> {
    let config = m
        .manifest
        .get("config_toml")
        .context("the master's manifest has no config_toml")?;
    let settings = MasterFile::parse(config, "the master recording's manifest")?;
    let offsets: Vec<i64> = m.clock.iter().map(|c| c.1).collect();
    let offset = median_offset_us(&offsets).context(
        "no clock offset in the master's recording (the master never completed a heartbeat \
         exchange with the slave), so the clocks cannot be aligned",
    )?;
    let samples = &m.master;
    if samples.len() < 2 {
        bail!("the master's recording holds {} samples", samples.len());
    }
    let period_us = period_us(settings.station.rate_hz);
    let start = find_start(&settings, samples, period_us)?;
    let replay = replay(&settings, samples, start.index, samples.len(), period_us)?;
    let end_s = duration_s.unwrap_or(f64::INFINITY);
    let op_s = |t_us: u64| (t_us as f64 - start.t0_us as f64) * 1e-6;
    let slave_op_s = |t_us: u64| (t_us as f64 - offset as f64 - start.t0_us as f64) * 1e-6;
    let covered_s = op_s(samples[samples.len() - 1].motion.t_us);

    let slave_rows: Vec<SlaveRow> = s
        .slave
        .iter()
        .map(|r| (slave_op_s(r.motion.t_us), r))
        .filter(|(t, r)| {
            *t >= 0.0 && *t <= end_s && r.motion.x_mm.is_finite() && r.force_n.is_finite()
        })
        .map(|(t, r)| SlaveRow::from_sample(t, r))
        .collect();
    let params: Vec<ParamsRow> = params_rows(
        s.slave
            .iter()
            .map(|r| (slave_op_s(r.motion.t_us), r))
            .filter(|(t, _)| *t >= 0.0 && *t <= end_s),
    );
    // The true surface on the master's clock: the nearest slave sample's.
    let surfaces: Vec<(f64, f64)> = s
        .slave
        .iter()
        .filter(|r| r.surface_mm.is_finite())
        .map(|r| (slave_op_s(r.motion.t_us), r.surface_mm))
        .collect();
    let mut j = 0;
    let mut surface_at = |t: f64| -> f64 {
        while j + 1 < surfaces.len() && (surfaces[j + 1].0 - t).abs() <= (surfaces[j].0 - t).abs() {
            j += 1;
        }
        surfaces.get(j).map_or(0.0, |s| s.1)
    };
    let mut master_rows = Vec::new();
    // The work of each rendered force over the stylus's next move, as the harness counts it.
    let mut energy = EnergyObserver::default();
    for r in &samples[start.index - 1..] {
        let t = op_s(r.motion.t_us);
        if t > end_s {
            break;
        }
        let energy_mj = energy.step_position(r.motion.x_mm, r.rendered_n);
        if !(r.motion.x_mm.is_finite()
            && r.motion.xdot_mm_s.is_finite()
            && r.predicted_n.is_finite())
        {
            continue;
        }
        let x_mm = r.motion.x_mm - surface_at(t);
        master_rows.push(MasterRow::from_sample(t, x_mm, energy_mj, r));
    }
    let window_s = end_s.min(covered_s);
    let slave_sent = s.counts.get(TOPIC_SENT).copied().unwrap_or(0);
    let uplink_datagrams = if covered_s > 0.0 {
        (slave_sent as f64 * window_s / covered_s).round() as u64
    } else {
        0
    };
    // As the harness marks it: a phase that begins after the trial's end was not reached.
    let palpation_s = replay
        .palpation
        .0
        .filter(|&a| a <= window_s)
        .map(|a| (a, replay.palpation.1.unwrap_or(window_s).min(window_s)));
    Ok(LiveRecords {
        output: TrialOutput {
            records: Records {
                master: master_rows,
                slave: slave_rows,
                params,
            },
            palpation_s,
            uplink_datagrams,
            energy_mj: energy.energy_mj(),
            energy_min_mj: energy.min_mj(),
            invalid: 0,
        },
        start,
        clock_offset_us: offset,
        epoch_offset_us: epoch_offset_us(s, m),
        covered_s,
        slave_sent,
    })
}

/// master epoch − slave epoch, µs: slave clock − master clock when both read the same wall
/// clock.
fn epoch_offset_us(s: &StationLog, m: &StationLog) -> Option<i64> {
    let epoch = |l: &StationLog| -> Option<i128> {
        l.manifest
            .get("clock_epoch_unix_ns")?
            .parse::<i128>()
            .ok()
            .filter(|&e| e > 0)
    };
    let d = (epoch(m)? - epoch(s)?) / 1_000;
    i64::try_from(d).ok()
}

/// The haptic loop's period, µs, as the station's ticker computes it.
fn period_us(rate_hz: f64) -> u64 {
    u64::try_from(std::time::Duration::from_secs_f64(1.0 / rate_hz).as_micros()).unwrap_or(1_000)
}

/// What a replay from one start gives.
struct Replay {
    /// Σ |replayed − recorded reading| and the ticks compared.
    mismatch_mm: f64,
    compared: usize,
    /// Palpation start and end, operator time, s.
    palpation: (Option<f64>, Option<f64>),
}

/// Replays the operator from sample `start` (its first moving tick) to `upto`, feeding it
/// the recorded felt force, as `SimHand::read` and `SimHand::render` drive it.
fn replay(
    settings: &MasterFile,
    samples: &[MasterSample],
    start: usize,
    upto: usize,
    period_us: u64,
) -> anyhow::Result<Replay> {
    let o = &settings.operator;
    let mut op = Operator::new(o.kind, o.seed, o.params())
        .map_err(|e| anyhow::anyhow!("[operator] in the master's manifest: {e}"))?;
    let mut device = HapticDevice::new(settings.devices.omni)
        .map_err(|e| anyhow::anyhow!("[devices.omni] in the master's manifest: {e}"))?;
    // The ticks before the start: the operator at rest, the device read at time 0.
    let rest = op.step(0.0, 0.0, 0.0);
    device.read(0.0, rest.x_mm, rest.xdot_mm_s);
    let dt_s = period_us as f64 * 1e-6;
    let mut t_s = 0.0;
    let mut out = Replay {
        mismatch_mm: 0.0,
        compared: 0,
        palpation: (None, None),
    };
    for k in start.max(1)..upto.min(samples.len()) {
        let gap = samples[k]
            .motion
            .t_us
            .saturating_sub(samples[k - 1].motion.t_us);
        let ticks = ((gap + period_us / 2) / period_us).max(1);
        let dt = dt_s * ticks as f64;
        t_s += dt;
        let felt = samples[k - 1].rendered_n;
        let hand = op.step(t_s - dt, dt, if felt.is_finite() { felt } else { 0.0 });
        let reading = device.read(t_s, hand.x_mm, hand.xdot_mm_s);
        if samples[k].motion.x_mm.is_finite() {
            out.mismatch_mm += (reading.x_mm - samples[k].motion.x_mm).abs();
            out.compared += 1;
        }
        let t_op = (samples[k].motion.t_us - samples[start.max(1) - 1].motion.t_us) as f64 * 1e-6;
        match op.phase() {
            Phase::Palpation if out.palpation.0.is_none() => out.palpation.0 = Some(t_op),
            Phase::Retraction | Phase::Done
                if out.palpation.0.is_some() && out.palpation.1.is_none() =>
            {
                out.palpation.1 = Some(t_op)
            }
            _ => {}
        }
    }
    Ok(out)
}

/// The operator's first moving tick: among the ticks up to the first recorded movement, the
/// one from which the replay reproduces the recorded stylus best.
fn find_start(
    settings: &MasterFile,
    samples: &[MasterSample],
    period_us: u64,
) -> anyhow::Result<OperatorStart> {
    let x0 = samples[0].motion.x_mm;
    let moved = samples
        .iter()
        .position(|s| s.motion.x_mm.is_finite() && (s.motion.x_mm - x0).abs() > 1e-9)
        .context("the master's stylus never moved: the operator never started (no connection?)")?;
    let first = moved.saturating_sub(START_SEARCH_TICKS).max(1);
    let mut best: Option<OperatorStart> = None;
    for start in first..=moved {
        let upto = (start + MATCH_TICKS).min(samples.len());
        let r = replay(settings, samples, start, upto, period_us)?;
        if r.compared == 0 {
            continue;
        }
        let mean = r.mismatch_mm / r.compared as f64;
        if best.is_none_or(|b| mean < b.mismatch_mm) {
            best = Some(OperatorStart {
                index: start,
                t0_us: samples[start - 1].motion.t_us,
                mismatch_mm: mean,
            });
        }
    }
    best.context("no master samples after the operator's start")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A master recording made by driving the operator as the live loop does: rest for
    /// `rest` ticks, then move, the device rendering a spring force.
    fn recording(rest: usize, ticks: usize, settings: &MasterFile) -> Vec<MasterSample> {
        let o = &settings.operator;
        let mut op = Operator::new(o.kind, o.seed, o.params()).unwrap();
        let mut dev = HapticDevice::new(settings.devices.omni).unwrap();
        let (mut t_s, mut felt) = (0.0, 0.0);
        let mut out = Vec::new();
        for k in 0..ticks {
            let hand = if k >= rest {
                t_s += 0.001;
                op.step(t_s - 0.001, 0.001, felt)
            } else {
                op.step(0.0, 0.0, 0.0)
            };
            let r = dev.read(t_s, hand.x_mm, hand.xdot_mm_s);
            // A wall at 0 mm, 1 N/mm.
            felt = dev.render_force((hand.x_mm.max(0.0)) * 1.0);
            out.push(MasterSample {
                motion: teleop_record::Motion {
                    t_us: 5_000 + k as u64 * 1_000,
                    x_mm: r.x_mm,
                    xdot_mm_s: r.xdot_mm_s,
                },
                predicted_n: felt,
                rendered_n: felt,
                mode: "hc".into(),
                blend_hc: 1.0,
                fade: 1.0,
                energy_mj: 0.0,
                phase: Some(op.phase().name().into()),
            });
        }
        out
    }

    #[test]
    fn the_start_tick_and_the_palpation_phase_are_recovered_by_replay() {
        let settings = MasterFile::default();
        let samples = recording(1_234, 9_000, &settings);
        let start = find_start(&settings, &samples, 1_000).unwrap();
        assert_eq!(start.index, 1_234, "{start:?}");
        assert_eq!(start.mismatch_mm, 0.0, "{start:?}");
        assert_eq!(start.t0_us, samples[1_233].motion.t_us);
        // The same operator driven directly enters palpation at the same operator time.
        let o = &settings.operator;
        let mut op = Operator::new(o.kind, o.seed, o.params()).unwrap();
        let mut dev = HapticDevice::new(settings.devices.omni).unwrap();
        let (mut felt, mut palp) = (0.0, None);
        for k in 1..=(9_000 - 1_234) {
            let t = k as f64 * 0.001;
            let h = op.step(t - 0.001, 0.001, felt);
            dev.read(t, h.x_mm, h.xdot_mm_s);
            felt = dev.render_force(h.x_mm.max(0.0));
            if op.phase() == Phase::Palpation {
                palp = Some(k as f64 * 0.001);
                break;
            }
        }
        let r = replay(&settings, &samples, start.index, samples.len(), 1_000).unwrap();
        let (a, b) = (r.palpation.0.unwrap(), palp.unwrap());
        assert!((a - b).abs() < 1e-9, "replay {a} s, direct {b} s");
    }

    #[test]
    fn a_stylus_that_never_moves_is_an_error() {
        let settings = MasterFile::default();
        let samples = recording(5_000, 100, &settings);
        let e = find_start(&settings, &samples, 1_000).unwrap_err();
        assert!(e.to_string().contains("never moved"), "{e}");
    }
}
