//! One virtual-time trial from the command line's arguments: the validated
//! [`TrialConfig`] ([`trial_config`]), the run and its summary ([`run_trial`]), and its files
//! ([`write_trial`]: `summary.json`, `master.csv`, `slave.csv`, `params.csv`). Used by
//! `teleop-lab run`, the sweeps and the live trials' lab twins.

use crate::cli::{ModeArg, OperatorArg, TrialArgs};
use crate::io::check_arg;
use crate::io::output;
use crate::summary::TrialSummary;
use crate::trial::{self, EnvChoice, TrialConfig};
use crate::InputError;
use anyhow::Context;
use std::path::Path;
use teleop_sim::operator::OperatorKind;
use teleop_slave_core::Uplink;
use teleop_wire::Mode;

impl From<ModeArg> for Mode {
    fn from(m: ModeArg) -> Mode {
        match m {
            ModeArg::Direct => Mode::Direct,
            ModeArg::Spring => Mode::Spring,
            ModeArg::Kv => Mode::Kv,
            ModeArg::Hc => Mode::Hc,
            ModeArg::Wave => Mode::Wave,
            ModeArg::Auto => Mode::Auto,
        }
    }
}

impl From<OperatorArg> for OperatorKind {
    fn from(o: OperatorArg) -> OperatorKind {
        match o {
            OperatorArg::Palpation => OperatorKind::Palpation,
            OperatorArg::Sine => OperatorKind::Sine,
            OperatorArg::Hold => OperatorKind::Hold,
        }
    }
}

/// A validated trial configuration from the shared arguments.
pub fn trial_config(
    t: &TrialArgs,
    mode: Mode,
    delay_ms: f64,
    seed: u64,
) -> Result<TrialConfig, InputError> {
    // The relay's range for --delay-ms (its other options were checked by the relay's own
    // parsers; the merged path is checked below as the relay checks it).
    check_arg(
        "--delay-ms",
        delay_ms,
        teleop_netem::DELAY_MS.contains(delay_ms),
        teleop_netem::DELAY_MS.expected(),
    )?;
    check_arg(
        "--duration-s",
        t.conditions.duration_s,
        t.conditions.duration_s > 0.0 && t.conditions.duration_s <= 3600.0,
        "a duration in (0, 3600] s",
    )?;
    let env = EnvChoice::load(&t.env)
        .map_err(|e| InputError::whole("--env", format!("`{}`", t.env), e))?;
    let uplink: Uplink = t.conditions.uplink.parse().map_err(|e: String| {
        InputError::whole("--uplink", format!("`{}`", t.conditions.uplink), e)
    })?;
    let mut cfg = TrialConfig::new(mode, delay_ms, env, t.conditions.operator.into(), seed)
        .with_uplink(uplink);
    cfg.jitter_ms = t.conditions.jitter_ms();
    cfg.loss = t.conditions.loss();
    cfg.impairment = t.conditions.netem.0.clone();
    check_path(&cfg.path())?;
    cfg.duration_s = t.conditions.duration_s;
    cfg.slave
        .validate()
        .map_err(|e| InputError::whole("--uplink", e.value.to_string(), e.expected))?;
    Ok(cfg)
}

/// Each direction of a merged network path checked as the relay checks its own
/// ([`teleop_netem::LinkConfig::validate`]); the error names the direction and the field.
pub fn check_path(path: &teleop_netem::PathConfig) -> Result<(), InputError> {
    for (direction, link) in [("down", &path.down), ("up", &path.up)] {
        link.validate().map_err(|e| {
            InputError::whole(
                format!("the {direction} direction's impairment (--{direction}-* options)"),
                e.field().to_string(),
                e.to_string(),
            )
        })?;
    }
    Ok(())
}

/// Runs a trial and measures its wall time.
pub fn run_trial(cfg: &TrialConfig) -> anyhow::Result<(trial::TrialOutput, TrialSummary)> {
    let start = std::time::Instant::now();
    let out = trial::run(cfg).map_err(anyhow::Error::msg)?;
    let wall_ms = start.elapsed().as_secs_f64() * 1000.0;
    let summary = trial::summarize(cfg, &out, wall_ms);
    Ok((out, summary))
}

/// `summary.json`: every figure of the trial except its wall time, so that it is identical for
/// identical arguments; with the `scoring` of its prediction errors and the `network` it ran
/// over (each direction as the `netem` relay's configuration, every option of the relay).
pub fn summary_json(s: &TrialSummary, cfg: &TrialConfig) -> serde_json::Value {
    let mut v = serde_json::to_value(s).expect("plain data");
    if let Some(o) = v.as_object_mut() {
        o.remove("wall_ms");
        o.insert(
            "scoring".into(),
            trial::scoring_json(trial::lab_scoring(s.delay_ms)),
        );
        o.insert(
            "network".into(),
            serde_json::to_value(cfg.path()).expect("plain data"),
        );
        for (_, x) in o.iter_mut() {
            if x.is_null() {
                *x = serde_json::Value::Null;
            }
        }
    }
    v
}

/// Writes a trial's files into `dir`.
pub fn write_trial(
    dir: &Path,
    out: &trial::TrialOutput,
    summary: &TrialSummary,
    cfg: &TrialConfig,
) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let json = serde_json::to_string_pretty(&summary_json(summary, cfg))?;
    std::fs::write(dir.join("summary.json"), json + "\n")
        .with_context(|| format!("cannot write {}", dir.join("summary.json").display()))?;
    out.records
        .write_master(&mut *output(Some(&dir.join("master.csv")))?)?;
    out.records
        .write_slave(&mut *output(Some(&dir.join("slave.csv")))?)?;
    out.records
        .write_params(&mut *output(Some(&dir.join("params.csv")))?)?;
    Ok(())
}
