//! The slave station's configuration: validated, with units and defaults in the docs.

use serde::{Deserialize, Serialize};
use teleop_control::contact::ContactConfig;
use teleop_control::drift::DriftForgetting;
use teleop_control::estimator::EstimatorConfig;
use teleop_control::forgetting::{AdaptiveLambda, Forgetting};
use teleop_control::model::Model;
use teleop_control::robust::{PassivityProjection, RobustOptions};
use teleop_control::ConfigError;
use teleop_wire::validate::{ALIGN_MM, WAVE_IMPEDANCE_N_S_MM};
use teleop_wire::Mode;

/// How often parameters go upstream.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "policy", rename_all = "lowercase", deny_unknown_fields)]
pub enum Uplink {
    /// Every estimator sample (200 Hz by default).
    Every,
    /// A perceptual deadband: send when any of K, B, n or the surface changes by more than
    /// `relative` (fraction) since the last sent update, or after `max_interval_ms` at the
    /// latest.
    Deadband {
        /// Relative change that triggers a send (e.g. 0.05 = 5 %).
        relative: f64,
        /// Longest gap between updates, ms.
        max_interval_ms: f64,
    },
}

impl std::str::FromStr for Uplink {
    type Err = String;
    /// `every`, `deadband:R` or `deadband:R:MS`.
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || {
            format!("uplink `{s}`: expected `every`, `deadband:R` or `deadband:R:MAX_MS` (R a fraction such as 0.05)")
        };
        match s.split(':').collect::<Vec<_>>()[..] {
            ["every"] => Ok(Uplink::Every),
            ["deadband", r] => Ok(Uplink::Deadband {
                relative: r.parse().map_err(|_| bad())?,
                max_interval_ms: 100.0,
            }),
            ["deadband", r, ms] => Ok(Uplink::Deadband {
                relative: r.parse().map_err(|_| bad())?,
                max_interval_ms: ms.parse().map_err(|_| bad())?,
            }),
            _ => Err(bad()),
        }
    }
}

/// Everything the slave core needs to know.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SlaveConfig {
    /// Control and estimation rate, Hz (thesis: 200).
    pub rate_hz: f64,
    /// The mode at start-up. `hc` until the wave-variable path is passive in closed loop (the
    /// design's default is `auto`; see docs/BENCHMARKS.md, "open problems").
    pub mode: Mode,
    /// Cut-off of the filter applied alike to x, ẋ and F before estimation, Hz (Table 6.2: 10).
    pub filter_hz: f64,
    /// Contact detection (thesis §6.1.3: 10 samples above 0.1 N).
    pub contact: ContactSettings,
    /// A static forgetting factor instead of the adaptive one (Table 5.1: 0.995); `None` =
    /// adaptive (eq. 6.7, chapter 6).
    pub lambda_static: Option<f64>,
    /// Adaptive forgetting (eq. 6.7): λ_min.
    pub lambda_min: f64,
    /// Adaptive forgetting: e_max, N.
    pub e_max_n: f64,
    /// Adaptive forgetting: steepness SF.
    pub sf: f64,
    /// Drift-aware forgetting (`teleop_control::drift`, beyond the thesis): the adaptive λ
    /// of the Hunt-Crossley estimator also answers the mean estimation error ē, as eq. 6.7 at
    /// g · max(0, |ē| − e₀); this is g (0 = off, λ exactly eq. 6.7's). Ignored with
    /// `lambda_static` and in kv.
    pub lambda_drift_gain: f64,
    /// Drift-aware forgetting: the time constant of the mean error ē over gated samples, s.
    pub lambda_drift_window_s: f64,
    /// Drift-aware forgetting: the dead band e₀, N (a mean error within it is noise).
    pub lambda_drift_dead_band_n: f64,
    /// Upper bound on trace(P) (no windup when excitation is poor).
    pub covariance_trace_max: f64,
    /// Smallest and largest published Hunt-Crossley exponent.
    pub n_range: [f64; 2],
    /// How often parameters go upstream.
    pub uplink: Uplink,
    /// Estimation error at which the confidence reaches 0, N. The confidence is
    /// (e_bad − ē)/(e_bad − e_good), clamped to [0, 1], with ē the average of |e_est| over
    /// ~`confidence_window_s`.
    pub confidence_e_n: f64,
    /// Estimation error at or below which the confidence is 1, N (about the sensor's noise).
    pub confidence_good_n: f64,
    /// Averaging window of |e_est| for the confidence, s.
    pub confidence_window_s: f64,
    /// Updates needed before the model is called valid.
    pub min_updates: u32,
    /// Wave impedance b, N·s/mm.
    pub wave_b: f64,
    /// Wave mode: gain of the drift correction, 1/s — a velocity towards the master's
    /// position (as the newest wave variable carries it) of this gain times the distance,
    /// faded by the master port's energy (`wave_drift_budget_mj`).
    pub wave_drift_gain_per_s: f64,
    /// Wave mode: the master port's energy (mJ, carried by each u) at and above which the
    /// drift correction acts at its full gain; below, in proportion, and not at all once the
    /// hand has put in nothing net (docs/ARCHITECTURE.md, "Wave variables").
    pub wave_drift_budget_mj: f64,
    /// Wave mode: the master's wave-variable period, s (what the first u received counts
    /// for; later ones count for the time between their send stamps, at most four periods).
    pub wave_u_period_s: f64,
    /// Safety limits and the watchdog.
    pub safety: SafetyConfig,
}

