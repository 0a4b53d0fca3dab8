//! The slave's force sensor, an ATI Nano25 on the tool's linear stage (thesis §3.1.3).
//!
//! "The sample rate of the sensors is 10 kHz, with blocks of 50 samples averaged for
//! communication with the controller at 200 Hz." Each 10 kHz sample of the true force is pushed
//! in; every `block`-th push returns one reading:
//!
//! `F_out = clamp(Q(mean of the block + w), ±range)`,  `w ~ N(0, σ²)`,  `Q(f) = q · round(f / q)`
//!
//! - **Noise is per output sample**: one Gaussian draw of σ = `noise_std_n` (default 0.02 N)
//!   per 200 Hz reading, added to the block mean. This equals white noise of σ·√50 ≈ 0.14 N on
//!   each 10 kHz sample before averaging.
//! - **Quantisation is on the output**: q = `quantum_n`, default 0.0625 N, the Nano25's F_z
//!   resolution (Table 3.3). Readings therefore lie on a 0.0625 N grid.
//! - **Resulting output σ** on a constant force: ≈ √(σ² + q²/12) = √(0.02² + 0.018²) ≈ 0.027 N
//!   averaged over where the force sits on the grid; it ranges from ≈ 0.021 N for a force on a
//!   grid point (only |w| > q/2 moves the reading) to ≈ 0.031 N for a force midway between two
//!   levels (readings split between them). The mean stays within ≈ 3 mN of the true force. That
//!   floor matches the thesis's best palpation estimation RMSE, 0.026 N (Table 6.3).
//! - Range ±500 N (F_z, Table 3.3): readings saturate there.
//!
//! The random source is a ChaCha8 generator seeded from the `seed` argument.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::error::{non_negative, positive, ConfigError};

/// Sensor parameters. Defaults: thesis §3.1.3 and Table 3.3.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// Raw sample rate in Hz (default 10 000).
    pub sample_rate_hz: f64,
    /// Samples averaged per reading (default 50, so readings at 200 Hz).
    pub block: usize,
    /// Gaussian noise σ in N added to each reading (default 0.02; 0 disables).
    pub noise_std_n: f64,
    /// Quantisation step of the reading in N (default 0.0625; 0 disables).
    pub quantum_n: f64,
    /// Measuring range in N, symmetric (default 500).
    pub range_n: f64,
}

impl Default for SensorConfig {
    fn default() -> Self {
        SensorConfig {
            sample_rate_hz: 10_000.0,
            block: 50,
            noise_std_n: 0.02,
            quantum_n: 0.0625,
            range_n: 500.0,
        }
    }
}

impl SensorConfig {
    /// Check every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("sensor.sample_rate_hz", self.sample_rate_hz)?;
        if self.block == 0 {
            return Err(ConfigError::Invalid {
                field: "sensor.block".into(),
                value: "0".into(),
                expected: "at least 1 sample".into(),
            });
        }
        non_negative("sensor.noise_std_n", self.noise_std_n)?;
        non_negative("sensor.quantum_n", self.quantum_n)?;
        positive("sensor.range_n", self.range_n)
    }

    /// Period of a raw sample in s (1e-4 by default).
    pub fn sample_period_s(&self) -> f64 {
        1.0 / self.sample_rate_hz
    }

    /// Period of a reading in s (5e-3 by default).
    pub fn output_period_s(&self) -> f64 {
        self.block as f64 / self.sample_rate_hz
    }
}

/// A seeded force sensor: push 10 kHz samples, get 200 Hz readings.
#[derive(Debug, Clone)]
pub struct ForceSensor {
    cfg: SensorConfig,
    rng: ChaCha8Rng,
    sum_n: f64,
    count: usize,
}

