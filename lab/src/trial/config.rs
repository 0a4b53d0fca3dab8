//! What a trial is made of.

use teleop_master_core::MasterConfig;
use teleop_netem::{
    derive_seed, ConfigError, JitterDistribution, LinkConfig, Loss, Netem, PathConfig, Payload,
};
use teleop_netem_relay::cli::Impairment;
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

/// The network of a trial or a live stack, per direction: `delay_ms`, `jitter_ms` (normal σ)
/// and `loss` (independent) in each direction, then the relay's `options` over them, merged as
/// the `netem` relay merges its own (a direction's own option wins).
pub fn network_path(delay_ms: f64, jitter_ms: f64, loss: f64, options: &Impairment) -> PathConfig {
    let each = LinkConfig {
        jitter_ms,
        jitter_distribution: JitterDistribution::Normal,
        loss: if loss > 0.0 {
            Loss::random(loss)
        } else {
            Loss::None
        },
        ..LinkConfig::with_delay_ms(delay_ms)
    };
    options.path_config_over(PathConfig::symmetric(each))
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
    /// The relay's options over the above (`--down-delay-ms`, `--up-loss`, `--gemodel`,
    /// `--rate-kbit`, …, as `netem` takes them); none by default. See [`TrialConfig::path`].
    pub impairment: Impairment,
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
            impairment: Impairment::default(),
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

    /// The datagram path's impairment per direction ([`network_path`]).
    pub fn path(&self) -> PathConfig {
        network_path(self.delay_ms, self.jitter_ms, self.loss, &self.impairment)
    }

    /// Whether the link is cut at `t_us` (inside one of [`TrialConfig::outages_s`]).
    pub fn cut_at(&self, t_us: u64) -> bool {
        let t = t_us as f64 * 1e-6;
        self.outages_s.iter().any(|&(a, b)| t >= a && t < b)
    }

    /// The four impairment models of a trial, each with its own seed (`derive_seed(seed, k)`,
    /// k = 1 down, 2 up, 3 and 4 the control stream's): the datagram paths of
    /// [`TrialConfig::path`] and the control stream's ([`TrialConfig::stream_link`]).
    pub fn netems<T: Payload>(&self) -> Result<[Netem<T>; 4], ConfigError> {
        let links = self.path();
        let (down_ctl, up_ctl) = (Self::stream_link(&links.down), Self::stream_link(&links.up));
        let model = |link: LinkConfig, k| Netem::new(link, derive_seed(self.seed, k));
        Ok([
            model(links.down, 1)?,
            model(links.up, 2)?,
            model(down_ctl, 3)?,
            model(up_ctl, 4)?,
        ])
    }

    /// The control stream's path in one direction (`datagram` is that direction's
    /// [`TrialConfig::path`]): the same delay, jitter and rate, but no loss, duplication or
    /// reordering (it is a reliable, ordered stream).
    pub fn stream_link(datagram: &LinkConfig) -> LinkConfig {
        LinkConfig {
            loss: Loss::None,
            duplicate_probability: 0.0,
            reorder_probability: 0.0,
            ..datagram.clone()
        }
    }
}
