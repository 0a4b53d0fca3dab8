//! The open-loop excitation trajectory of thesis eq. 4.11.

use std::f64::consts::TAU;

/// (amplitude mm, frequency Hz) of the three sines of eq. 4.11.
const SINES: [(f64, f64); 3] = [(1.2, 0.6), (2.3, 1.5), (1.6, 2.4)];

/// x(t) = x0 + 1.2 sin(2π·0.6t) + 2.3 sin(2π·1.5t) + 1.6 sin(2π·2.4t) in mm (eq. 4.11), and its
/// analytic derivative in mm/s.
pub fn eq_4_11(t_s: f64, x0_mm: f64) -> (f64, f64) {
    SINES.iter().fold((x0_mm, 0.0), |(x, xd), &(a, f)| {
        let w = TAU * f;
        (x + a * (w * t_s).sin(), xd + a * w * (w * t_s).cos())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_and_derivative() {
        let (x, xd) = eq_4_11(0.0, 4.5);
        assert_eq!(x, 4.5);
        assert!((xd - TAU * (1.2 * 0.6 + 2.3 * 1.5 + 1.6 * 2.4)).abs() < 1e-12);
        // The derivative is the derivative: central difference agrees.
        let h = 1e-6;
        for t in [0.3, 1.7, 12.25] {
            let fd = (eq_4_11(t + h, 4.5).0 - eq_4_11(t - h, 4.5).0) / (2.0 * h);
            assert!((fd - eq_4_11(t, 4.5).1).abs() < 1e-6);
        }
    }
}
