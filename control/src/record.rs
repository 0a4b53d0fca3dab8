//! A timestamped sample of one station's record (the `docs/ESTIMATION.md` input format).

use crate::estimator::Sample;

/// One row of a record: `time_s,x_mm,xdot_mm_s,force_n`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Record {
    /// Time in s on the record's clock.
    pub time_s: f64,
    /// Penetration in mm (positive inside the environment).
    pub x_mm: f64,
    /// Velocity in mm/s (positive into the environment).
    pub xdot_mm_s: f64,
    /// Force in N (compressive positive). For a master record: the predicted force.
    pub force_n: f64,
}

impl Record {
    /// The sample without its timestamp.
    #[inline]
    pub fn sample(&self) -> Sample {
        Sample {
            x_mm: self.x_mm,
            xdot_mm_s: self.xdot_mm_s,
            force_n: self.force_n,
        }
    }
}
