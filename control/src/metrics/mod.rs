//! Metrics of teleoperator performance (thesis §4.2): estimation error, prediction error and
//! the optimal solution.

pub mod fit;
pub mod prediction;

/// Root mean square of `values`; NaN when there are none.
pub fn rmse<I: IntoIterator<Item = f64>>(values: I) -> f64 {
    let (sum, n) = values
        .into_iter()
        .fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        (sum / n as f64).sqrt()
    }
}

/// Estimation RMSE in N: over the samples that passed the update gate only (`docs/ESTIMATION.md`).
pub fn estimation_rmse(estimates: &[crate::estimator::Estimate]) -> f64 {
    rmse(estimates.iter().filter(|e| e.updated).map(|e| e.e_est_n))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rmse_worked() {
        assert!((rmse([3.0, -4.0]) - (12.5f64).sqrt()).abs() < 1e-15);
        assert!(rmse(std::iter::empty()).is_nan());
    }
}
