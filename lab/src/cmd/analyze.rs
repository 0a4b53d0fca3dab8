//! `teleop-lab analyze`: the prediction error of a master record against a slave record,
//! from the record CSVs or from the two stations' MCAP recordings.

use crate::cli::AnalyzeArgs;
use crate::io::check_arg;
use crate::io::{fmt_f64, output, read_records};
use crate::mcap_read::{median_offset_us, read_station_log, to_master_clock};
use anyhow::{bail, Context};
use std::io::Write;
use std::path::Path;
use teleop_control::metrics::prediction::{PredictionError, Scoring, TissueFrame};
use teleop_control::record::Record;
use teleop_sim::operator::Phase;

/// Writes `time_s,k_m,e_pred_n` (k_m = −1 when unmatched).
pub fn write_points(w: &mut dyn Write, p: &PredictionError) -> std::io::Result<()> {
    writeln!(w, "time_s,k_m,e_pred_n")?;
    for pt in &p.points {
        let k_m = pt.k_m.map_or(-1, |k| k as i64);
        writeln!(w, "{},{},{}", fmt_f64(pt.time_s), k_m, fmt_f64(pt.e_pred_n))?;
    }
    w.flush()
}

/// The palpation phase of a master record, from its phases tick by tick: from the first
/// tick in `palpation` to the first after it in `retraction` or `done` (the record's last
/// tick when the phase never ended) — the window the lab's harness marks for
/// `prediction_rmse_palpation_n`. None when the operator never palpated, or the record does
/// not say (a real device).
pub fn palpation_window(
    phases: impl IntoIterator<Item = (f64, Option<Phase>)>,
) -> Option<(f64, f64)> {
    let (mut start, mut last) = (None, None);
    for (t, phase) in phases {
        last = Some(t);
        match (start, phase) {
            (None, Some(Phase::Palpation)) => start = Some(t),
            (Some(a), Some(Phase::Retraction | Phase::Done)) => return Some((a, t)),
            _ => {}
        }
    }
    start.zip(last)
}

/// A master record's phase tick by tick: (time in s, the phase if known).
pub type Phases = Vec<(f64, Option<Phase>)>;

/// The cells of column `name` of a CSV, row by row with the row's time (its first cell), if
/// the header has that column.
fn read_column(path: &Path, name: &str) -> anyhow::Result<Option<Vec<(f64, String)>>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text.lines();
    let Some(header) = lines.next() else {
        return Ok(None);
    };
    let Some(col) = header.split(',').position(|c| c.trim() == name) else {
        return Ok(None);
    };
    let mut out = Vec::new();
    for line in lines.filter(|l| !l.trim().is_empty()) {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let (Some(t), Some(cell)) = (cells.first().and_then(|c| c.parse().ok()), cells.get(col))
        else {
            continue;
        };
        out.push((t, (*cell).to_string()));
    }
    Ok(Some(out))
}

/// The `phase` column of a master CSV ([`crate::trial::MASTER_HEADER`]), if it has one.
fn read_phases(path: &Path) -> anyhow::Result<Option<Phases>> {
    Ok(read_column(path, "phase")?.map(|rows| {
        rows.into_iter()
            .map(|(t, p)| (t, Phase::from_name(&p)))
            .collect()
    }))
}

/// A master CSV's positions in the tissue frame: `x_mm − offset_mm` where the record has the
/// `offset_mm` column (the master's re-indexed offset, docs/ARCHITECTURE.md "First contact";
/// the lab scores in that frame), as they are otherwise.
fn to_tissue_frame(path: &Path, master: Vec<Record>) -> anyhow::Result<TissueFrame> {
    let Some(offsets) = read_column(path, "offset_mm")? else {
        return Ok(TissueFrame::new(master.into_iter().map(|r| (r, 0.0))));
    };
    if offsets.len() != master.len() {
        bail!(
            "{}: {} rows with an offset_mm, {} records: expected one offset per record",
            path.display(),
            offsets.len(),
            master.len()
        );
    }
    let mut rows = Vec::with_capacity(master.len());
    for (r, (t, cell)) in master.into_iter().zip(&offsets) {
        let offset: f64 = cell.parse().map_err(|_| {
            anyhow::anyhow!(
                "{}: offset_mm {cell:?} at {t} s: expected a number of mm",
                path.display()
            )
        })?;
        rows.push((r, offset));
    }
    Ok(TissueFrame::new(rows))
}

