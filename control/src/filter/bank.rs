//! One filter applied alike to x, ẋ and F (the phase-coherence finding of §4.3.2).

use super::Butterworth1;
use crate::estimator::Sample;
use crate::ConfigError;

/// Filters a sample's x, ẋ and F. Built by [`FilterBank::coherent`] (the same filter on all
/// three — what the stations use) or, for the thesis's filter study only,
/// [`FilterBank::velocity_force_only`], which reproduces the negative damping of Fig. 4.6–4.7.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilterBank {
    x: Option<Butterworth1>,
    xdot: Option<Butterworth1>,
    force: Option<Butterworth1>,
}

impl FilterBank {
    /// No filtering (the reference mode).
    pub fn passthrough() -> Self {
        FilterBank {
            x: None,
            xdot: None,
            force: None,
        }
    }

    /// The same first-order Butterworth at `fc_hz` on x, ẋ and F ("PVF" in Table 4.3).
    pub fn coherent(fc_hz: f64, fs_hz: f64) -> Result<Self, ConfigError> {
        let f = Butterworth1::new(fc_hz, fs_hz)?;
        Ok(FilterBank {
            x: Some(f),
            xdot: Some(f),
            force: Some(f),
        })
    }

    /// ẋ and F filtered, x not ("VF" in Table 4.3): the phase-incoherent set-up the thesis
    /// warns against. For reproducing its filter study only.
    pub fn velocity_force_only(fc_hz: f64, fs_hz: f64) -> Result<Self, ConfigError> {
        let f = Butterworth1::new(fc_hz, fs_hz)?;
        Ok(FilterBank {
            x: None,
            xdot: Some(f),
            force: Some(f),
        })
    }

    /// Filters one sample.
    #[inline]
    pub fn filter(&mut self, s: &Sample) -> Sample {
        #[inline]
        fn apply(f: &mut Option<Butterworth1>, v: f64) -> f64 {
            match f {
                Some(f) => f.filter(v),
                None => v,
            }
        }
        Sample {
            x_mm: apply(&mut self.x, s.x_mm),
            xdot_mm_s: apply(&mut self.xdot, s.xdot_mm_s),
            force_n: apply(&mut self.force, s.force_n),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coherent_bank_delays_all_three_alike() {
        let mut bank = FilterBank::coherent(5.0, 200.0).unwrap();
        let mut single = Butterworth1::new(5.0, 200.0).unwrap();
        for i in 0..50 {
            let v = (i as f64 * 0.1).sin();
            let out = bank.filter(&Sample {
                x_mm: v,
                xdot_mm_s: v,
                force_n: v,
            });
            let want = single.filter(v);
            assert_eq!((out.x_mm, out.xdot_mm_s, out.force_n), (want, want, want));
        }
    }

    #[test]
    fn velocity_force_bank_leaves_x_alone() {
        let mut bank = FilterBank::velocity_force_only(2.0, 200.0).unwrap();
        let out = bank.filter(&Sample {
            x_mm: 3.0,
            xdot_mm_s: 3.0,
            force_n: 3.0,
        });
        assert_eq!(out.x_mm, 3.0);
        assert!(out.xdot_mm_s < 0.1 && out.force_n < 0.1);
        let mut none = FilterBank::passthrough();
        let s = Sample {
            x_mm: 1.0,
            xdot_mm_s: 2.0,
            force_n: 3.0,
        };
        assert_eq!(none.filter(&s), s);
    }
}
