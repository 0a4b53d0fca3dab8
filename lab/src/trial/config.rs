//! What a trial is made of.

use teleop_master_core::MasterConfig;
use teleop_netem::{JitterDistribution, LinkConfig, Loss};
use teleop_sim::environment::Environment;
use teleop_sim::operator::OperatorKind;
use teleop_slave_core::{SlaveConfig, Uplink};
use teleop_wire::Mode;

/// An environment and the name it goes by in reports.
#[derive(Debug, Clone)]
pub struct EnvChoice {
    /// Preset name or file stem.
    pub name: String,
    /// The environment.
    pub env: Environment,
}

impl EnvChoice {
    /// A preset (`foam`, `tissue`, `foam-to-tissue`) or a TOML file.
    pub fn load(spec: &str) -> Result<Self, String> {
        if let Ok(env) = Environment::preset(spec) {
            return Ok(EnvChoice {
                name: spec.to_string(),
                env,
            });
        }
        let path = std::path::Path::new(spec);
        if path.extension().is_some_and(|e| e == "toml") {
            let text = std::fs::read_to_string(path)
                .map_err(|e| format!("{spec}: cannot be read ({e})"))?;
            let env = Environment::from_toml_str(&text).map_err(|e| format!("{spec}: {e}"))?;
            let name = path
                .file_stem()
                .map_or(spec.to_string(), |s| s.to_string_lossy().into_owned());
            return Ok(EnvChoice { name, env });
        }
        Err(format!(
            "environment `{spec}`: expected a preset ({}) or a .toml file",
            teleop_sim::environment::presets::PRESETS.join(", ")
        ))
    }

    /// True for environments that change during the trial (the chapter 6 swap).
    pub fn switches(&self) -> bool {
        matches!(self.env, Environment::Switch(_))
    }
}

/// Everything that defines one trial. The same config and seed give the same bytes.
#[derive(Debug, Clone)]
pub struct TrialConfig {
    /// Feedback mode at the start.
    pub mode: Mode,
    /// One-way delay in each direction, ms.
    pub delay_ms: f64,
    /// Jitter (normal σ) in each direction, ms.
    pub jitter_ms: f64,
    /// Random loss probability in each direction (the control stream is reliable).
    pub loss: f64,
    /// The contact environment.
    pub env: EnvChoice,
    /// The operator model.
    pub operator: OperatorKind,
    /// The seed of everything random in the trial.
    pub seed: u64,
    /// Length, s.
    pub duration_s: f64,
    /// Mode switches requested by the master during the trial: (time s, mode).
    pub switches: Vec<(f64, Mode)>,
    /// Link cuts: (from s, to s) windows of 100 % loss both ways. Datagrams sent in a window
    /// are lost; control-stream messages (reliable) are held and delivered when it ends.
    pub outages_s: Vec<(f64, f64)>,
    /// Master station settings.
    pub master: MasterConfig,
    /// Slave station settings.
    pub slave: SlaveConfig,
    /// Every transcendental function of the contact law exact at every 10 kHz sub-step, as
    /// before issue 13 (`Environment::set_reference_physics`): the baseline of the trial bench
    /// and the tests. Default false: the cached functions, a few parts in 10¹⁵ from it.
    pub reference_physics: bool,
}

impl TrialConfig {
    /// A trial with the stations' defaults.
    pub fn new(
        mode: Mode,
        delay_ms: f64,
        env: EnvChoice,
        operator: OperatorKind,
        seed: u64,
    ) -> Self {
        TrialConfig {
            mode,
            delay_ms,
            jitter_ms: 0.0,
            loss: 0.0,
            env,
            operator,
            seed,
            duration_s: 60.0,
            switches: Vec::new(),
            outages_s: Vec::new(),
            master: MasterConfig::default(),
            slave: SlaveConfig::default(),
            reference_physics: false,
        }
    }

    /// Sets the uplink policy.
    pub fn with_uplink(mut self, uplink: Uplink) -> Self {
        self.slave.uplink = uplink;
        self
    }

    /// The datagram path's impairment (each direction alike).
    pub fn datagram_link(&self) -> LinkConfig {
        LinkConfig {
            jitter_ms: self.jitter_ms,
            jitter_distribution: JitterDistribution::Normal,
            loss: if self.loss > 0.0 {
                Loss::random(self.loss)
            } else {
                Loss::None
            },
            ..LinkConfig::with_delay_ms(self.delay_ms)
        }
    }

    /// Whether the link is cut at `t_us` (inside one of [`TrialConfig::outages_s`]).
    pub fn cut_at(&self, t_us: u64) -> bool {
        let t = t_us as f64 * 1e-6;
        self.outages_s.iter().any(|&(a, b)| t >= a && t < b)
    }

    /// The control stream's path: the same delay and jitter, no loss (it is reliable).
    pub fn stream_link(&self) -> LinkConfig {
        LinkConfig {
            loss: Loss::None,
            ..self.datagram_link()
        }
    }
}
