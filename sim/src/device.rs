//! The haptic master, a Phantom Omni (Geomagic Touch) along the tool axis (thesis §3.2,
//! Table 3.4).
//!
//! - **Force**: the rendered force is the commanded one saturated symmetrically at ±3.3 N
//!   ("Maximum Force (nominal position)"); a non-finite command renders 0. The Omni cannot
//!   measure the force it exerts (§3.2), so there is nothing to read back.
//! - **Position**: the reported position is the stylus position clamped to the workspace
//!   (default ±60 mm, half the Omni's 120 mm z range) and quantised to the 0.055 mm nominal
//!   resolution, `x_q = r · round(x / r)`.
//! - **Velocity**: by default a backward difference of the *quantised* positions over a window of
//!   `window` readings, `(x_q[k] − x_q[k−w]) / (t[k] − t[k−w])` (fewer at start-up, 0 for the first
//!   reading). With the default w = 10 at the 1 kHz haptic rate that is a 10 ms difference,
//!   5 ms of lag and a 5.5 mm/s velocity step — the "jagged" Omni velocity of §5.1.4 that the
//!   master then low-passes (Table 6.2: 3 Hz). `VelocityEstimate::PassThrough` reports the true
//!   velocity instead (an ideal sensor, for tests and ablations).

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::error::{finite, non_negative, positive, ConfigError};

/// How the device derives the velocity it reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum VelocityEstimate {
    /// The true stylus velocity, unquantised.
    PassThrough,
    /// Backward difference of quantised positions over `window` readings (≥ 1).
    BackwardDifference {
        /// Number of readings spanned.
        window: usize,
    },
}

/// Device parameters. Defaults: Phantom Omni, Table 3.4.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DeviceConfig {
    /// Force saturation in N, symmetric (default 3.3).
    pub max_force_n: f64,
    /// Position resolution in mm (default 0.055; 0 disables quantisation).
    pub resolution_mm: f64,
    /// Workspace along the axis, `[min, max]` in mm (default [−60, 60]).
    pub workspace_mm: [f64; 2],
    /// Velocity estimate (default backward difference over 10 readings).
    pub velocity: VelocityEstimate,
}

impl Default for DeviceConfig {
    fn default() -> Self {
        DeviceConfig {
            max_force_n: 3.3,
            resolution_mm: 0.055,
            workspace_mm: [-60.0, 60.0],
            velocity: VelocityEstimate::BackwardDifference { window: 10 },
        }
    }
}

impl DeviceConfig {
    /// Check every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("device.max_force_n", self.max_force_n)?;
        non_negative("device.resolution_mm", self.resolution_mm)?;
        finite("device.workspace_mm[0]", self.workspace_mm[0])?;
        finite("device.workspace_mm[1]", self.workspace_mm[1])?;
        if self.workspace_mm[0] >= self.workspace_mm[1] {
            return Err(ConfigError::Invalid {
                field: "device.workspace_mm".into(),
                value: format!("{:?}", self.workspace_mm),
                expected: "[min, max] with min < max".into(),
            });
        }
        if let VelocityEstimate::BackwardDifference { window: 0 } = self.velocity {
            return Err(ConfigError::Invalid {
                field: "device.velocity.window".into(),
                value: "0".into(),
                expected: "at least 1 reading".into(),
            });
        }
        Ok(())
    }
}

/// What the device reports.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DeviceReading {
    /// Stylus position in mm (clamped, quantised).
    pub x_mm: f64,
    /// Stylus velocity in mm/s (see [`VelocityEstimate`]).
    pub xdot_mm_s: f64,
    /// True when the stylus is at or beyond a workspace limit.
    pub at_limit: bool,
}

/// A Phantom Omni-like device: force saturation, position quantisation, velocity estimate.
#[derive(Debug, Clone)]
pub struct HapticDevice {
    cfg: DeviceConfig,
    /// (t_s, x_q) of recent readings, newest last.
    history: VecDeque<(f64, f64)>,
}

