//! A slew-rate limiter: the output moves towards its input by at most `rate` per second.

/// Limits how fast a signal may change (e.g. the master force, N/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlewLimiter {
    /// Largest change per second (units of the signal per s).
    pub rate_per_s: f64,
    value: f64,
}

impl SlewLimiter {
    /// A limiter starting at `initial`.
    pub fn new(rate_per_s: f64, initial: f64) -> Self {
        SlewLimiter {
            rate_per_s,
            value: initial,
        }
    }

    /// Moves towards `target` by at most `rate · dt_s`; a non-finite target holds the value.
    #[inline]
    pub fn step(&mut self, target: f64, dt_s: f64) -> f64 {
        if target.is_finite() && dt_s.is_finite() && dt_s >= 0.0 {
            let max = self.rate_per_s * dt_s;
            self.value += (target - self.value).clamp(-max, max);
        }
        self.value
    }

    /// Moves the output to `value` at once (a force cut that may not wait for the ramp, e.g.
    /// a passivity controller's); a non-finite value is ignored.
    pub fn set(&mut self, value: f64) {
        if !value.is_finite() {
            return;
        }
        self.value = value;
    }

    /// The current output.
    pub fn value(&self) -> f64 {
        self.value
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_the_step_and_then_tracks() {
        let mut s = SlewLimiter::new(500.0, 0.0);
        assert_eq!(s.step(3.0, 0.001), 0.5);
        assert_eq!(s.step(3.0, 0.001), 1.0);
        for _ in 0..10 {
            s.step(3.0, 0.001);
        }
        assert_eq!(s.value(), 3.0);
        assert_eq!(s.step(f64::NAN, 0.001), 3.0);
        assert_eq!(s.step(2.9, 0.001), 2.9);
    }
}
