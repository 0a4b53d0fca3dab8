//! `teleop-lab run`: one trial in virtual time.

use crate::cli::RunArgs;
use crate::run::{run_trial, trial_config, write_trial};

/// The whole command.
pub fn main(args: &RunArgs) -> anyhow::Result<()> {
    let cfg = trial_config(&args.trial, args.mode.into(), args.delay_ms, args.seed)?;
    let (out, s) = run_trial(&cfg)?;
    write_trial(&args.out, &out, &s, &cfg)?;
    eprintln!(
        "run: {} at {} ms on {} (seed {}): prediction RMSE {:.4} N over the palpation phase, {:.4} N over all samples, estimation RMSE {:.4} N, max force {:.2} N, passivity min {:.3} mJ, uplink {:.0} packets/s; {:.0} ms wall",
        s.mode, s.delay_ms, s.env, s.seed, s.prediction_rmse_palpation_n, s.prediction_rmse_all_n, s.estimation_rmse_n, s.max_force_n, s.passivity_min_mj, s.uplink_packets_per_s, s.wall_ms
    );
    eprintln!(
        "wrote {}/{{summary.json,master.csv,slave.csv,params.csv}}",
        args.out.display()
    );
    Ok(())
}