impl HapticDevice {
    /// A device with no reading history.
    pub fn new(cfg: DeviceConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        Ok(HapticDevice {
            cfg,
            history: VecDeque::new(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &DeviceConfig {
        &self.cfg
    }

    /// The force the motors actually exert for a command `f_cmd_n` (N): saturated at
    /// ±`max_force_n`; a non-finite command gives 0.
    pub fn render_force(&self, f_cmd_n: f64) -> f64 {
        if f_cmd_n.is_finite() {
            f_cmd_n.clamp(-self.cfg.max_force_n, self.cfg.max_force_n)
        } else {
            0.0
        }
    }

    /// Quantise a position in mm to the device resolution (after the workspace clamp).
    pub fn quantise_mm(&self, x_mm: f64) -> f64 {
        let [lo, hi] = self.cfg.workspace_mm;
        let x = x_mm.clamp(lo, hi);
        let r = self.cfg.resolution_mm;
        if r > 0.0 {
            r * (x / r).round()
        } else {
            x
        }
    }

    /// Read the encoders at time `t_s` (s) with the stylus at `x_true_mm` moving at
    /// `xdot_true_mm_s`. Call once per haptic-loop tick with increasing `t_s`; a non-finite
    /// position reads as the last reported one (or 0).
    pub fn read(&mut self, t_s: f64, x_true_mm: f64, xdot_true_mm_s: f64) -> DeviceReading {
        let [lo, hi] = self.cfg.workspace_mm;
        let x_true = if x_true_mm.is_finite() {
            x_true_mm
        } else {
            self.history.back().map_or(0.0, |h| h.1)
        };
        let at_limit = x_true <= lo || x_true >= hi;
        let x_q = self.quantise_mm(x_true);
        let xdot = match self.cfg.velocity {
            VelocityEstimate::PassThrough => {
                if at_limit || !xdot_true_mm_s.is_finite() {
                    0.0
                } else {
                    xdot_true_mm_s
                }
            }
            VelocityEstimate::BackwardDifference { window } => {
                // A reading at a time not after the newest restarts the history.
                if self.history.back().is_some_and(|h| t_s <= h.0) {
                    self.history.clear();
                }
                self.history.push_back((t_s, x_q));
                while self.history.len() > window + 1 {
                    self.history.pop_front();
                }
                let (t0, x0) = self.history[0];
                if self.history.len() > 1 && t_s > t0 {
                    (x_q - x0) / (t_s - t0)
                } else {
                    0.0
                }
            }
        };
        if matches!(self.cfg.velocity, VelocityEstimate::PassThrough) {
            self.history.clear();
            self.history.push_back((t_s, x_q));
        }
        DeviceReading {
            x_mm: x_q,
            xdot_mm_s: xdot,
            at_limit,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_saturates_symmetrically_at_3_3_n() {
        let d = HapticDevice::new(DeviceConfig::default()).unwrap();
        assert_eq!(d.render_force(2.0), 2.0);
        assert_eq!(d.render_force(5.0), 3.3);
        assert_eq!(d.render_force(-5.0), -3.3);
        assert_eq!(d.render_force(f64::NAN), 0.0);
        assert_eq!(d.render_force(f64::INFINITY), 0.0);
    }

    #[test]
    fn position_is_quantised_to_0_055_mm_and_clamped() {
        let mut d = HapticDevice::new(DeviceConfig::default()).unwrap();
        let mut levels = std::collections::BTreeSet::new();
        for i in 0..1000 {
            let x = i as f64 * 0.001; // 0 … 1 mm in 1 µm steps
            let r = d.read(i as f64 * 1e-3, x, 1.0);
            let k = r.x_mm / 0.055;
            assert!((k - k.round()).abs() < 1e-9);
            assert!((r.x_mm - x).abs() <= 0.0275 + 1e-12);
            levels.insert(k.round() as i64);
        }
        assert_eq!(levels.len(), 19); // 0, 0.055, …, 0.99
        let r = d.read(2.0, 75.0, 0.0);
        assert!(r.at_limit && (r.x_mm - 60.005).abs() < 0.03);
    }

    #[test]
    fn velocity_is_a_backward_difference_of_quantised_positions() {
        let mut d = HapticDevice::new(DeviceConfig::default()).unwrap();
        // 10 mm/s ramp at 1 kHz: after the window fills, the estimate is within one
        // quantum over the 10 ms window (5.5 mm/s) of the truth, and averages to it.
        let mut sum = 0.0;
        let mut n = 0;
        for i in 0..2000 {
            let t = i as f64 * 1e-3;
            let r = d.read(t, 10.0 * t, 10.0);
            if i == 0 {
                assert_eq!(r.xdot_mm_s, 0.0);
            }
            if i >= 10 {
                assert!((r.xdot_mm_s - 10.0).abs() <= 5.5 + 1e-9, "{}", r.xdot_mm_s);
                sum += r.xdot_mm_s;
                n += 1;
            }
        }
        assert!((sum / n as f64 - 10.0).abs() < 0.05);
        let mut p = HapticDevice::new(DeviceConfig {
            velocity: VelocityEstimate::PassThrough,
            ..Default::default()
        })
        .unwrap();
        assert_eq!(p.read(0.0, 1.0, 7.25).xdot_mm_s, 7.25);
        assert!(HapticDevice::new(DeviceConfig {
            velocity: VelocityEstimate::BackwardDifference { window: 0 },
            ..Default::default()
        })
        .is_err());
    }
}
