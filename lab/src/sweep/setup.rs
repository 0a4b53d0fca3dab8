//! A validated `teleop-lab sweep` invocation ([`Sweep`]: its plan, settings, shard and the
//! configuration of each trial), shared by the virtual-time sweep and `sweep --live`, and the
//! preparation of a sweep directory for its report ([`write_prelude`]).

use super::figures::{detail_series, write_detail, DetailSeries};
use super::plan::{parse_delays, parse_list, parse_modes, seed_range, Arm, Plan, Shard, TrialSpec};
use super::settings::{EnvInfo, Manifest, SweepSettings};
use super::{clear_old_outputs, report_err};
use crate::cli::{SweepArgs, TrialArgs};
use crate::run::trial_config;
use crate::trial::{TrialConfig, TrialOutput};
use crate::InputError;
use anyhow::Context;
use clap::ValueEnum;
use std::path::Path;
use teleop_sim::environment::Environment;
use teleop_slave_core::Uplink;

/// A validated sweep: the plan, its settings and how to run this invocation's part of it.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The whole trial list's grid.
    pub plan: Plan,
    /// What `sweep.json` records.
    pub settings: SweepSettings,
    /// The slice to run.
    pub shard: Shard,
    /// Worker threads.
    pub jobs: usize,
    /// Per environment of the plan (same order): the `--env` item it came from.
    env_specs: Vec<String>,
    /// Per environment of the plan: its file-name stem.
    env_stems: Vec<String>,
    /// The shared trial arguments (env and uplink are set per trial).
    trial: TrialArgs,
}

fn env_kind(env: &Environment) -> &'static str {
    match env {
        Environment::Kv(_) => "kv",
        Environment::Hc(_) => "hc",
        Environment::Foam(_) => "foam",
        Environment::Layered(_) => "layered",
        Environment::Switch(_) => "switch",
    }
}

/// The relay's options of a sweep besides `--jitter-ms` and `--loss P` (which its settings
/// hold as numbers), as the command line gives them.
fn other_netem_options(netem: &crate::cli::ImpairmentBesidesDelay) -> Vec<String> {
    let mut rest = netem.0.clone();
    rest.both.jitter_ms = None;
    if matches!(rest.both.loss, Some(teleop_netem::Loss::Random { .. })) {
        rest.both.loss = None;
    }
    rest.to_args()
}

impl Sweep {
    /// The time series of the detail figures for trial `spec`'s output.
    pub fn detail_series(&self, spec: &TrialSpec, out: &TrialOutput) -> DetailSeries {
        detail_series(
            &self.plan.envs[spec.env],
            self.env_stem(spec.env),
            self.settings.envs[spec.env].switches,
            spec.mode,
            spec.delay_ms,
            spec.seed,
            out,
        )
    }

