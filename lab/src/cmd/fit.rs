//! `teleop-lab fit`: the optimal solution of a record.

use crate::cli::FitArgs;
use crate::io::read_records;
use crate::InputError;
use teleop_control::estimator::Sample;
use teleop_control::metrics::fit::{optimal_solution, Fit};
use teleop_control::model::Model;

/// The JSON printed on stdout (`n` is null for kv).
pub fn fit_json(fit: &Fit) -> serde_json::Value {
    let p = fit.params;
    serde_json::json!({
        "model": p.model.name(),
        "k": p.k,
        "b": p.b,
        "n": if p.model == Model::Hc { Some(p.n) } else { None },
        "rmse_n": fit.rmse_n,
        "r2": fit.r2,
        "samples": fit.samples,
    })
}

/// The whole command.
pub fn main(args: &FitArgs) -> anyhow::Result<()> {
    let records = read_records(&args.input)?;
    let samples: Vec<Sample> = records.iter().map(|r| r.sample()).collect();
    let fit = optimal_solution(&samples, args.model.into()).map_err(|e| {
        InputError::whole(
            args.input.display().to_string(),
            e.to_string(),
            "a record with enough varied contact to fit",
        )
    })?;
    println!("{}", fit_json(&fit));
    Ok(())
}
