//! `teleop-lab sweep --live`: the sweep's grid (the same plan, settings and shards as the
//! virtual-time sweep) run over the real processes in real time, one trial at a time.
//!
//! Each trial is a [`crate::live::run_live_trial`]: slave-station, the netem relay (the
//! trial's delay, jitter and loss in each direction) and master-station on loopback with free
//! ports, both recording, for the trial's `--duration-s` of operator time; its folder
//! `DIR/live/<mode>_<delay>ms_seed<seed>_<env>/` keeps the logs, the recordings and its
//! `summary.json`. The rows have the columns of the virtual-time `results.csv` and are
//! computed by the lab's own metric code from the recordings; `wall_ms` is the trial's real
//! time (start of the stack to its stop). Trials run one at a time: each is real time
//! already, and three processes per trial share the machine's cores, so parallel trials
//! would disturb each other's loops.
//!
//! A line per trial goes to stderr. `results.csv` is rewritten after every trial; Ctrl-C
//! (SIGINT or SIGTERM) stops the running trial's processes cleanly, drops that trial, and
//! writes the report of the finished ones (marked partial). With `--compare-lab LAB_DIR`,
//! `lab_vs_live.csv` and `lab_vs_live.md` put every live row beside the lab row of the same
//! trial with the live/lab ratio ([`crate::live::compare`]).

use crate::cli::SweepArgs;
use crate::io::fmt_f64;
use crate::live::compare::{write_comparison, COMPARE_CSV, COMPARE_MD};
use crate::live::demo::binaries::Binaries;
use crate::live::demo::stack::{certificates, stop_flag};
use crate::live::run_live_trial;
use crate::report::{sort_trials, write_results, write_sweep_outputs, RESULTS_FILE};
use crate::summary::TrialSummary;
use crate::sweep::plan::Arm;
use crate::sweep::settings::{Manifest, FORMAT};
use crate::sweep::setup::{write_prelude, Sweep};
use crate::sweep::{check_out_dir, report_err, report_extras, timing_text, TIMING_FILE};
use crate::InputError;
use anyhow::Context;
use std::sync::atomic::Ordering;
use std::time::Instant;

/// The folder of the trials' own files inside the sweep directory.
pub const LIVE_DIR: &str = "live";

/// The options --live cannot honour, refused before anything runs.
pub fn check_live_args(args: &SweepArgs) -> Result<(), InputError> {
    if let Some(c) = &args.compare_uplink {
        return Err(InputError::whole(
            "--compare-uplink",
            format!("`{c}` with --live"),
            "no --compare-uplink with --live (the stations have no option for the uplink \
             policy; run the comparison in virtual time)",
        ));
    }
    if args.conditions.uplink != "every" {
        return Err(InputError::whole(
            "--uplink",
            format!("`{}` with --live", args.conditions.uplink),
            "`every` with --live (the stations send every sample; they have no option for \
             another policy)",
        ));
    }
    if let Some(j) = args.jobs.filter(|&j| j > 1) {
        return Err(InputError::whole(
            "--jobs",
            format!("{j} with --live"),
            "1 (or leave it out): live trials run one at a time, each in real time on the \
             machine's cores",
        ));
    }
    if let Some(dir) = &args.compare_lab {
        if !dir.join(RESULTS_FILE).is_file() {
            return Err(InputError::whole(
                "--compare-lab",
                dir.display().to_string(),
                format!("a lab sweep's folder holding {RESULTS_FILE}"),
            ));
        }
    }
    Ok(())
}

/// `mode_delayms_seedN_env`, safe as a folder name.
fn slug(mode: &str, delay_ms: f64, seed: u64, env_stem: &str) -> String {
    format!("{mode}_{}ms_seed{seed}_{env_stem}", fmt_f64(delay_ms))
}

