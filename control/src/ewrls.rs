//! Exponentially weighted recursive least squares over a fixed parameter count (eq. 4.5).
//!
//! Written exactly as the thesis prints it, with no symmetrisation or regularisation: that is
//! the reference mode of `docs/ESTIMATION.md`. Guards for live use (a covariance bound) live in
//! [`crate::robust`] and are applied by the estimator, not here.

use nalgebra::{SMatrix, SVector};

/// EWRLS state: the parameter estimate θ̂ and its covariance P, for `N` parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Ewrls<const N: usize> {
    /// The parameter estimate θ̂.
    pub theta: SVector<f64, N>,
    /// The covariance matrix P.
    pub p: SMatrix<f64, N, N>,
}

impl<const N: usize> Ewrls<N> {
    /// Starts from θ̂₀ = `theta0` and P₀ = `p0_diag` · I (the thesis uses P₀ = I, Table 4.2).
    pub fn new(theta0: SVector<f64, N>, p0_diag: f64) -> Self {
        Ewrls {
            theta: theta0,
            p: SMatrix::<f64, N, N>::identity() * p0_diag,
        }
    }

    /// One EWRLS update with regressor φ, measurement y and forgetting factor λ (eq. 4.5a–c).
    ///
    /// L = Pφ / (λ + φᵀPφ); P ← (P − L φᵀ P) / λ; θ̂ ← θ̂ + L (y − φᵀθ̂).
    /// Returns the a-priori error y − φᵀθ̂ₖ₋₁ (eq. 4.7).
    #[inline]
    pub fn update(&mut self, phi: &SVector<f64, N>, y: f64, lambda: f64) -> f64 {
        debug_assert!(lambda > 0.0 && lambda <= 1.0, "lambda = {lambda}");
        let p_phi = self.p * phi; // P φ
        let phi_t_p = phi.transpose() * self.p; // φᵀ P (P need not be exactly symmetric)
        let l = p_phi / (lambda + phi.dot(&p_phi)); // eq. 4.5a
        self.p = (self.p - l * phi_t_p) / lambda; // eq. 4.5b
        let innovation = y - phi.dot(&self.theta); // eq. 4.7
        self.theta += l * innovation; // eq. 4.5c
        innovation
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector2};

    /// One update worked by hand: θ₀ = [0.5, 0.01], P₀ = I, φ = [2, 10], y = 1.2, λ = 1.
    #[test]
    fn one_update_matches_the_hand_calculation() {
        let mut e = Ewrls::new(Vector2::new(0.5, 0.01), 1.0);
        let innovation = e.update(&Vector2::new(2.0, 10.0), 1.2, 1.0);
        // φᵀθ = 1.0 + 0.1 = 1.1 → innovation 0.1; φᵀPφ = 104 → L = [2, 10]/105.
        assert!((innovation - 0.1).abs() < 1e-15);
        let l = Vector2::new(2.0 / 105.0, 10.0 / 105.0);
        let theta = Vector2::new(0.5, 0.01) + l * 0.1;
        assert!((e.theta - theta).norm() < 1e-15);
        // P = I − L φᵀ = [[1 − 4/105, −20/105], [−20/105, 1 − 100/105]].
        let p = Matrix2::new(101.0 / 105.0, -20.0 / 105.0, -20.0 / 105.0, 5.0 / 105.0);
        assert!((e.p - p).norm() < 1e-15);
    }

    /// With λ < 1 the covariance is divided by λ after the rank-one downdate.
    #[test]
    fn forgetting_inflates_the_covariance() {
        let mut a = Ewrls::new(Vector2::new(0.0, 0.0), 1.0);
        let mut b = a.clone();
        let phi = Vector2::new(1.0, 0.5);
        a.update(&phi, 1.0, 1.0);
        b.update(&phi, 1.0, 0.98);
        // The direction orthogonal to φ keeps its variance 1 at λ = 1 and grows to 1/λ.
        let q = Vector2::new(-0.5, 1.0).normalize();
        let va = q.dot(&(a.p * q));
        let vb = q.dot(&(b.p * q));
        assert!((va - 1.0).abs() < 1e-12, "va = {va}");
        assert!((vb - 1.0 / 0.98).abs() < 1e-12, "vb = {vb}");
    }

    /// RLS (λ = 1) equals batch least squares with the prior P₀⁻¹ (θ − θ₀) regulariser.
    #[test]
    fn rls_equals_regularised_batch_least_squares() {
        let data = [
            (1.0, 2.0, 3.1),
            (2.0, -1.0, 2.9),
            (3.0, 0.5, 6.2),
            (0.5, 4.0, 2.2),
            (2.5, 2.5, 6.0),
        ];
        let theta0 = Vector2::new(0.5, 0.01);
        let mut e = Ewrls::new(theta0, 1.0);
        let mut a = Matrix2::identity();
        let mut rhs = theta0;
        for &(x, xd, f) in &data {
            let phi = Vector2::new(x, xd);
            e.update(&phi, f, 1.0);
            a += phi * phi.transpose();
            rhs += phi * f;
        }
        let batch = a.try_inverse().unwrap() * rhs;
        assert!((e.theta - batch).norm() < 1e-12, "{} vs {}", e.theta, batch);
        assert!((e.p - a.try_inverse().unwrap()).norm() < 1e-12);
    }
}