/// Contact detection thresholds (see [`ContactConfig`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactSettings {
    /// Force that counts towards contact, N.
    pub f_on_n: f64,
    /// Force that counts towards release, N.
    pub f_off_n: f64,
    /// Consecutive samples to register contact.
    pub count_on: u32,
    /// Consecutive samples to release it.
    pub count_off: u32,
    /// The surface is placed at the last sample at or below this force before contact, N.
    pub f_quiet_n: f64,
}

impl Default for ContactSettings {
    fn default() -> Self {
        let c = ContactConfig::default();
        ContactSettings {
            f_on_n: c.f_on_n,
            f_off_n: c.f_off_n,
            count_on: c.count_on,
            count_off: c.count_off,
            f_quiet_n: c.f_quiet_n,
        }
    }
}

/// Limits and the watchdog (docs/ARCHITECTURE.md#safety-in-one-place-each).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    /// Hold position after this long without a valid command, ms.
    pub hold_after_ms: f64,
    /// Retract to the pre-contact position after this long, ms.
    pub retract_after_ms: f64,
    /// How far above the detected surface "pre-contact" is, mm.
    pub retract_clearance_mm: f64,
    /// Largest speed of the position target, mm/s (Table 3.1: 92).
    pub speed_max_mm_s: f64,
    /// Workspace along the tool axis, [min, max] mm.
    pub workspace_mm: [f64; 2],
    /// Above this measured force the target may not go deeper, N.
    pub force_max_n: f64,
    /// Above this measured force the e-stop latches, N.
    pub force_estop_n: f64,
    /// After an e-stop reset, a watchdog hold or a new session the robot holds until the
    /// stylus comes within this distance of its position, mm (then it follows again).
    pub align_mm: f64,
    /// The first-contact guard, mm: in kv, hc and auto, while the master's commands say it
    /// renders no model yet, the target goes at most this far past the detected surface
    /// (docs/ARCHITECTURE.md#first-contact). 0 turns the guard off.
    pub contact_guard_mm: f64,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        SafetyConfig {
            hold_after_ms: 100.0,
            retract_after_ms: 1000.0,
            retract_clearance_mm: 2.0,
            speed_max_mm_s: 92.0,
            workspace_mm: [-50.0, 50.0],
            force_max_n: 8.0,
            force_estop_n: 12.0,
            align_mm: 1.0,
            contact_guard_mm: 1.0,
        }
    }
}

