//! An interval of accepted values with its unit ([`Bounds`]): what validation checks a value
//! against, and what its errors say was expected.

use std::fmt;

/// An interval of accepted values, with its unit, for error messages.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Lower end.
    pub min: f64,
    /// Upper end.
    pub max: f64,
    /// Whether `min` itself is accepted.
    pub min_inclusive: bool,
    /// Whether `max` itself is accepted.
    pub max_inclusive: bool,
    /// The unit of the values, e.g. `"mm"`; empty when dimensionless.
    pub unit: &'static str,
}

impl Bounds {
    /// `[min, max]`.
    pub const fn closed(min: f64, max: f64, unit: &'static str) -> Self {
        Bounds {
            min,
            max,
            min_inclusive: true,
            max_inclusive: true,
            unit,
        }
    }

    /// `(min, max]`.
    pub const fn open_closed(min: f64, max: f64, unit: &'static str) -> Self {
        Bounds {
            min,
            max,
            min_inclusive: false,
            max_inclusive: true,
            unit,
        }
    }

    /// `[-limit, limit]`.
    pub const fn symmetric(limit: f64, unit: &'static str) -> Self {
        Bounds::closed(-limit, limit, unit)
    }

    /// Whether `value` lies in the interval; never true for NaN.
    pub fn contains(&self, value: f64) -> bool {
        let above = if self.min_inclusive {
            value >= self.min
        } else {
            value > self.min
        };
        let below = if self.max_inclusive {
            value <= self.max
        } else {
            value < self.max
        };
        above && below
    }
}

impl fmt::Display for Bounds {
    /// Interval notation with the unit: `[-1000, 1000] mm`, `(0, 1]`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let open = if self.min_inclusive { '[' } else { '(' };
        let close = if self.max_inclusive { ']' } else { ')' };
        write!(f, "{open}{}, {}{close}", self.min, self.max)?;
        if !self.unit.is_empty() {
            write!(f, " {}", self.unit)?;
        }
        Ok(())
    }
}
