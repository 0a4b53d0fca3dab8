//! The spring adaptor (thesis §5.1.3, eq. 5.2–5.3): direct force feedback plus a spring
//! between master and slave whose stiffness is the slave's average stiffness since contact.

use crate::ConfigError;

/// The spring adaptor's configuration and its contact reference (F_c, x_c).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpringAdaptor {
    /// K_max in N/mm: the cap on K̂1 (the thesis prints "0.5 N m⁻¹"; N/mm is meant).
    pub k_max: f64,
    /// F_contact in N: the slave force when contact was detected.
    pub f_contact_n: f64,
    /// x_contact in mm: the slave position when contact was detected.
    pub x_contact_mm: f64,
}

impl SpringAdaptor {
    /// The thesis's cap, K_max = 0.5 N/mm.
    pub const K_MAX: f64 = 0.5;

    /// An adaptor with cap `k_max` (N/mm) and contact reference (`f_contact_n`, `x_contact_mm`).
    pub fn new(k_max: f64, f_contact_n: f64, x_contact_mm: f64) -> Result<Self, ConfigError> {
        ConfigError::check("k_max", k_max, k_max >= 0.0, ">= 0 N/mm")?;
        Ok(SpringAdaptor {
            k_max,
            f_contact_n,
            x_contact_mm,
        })
    }

    /// K̂1 = min(|(F_s − F_c)/(x_s − x_c)|, K_max), and K_max when |x_s − x_c| ≤ 1e-9 mm (eq. 5.3).
    #[inline]
    pub fn k1(&self, f_s_n: f64, x_s_mm: f64) -> f64 {
        let dx = x_s_mm - self.x_contact_mm;
        if dx.abs() <= 1e-9 {
            return self.k_max;
        }
        let k = ((f_s_n - self.f_contact_n) / dx).abs();
        if k.is_nan() {
            self.k_max
        } else {
            k.min(self.k_max)
        }
    }

    /// The master force F_m = F_s + K̂1 (x_m − x_s) in N (eq. 5.2).
    #[inline]
    pub fn master_force(&self, f_s_n: f64, x_s_mm: f64, x_m_mm: f64) -> f64 {
        f_s_n + self.k1(f_s_n, x_s_mm) * (x_m_mm - x_s_mm)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn worked_values() {
        let s = SpringAdaptor::new(0.5, 0.1, 1.0).unwrap();
        // K̂1 = |(1.3 − 0.1)/(5 − 1)| = 0.3; F_m = 1.3 + 0.3 (6 − 5) = 1.6.
        assert!((s.k1(1.3, 5.0) - 0.3).abs() < 1e-15);
        assert!((s.master_force(1.3, 5.0, 6.0) - 1.6).abs() < 1e-15);
        // Above the cap: |(3.1 − 0.1)/(2 − 1)| = 3 → 0.5.
        assert_eq!(s.k1(3.1, 2.0), 0.5);
        assert!((s.master_force(3.1, 2.0, 1.0) - 2.6).abs() < 1e-15);
        // Degenerate: x_s = x_c → K_max; the absolute value handles x_s < x_c.
        assert_eq!(s.k1(0.5, 1.0 + 1e-10), 0.5);
        assert!((s.k1(0.0, 0.5) - 0.2).abs() < 1e-15);
        assert_eq!(
            SpringAdaptor::new(-1.0, 0.0, 0.0).unwrap_err().name,
            "k_max"
        );
    }
}