impl Default for SlaveConfig {
    fn default() -> Self {
        SlaveConfig {
            rate_hz: 200.0,
            mode: Mode::Hc,
            filter_hz: 10.0,
            contact: ContactSettings::default(),
            lambda_static: None,
            lambda_min: AdaptiveLambda::DEFAULT_LAMBDA_MIN,
            e_max_n: AdaptiveLambda::DEFAULT_E_MAX_N,
            sf: AdaptiveLambda::DEFAULT_SF,
            lambda_drift_gain: 8.0,
            lambda_drift_window_s: 0.5,
            lambda_drift_dead_band_n: 0.01,
            covariance_trace_max: 10.0,
            n_range: [1.0, 3.0],
            uplink: Uplink::Every,
            confidence_e_n: 0.25,
            confidence_good_n: 0.05,
            confidence_window_s: 0.5,
            min_updates: 20,
            wave_b: 0.02,
            wave_drift_gain_per_s: 3.0,
            wave_drift_budget_mj: 1.0,
            wave_u_period_s: 0.001,
            safety: SafetyConfig::default(),
        }
    }
}

impl SlaveConfig {
    /// The estimator's forgetting policy.
    pub fn forgetting(&self) -> Result<Forgetting, ConfigError> {
        match self.lambda_static {
            Some(l) => Forgetting::fixed(l),
            None => Ok(Forgetting::Adaptive(AdaptiveLambda::new(
                self.lambda_min,
                self.e_max_n,
                self.sf,
            )?)),
        }
    }

    /// The slave's estimator for `model` under the `forgetting` policy: the reference EWRLS
    /// with this configuration's covariance bound and passivity projection (n within
    /// `n_range`) and the Hunt-Crossley validity gate (thesis eq. 2.22a). The core runs it
    /// with [`SlaveConfig::forgetting`]; the lab's studies re-run it offline with other λ.
    pub fn estimator_config(&self, model: Model, forgetting: Forgetting) -> EstimatorConfig {
        let mut e = EstimatorConfig::reference(model, forgetting);
        e.robust = RobustOptions {
            covariance_trace_max: Some(self.covariance_trace_max),
            passivity: Some(PassivityProjection {
                n_min: self.n_range[0],
                n_max: self.n_range[1],
                ..PassivityProjection::default()
            }),
            hc_validity_gate: true,
            hc_validity_bk_max_s_mm: 0.005,
            // Hunt-Crossley only: Kelvin-Voigt's own error on a non-linear material is signed
            // and persistent by construction (a line through a curve), which the drift term
            // would take for a drift (a still hand on `tissue` sank in kv at 1000 ms).
            drift: if model == Model::Hc {
                self.drift()
            } else {
                None
            },
        };
        e
    }

    /// The drift-aware forgetting option (`teleop_control::drift`), `None` when its gain is 0.
    pub fn drift(&self) -> Option<DriftForgetting> {
        (self.lambda_drift_gain > 0.0).then(|| DriftForgetting {
            window_samples: (self.lambda_drift_window_s * self.rate_hz).max(1.0),
            gain: self.lambda_drift_gain,
            dead_band_n: self.lambda_drift_dead_band_n,
        })
    }

    /// The model estimated in a mode: Kelvin-Voigt in `kv`, Hunt-Crossley otherwise.
    pub fn model_for(mode: Mode) -> Model {
        if mode == Mode::Kv {
            Model::Kv
        } else {
            Model::Hc
        }
    }

    /// The contact detector's configuration.
    pub fn contact_config(&self) -> ContactConfig {
        ContactConfig {
            f_on_n: self.contact.f_on_n,
            f_off_n: self.contact.f_off_n,
            count_on: self.contact.count_on,
            count_off: self.contact.count_off,
            f_quiet_n: self.contact.f_quiet_n,
        }
    }