/// Both figures of one pair of records, named by their windows.
#[derive(Debug, Clone)]
pub struct Analysis {
    /// How the slave samples were scored (shift and look-back).
    pub scoring: Scoring,
    /// Every slave sample from `--from-s` (from the master record's start by default), shifted
    /// by the scoring.
    pub all: PredictionError,
    /// The slave samples of the operator's palpation phase (from `--from-s`) shifted by the
    /// scoring, when the master record marks its phase.
    pub palpation: Option<(PredictionError, (f64, f64))>,
}

/// The prediction error over every slave sample from `from_s`, and over those of the palpation
/// window when it is known, each window's slave samples shifted by `scoring` (the master
/// windows are on the master's clock).
fn analysis(
    slave: &[Record],
    master: &TissueFrame,
    from_s: f64,
    scoring: Scoring,
    palpation: Option<(f64, f64)>,
) -> Analysis {
    let within = |(a, b): (f64, f64)| -> Vec<Record> {
        slave
            .iter()
            .filter(|r| r.time_s >= a && r.time_s <= b)
            .copied()
            .collect()
    };
    // The window starts at --from-s, or where the master record does (operator time 0 of a
    // lab trial), as `run` scores its window (0, duration).
    let start_s = if from_s.is_finite() {
        from_s
    } else {
        master.records.first().map_or(from_s, |r| r.time_s)
    };
    let (from, _) = scoring.slave_window((start_s, f64::INFINITY));
    let all = master.prediction_error(slave, from, scoring.lookback_s);
    let palpation = palpation.map(|(a, b)| {
        let a = a.max(from_s);
        let w = scoring.slave_window((a, b));
        (
            master.prediction_error(&within(w), w.0, scoring.lookback_s),
            (a, b),
        )
    });
    Analysis {
        scoring,
        all,
        palpation,
    }
}