impl ForceSensor {
    /// A sensor with an empty block and a ChaCha8 noise source seeded with `seed`.
    pub fn new(cfg: SensorConfig, seed: u64) -> Result<Self, ConfigError> {
        cfg.validate()?;
        Ok(ForceSensor {
            cfg,
            rng: ChaCha8Rng::seed_from_u64(seed),
            sum_n: 0.0,
            count: 0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &SensorConfig {
        &self.cfg
    }

    /// Push one raw sample of the true force in N; returns the reading when the block is full.
    /// A non-finite sample counts as 0 N.
    pub fn push(&mut self, f_true_n: f64) -> Option<f64> {
        self.sum_n += if f_true_n.is_finite() { f_true_n } else { 0.0 };
        self.count += 1;
        if self.count < self.cfg.block {
            return None;
        }
        let mean = self.sum_n / self.count as f64;
        self.sum_n = 0.0;
        self.count = 0;
        Some(self.finish(mean))
    }

    /// One whole block of a force held constant at `f_true_n`: the next reading.
    /// (Any partly filled block is completed with this force.)
    pub fn measure(&mut self, f_true_n: f64) -> f64 {
        loop {
            if let Some(f) = self.push(f_true_n) {
                return f;
            }
        }
    }

    fn finish(&mut self, mean_n: f64) -> f64 {
        let mut f = mean_n;
        if self.cfg.noise_std_n > 0.0 {
            let z: f64 = self.rng.sample(StandardNormal);
            f += self.cfg.noise_std_n * z;
        }
        if self.cfg.quantum_n > 0.0 {
            f = self.cfg.quantum_n * (f / self.cfg.quantum_n).round();
        }
        f.clamp(-self.cfg.range_n, self.cfg.range_n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats(v: &[f64]) -> (f64, f64) {
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
        (m, var.sqrt())
    }

    #[test]
    fn readings_come_every_50_samples_at_200_hz() {
        let mut s = ForceSensor::new(SensorConfig::default(), 1).unwrap();
        let outs: Vec<usize> = (0..500).filter(|_| s.push(1.0).is_some()).collect();
        assert_eq!(outs.len(), 10);
        assert_eq!(s.config().output_period_s(), 0.005);
        // The block mean is averaged: a ramp over the block reads as its mean.
        let cfg = SensorConfig {
            noise_std_n: 0.0,
            quantum_n: 0.0,
            ..Default::default()
        };
        let mut s = ForceSensor::new(cfg, 1).unwrap();
        let mut out = None;
        for i in 0..50 {
            out = s.push(i as f64 * 0.01);
        }
        assert!((out.unwrap() - 0.245).abs() < 1e-12);
    }

    #[test]
    fn output_statistics_on_a_constant_force() {
        // Mid-cell force: 1.03125 N = 16.5 q. Readings split between 16 q and 17 q: std ≈ q/2.
        let mut s = ForceSensor::new(SensorConfig::default(), 7).unwrap();
        let v: Vec<f64> = (0..4000).map(|_| s.measure(1.0 + 0.03125)).collect();
        let (m, sd) = stats(&v);
        assert!((m - 1.03125).abs() < 0.003, "mean {m}");
        assert!((0.028..=0.036).contains(&sd), "std {sd}");
        // On a grid point the 0.02 N noise mostly rounds away: std ≈ q·√P(|w| > q/2) ≈ 0.021 N.
        let v: Vec<f64> = (0..4000).map(|_| s.measure(1.0)).collect();
        let (m, sd) = stats(&v);
        assert!((m - 1.0).abs() < 0.002, "mean {m}");
        assert!((0.017..=0.025).contains(&sd), "std {sd}");
        // Every reading is a multiple of the 0.0625 N step, and neighbouring levels appear.
        let q = 0.0625;
        for x in &v {
            assert!(((x / q) - (x / q).round()).abs() < 1e-9, "{x}");
        }
        let levels: std::collections::BTreeSet<i64> =
            v.iter().map(|x| (x / q).round() as i64).collect();
        assert!(levels.contains(&16) && levels.contains(&15) && levels.contains(&17));
        // Noise alone (no quantisation) has the configured σ.
        let cfg = SensorConfig {
            quantum_n: 0.0,
            ..Default::default()
        };
        let mut s = ForceSensor::new(cfg, 9).unwrap();
        let v: Vec<f64> = (0..4000).map(|_| s.measure(2.0)).collect();
        let (m, sd) = stats(&v);
        assert!(
            (m - 2.0).abs() < 0.002 && (sd - 0.02).abs() < 0.002,
            "{m} {sd}"
        );
    }

    #[test]
    fn seeded_and_saturating() {
        let run = |seed| {
            let mut s = ForceSensor::new(SensorConfig::default(), seed).unwrap();
            (0..50).map(|_| s.measure(0.5)).collect::<Vec<_>>()
        };
        assert_eq!(run(3), run(3));
        assert_ne!(run(3), run(4));
        let mut s = ForceSensor::new(SensorConfig::default(), 3).unwrap();
        assert_eq!(s.measure(1e4), 500.0);
        assert!(s.measure(f64::NAN).abs() < 0.2);
        assert!(ForceSensor::new(
            SensorConfig {
                block: 0,
                ..Default::default()
            },
            0
        )
        .is_err());
    }
}
