//! `teleop-lab analyze`: the prediction error of a master record against a slave record.

use crate::cli::AnalyzeArgs;
use crate::cmd::check_arg;
use crate::io::{fmt_f64, output, read_records};
use std::io::Write;
use teleop_control::metrics::prediction::{prediction_error, PredictionError};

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
        "--window-s",
        args.window_s,
        args.window_s > 0.0,
        "a window > 0 s",
    )?;
    if args.from_s.is_nan() {
        return Err(crate::InputError::whole("--from-s", "NaN", "a time in s").into());
    }
    let slave = read_records(&args.slave)?;
    let master = read_records(&args.master)?;
    let p = prediction_error(&slave, &master, args.from_s, args.window_s);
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
