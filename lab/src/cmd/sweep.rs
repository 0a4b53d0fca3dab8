//! `teleop-lab sweep`: many trials over modes, delays and seeds, with a report.

use crate::cli::SweepArgs;
use crate::report::{sort_trials, write_sweep_outputs};
use crate::run::run_trial;
use crate::summary::TrialSummary;
use crate::sweep::figures::DetailSeries;
use crate::sweep::plan::{Arm, TrialSpec};
use crate::sweep::pool::run_parallel;
use crate::sweep::settings::{Manifest, FORMAT};
use crate::sweep::setup::{write_prelude, Sweep};
use crate::sweep::{
    check_out_dir, report_err, report_extras, timing_text, uplink_extras, TIMING_FILE, UPLINK_DIR,
};
use crate::trial::TrialConfig;
use anyhow::Context;
use std::time::Instant;

/// What one trial leaves: its row, and its detail series if it is a figure trial.
struct Done {
    arm: Arm,
    summary: TrialSummary,
    detail: Option<DetailSeries>,
}

/// Runs this invocation's trials; returns (main rows, comparison rows, detail series), rows in
/// canonical order.
fn run_trials(
    sweep: &Sweep,
    trials: &[(TrialSpec, TrialConfig)],
) -> anyhow::Result<(Vec<TrialSummary>, Vec<TrialSummary>, Vec<DetailSeries>)> {
    let total = sweep.plan.trials().len();
    let label = if sweep.shard.is_whole() {
        "sweep".to_string()
    } else {
        format!("sweep {}", sweep.shard)
    };
    let progress = crate::report::Progress::new(trials.len() as u64, &label);
    let done = run_parallel(trials, sweep.jobs, |(spec, cfg)| {
        progress.set_message(sweep.plan.label(spec));
        let (out, summary) = run_trial(cfg)?;
        let detail = sweep
            .plan
            .is_detail_trial(spec)
            .then(|| sweep.detail_series(spec, &out));
        progress.inc();
        Ok(Done {
            arm: spec.arm,
            summary,
            detail,
        })
    })
    .map_err(|f| {
        let spec = &trials[f.position].0;
        f.error.context(format!(
            "trial {} (number {} of the sweep's {total}) failed; the sweep stopped",
            sweep.plan.label(spec),
            spec.index + 1
        ))
    })?;
    progress.finish();
    let mut main = Vec::new();
    let mut compare = Vec::new();
    let mut details = Vec::new();
    for d in done {
        match d.arm {
            Arm::Main => main.push(d.summary),
            Arm::Compare => compare.push(d.summary),
        }
        details.extend(d.detail);
    }
    sort_trials(&mut main);
    sort_trials(&mut compare);
    Ok((main, compare, details))
}

/// The whole command.
pub fn main(args: &SweepArgs) -> anyhow::Result<()> {
    let sweep = Sweep::from_args(args)?;
    if args.live {
        return crate::live::sweep::main(args, &sweep);
    }
    check_out_dir("--out", &args.out)?;
    let trials = sweep.trials()?;
    let total = sweep.plan.trials().len();
    if trials.is_empty() {
        eprintln!(
            "sweep: shard {} holds none of the {total} trials (more slices than trials); \
             writing an empty slice",
            sweep.shard
        );
    }
    let start = Instant::now();
    let (rows, uplink_rows, details) = run_trials(&sweep, &trials)?;
    let manifest = Manifest {
        format: FORMAT,
        settings: sweep.settings.clone(),
        shard: (!sweep.shard.is_whole()).then_some(sweep.shard),
        trials: rows.len(),
        uplink_trials: uplink_rows.len(),
        git_commit: teleop_build_info::GIT_COMMIT.into(),
        version: teleop_build_info::VERSION.into(),
    };
    write_prelude(&args.out, &manifest, &details, &[])?;
    let settings = &sweep.settings;
    if settings.compare_uplink.is_some() {
        let dir = args.out.join(UPLINK_DIR);
        write_sweep_outputs(&dir, &uplink_rows, &uplink_extras(settings)).map_err(report_err)?;
    }
    let extras = report_extras(settings, &rows, &uplink_rows);
    write_sweep_outputs(&args.out, &rows, &extras).map_err(report_err)?;
    let all: Vec<TrialSummary> = rows.iter().chain(&uplink_rows).cloned().collect();
    let scope = if sweep.shard.is_whole() {
        format!("{} trials", all.len())
    } else {
        format!(
            "{} trials, shard {} of a {total}-trial sweep",
            all.len(),
            sweep.shard
        )
    };
    let (text, line) = timing_text(&scope, &all, Some((start.elapsed(), sweep.jobs)));
    let path = args.out.join(TIMING_FILE);
    std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
    eprintln!("{line}");
    eprintln!(
        "wrote {}/{{results.csv,report.md,*.svg,sweep.json,timing.txt{}}}",
        args.out.display(),
        if sweep.settings.compare_uplink.is_some() {
            ",uplink/"
        } else {
            ""
        }
    );
    Ok(())
}
