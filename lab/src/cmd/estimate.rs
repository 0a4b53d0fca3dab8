//! `teleop-lab estimate`: the reference-mode estimator over a record.

use crate::cli::EstimateArgs;
use crate::io::{fmt_f64, output, read_records};
use crate::InputError;
use std::io::Write;
use teleop_control::estimator::{Estimate, Estimator, EstimatorConfig};
use teleop_control::filter::FilterBank;
use teleop_control::forgetting::{AdaptiveLambda, Forgetting};
use teleop_control::metrics::estimation_rmse;
use teleop_control::record::Record;
use teleop_control::robust::RobustOptions;

/// The estimator output header (`docs/ESTIMATION.md`).
pub const ESTIMATE_HEADER: &str = "time_s,k,b,n,lambda,e_est_n";

/// The sample rate of a record in Hz, from its median sample interval.
pub fn sample_rate_hz(records: &[Record]) -> Option<f64> {
    let mut dt: Vec<f64> = records
        .windows(2)
        .map(|w| w[1].time_s - w[0].time_s)
        .collect();
    if dt.is_empty() {
        return None;
    }
    dt.sort_by(f64::total_cmp);
    Some(1.0 / dt[dt.len() / 2])
}

/// Runs `estimator` over `records`, filtering each sample through `filter` first.
pub fn run(
    records: &[Record],
    estimator: &mut Estimator,
    filter: &mut FilterBank,
) -> Vec<Estimate> {
    records
        .iter()
        .map(|r| estimator.step(&filter.filter(&r.sample())))
        .collect()
}

/// Builds the estimator configuration the arguments ask for.
pub fn config(args: &EstimateArgs) -> Result<EstimatorConfig, InputError> {
    let forgetting = match (args.forgetting.lambda, args.forgetting.adaptive) {
        (Some(l), _) => Forgetting::fixed(l)
            .map_err(|e| InputError::whole("--lambda", e.value.to_string(), e.expected))?,
        _ => Forgetting::Adaptive(
            AdaptiveLambda::new(args.lambda_min, args.e_max, args.sf).map_err(|e| {
                let flag = match e.name {
                    "lambda_min" => "--lambda-min",
                    "e_max" => "--e-max",
                    _ => "--sf",
                };
                InputError::whole(flag, e.value.to_string(), e.expected)
            })?,
        ),
    };
    let mut cfg = EstimatorConfig::reference(args.model.into(), forgetting);
    if args.robust {
        cfg.robust = RobustOptions::live();
    }
    Ok(cfg)
}

/// Writes the estimate CSV.
pub fn write_estimates(
    w: &mut dyn Write,
    records: &[Record],
    estimates: &[Estimate],
) -> std::io::Result<()> {
    writeln!(w, "{ESTIMATE_HEADER}")?;
    for (r, e) in records.iter().zip(estimates) {
        writeln!(
            w,
            "{},{},{},{},{},{}",
            fmt_f64(r.time_s),
            fmt_f64(e.params.k),
            fmt_f64(e.params.b),
            fmt_f64(e.params.n),
            fmt_f64(e.lambda),
            fmt_f64(e.e_est_n)
        )?;
    }
    w.flush()
}

/// The whole command.
pub fn main(args: &EstimateArgs) -> anyhow::Result<()> {
    let records = read_records(&args.input)?;
    let cfg = config(args)?;
    let mut filter = match args.filter_hz {
        None => FilterBank::passthrough(),
        Some(fc) => {
            let fs = sample_rate_hz(&records).ok_or_else(|| {
                InputError::whole(
                    args.input.display().to_string(),
                    "a single sample",
                    "at least two samples to tell the sample rate for --filter-hz",
                )
            })?;
            FilterBank::coherent(fc, fs).map_err(|_| {
                InputError::whole(
                    "--filter-hz",
                    fc.to_string(),
                    format!(
                        "a cut-off between 0 and {} Hz (half the record's {} Hz sample rate)",
                        fs / 2.0,
                        fs
                    ),
                )
            })?
        }
    };
    let mut est = Estimator::new(cfg)
        .map_err(|e| InputError::whole(e.name, e.value.to_string(), e.expected))?;
    let estimates = run(&records, &mut est, &mut filter);
    let mut out = output(args.output.as_deref())?;
    write_estimates(&mut *out, &records, &estimates)?;
    let last = estimates.last().expect("records are never empty");
    let p = last.params;
    eprintln!(
        "estimate: {} samples, {} in contact (updated); model {}{}{}",
        records.len(),
        est.updates(),
        cfg.model,
        match cfg.forgetting {
            Forgetting::Static(l) => format!(", static lambda {l}"),
            Forgetting::Adaptive(a) => format!(
                ", adaptive lambda (e_max {} N, SF {}, lambda_min {})",
                a.e_max_n, a.sf, a.lambda_min
            ),
        },
        args.filter_hz
            .map_or(String::new(), |f| format!(", x/xdot/F filtered at {f} Hz")),
    );
    eprintln!(
        "final: k = {}  b = {}  n = {}  lambda = {}",
        fmt_f64(p.k),
        fmt_f64(p.b),
        fmt_f64(p.n),
        fmt_f64(last.lambda)
    );
    eprintln!(
        "estimation RMSE (gated samples): {} N",
        fmt_f64(estimation_rmse(&estimates))
    );
    Ok(())
}
