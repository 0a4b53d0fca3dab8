//! A live run's two MCAP recordings turned into the virtual-time lab's [`TrialOutput`], so
//! that [`crate::trial::summarize`] — the lab's own metric code — computes a live trial's
//! row of `results.csv`, and lab and live rows compare like for like.
//!
//! The lab's trial clock is *operator time*: 0 is when the simulated surgeon starts to move.
//! The live master's operator rests until the master first connects, then starts; the
//! master records its clock with every sample (`operator_s`, null before the start) and the
//! protocol phase (`phase`), so operator time 0 on the master's clock and the palpation
//! window are read from the recording, without replaying anything.
//!
//! Then, on the master's clock shifted to operator time:
//! - master rows: the stylus reading (x less the true surface the slave recorded nearest in
//!   time) with the recorded position offset, so the metrics score them at the tissue depth
//!   x − offset as the lab does; the rendered surface and whether a model was felt (the
//!   first-contact figures); the predicted force, the rendered force, the energy at the master port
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
use teleop_sim::operator::Phase;

/// Where the operator started, as the master's recording says.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatorStart {
    /// Index of the first master sample with the operator started (an `operator_s`).
    pub index: usize,
    /// Operator time 0 on the master's clock, µs (that sample's time less its `operator_s`).
    pub t0_us: i64,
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
    let offsets: Vec<i64> = m.clock.iter().map(|c| c.1).collect();
    let offset = median_offset_us(&offsets).context(
        "no clock offset in the master's recording (the master never completed a heartbeat \
         exchange with the slave), so the clocks cannot be aligned",
    )?;
    let samples = &m.master;
    if samples.len() < 2 {
        bail!("the master's recording holds {} samples", samples.len());
    }
    let start = operator_start(samples)?;
    let end_s = duration_s.unwrap_or(f64::INFINITY);
    let op_s = |t_us: u64| (t_us as f64 - start.t0_us as f64) * 1e-6;
    let palpation = palpation(samples, op_s);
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
        master_rows.push(MasterRow::from_sample(t, surface_at(t), energy_mj, r));
    }
    let window_s = end_s.min(covered_s);
    let slave_sent = s.counts.get(TOPIC_SENT).copied().unwrap_or(0);
    let uplink_datagrams = if covered_s > 0.0 {
        (slave_sent as f64 * window_s / covered_s).round() as u64
    } else {
        0
    };
    // As the harness marks it: a phase that begins after the trial's end was not reached.
    let palpation_s = palpation
        .0
        .filter(|&a| a <= window_s)
        .map(|a| (a, palpation.1.unwrap_or(window_s).min(window_s)));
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

/// The first sample with the operator started, and operator time 0 on the master's clock.
fn operator_start(samples: &[MasterSample]) -> anyhow::Result<OperatorStart> {
    let (index, r) = samples
        .iter()
        .enumerate()
        .find_map(|(k, r)| r.operator_s.map(|o| (k, o)))
        .context(
            "no master sample has an operator time (`operator_s`): the simulated operator never \
             started (no connection?), the master ran an external device, or the recording was \
             made before stations recorded it",
        )?;
    if index == 0 {
        bail!(
            "the master's recording begins with the operator already started (operator_s \
             {r} s): expected it to record the rest before the start"
        );
    }
    Ok(OperatorStart {
        index,
        t0_us: samples[index].motion.t_us as i64 - (r * 1e6).round() as i64,
    })
}

/// The palpation window in operator time, s, from the recorded phases: its first sample,
/// and the first retraction (or end of protocol) after it, as the harness marks them.
fn palpation(samples: &[MasterSample], op_s: impl Fn(u64) -> f64) -> (Option<f64>, Option<f64>) {
    let phase = |r: &MasterSample| r.phase.as_deref().and_then(Phase::from_name);
    let Some(a) = samples
        .iter()
        .position(|r| phase(r) == Some(Phase::Palpation))
    else {
        return (None, None);
    };
    let end = samples[a..]
        .iter()
        .find(|r| matches!(phase(r), Some(Phase::Retraction | Phase::Done)))
        .map(|r| op_s(r.motion.t_us));
    (Some(op_s(samples[a].motion.t_us)), end)
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_sim::device::HapticDevice;
    use teleop_sim::operator::Operator;
    use teleop_station::master::config_file::MasterFile;

    /// A master recording made as the live loop makes it: the operator rests for `rest` ticks
    /// (no operator time), then moves, the device rendering a spring force; the samples carry
    /// the operator's clock and phase, and a position offset of 1.5 mm.
    fn recording(rest: usize, ticks: usize) -> Vec<MasterSample> {
        let settings = MasterFile::default();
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
                operator_s: (k >= rest).then_some(t_s),
                offset_mm: 1.5,
                rendered_surface_mm: Some(1.5),
                model_version: Some(7),
            });
        }
        out
    }

    #[test]
    fn the_start_and_the_palpation_phase_are_read_from_the_recording() {
        let samples = recording(1_234, 9_000);
        let start = operator_start(&samples).unwrap();
        assert_eq!(start.index, 1_234, "{start:?}");
        assert_eq!(start.t0_us, samples[1_233].motion.t_us as i64);
        // The same operator driven directly enters palpation at the same operator time.
        let settings = MasterFile::default();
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
        let op_s = |t_us: u64| (t_us as f64 - start.t0_us as f64) * 1e-6;
        let (a, b) = (palpation(&samples, op_s).0.unwrap(), palp.unwrap());
        assert!((a - b).abs() < 1e-9, "recorded {a} s, direct {b} s");
    }

    #[test]
    fn the_rows_carry_the_offset_the_rendered_surface_and_the_model() {
        let r = &recording(0, 1)[0];
        let row = MasterRow::from_sample(0.0, 0.25, 0.0, r);
        assert_eq!(row.offset_mm, 1.5);
        assert!((row.x_mm - (r.motion.x_mm - 0.25)).abs() < 1e-12);
        // Rendered at 1.5 mm in the master's frame = 0 mm in the tissue's, 0.25 mm above truth.
        assert!((row.surface_mm + 0.25).abs() < 1e-12, "{}", row.surface_mm);
        assert!(row.model);
    }

    #[test]
    fn a_recording_without_operator_time_is_an_error_naming_it() {
        let mut samples = recording(5_000, 100);
        let e = operator_start(&samples).unwrap_err();
        assert!(e.to_string().contains("operator_s"), "{e}");
        samples.iter_mut().for_each(|s| s.operator_s = Some(1.0));
        let e = operator_start(&samples).unwrap_err();
        assert!(e.to_string().contains("already started"), "{e}");
    }
}
