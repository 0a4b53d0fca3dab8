//! # teleop-control — the mathematics of model-mediated teleoperation
//!
//! One job: the pure numerics of the thesis "Predictive Force Feedback in a Teleoperated Robotic
//! Surgical System", chapters 4–6, and nothing else. This crate reads no clock, opens no socket
//! and owns no random source: every input, including time, is an argument.
//!
//! | module | what | thesis |
//! |---|---|---|
//! | [`model`] | Kelvin-Voigt and Hunt-Crossley force models, their EWRLS regressors | eq. 4.1–4.3, Table 4.1 |
//! | [`ewrls`] | exponentially weighted recursive least squares over a fixed parameter count | eq. 4.5 |
//! | [`forgetting`] | static or adaptive forgetting factor λ(e) | eq. 6.2–6.8 |
//! | [`gate`] | when an update may run: contact, log-linearisation validity | §4.3, eq. 2.22a |
//! | [`estimator`] | model + EWRLS + gate + forgetting + estimation error, in the reference order | eq. 4.8, `docs/ESTIMATION.md` |
//! | [`robust`] | guards for the live stations (covariance bound, passivity projection); off in reference mode | docs/ARCHITECTURE.md#algorithms-beyond-the-thesis |
//! | [`filter`] | first-order Butterworth low-pass and the phase-coherent filter bank | §4.3.2, Table 6.2 |
//! | [`spring`] | the spring adaptor | eq. 5.2–5.3 |
//! | [`metrics`] | prediction error, estimation RMSE, the optimal solution | §4.2 |
//! | [`contact`] | contact and surface detection with hysteresis | §6.1.3 |
//! | [`wave`] | wave-variable transforms (the passive fallback) | eq. 2.18 |
//! | [`wave_hold`] | passive resampling of a received wave variable (box average, energy-preserving hold) | docs/ARCHITECTURE.md#algorithms-beyond-the-thesis |
//! | [`energy`] | the energy observer at the master port | docs/ARCHITECTURE.md#algorithms-beyond-the-thesis |
//! | [`slew`] | slew-rate limiting of rendered forces | docs/ARCHITECTURE.md#safety-in-one-place-each |
//! | [`tank`] | the energy tank that pays for changes of the rendered virtual environment | docs/ARCHITECTURE.md#algorithms-beyond-the-thesis |
//!
//! Units are the thesis's: millimetres, mm/s, newtons, seconds. Kelvin-Voigt K in N/mm,
//! B in N·s/mm; Hunt-Crossley K in N/mm^n, B in N·s/mm^(n+1).
//!
//! ```
//! use teleop_control::estimator::{Estimator, EstimatorConfig, Sample};
//! use teleop_control::model::Model;
//!
//! // Reference mode, Hunt-Crossley, static λ = 0.995 (Table 5.1).
//! let mut est = Estimator::new(EstimatorConfig::reference(Model::Hc, 0.995.into())).unwrap();
//! let (k, b, n) = (0.08, 1.5e-4, 1.6);
//! for i in 0..4000 {
//!     let t = i as f64 / 200.0;
//!     let x = 4.0 + 2.0 * (2.0 * std::f64::consts::PI * 0.7 * t).sin();
//!     let xdot = 2.0 * 2.0 * std::f64::consts::PI * 0.7 * (2.0 * std::f64::consts::PI * 0.7 * t).cos();
//!     let f = k * x.powf(n) + b * x.powf(n) * xdot;
//!     est.step(&Sample { x_mm: x, xdot_mm_s: xdot, force_n: f });
//! }
//! // Noiseless data: only the log-linearisation bias of eq. 4.3 (|B ẋ/K| ≪ 1) remains.
//! let p = est.params();
//! assert!((p.k - k).abs() < 1e-3 * k && (p.n - n).abs() < 1e-3, "{p:?}");
//! ```

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod contact;
pub mod drift;
pub mod energy;
pub mod error;
pub mod estimator;
pub mod ewrls;
pub mod filter;
pub mod forgetting;
pub mod gate;
pub mod metrics;
pub mod model;
pub mod record;
pub mod robust;
pub mod slew;
pub mod spring;
pub mod tank;
pub mod wave;
pub mod wave_hold;

pub use error::ConfigError;
