//! `teleop-lab analyze`: the prediction error of a master record against a slave record,
//! from the record CSVs or from the two stations' MCAP recordings.

use crate::cli::AnalyzeArgs;
use crate::io::check_arg;
use crate::io::{fmt_f64, output, read_records};
use crate::mcap_read::{median_offset_us, read_station_record, to_master_clock};
use anyhow::{bail, Context};
use std::io::Write;
use std::path::Path;
use teleop_control::metrics::prediction::{prediction_error, PredictionError, DEFAULT_WINDOW_S};

/// Writes `time_s,k_m,e_pred_n` (k_m = −1 when unmatched).
pub fn write_points(w: &mut dyn Write, p: &PredictionError) -> std::io::Result<()> {
    writeln!(w, "time_s,k_m,e_pred_n")?;
    for pt in &p.points {
        let k_m = pt.k_m.map_or(-1, |k| k as i64);
        writeln!(w, "{},{},{}", fmt_f64(pt.time_s), k_m, fmt_f64(pt.e_pred_n))?;
    }
    w.flush()
}

/// The JSON summary printed on stdout (`prediction_rmse_n` is null when nothing matched).
pub fn summary_json(p: &PredictionError) -> serde_json::Value {
    serde_json::json!({
        "prediction_rmse_n": if p.rmse_n.is_finite() { Some(p.rmse_n) } else { None },
        "matched": p.matched,
        "unmatched": p.unmatched,
    })
}

/// The whole command.
pub fn main(args: &AnalyzeArgs) -> anyhow::Result<()> {
    check_arg(
        "--lookback-s",
        args.lookback_s,
        args.lookback_s > 0.0,
        "a look-back > 0 s",
    )?;
    if args.from_s.is_nan() {
        return Err(crate::InputError::whole("--from-s", "NaN", "a time in s").into());
    }
    let p =
        match (
            &args.slave,
            &args.master,
            &args.slave_mcap,
            &args.master_mcap,
        ) {
            (Some(slave), Some(master), None, None) => {
                let slave = read_records(slave)?;
                let master = read_records(master)?;
                prediction_error(&slave, &master, args.from_s, args.lookback_s)
            }
            (None, None, Some(slave), Some(master)) => {
                analyze_mcaps_within(slave, master, args.from_s, args.lookback_s)?
            }
            _ => return Err(crate::InputError::whole(
                "the records",
                "--slave/--master and --slave-mcap/--master-mcap mixed, or one missing",
                "either --slave S.csv --master M.csv, or --slave-mcap S.mcap --master-mcap M.mcap",
            )
            .into()),
        };
    if let Some(path) = &args.output {
        write_points(&mut *output(Some(path))?, &p)?;
    }
    println!("{}", summary_json(&p));
    if p.points.is_empty() {
        eprintln!(
            "analyze: no slave sample at or after --from-s {}",
            args.from_s
        );
    }
    Ok(())
}

/// The prediction error from the two stations' MCAP recordings, with the default search
/// window: the slave's times are put on the master's clock with the median clock offset the
/// master recorded, then as for the CSVs. `from_s` is master time.
pub fn analyze_mcaps(slave: &Path, master: &Path, from_s: f64) -> anyhow::Result<PredictionError> {
    analyze_mcaps_within(slave, master, from_s, DEFAULT_WINDOW_S)
}

/// [`analyze_mcaps`] with a search window of `window_s`.
pub fn analyze_mcaps_within(
    slave: &Path,
    master: &Path,
    from_s: f64,
    window_s: f64,
) -> anyhow::Result<PredictionError> {
    let s = read_station_record(slave)?;
    let m = read_station_record(master)?;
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
    let offset = median_offset_us(&m.clock_offsets_us).with_context(|| {
        format!(
            "--master-mcap {}: no clock offset recorded (the master never completed a \
             heartbeat exchange with the slave), so the clocks cannot be aligned",
            master.display()
        )
    })?;
    if s.records.is_empty() || m.records.is_empty() {
        bail!(
            "no samples in {}",
            if s.records.is_empty() { slave } else { master }.display()
        );
    }
    let slave_on_master = to_master_clock(&s.records, offset);
    Ok(prediction_error(
        &slave_on_master,
        &m.records,
        from_s,
        window_s,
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
            lookback_s: DEFAULT_WINDOW_S,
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
}