    /// Checks every value; the error names the first one out of range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        #[rustfmt::skip]
        let timing = [
            ("rate_hz", self.rate_hz, self.rate_hz > 0.0 && self.rate_hz <= 10_000.0, "a rate in (0, 10000] Hz"),
            ("filter_hz", self.filter_hz, self.filter_hz > 0.0 && self.filter_hz < self.rate_hz / 2.0, "a cut-off below rate_hz / 2"),
        ];
        first_invalid(timing)?;
        self.contact_config().validate()?;
        self.forgetting()?;
        let n = self.n_range;
        #[rustfmt::skip]
        let estimator = [
            ("covariance_trace_max", self.covariance_trace_max, self.covariance_trace_max > 0.0, "> 0"),
            ("lambda_drift_gain", self.lambda_drift_gain, self.lambda_drift_gain >= 0.0 && self.lambda_drift_gain.is_finite(), "a finite gain >= 0 (0 = off)"),
            ("lambda_drift_window_s", self.lambda_drift_window_s, self.lambda_drift_window_s > 0.0 && self.lambda_drift_window_s <= 60.0, "a time constant in (0, 60] s"),
            ("lambda_drift_dead_band_n", self.lambda_drift_dead_band_n, self.lambda_drift_dead_band_n >= 0.0 && self.lambda_drift_dead_band_n.is_finite(), "a finite error >= 0 N"),
            ("n_range[0]", n[0], n[0] > 0.0, "> 0"),
            ("n_range[1]", n[1], n[1] >= n[0] && n[1] <= 5.0, "n_range[0] <= n_range[1] <= 5"),
        ];
        first_invalid(estimator)?;
        if let Uplink::Deadband {
            relative,
            max_interval_ms,
        } = self.uplink
        {
            #[rustfmt::skip]
            let deadband = [
                ("uplink.relative", relative, relative > 0.0 && relative < 10.0, "a fraction in (0, 10)"),
                ("uplink.max_interval_ms", max_interval_ms, max_interval_ms > 0.0 && max_interval_ms <= 10_000.0, "(0, 10000] ms"),
            ];
            first_invalid(deadband)?;
        }
        let s = &self.safety;
        #[rustfmt::skip]
        let rest = [
            ("confidence_e_n", self.confidence_e_n, self.confidence_e_n > 0.0, "> 0 N"),
            ("confidence_window_s", self.confidence_window_s, self.confidence_window_s > 0.0, "> 0 s"),
            ("wave_b", self.wave_b, WAVE_IMPEDANCE_N_S_MM.contains(self.wave_b), "[0.001, 10] N·s/mm"),
            ("wave_drift_gain_per_s", self.wave_drift_gain_per_s, self.wave_drift_gain_per_s >= 0.0, ">= 0 1/s"),
            ("wave_drift_budget_mj", self.wave_drift_budget_mj, self.wave_drift_budget_mj > 0.0, "> 0 mJ"),
            ("wave_u_period_s", self.wave_u_period_s, self.wave_u_period_s > 0.0 && self.wave_u_period_s <= 1.0, "(0, 1] s"),
            ("safety.hold_after_ms", s.hold_after_ms, s.hold_after_ms > 0.0, "> 0 ms"),
            ("safety.retract_after_ms", s.retract_after_ms, s.retract_after_ms > s.hold_after_ms, "> hold_after_ms"),
            ("safety.retract_clearance_mm", s.retract_clearance_mm, s.retract_clearance_mm >= 0.0, ">= 0 mm"),
            ("safety.speed_max_mm_s", s.speed_max_mm_s, s.speed_max_mm_s > 0.0, "> 0 mm/s"),
            ("safety.workspace_mm[1]", s.workspace_mm[1], s.workspace_mm[1] > s.workspace_mm[0], "> workspace_mm[0]"),
            ("safety.force_max_n", s.force_max_n, s.force_max_n > 0.0, "> 0 N"),
            ("safety.force_estop_n", s.force_estop_n, s.force_estop_n >= s.force_max_n, ">= force_max_n"),
            ("safety.align_mm", s.align_mm, ALIGN_MM.contains(s.align_mm), "(0, 100] mm"),
            ("safety.contact_guard_mm", s.contact_guard_mm, (0.0..=100.0).contains(&s.contact_guard_mm), "[0, 100] mm (0: off)"),
        ];
        first_invalid(rest)
    }
}

/// The first row of a validation table (name, value, whether it is acceptable, what is
/// expected) that fails, as the error.
fn first_invalid<const N: usize>(
    checks: [(&'static str, f64, bool, &'static str); N],
) -> Result<(), ConfigError> {
    for (name, value, ok, expected) in checks {
        ConfigError::check(name, value, ok, expected)?;
    }
    Ok(())
}
