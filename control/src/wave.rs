//! Wave variables (Niemeyer–Slotine), the passive fallback for any constant delay.
//!
//! With wave impedance b (N·s/mm), velocity ẋ (mm/s, positive into the environment) and force F
//! (N, the environment pushing back, positive):
//! u = (b ẋ + F)/√(2b) travels master → slave, v = (b ẋ − F)/√(2b) travels slave → master
//! (thesis eq. 2.18 with its typo resolved, ESTIMATION.md). The power into the channel,
//! F ẋ = (u² − v²)/2, so a channel that only delays u and v stores energy and never makes it.
//! Units of u, v: √(N·mm/s) = √mW.

use crate::ConfigError;

/// The transform at one impedance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WaveTransform {
    /// Wave impedance b, N·s/mm.
    pub b: f64,
    sqrt_2b: f64,
}

impl WaveTransform {
    /// A transform with impedance `b` > 0 (N·s/mm).
    pub fn new(b: f64) -> Result<Self, ConfigError> {
        ConfigError::check("wave_b", b, b > 0.0, "a wave impedance > 0 N·s/mm")?;
        Ok(WaveTransform {
            b,
            sqrt_2b: (2.0 * b).sqrt(),
        })
    }

    /// Master side: the wave u_m it sends, from its velocity and its (rendered) force.
    #[inline]
    pub fn master_u(&self, xdot_mm_s: f64, force_n: f64) -> f64 {
        (self.b * xdot_mm_s + force_n) / self.sqrt_2b
    }

    /// Master side: the force to render given its velocity and the received v.
    /// From v = (b ẋ − F)/√(2b): F = b ẋ − √(2b) v.
    #[inline]
    pub fn master_force(&self, xdot_mm_s: f64, v_received: f64) -> f64 {
        self.b * xdot_mm_s - self.sqrt_2b * v_received
    }

    /// Slave side: the velocity command from the received u and the measured force.
    /// From u = (b ẋ + F)/√(2b): ẋ = (√(2b) u − F)/b.
    #[inline]
    pub fn slave_velocity(&self, u_received: f64, force_n: f64) -> f64 {
        (self.sqrt_2b * u_received - force_n) / self.b
    }

    /// Slave side: the wave v_s it sends back: v = u − √(2/b) F (eq. 2.18 with ẋ eliminated).
    #[inline]
    pub fn slave_v(&self, u_received: f64, force_n: f64) -> f64 {
        u_received - self.sqrt_2b / self.b * force_n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_transform_inverts_and_conserves_power() {
        let w = WaveTransform::new(0.05).unwrap();
        let (xd, f) = (12.0, 0.8);
        let u = w.master_u(xd, f);
        let v = (w.b * xd - f) / (2.0 * w.b).sqrt();
        assert!((w.master_force(xd, v) - f).abs() < 1e-12);
        assert!(
            (f * xd - (u * u - v * v) / 2.0).abs() < 1e-12,
            "F ẋ = (u² − v²)/2"
        );
        // Slave: the velocity it is told and the v it returns are one consistent pair.
        let xs = w.slave_velocity(u, f);
        assert!((xs - xd).abs() < 1e-12);
        assert!((w.slave_v(u, f) - v).abs() < 1e-12);
        assert_eq!(WaveTransform::new(0.0).unwrap_err().name, "wave_b");
    }
}
