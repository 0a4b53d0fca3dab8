//! One live trial: the stack started with the trial's settings, run for the trial's duration
//! of operator time (plus a short tail), stopped, and summarised from its recordings by the
//! lab's own metric code. Its folder keeps the logs, the recordings and `summary.json`.

use super::recordings::{live_records, LiveRecords};
use crate::live::demo::binaries::Binaries;
use crate::live::demo::stack::{Stack, StackOptions, READY_WITHIN};
use crate::live::demo::summary::ChildEnd;
use crate::summary::TrialSummary;
use crate::trial::{lab_scoring, prediction_over, summarize, TrialConfig, TrialOutput};
use anyhow::{bail, Context};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How much longer than the duration the stack runs, so that the recordings cover all of it
/// (the operator starts a little after the demo sees `connected to the slave`, and the
/// stations flush their recordings when they stop).
pub const TAIL: Duration = Duration::from_millis(750);
/// How often the wait looks at the stop flag and the children.
const POLL: Duration = Duration::from_millis(50);

/// Lab and live prediction RMSE over one window of operator time: from the virtual-time
/// twin's first contact (its first slave sample above 0.1 N) to the end of the trial. Unlike
/// the palpation phase, which a short trial barely reaches (a 10-s palpation trial at 100 ms
/// enters palpation after about 9.9 s), this window is the same for both and always holds
/// the in-contact samples.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SameWindow {
    /// Start, s of operator time.
    pub from_s: f64,
    /// End, s of operator time.
    pub to_s: f64,
    /// The virtual-time twin's prediction RMSE over the window, N.
    pub lab_rmse_n: f64,
    /// The live trial's, N.
    pub live_rmse_n: f64,
    /// The twin's slave samples matched.
    pub lab_matched: usize,
    /// The live trial's slave samples matched.
    pub live_matched: usize,
    /// The twin's row (its palpation-phase figures), for the side-by-side report.
    #[serde(skip)]
    pub lab: Option<TrialSummary>,
}

/// The contact force that starts [`SameWindow`], N (the thesis's contact threshold).
pub const CONTACT_N: f64 = 0.1;

/// Runs `cfg` in virtual time and compares it with the live `records` over the same window.
pub fn same_window(cfg: &TrialConfig, live: &TrialOutput) -> anyhow::Result<SameWindow> {
    let (twin, lab) = crate::run::run_trial(cfg)?;
    let from_s = twin
        .records
        .slave
        .iter()
        .find(|s| s.force_n > CONTACT_N)
        .map_or(0.0, |s| s.time_s);
    let to_s = cfg.duration_s;
    let scoring = lab_scoring(cfg.delay_ms);
    let l = prediction_over(&twin, (from_s, to_s), scoring);
    let v = prediction_over(live, (from_s, to_s), scoring);
    Ok(SameWindow {
        from_s,
        to_s,
        lab_rmse_n: l.rmse_n,
        live_rmse_n: v.rmse_n,
        lab_matched: l.matched,
        live_matched: v.matched,
        lab: Some(lab),
    })
}

/// A finished live trial.
#[derive(Debug, Clone)]
pub struct LiveTrial {
    /// Its row, by the lab's metric code (`wall_ms`: start of the stack to its stop).
    pub summary: TrialSummary,
    /// The recordings as the lab's trial output, and how they were aligned.
    pub records: LiveRecords,
    /// The trial's folder.
    pub dir: PathBuf,
    /// How each child ended.
    pub ends: BTreeMap<String, ChildEnd>,
    /// Lab and live over the same window of operator time.
    pub same_window: SameWindow,
}

/// Runs `cfg` live in `dir` (created), the environment given to the slave as `env_spec` (the
/// `--env` item: a preset or a FILE.toml). `Ok(None)` when `stop` was set before the trial
/// finished (the children are stopped cleanly either way). The uplink policy must be the
/// stations' default (every sample): the stations have no option for another.
pub fn run_live_trial(
    bins: &Binaries,
    certs: &Path,
    dir: &Path,
    cfg: &TrialConfig,
    env_spec: &str,
    stop: &AtomicBool,
) -> anyhow::Result<Option<LiveTrial>> {
    if !cfg.switches.is_empty() {
        bail!(
            "a live trial cannot schedule mode switches (the configuration has {})",
            cfg.switches.len()
        );
    }
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let opts = StackOptions {
        mode: cfg.mode.name().to_owned(),
        env: env_spec.to_owned(),
        operator: cfg.operator.name().to_owned(),
        delay_ms: cfg.delay_ms,
        jitter_ms: cfg.jitter_ms,
        loss: cfg.loss,
        impairment: cfg.impairment.clone(),
        http_port_base: None,
        seed: cfg.seed,
        out: dir.to_path_buf(),
        certs: certs.to_path_buf(),
        record: true,
        http: false,
        console: false,
        netem_stats_every_s: None,
        ready_within: READY_WITHIN,
    };
    let began = Instant::now();
    let mut stack = Stack::new(bins.clone(), opts);
    let started = stack.start(stop);
    let mut exited = None;
    if started.is_ok() {
        let until = stack.ready_at().unwrap_or_else(Instant::now)
            + Duration::from_secs_f64(cfg.duration_s)
            + TAIL;
        while Instant::now() < until && !stop.load(Ordering::Relaxed) {
            if let Some(e) = stack.poll_exit()? {
                exited = Some(e);
                break;
            }
            std::thread::sleep(POLL);
        }
    }
    let ends = stack.stop()?;
    let wall_ms = began.elapsed().as_secs_f64() * 1000.0;
    if stop.load(Ordering::Relaxed) {
        return Ok(None);
    }
    started?;
    if let Some(e) = exited {
        bail!(
            "{} exited ({}) during the trial; its log {}:\n{}",
            e.name,
            e.ended.status,
            e.log.display(),
            e.tail
        );
    }
    let r = stack.recordings();
    let (Some(slave), Some(master)) = (r.slave.clone(), r.master.clone()) else {
        bail!(
            "the stations cannot record (no --record option): a live trial needs both recordings"
        );
    };
    let records = live_records(&slave, &master, Some(cfg.duration_s))?;
    if records.covered_s + 0.05 < cfg.duration_s {
        bail!(
            "the master's recording covers {:.2} s of operator time, less than the trial's {} s",
            records.covered_s,
            cfg.duration_s
        );
    }
    let summary = summarize(cfg, &records.output, wall_ms);
    let window = same_window(cfg, &records.output)?;
    let mut json = crate::run::summary_json(&summary, cfg);
    if let Some(o) = json.as_object_mut() {
        o.insert(
            "live".into(),
            serde_json::json!({
                "operator_start_us": records.start.t0_us,
                "clock_offset_us": records.clock_offset_us,
                "epoch_offset_us": records.epoch_offset_us,
                "same_window": window,
                "covered_s": records.covered_s,
                "palpation_s": records.output.palpation_s.map(|(a, b)| [a, b]),
                "slave_sent": records.slave_sent,
                "seeds_differ_from_lab": crate::live::demo::stack::ChildSeeds::of(cfg.seed).difference(),
                "wall_ms": wall_ms,
            }),
        );
    }
    crate::live::demo::endpoints::write_json(&dir.join("summary.json"), &json)?;
    Ok(Some(LiveTrial {
        summary,
        records,
        dir: dir.to_path_buf(),
        ends,
        same_window: window,
    }))
}
