//! First-order Butterworth low-pass by the bilinear transform with pre-warping.

use crate::ConfigError;

/// A first-order Butterworth low-pass filter, identical to `scipy.signal.butter(1, fc, fs)`
/// applied with `lfilter` (zero initial state).
///
/// Kw = tan(π fc/fs), b0 = b1 = Kw/(1+Kw), a1 = (Kw−1)/(Kw+1);
/// y[k] = b0 x[k] + b1 x[k−1] − a1 y[k−1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Butterworth1 {
    /// Feed-forward coefficient b0 (= b1).
    pub b0: f64,
    /// Feed-forward coefficient b1.
    pub b1: f64,
    /// Feedback coefficient a1 (a0 = 1).
    pub a1: f64,
    x_prev: f64,
    y_prev: f64,
}

impl Butterworth1 {
    /// A filter with cut-off `fc_hz` at sample rate `fs_hz`; requires 0 < fc < fs/2.
    pub fn new(fc_hz: f64, fs_hz: f64) -> Result<Self, ConfigError> {
        ConfigError::check("fs_hz", fs_hz, fs_hz > 0.0, "a sample rate > 0 Hz")?;
        ConfigError::check(
            "fc_hz",
            fc_hz,
            fc_hz > 0.0 && fc_hz < fs_hz / 2.0,
            "a cut-off between 0 Hz and the Nyquist frequency fs/2",
        )?;
        let kw = (std::f64::consts::PI * fc_hz / fs_hz).tan();
        let b0 = kw / (1.0 + kw);
        Ok(Butterworth1 {
            b0,
            b1: b0,
            a1: (kw - 1.0) / (kw + 1.0),
            x_prev: 0.0,
            y_prev: 0.0,
        })
    }

    /// Filters one sample.
    #[inline]
    pub fn filter(&mut self, x: f64) -> f64 {
        let y = self.b0 * x + self.b1 * self.x_prev - self.a1 * self.y_prev;
        self.x_prev = x;
        self.y_prev = y;
        y
    }

    /// Clears the state (back to zero initial conditions).
    pub fn reset(&mut self) {
        self.x_prev = 0.0;
        self.y_prev = 0.0;
    }

    /// Group delay in samples at frequency `f_hz` (sample rate `fs_hz`): the ½ sample of the
    /// (1 + z⁻¹) numerator minus the group delay of the 1 + a1 z⁻¹ denominator.
    pub fn group_delay_samples(&self, f_hz: f64, fs_hz: f64) -> f64 {
        let w = 2.0 * std::f64::consts::PI * f_hz / fs_hz;
        let a = self.a1;
        let c = w.cos();
        0.5 - (a * c + a * a) / (1.0 + 2.0 * a * c + a * a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// scipy 1.17.1: `b, a = scipy.signal.butter(1, fc, fs=200)` → (fc, b[0], b[1], a[1]).
    const SCIPY: [(f64, f64, f64, f64); 4] = [
        (
            2.0,
            0.03046874709125383,
            0.03046874709125383,
            -0.9390625058174923,
        ),
        (
            3.0,
            0.045035005911131264,
            0.045035005911131264,
            -0.9099299881777375,
        ),
        (
            5.0,
            0.07295965726826667,
            0.07295965726826667,
            -0.8540806854634666,
        ),
        (
            10.0,
            0.13672873599731955,
            0.13672873599731955,
            -0.726542528005361,
        ),
    ];

    #[test]
    fn coefficients_equal_scipy() {
        for (fc, b0, b1, a1) in SCIPY {
            let f = Butterworth1::new(fc, 200.0).unwrap();
            assert!((f.b0 - b0).abs() < 1e-15, "b0 at {fc} Hz: {} vs {b0}", f.b0);
            assert!((f.b1 - b1).abs() < 1e-15, "b1 at {fc} Hz");
            assert!((f.a1 - a1).abs() < 1e-15, "a1 at {fc} Hz: {} vs {a1}", f.a1);
        }
    }

    #[test]
    fn group_delays_at_one_hertz_match_the_thesis() {
        // docs/ESTIMATION.md: 9.55 samples for fc = 3 Hz, 6.11 for fc = 5 Hz (scipy: 9.5458, 6.1112).
        let d3 = Butterworth1::new(3.0, 200.0)
            .unwrap()
            .group_delay_samples(1.0, 200.0);
        let d5 = Butterworth1::new(5.0, 200.0)
            .unwrap()
            .group_delay_samples(1.0, 200.0);
        assert!((d3 - 9.545_837_87).abs() < 1e-6, "fc=3: {d3}");
        assert!((d5 - 6.111_187_28).abs() < 1e-6, "fc=5: {d5}");
        assert_eq!(format!("{d3:.2} {d5:.2}"), "9.55 6.11");
    }

    #[test]
    fn impulse_response_is_the_difference_equation() {
        let mut f = Butterworth1::new(5.0, 200.0).unwrap();
        let (b0, a1) = (f.b0, f.a1);
        let y0 = f.filter(1.0);
        let y1 = f.filter(0.0);
        let y2 = f.filter(0.0);
        assert_eq!(y0, b0);
        assert!((y1 - (b0 - a1 * b0)).abs() < 1e-16);
        assert!((y2 - (-a1 * y1)).abs() < 1e-16);
        // Unity gain at DC.
        let mut g = Butterworth1::new(5.0, 200.0).unwrap();
        let mut y = 0.0;
        for _ in 0..5000 {
            y = g.filter(2.5);
        }
        assert!((y - 2.5).abs() < 1e-12);
    }

    #[test]
    fn bad_cutoffs_are_refused() {
        assert_eq!(Butterworth1::new(100.0, 200.0).unwrap_err().name, "fc_hz");
        assert_eq!(Butterworth1::new(0.0, 200.0).unwrap_err().name, "fc_hz");
        assert_eq!(Butterworth1::new(5.0, f64::NAN).unwrap_err().name, "fs_hz");
    }
}