/// The whole `sweep --live` command.
pub fn main(args: &SweepArgs, sweep: &Sweep) -> anyhow::Result<()> {
    check_live_args(args)?;
    check_out_dir("--out", &args.out)?;
    let trials = sweep.trials()?;
    let bins = Binaries::find_or_build()?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let out = std::path::absolute(&args.out).unwrap_or_else(|_| args.out.clone());
    let certs = certificates(args.certs.as_deref(), &out)?;
    let stop = stop_flag()?;
    let total = trials.len();
    eprintln!(
        "sweep --live: {total} trials, one at a time, {} s each in real time (plus start-up); \
         Ctrl-C stops cleanly and keeps the finished rows",
        fmt_f64(sweep.settings.duration_s)
    );
    let start = Instant::now();
    let mut rows: Vec<TrialSummary> = Vec::new();
    let mut windows = Vec::new();
    let mut details = Vec::new();
    let mut failure = None;
    for (k, (spec, cfg)) in trials.iter().enumerate() {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        debug_assert_eq!(spec.arm, Arm::Main);
        let label = sweep.plan.label(spec);
        let dir = out.join(LIVE_DIR).join(slug(
            spec.mode.name(),
            spec.delay_ms,
            spec.seed,
            sweep.env_stem(spec.env),
        ));
        eprintln!("sweep --live: [{}/{total}] {label} …", k + 1);
        let t = match run_live_trial(&bins, &certs, &dir, cfg, sweep.env_spec(spec.env), &stop) {
            Ok(Some(t)) => t,
            Ok(None) => {
                eprintln!(
                    "sweep --live: interrupted during {label}; that trial is dropped, {} \
                     finished rows kept",
                    rows.len()
                );
                break;
            }
            Err(e) => {
                failure = Some(e.context(format!(
                    "live trial {label} (number {} of {total}) failed; its files are in {}",
                    k + 1,
                    dir.display()
                )));
                break;
            }
        };
        let s = &t.summary;
        let w = &t.same_window;
        eprintln!(
            "sweep --live: [{}/{total}] {label}: prediction RMSE {:.4} N (lab {:.4} N over the \
             same {:.2}–{:.2} s), max force {:.2} N, uplink {:.0} packets/s, palpation {} \
             ({:.1} s wall)",
            k + 1,
            s.prediction_rmse_palpation_n,
            w.lab_rmse_n,
            w.from_s,
            w.to_s,
            s.max_force_n,
            s.uplink_packets_per_s,
            t.records
                .output
                .palpation_s
                .map_or("not reached".to_owned(), |(a, b)| format!(
                    "{a:.2}–{b:.2} s"
                )),
            s.wall_ms / 1000.0
        );
        if sweep.plan.is_detail_trial(spec) {
            details.push(sweep.detail_series(spec, &t.records.output));
        }
        windows.push((t.summary.clone(), t.same_window));
        rows.push(t.summary);
        sort_trials(&mut rows);
        write_results(&out.join(RESULTS_FILE), &rows).map_err(report_err)?;
    }
    let manifest = Manifest {
        format: FORMAT,
        settings: sweep.settings.clone(),
        shard: (!sweep.shard.is_whole()).then_some(sweep.shard),
        trials: rows.len(),
        uplink_trials: 0,
        git_commit: teleop_build_info::GIT_COMMIT.into(),
        version: teleop_build_info::VERSION.into(),
    };
    write_prelude(&out, &manifest, &details, &[])?;
    let mut extras = report_extras(&sweep.settings, &rows, &[]);
    extras.title = extras.title.map(|t| format!("{t}, live"));
    extras.notes.insert(
        0,
        format!(
            "**Live:** every trial ran over the real processes (slave-station, the netem relay, \
             master-station on loopback, QUIC with mutual TLS) in real time, one at a time; the \
             rows come from the stations' MCAP recordings through the lab's own metric code, in \
             operator time (see `teleop_lab::live::recordings`). Each trial's logs and \
             recordings are in `{LIVE_DIR}/`. `wall_ms` is the trial's real time."
        ),
    );
    write_sweep_outputs(&out, &rows, &extras).map_err(report_err)?;
    let scope = format!("{} live trials of {total}", rows.len());
    let (text, line) = timing_text(&scope, &rows, Some((start.elapsed(), 1)));
    let path = out.join(TIMING_FILE);
    std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
    eprintln!("{line}");
    if !windows.is_empty() {
        let pairs = write_comparison(args.compare_lab.as_deref(), &windows, &out)?;
        let missing = pairs.iter().filter(|p| p.lab.is_none()).count();
        eprintln!(
            "sweep --live: {} rows beside {}{} in {}/{{{COMPARE_CSV},{COMPARE_MD}}}",
            pairs.len(),
            args.compare_lab
                .as_ref()
                .map_or("their virtual-time twins".to_owned(), |d| d
                    .display()
                    .to_string()),
            if missing > 0 {
                format!(" ({missing} without a lab row)")
            } else {
                String::new()
            },
            out.display()
        );
    }
    eprintln!(
        "wrote {}/{{results.csv,report.md,*.svg,sweep.json,timing.txt,{LIVE_DIR}/}}",
        out.display()
    );
    match failure {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    fn parse(extra: &[&str]) -> SweepArgs {
        let mut argv = vec!["teleop-lab", "sweep", "--out", "x"];
        argv.extend_from_slice(extra);
        match crate::cli::Cli::try_parse_from(argv).unwrap().command {
            crate::cli::Command::Sweep(a) => a,
            _ => unreachable!(),
        }
    }

    #[test]
    fn options_live_cannot_honour_are_refused_by_name() {
        assert!(check_live_args(&parse(&["--live"])).is_ok());
        for (extra, name) in [
            (
                vec!["--live", "--compare-uplink", "deadband:0.05"],
                "--compare-uplink",
            ),
            (vec!["--live", "--uplink", "deadband:0.05"], "--uplink"),
            (vec!["--live", "--jobs", "2"], "--jobs"),
            (
                vec!["--live", "--compare-lab", "/nonexistent"],
                "--compare-lab",
            ),
        ] {
            let e = check_live_args(&parse(&extra)).unwrap_err();
            assert_eq!(e.source, name, "{e}");
        }
        // --compare-lab and --certs only with --live.
        let argv = ["teleop-lab", "sweep", "--out", "x", "--compare-lab", "y"];
        assert!(crate::cli::Cli::try_parse_from(argv).is_err());
    }

    #[test]
    fn trial_folders_are_named_by_the_trial() {
        assert_eq!(slug("hc", 100.0, 1, "foam"), "hc_100ms_seed1_foam");
        assert_eq!(
            slug("direct", 0.5, 2, "tissue"),
            "direct_0.5ms_seed2_tissue"
        );
    }
}
