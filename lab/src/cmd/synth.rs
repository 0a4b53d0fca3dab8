//! `teleop-lab synth`: a synthetic record of the eq. 4.11 trajectory in a given environment.

use crate::cli::SynthArgs;
use crate::envspec::parse_env_spec;
use crate::io::check_arg;
use crate::io::{output, write_records};
use crate::trajectory::eq_4_11;
use crate::InputError;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use teleop_control::model::Params;
use teleop_control::record::Record;

/// What a synthetic record is made of.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthSpec {
    /// The environment from t = 0.
    pub env: Params,
    /// An optional switch: (time s, environment after it).
    pub switch: Option<(f64, Params)>,
    /// x0 of eq. 4.11, mm.
    pub x0_mm: f64,
    /// Gaussian force noise σ, N.
    pub noise_n: f64,
    /// Force quantisation step, N (0: none).
    pub quant_n: f64,
    /// Length, s.
    pub duration_s: f64,
    /// Sample rate, Hz.
    pub rate_hz: f64,
    /// Noise seed.
    pub seed: u64,
}

impl SynthSpec {
    /// Validates the arguments into a spec.
    pub fn from_args(a: &SynthArgs) -> Result<Self, InputError> {
        let env = parse_env_spec("--env", &a.env)?;
        let switch = match (a.switch_at_s, &a.to) {
            (Some(t), Some(to)) => Some((
                check_arg("--switch-at-s", t, t >= 0.0, "a time >= 0 s")?,
                parse_env_spec("--to", to)?,
            )),
            _ => None,
        };
        Ok(SynthSpec {
            env,
            switch,
            x0_mm: check_arg("--x0-mm", a.x0_mm, true, "a finite penetration in mm")?,
            noise_n: check_arg(
                "--noise-n",
                a.noise_n,
                a.noise_n >= 0.0,
                "a standard deviation >= 0 N",
            )?,
            quant_n: check_arg("--quant-n", a.quant_n, a.quant_n >= 0.0, "a step >= 0 N")?,
            duration_s: check_arg(
                "--duration-s",
                a.duration_s,
                a.duration_s > 0.0 && a.duration_s <= 86_400.0,
                "a duration > 0 s and at most a day",
            )?,
            rate_hz: check_arg(
                "--rate-hz",
                a.rate_hz,
                a.rate_hz > 0.0 && a.rate_hz <= 100_000.0,
                "a rate > 0 Hz and at most 100 kHz",
            )?,
            seed: a.seed,
        })
    }

    /// Generates the record. Deterministic for a given spec.
    pub fn generate(&self) -> Vec<Record> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let noise = Normal::new(0.0, self.noise_n).expect("σ validated >= 0");
        let samples = (self.duration_s * self.rate_hz).round() as usize;
        (0..samples)
            .map(|i| {
                let t = i as f64 / self.rate_hz;
                let (x, xdot) = eq_4_11(t, self.x0_mm);
                let env = match self.switch {
                    Some((at, to)) if t >= at => to,
                    _ => self.env,
                };
                let mut f = env.force(x, xdot).max(0.0);
                if self.noise_n > 0.0 {
                    f += noise.sample(&mut rng);
                }
                if self.quant_n > 0.0 {
                    f = (f / self.quant_n).round() * self.quant_n;
                }
                Record {
                    time_s: t,
                    x_mm: x,
                    xdot_mm_s: xdot,
                    force_n: f.max(0.0),
                }
            })
            .collect()
    }
}

/// The whole command.
pub fn main(args: &SynthArgs) -> anyhow::Result<()> {
    let spec = SynthSpec::from_args(args)?;
    let records = spec.generate();
    write_records(&mut *output(args.output.as_deref())?, &records)?;
    if let Some(p) = &args.output {
        eprintln!(
            "synth: {} samples ({} s at {} Hz) written to {}",
            records.len(),
            spec.duration_s,
            spec.rate_hz,
            p.display()
        );
    }
    Ok(())
}
