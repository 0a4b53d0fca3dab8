//! The online environment estimator: model, EWRLS, update gate, forgetting and estimation
//! error, in exactly the order of operations of `docs/ESTIMATION.md`.
//!
//! Per sample k:
//! 1. λₖ = the static value, or λ(e_last) (eq. 6.7 with a one-sample delay); with the
//!    drift option ([`crate::drift`]) λ(max(|e_last|, g·max(0, |ē| − e₀)));
//! 2. if the sample passes the gate: (θ̂, P) ← EWRLS(θ̂, P, φₖ, yₖ, λₖ) (eq. 4.5);
//! 3. e_est[k] = F[k] − F_model(x[k], ẋ[k]; θ̂ after step 2) in newtons (eq. 4.8);
//! 4. if the sample passed the gate: e_last = e_est[k] (and, with the drift option,
//!    ē ← ē + (e_est[k] − ē)/N).
//!
//! With [`RobustOptions`] off (the reference mode) nothing else happens.

use crate::ewrls::Ewrls;
use crate::forgetting::Forgetting;
use crate::gate::{hc_linearisation_holds, UpdateGate};
use crate::model::{self, Model, Params};
use crate::robust::{bound_covariance, RobustOptions};
use crate::ConfigError;

/// One slave sample along the tool axis.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample {
    /// Penetration x in mm (positive inside the environment).
    pub x_mm: f64,
    /// Velocity ẋ in mm/s (positive into the environment).
    pub xdot_mm_s: f64,
    /// Measured contact force F in N (compressive positive).
    pub force_n: f64,
}

/// What the estimator reports after each sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The parameters after this sample's update (projected when the passivity option is on).
    pub params: Params,
    /// λₖ, the forgetting factor chosen for this sample (applied only if `updated`).
    pub lambda: f64,
    /// e_est[k] in N (eq. 4.8), with the nonlinear model; not clipped at zero.
    pub e_est_n: f64,
    /// Whether the sample passed the gate and updated θ̂ and P.
    pub updated: bool,
}

/// Everything that defines an estimator run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorConfig {
    /// The contact model.
    pub model: Model,
    /// Static or adaptive λ.
    pub forgetting: Forgetting,
    /// Initial parameters (Table 4.2: K = 0.5, B = 0.01, n = 2).
    pub initial: Params,
    /// P₀ = `p0_diag` · I (Table 4.2: 1).
    pub p0_diag: f64,
    /// The contact gate (reference: x > 0, F > 0.1 N).
    pub gate: UpdateGate,
    /// Live-station guards; all off in reference mode.
    pub robust: RobustOptions,
}

impl EstimatorConfig {
    /// The reference mode of `docs/ESTIMATION.md`: Table 4.2 initial values, P₀ = I, the reference
    /// gate, no robust options.
    pub fn reference(model: Model, forgetting: Forgetting) -> Self {
        EstimatorConfig {
            model,
            forgetting,
            initial: Params::initial(model),
            p0_diag: 1.0,
            gate: UpdateGate::REFERENCE,
            robust: RobustOptions::default(),
        }
    }

    /// Checks every value; the error names the first one out of range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if let Forgetting::Static(l) = self.forgetting {
            Forgetting::fixed(l)?;
        }
        ConfigError::check("p0", self.p0_diag, self.p0_diag > 0.0, "> 0")?;
        ConfigError::check(
            "k0",
            self.initial.k,
            self.model == Model::Kv || self.initial.k > 0.0,
            "> 0 for hc (ln K is estimated)",
        )?;
        ConfigError::check("b0", self.initial.b, true, "a finite number")?;
        if self.model == Model::Hc {
            ConfigError::check("n0", self.initial.n, true, "a finite number")?;
        }
        ConfigError::check(
            "f_min_n",
            self.gate.f_min_n,
            self.gate.f_min_n >= 0.0,
            ">= 0",
        )?;
        ConfigError::check(
            "x_min_mm",
            self.gate.x_min_mm,
            self.gate.x_min_mm >= 0.0,
            ">= 0",
        )?;
        self.robust.validate()
    }
}

/// The EWRLS state for either model.
#[derive(Debug, Clone, PartialEq)]
enum State {
    Kv(Ewrls<2>),
    Hc(Ewrls<3>),
}

