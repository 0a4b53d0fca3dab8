//! The energy observer at the master port: E(t) = ∫ F ẋ dt (docs/ARCHITECTURE.md; the
//! thesis's passivity condition).
//!
//! F is the force rendered on the hand (N, resisting penetration), ẋ the stylus velocity
//! (mm/s, positive into the environment), so E is in N·mm = mJ. A passive rendering keeps
//! E(t) ≥ 0 at all times: the environment can give back only what it was given.
//!
//! Two ways to feed it, one per observer:
//! - [`EnergyObserver::step`]: samples of force and velocity, port power integrated with
//!   the trapezoidal rule;
//! - [`EnergyObserver::step_position`]: samples of position and the force rendered from
//!   then on; each interval adds the work F·Δx of the force held over it (zero-order hold,
//!   as a device renders it), exact for the force actually rendered. The lab's harness and
//!   its reading of station recordings observe the master port this way.

/// Integrates port power (or held-force work) and tracks the running minimum.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EnergyObserver {
    energy_mj: f64,
    min_mj: f64,
    last_power_mw: Option<f64>,
    /// The last [`EnergyObserver::step_position`] sample: position (mm), force held since (N).
    last_held: Option<(f64, f64)>,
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

    /// Adds one port sample: the stylus at `x_mm`, the force `force_n` (N) rendered from
    /// now until the next sample. The interval since the last sample adds the work of the
    /// force held over it, F·(x − x_prev); an interval with a non-finite displacement or
    /// force adds nothing.
    #[inline]
    pub fn step_position(&mut self, x_mm: f64, force_n: f64) -> f64 {
        if let Some((prev_x_mm, held_n)) = self.last_held {
            let dx_mm = x_mm - prev_x_mm;
            if dx_mm.is_finite() && held_n.is_finite() {
                self.energy_mj += held_n * dx_mm;
                self.min_mj = self.min_mj.min(self.energy_mj);
            }
        }
        self.last_held = Some((x_mm, force_n));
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

    #[test]
    fn held_forces_add_their_work_over_each_displacement() {
        let mut e = EnergyObserver::default();
        assert_eq!(
            e.step_position(1.0, 2.0),
            0.0,
            "the first sample starts the count"
        );
        assert_eq!(
            e.step_position(1.5, -4.0),
            2.0 * 0.5,
            "2 N held over 0.5 mm"
        );
        assert_eq!(e.step_position(2.0, 1.0), 1.0 - 4.0 * 0.5);
        assert_eq!(e.min_mj(), -1.0);
        // A gap in the record (NaN position or force) adds nothing, and the count goes on.
        assert_eq!(e.step_position(f64::NAN, f64::NAN), -1.0);
        assert_eq!(
            e.step_position(3.0, 0.0),
            -1.0,
            "NaN force held since the gap"
        );
        assert_eq!(e.step_position(5.0, 0.0), -1.0);
        assert_eq!((e.energy_mj(), e.min_mj()), (-1.0, -1.0));
        // Held-force work of a spring F = k x, sampled finely: ≈ k x²/2, the small deficit
        // the zero-order hold loses (k/2 · Σ Δx²).
        let (k, dx) = (0.3, 1e-4);
        let mut s = EnergyObserver::default();
        for i in 0..=10_000 {
            let x = i as f64 * dx;
            s.step_position(x, k * x);
        }
        assert!((s.energy_mj() - (k / 2.0 - k / 2.0 * 1e4 * dx * dx)).abs() < 1e-9);
    }
}