    /// Checks every argument; nothing is run or written.
    pub fn from_args(args: &SweepArgs) -> Result<Sweep, InputError> {
        let modes = parse_modes("--modes", &args.modes)?;
        let delays = parse_delays("--delays-ms", &args.delays_ms)?;
        let seeds = seed_range(args.seed_base, args.seeds)?;
        let shard = match &args.shard {
            Some(s) => Shard::parse("--shard", s)?,
            None => Shard::WHOLE,
        };
        let jobs = match args.jobs {
            Some(0) => {
                return Err(InputError::whole(
                    "--jobs",
                    "0",
                    "at least 1 thread (or leave it out for the available parallelism)",
                ))
            }
            Some(j) => j,
            None => std::thread::available_parallelism().map_or(1, |n| n.get()),
        };
        if let Some(c) = &args.compare_uplink {
            let policy: Uplink = c
                .parse()
                .map_err(|e: String| InputError::whole("--compare-uplink", format!("`{c}`"), e))?;
            if !matches!(policy, Uplink::Deadband { .. }) {
                return Err(InputError::whole(
                    "--compare-uplink",
                    format!("`{c}`"),
                    "a deadband policy, `deadband:R` or `deadband:R:MAX_MS` (R a fraction \
                     such as 0.05), to compare with the every-sample uplink",
                ));
            }
        }
        let template = TrialArgs {
            env: String::new(),
            conditions: args.conditions.clone(),
        };
        let first_mode = modes[0];
        let (d0, s0) = (delays[0], seeds[0]);
        // Load each environment once through the very checks `run` applies.
        let mut envs: Vec<EnvInfo> = Vec::new();
        for spec in parse_list("--env", &args.env, "environments")? {
            let t = TrialArgs {
                env: spec.to_string(),
                ..template.clone()
            };
            let cfg = trial_config(&t, first_mode, d0, s0)?;
            if let Some(c) = &args.compare_uplink {
                let mut t = t.clone();
                t.conditions.uplink = c.clone();
                trial_config(&t, teleop_wire::Mode::Hc, d0, s0).map_err(|mut e| {
                    if e.source == "--uplink" {
                        e.source = "--compare-uplink".to_string();
                    }
                    e
                })?;
            }
            envs.push(EnvInfo {
                name: cfg.env.name.clone(),
                spec: spec.to_string(),
                kind: env_kind(&cfg.env.env).to_string(),
                pure_hc: matches!(cfg.env.env, Environment::Hc(_)),
                switches: cfg.env.switches(),
            });
        }
        let plan = Plan::new(
            envs.iter().map(|e| e.name.clone()).collect(),
            modes,
            delays,
            seeds,
            args.compare_uplink.is_some(),
        )?;
        envs.sort_by(|a, b| a.name.cmp(&b.name));
        let names: Vec<&str> = plan.envs.iter().map(String::as_str).collect();
        let env_stems = crate::report::outputs::env_file_stems(&names)
            .into_iter()
            .map(|(_, s)| s)
            .collect();
        let settings = SweepSettings {
            envs: envs.clone(),
            modes: plan.modes.iter().map(|m| m.name().to_string()).collect(),
            delays_ms: plan.delays_ms.clone(),
            seeds: args.seeds,
            seed_base: args.seed_base,
            operator: args
                .conditions
                .operator
                .to_possible_value()
                .map_or_else(String::new, |v| v.get_name().to_string()),
            duration_s: args.conditions.duration_s,
            jitter_ms: args.conditions.jitter_ms(),
            loss: args.conditions.loss(),
            netem_options: other_netem_options(&args.conditions.netem),
            uplink: args.conditions.uplink.clone(),
            compare_uplink: args.compare_uplink.clone(),
        };
        Ok(Sweep {
            plan,
            settings,
            shard,
            jobs,
            env_specs: envs.into_iter().map(|e| e.spec).collect(),
            env_stems,
            trial: template,
        })
    }

    /// The configuration of one trial of the list.
    pub fn config(&self, t: &TrialSpec) -> Result<TrialConfig, InputError> {
        let mut args = TrialArgs {
            env: self.env_specs[t.env].clone(),
            ..self.trial.clone()
        };
        if t.arm == Arm::Compare {
            args.conditions.uplink = self
                .settings
                .compare_uplink
                .clone()
                .expect("comparison trials only with --compare-uplink");
        }
        trial_config(&args, t.mode, t.delay_ms, t.seed)
    }

    /// The `--env` item environment `env` of the plan came from (a preset or a FILE.toml).
    pub fn env_spec(&self, env: usize) -> &str {
        &self.env_specs[env]
    }

    /// The file-name stem of environment `env` of the plan.
    pub fn env_stem(&self, env: usize) -> &str {
        &self.env_stems[env]
    }

    /// This invocation's trials (its shard) with their configurations.
    pub fn trials(&self) -> Result<Vec<(TrialSpec, TrialConfig)>, InputError> {
        self.plan
            .shard(self.shard)
            .into_iter()
            .map(|t| Ok((t, self.config(&t)?)))
            .collect()
    }
}

/// Prepares a sweep directory for its report: clears an earlier sweep's files, writes the
/// manifest, the detail figures (`details` drawn, `extra_figures` (name, bytes) copied as they
/// are, e.g. the shards' figures for a merge). The caller then writes results and report, which
/// list the figures present.
pub fn write_prelude(
    out: &Path,
    manifest: &Manifest,
    details: &[DetailSeries],
    extra_figures: &[(String, Vec<u8>)],
) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    clear_old_outputs(out)?;
    manifest.write(out)?;
    for d in details {
        write_detail(out, d).map_err(report_err)?;
    }
    for (name, bytes) in extra_figures {
        crate::report::write_atomic(&out.join(name), bytes).map_err(report_err)?;
    }
    Ok(())
}