/// The online estimator (see the module doc for the order of operations).
#[derive(Debug, Clone, PartialEq)]
pub struct Estimator {
    config: EstimatorConfig,
    state: State,
    /// e_est of the most recent gated sample, N; starts at 0 so the first update uses λ(0) = 1.
    e_last_n: f64,
    /// ē, the drift option's mean gated error, N (0 without the option).
    e_mean_n: f64,
    updates: u64,
}

impl Estimator {
    /// Builds an estimator from a validated configuration.
    pub fn new(config: EstimatorConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let state = match config.model {
            Model::Kv => State::Kv(Ewrls::new(
                nalgebra::Vector2::new(config.initial.k, config.initial.b),
                config.p0_diag,
            )),
            Model::Hc => State::Hc(Ewrls::new(model::hc_theta(&config.initial), config.p0_diag)),
        };
        Ok(Estimator {
            config,
            state,
            e_last_n: 0.0,
            e_mean_n: 0.0,
            updates: 0,
        })
    }

    /// The configuration this estimator runs with.
    pub fn config(&self) -> &EstimatorConfig {
        &self.config
    }

    /// ē, the drift option's mean gated estimation error, N ([`crate::drift`]; 0 without it).
    pub fn drift_mean_n(&self) -> f64 {
        self.e_mean_n
    }

    /// Number of samples that passed the gate so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// trace(P), a scalar measure of the estimate's uncertainty.
    pub fn covariance_trace(&self) -> f64 {
        match &self.state {
            State::Kv(e) => e.p.trace(),
            State::Hc(e) => e.p.trace(),
        }
    }

    /// The raw parameters θ̂ maps to (Table 4.1), before any projection.
    pub fn raw_params(&self) -> Params {
        match &self.state {
            State::Kv(e) => model::kv_params(&e.theta),
            State::Hc(e) => model::hc_params(&e.theta),
        }
    }

    /// The parameters to publish: raw, or projected onto the passive set when that option is on.
    pub fn params(&self) -> Params {
        let raw = self.raw_params();
        match self.config.robust.passivity {
            Some(pp) => pp.project(raw),
            None => raw,
        }
    }

    /// Processes one sample in the order of `docs/ESTIMATION.md` and reports the result.
    pub fn step(&mut self, s: &Sample) -> Estimate {
        // 1. λₖ from the last gated error (one-sample delay closes eq. 6.2's circularity).
        let lambda = match self.config.robust.drift {
            None => self.config.forgetting.lambda(self.e_last_n),
            Some(d) => self
                .config
                .forgetting
                .lambda(d.effective_error_n(self.e_last_n, self.e_mean_n)),
        };
        // 2. Gate, then EWRLS.
        let mut updated = self.config.gate.in_contact(s.x_mm, s.xdot_mm_s, s.force_n);
        let trace_max = self.config.robust.covariance_trace_max;
        match &mut self.state {
            State::Kv(e) => {
                if updated {
                    let (phi, y) = model::kv_regressor(s.x_mm, s.xdot_mm_s, s.force_n);
                    e.update(&phi, y, lambda);
                    if let Some(t) = trace_max {
                        bound_covariance(&mut e.p, t);
                    }
                }
            }
            State::Hc(e) => {
                if updated && self.config.robust.hc_validity_gate {
                    let bk_max = self.config.robust.hc_validity_bk_max_s_mm;
                    updated =
                        hc_linearisation_holds(e.theta[1].clamp(-bk_max, bk_max), s.xdot_mm_s);
                }
                if updated {
                    let (phi, y) = model::hc_regressor(s.x_mm, s.xdot_mm_s, s.force_n);
                    e.update(&phi, y, lambda);
                    if let Some(t) = trace_max {
                        bound_covariance(&mut e.p, t);
                    }
                }
            }
        }
        // 3. Estimation error with the parameters after the update (eq. 4.8).
        let params = self.params();
        let e_est_n = s.force_n - params.force(s.x_mm, s.xdot_mm_s);
        // 4. Remember it for the next λ, on gated samples only.
        if updated {
            self.e_last_n = e_est_n;
            if let Some(d) = self.config.robust.drift {
                self.e_mean_n = d.step_mean(self.e_mean_n, e_est_n);
            }
            self.updates += 1;
        }
        Estimate {
            params,
            lambda,
            e_est_n,
            updated,
        }
    }
}