/// A figure as JSON: null when nothing matched.
fn figure(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// The JSON summary printed on stdout: `prediction_rmse_all_n` (every slave sample from
/// `--from-s`) with its `matched` and `unmatched` counts, and `prediction_rmse_palpation_n`
/// with `palpation_matched` and `palpation_s` (null when the master record does not mark
/// the phase). Each is null when nothing matched.
pub fn summary_json(a: &Analysis) -> serde_json::Value {
    let p = a.palpation.as_ref();
    serde_json::json!({
        "scoring": crate::trial::scoring_json(a.scoring),
        "prediction_rmse_all_n": figure(a.all.rmse_n),
        "matched": a.all.matched,
        "unmatched": a.all.unmatched,
        "prediction_rmse_palpation_n": p.and_then(|(e, _)| figure(e.rmse_n)),
        "palpation_matched": p.map(|(e, _)| e.matched),
        "palpation_s": p.map(|(_, w)| [w.0, w.1]),
    })
}

/// The scoring the arguments ask for: delay-aware for `--delay-ms`, the look-back overridden
/// by `--lookback-s`.
fn scoring(args: &AnalyzeArgs) -> anyhow::Result<Scoring> {
    check_arg(
        "--delay-ms",
        args.delay_ms,
        args.delay_ms.is_finite() && args.delay_ms >= 0.0,
        "a one-way delay ≥ 0 ms",
    )?;
    let mut s = Scoring::delay_aware(args.delay_ms / 1000.0);
    if let Some(l) = args.lookback_s {
        check_arg("--lookback-s", l, l > 0.0, "a look-back > 0 s")?;
        s.lookback_s = l;
    }
    Ok(s)
}

/// The whole command.
pub fn main(args: &AnalyzeArgs) -> anyhow::Result<()> {
    let scoring = scoring(args)?;
    if args.from_s.is_nan() {
        return Err(crate::InputError::whole("--from-s", "NaN", "a time in s").into());
    }
    let a =
        match (
            &args.slave,
            &args.master,
            &args.slave_mcap,
            &args.master_mcap,
        ) {
            (Some(slave), Some(master), None, None) => {
                let slave = read_records(slave)?;
                let phases = read_phases(master)?;
                let master = to_tissue_frame(master, read_records(master)?)?;
                let palpation = phases.and_then(palpation_window);
                analysis(&slave, &master, args.from_s, scoring, palpation)
            }
            (None, None, Some(slave), Some(master)) => {
                analyze_mcaps_within(slave, master, args.from_s, scoring)?
            }
            _ => return Err(crate::InputError::whole(
                "the records",
                "--slave/--master and --slave-mcap/--master-mcap mixed, or one missing",
                "either --slave S.csv --master M.csv, or --slave-mcap S.mcap --master-mcap M.mcap",
            )
            .into()),
        };
    if let Some(path) = &args.output {
        write_points(&mut *output(Some(path))?, &a.all)?;
    }
    println!("{}", summary_json(&a));
    if a.all.points.is_empty() {
        eprintln!(
            "analyze: no slave sample at or after --from-s {}",
            args.from_s
        );
    }
    Ok(())
}

/// The prediction error from the two stations' MCAP recordings, scored as the reference
/// (docs/ESTIMATION.md): the slave's times are put on the master's clock with the median clock offset the
/// master recorded, then as for the CSVs; the palpation window from the phase the master
/// recorded. `from_s` is master time.
pub fn analyze_mcaps(slave: &Path, master: &Path, from_s: f64) -> anyhow::Result<Analysis> {
    analyze_mcaps_within(slave, master, from_s, Scoring::REFERENCE)
}

/// [`analyze_mcaps`] scored by `scoring`.
pub fn analyze_mcaps_within(
    slave: &Path,
    master: &Path,
    from_s: f64,
    scoring: Scoring,
) -> anyhow::Result<Analysis> {
    let s = read_station_log(slave)?;
    let m = read_station_log(master)?;
    if s.role != "slave" {
        bail!(
            "--slave-mcap {}: a {} recording, expected the slave's",
            slave.display(),
            s.role
        );
    }
    if m.role != "master" {
        bail!(
            "--master-mcap {}: a {} recording, expected the master's",
            master.display(),
            m.role
        );
    }
    let offsets: Vec<i64> = m.clock.iter().map(|c| c.1).collect();
    let offset = median_offset_us(&offsets).with_context(|| {
        format!(
            "--master-mcap {}: no clock offset recorded (the master never completed a \
             heartbeat exchange with the slave), so the clocks cannot be aligned",
            master.display()
        )
    })?;
    let (s_rec, m_rec) = (s.records(), m.master_frame());
    if s_rec.is_empty() || m_rec.records.is_empty() {
        bail!(
            "no samples in {}",
            if s_rec.is_empty() { slave } else { master }.display()
        );
    }
    let slave_on_master = to_master_clock(&s_rec, offset);
    let palpation = palpation_window(m.master.iter().map(|x| {
        let phase = x.phase.as_deref().and_then(Phase::from_name);
        (x.motion.t_us as f64 / 1e6, phase)
    }));
    Ok(analysis(
        &slave_on_master,
        &m_rec,
        from_s,
        scoring,
        palpation,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_kinds_of_record_or_neither_is_refused() {
        let args = |csv: bool, mcap: bool| AnalyzeArgs {
            slave: csv.then(|| "s.csv".into()),
            master: csv.then(|| "m.csv".into()),
            slave_mcap: mcap.then(|| "s.mcap".into()),
            master_mcap: mcap.then(|| "m.mcap".into()),
            from_s: f64::NEG_INFINITY,
            delay_ms: 0.0,
            lookback_s: None,
            output: None,
        };
        for (csv, mcap) in [(true, true), (false, false)] {
            let e = main(&args(csv, mcap)).unwrap_err();
            let e = e
                .downcast_ref::<crate::InputError>()
                .expect("an input error");
            assert!(e.expected.contains("--slave-mcap"), "{e}");
        }
        let mut half = args(true, false);
        half.master = None;
        half.master_mcap = Some("m.mcap".into());
        assert!(main(&half).is_err());
    }

    #[test]
    fn the_palpation_window_runs_from_the_first_palpation_tick_to_the_retraction() {
        use Phase::*;
        let phases = |p: &[Phase]| -> Vec<(f64, Option<Phase>)> {
            p.iter()
                .enumerate()
                .map(|(i, p)| (i as f64, Some(*p)))
                .collect()
        };
        let w = palpation_window(phases(&[
            Approach, Insertion, Palpation, Palpation, Retraction, Done,
        ]));
        assert_eq!(w, Some((2.0, 4.0)));
        // A run cut short during palpation: to its last tick.
        assert_eq!(
            palpation_window(phases(&[Insertion, Palpation, Palpation])),
            Some((1.0, 2.0))
        );
        assert_eq!(palpation_window(phases(&[Approach, Insertion])), None);
        assert_eq!(palpation_window(vec![(0.0, None), (1.0, None)]), None);
    }
}
