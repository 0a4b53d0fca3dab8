//! The energy observer at the master port: E(t) = ∫ F ẋ dt (DESIGN.md §5).
//!
//! F is the force rendered on the hand (N, resisting penetration), ẋ the stylus velocity
//! (mm/s, positive into the environment), so E is in N·mm = mJ. A passive rendering keeps
//! E(t) ≥ 0 at all times: the environment can give back only what it was given.

/// Integrates port power with the trapezoidal rule and tracks the running minimum.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EnergyObserver {
    energy_mj: f64,
    min_mj: f64,
    last_power_mw: Option<f64>,
}

impl EnergyObserver {
    /// Adds one sample of force (N) and velocity (mm/s) after `dt_s` seconds.
    #[inline]
    pub fn step(&mut self, force_n: f64, xdot_mm_s: f64, dt_s: f64) -> f64 {
        let p = force_n * xdot_mm_s; // N·mm/s = mW
        if !p.is_finite() || !dt_s.is_finite() {
            return self.energy_mj;
        }
        if let Some(prev) = self.last_power_mw {
            self.energy_mj += 0.5 * (prev + p) * dt_s;
            self.min_mj = self.min_mj.min(self.energy_mj);
        }
        self.last_power_mw = Some(p);
        self.energy_mj
    }

    /// Energy absorbed so far, mJ.
    pub fn energy_mj(&self) -> f64 {
        self.energy_mj
    }

    /// The running minimum of E(t), mJ (passive ⇔ never below zero).
    pub fn min_mj(&self) -> f64 {
        self.min_mj
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_spring_stores_and_returns_energy() {
        // F = k x along x = sin t: E(t) = k x²/2 ≥ 0, back to 0 after a full period.
        let k = 0.3;
        let mut e = EnergyObserver::default();
        let dt = 1e-4;
        let mut peak: f64 = 0.0;
        for i in 0..=(std::f64::consts::TAU / dt) as usize {
            let t = i as f64 * dt;
            e.step(k * t.sin().max(0.0), t.cos(), dt);
            peak = peak.max(e.energy_mj());
        }
        assert!((peak - k / 2.0).abs() < 1e-6, "peak {peak}");
        assert!(e.energy_mj().abs() < 1e-6);
        assert!(e.min_mj() > -1e-9);
        // A force that pushes along the motion injects energy: E goes negative.
        let mut bad = EnergyObserver::default();
        for _ in 0..100 {
            bad.step(-1.0, 10.0, 0.001);
        }
        assert!(
            (bad.min_mj() - (-0.99)).abs() < 1e-9,
            "99 intervals of −10 mW × 1 ms"
        );
    }
}
