//! Contact and surface detection with hysteresis (thesis §6.1.3, Fig. 6.6).
//!
//! Contact is registered once `count_on` consecutive forces exceed `f_on_n` (thesis: 10 samples
//! above 0.1 N), and the surface is placed at the tool position of the *first* of them. Contact
//! is released once `count_off` consecutive forces fall below `f_off_n` (< `f_on_n`), so noise
//! around one threshold cannot chatter the state.

use crate::ConfigError;

/// The detector's thresholds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactConfig {
    /// Force above which a sample counts towards contact, N (thesis: 0.1).
    pub f_on_n: f64,
    /// Force below which a sample counts towards release, N.
    pub f_off_n: f64,
    /// Consecutive samples above `f_on_n` that register contact (thesis: 10).
    pub count_on: u32,
    /// Consecutive samples below `f_off_n` that release it.
    pub count_off: u32,
    /// Force at or below which the tool counts as free, N; the surface goes at the last free
    /// sample before contact. 0 disables this (surface at the first sample above `f_on_n`).
    pub f_quiet_n: f64,
}

impl Default for ContactConfig {
    fn default() -> Self {
        ContactConfig {
            f_on_n: 0.1,
            f_off_n: 0.05,
            count_on: 10,
            count_off: 10,
            f_quiet_n: 0.02,
        }
    }
}

impl ContactConfig {
    /// Checks 0 ≤ f_off < f_on and non-zero counts.
    pub fn validate(&self) -> Result<(), ConfigError> {
        ConfigError::check("f_on_n", self.f_on_n, self.f_on_n > 0.0, "> 0 N")?;
        ConfigError::check(
            "f_off_n",
            self.f_off_n,
            self.f_off_n >= 0.0 && self.f_off_n < self.f_on_n,
            "0 <= f_off_n < f_on_n",
        )?;
        ConfigError::check(
            "f_quiet_n",
            self.f_quiet_n,
            self.f_quiet_n >= 0.0 && self.f_quiet_n < self.f_on_n,
            "0 <= f_quiet_n < f_on_n",
        )?;
        ConfigError::check("count_on", self.count_on as f64, self.count_on > 0, ">= 1")?;
        ConfigError::check(
            "count_off",
            self.count_off as f64,
            self.count_off > 0,
            ">= 1",
        )?;
        Ok(())
    }
}

/// The detector's state machine.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactDetector {
    cfg: ContactConfig,
    in_contact: bool,
    run: u32,
    candidate_surface_mm: f64,
    last_quiet_mm: Option<f64>,
    surface_mm: Option<f64>,
}

impl ContactDetector {
    /// A detector, out of contact, with no surface known.
    pub fn new(cfg: ContactConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        Ok(ContactDetector {
            cfg,
            in_contact: false,
            run: 0,
            candidate_surface_mm: 0.0,
            last_quiet_mm: None,
            surface_mm: None,
        })
    }

    /// Feeds one sample: tool position along the axis (mm, positive into the environment) and
    /// measured force (N). Returns whether the tool is in contact after it.
    pub fn step(&mut self, x_tool_mm: f64, force_n: f64) -> bool {
        if !force_n.is_finite() || !x_tool_mm.is_finite() {
            return self.in_contact;
        }
        if self.in_contact {
            if force_n < self.cfg.f_off_n {
                self.run += 1;
                if self.run >= self.cfg.count_off {
                    self.in_contact = false;
                    self.run = 0;
                }
            } else {
                self.run = 0;
            }
        } else if force_n > self.cfg.f_on_n {
            if self.run == 0 {
                self.candidate_surface_mm = match self.last_quiet_mm {
                    Some(q) if self.cfg.f_quiet_n > 0.0 => q,
                    _ => x_tool_mm,
                };
            }
            self.run += 1;
            if self.run >= self.cfg.count_on {
                self.in_contact = true;
                self.surface_mm = Some(self.candidate_surface_mm);
                self.run = 0;
            }
        } else {
            self.run = 0;
        }
        if !self.in_contact && force_n <= self.cfg.f_quiet_n {
            self.last_quiet_mm = Some(x_tool_mm);
        }
        self.in_contact
    }

    /// Whether the tool is in contact.
    pub fn in_contact(&self) -> bool {
        self.in_contact
    }

    /// The surface position of the most recent contact, mm (kept after release).
    pub fn surface_mm(&self) -> Option<f64> {
        self.surface_mm
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ten_consecutive_samples_register_contact_at_the_first() {
        let thesis = ContactConfig {
            f_quiet_n: 0.0,
            ..Default::default()
        };
        let mut d = ContactDetector::new(thesis).unwrap();
        // A spurious spike does not trigger contact.
        assert!(!d.step(0.5, 0.3));
        assert!(!d.step(0.6, 0.0));
        for i in 0..9 {
            assert!(!d.step(1.0 + i as f64 * 0.1, 0.2), "sample {i}");
        }
        assert!(d.step(1.9, 0.2));
        assert_eq!(d.surface_mm(), Some(1.0));
    }

    #[test]
    fn the_surface_goes_at_the_last_free_sample() {
        let mut d = ContactDetector::new(ContactConfig::default()).unwrap();
        // Approach: free (F = 0) up to x = 0.4, then the force rises through 0.05 (not free,
        // not contact) to above 0.1.
        for i in 0..=4 {
            d.step(i as f64 * 0.1, 0.0);
        }
        d.step(0.5, 0.05);
        for i in 0..10 {
            d.step(0.6 + i as f64 * 0.1, 0.2);
        }
        assert!(d.in_contact());
        assert_eq!(d.surface_mm(), Some(0.4));
    }

    #[test]
    fn release_needs_consecutive_low_forces() {
        let mut d = ContactDetector::new(ContactConfig::default()).unwrap();
        for _ in 0..10 {
            d.step(2.0, 1.0);
        }
        assert!(d.in_contact());
        // Noise dipping below f_on but above f_off keeps contact; so does one low sample.
        for _ in 0..50 {
            assert!(d.step(2.0, 0.07));
        }
        for _ in 0..9 {
            assert!(d.step(2.0, 0.0));
        }
        assert!(d.step(2.0, 0.06), "a sample above f_off restarts the count");
        for _ in 0..9 {
            assert!(d.step(2.0, 0.0));
        }
        assert!(!d.step(2.0, 0.0));
        assert_eq!(d.surface_mm(), Some(2.0), "the surface is remembered");
        assert!(!d.step(2.0, f64::NAN));
    }

    #[test]
    fn bad_thresholds_are_named() {
        let c = ContactConfig {
            f_off_n: 0.2,
            ..Default::default()
        };
        assert_eq!(ContactDetector::new(c).unwrap_err().name, "f_off_n");
    }
}
