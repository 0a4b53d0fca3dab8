//! Wave variables (Niemeyer–Slotine), the passive fallback for any constant delay.
//!
//! With wave impedance b (N·s/mm), velocity ẋ (mm/s, positive into the environment) and force F
//! (N, the environment pushing back, positive):
//! u = (b ẋ + F)/√(2b) travels master → slave, v = (b ẋ − F)/√(2b) travels slave → master
//! (thesis eq. 2.18 with its typo resolved, docs/ESTIMATION.md). The power into the channel,
//! F ẋ = (u² − v²)/2, so a channel that only delays u and v stores energy and never makes it.
//! Units of u, v: √(N·mm/s) = √mW.
//!
//! The slave side is *impedance-matched*: it terminates the channel with a damper of the wave
//! impedance b in parallel with the tissue, so that nothing the master sends is reflected
//! back (an unmatched slave in free space returns v = u, and the wave bounces between the
//! stations every round trip — a sustained oscillation at 1/(4T)). Terminated so, the slave
//! returns v = −F_s/√(2b) and the master feels F_m = b ẋ_m + F_s(t − T): the slave's force,
//! delayed, plus the damping b — passive for any constant delay T (Niemeyer & Slotine).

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

    /// Slave side, matched: the velocity command from the received u and the measured force.
    /// With the port force F' = F + b ẋ (tissue plus the matching damper),
    /// u = (b ẋ + F')/√(2b) gives ẋ = (√(2b) u − F)/(2b).
    #[inline]
    pub fn slave_velocity(&self, u_received: f64, force_n: f64) -> f64 {
        (self.sqrt_2b * u_received - force_n) / (2.0 * self.b)
    }

    /// Slave side, matched: the wave it sends back, v = (b ẋ − F')/√(2b) = −F/√(2b).
    #[inline]
    pub fn slave_v(&self, force_n: f64) -> f64 {
        -force_n / self.sqrt_2b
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
        assert_eq!(WaveTransform::new(0.0).unwrap_err().name, "wave_b");
    }

    #[test]
    fn a_matched_slave_reflects_nothing_and_the_master_feels_force_plus_damping() {
        let w = WaveTransform::new(0.05).unwrap();
        // Free space (F_s = 0): whatever u arrives, v = 0 goes back — no reflection.
        assert_eq!(w.slave_v(0.0), 0.0);
        // In contact: the master feels b ẋ_m + F_s.
        let (xd_m, f_s) = (8.0, 1.3);
        let v = w.slave_v(f_s);
        assert!((w.master_force(xd_m, v) - (0.05 * xd_m + f_s)).abs() < 1e-12);
        // The slave's port power F'ẋ = (u² − v²)/2 with F' = F + b ẋ: the matched port is a
        // passive termination.
        let u = 3.0;
        let xs = w.slave_velocity(u, f_s);
        let f_port = f_s + w.b * xs;
        assert!((f_port * xs - (u * u - v * v) / 2.0).abs() < 1e-12);
    }
}
