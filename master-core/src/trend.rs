//! The model's trend: the rate at which the slave's estimate changes, estimated at the master
//! from consecutive parameter updates, and the model extrapolated over the time its force is
//! late by (issue 14, part 6: a softening material). Beyond the thesis; a configured option
//! (`MasterConfig::trend_window_s`, 0 = off).
//!
//! A parameter update is late twice over when the slave's tool meets the depth the stylus
//! renders now: it was estimated from a sample one uplink delay ago and the position command
//! reaches the slave one downlink delay from now — a round trip, plus what the update waited
//! at the slave (`sent_us − sample_us`); and the estimator's own memory makes the estimate
//! lag the material by about λ/(1 − λ) samples of its forgetting factor (a linear drift r
//! of an exponentially weighted estimate lags by r · Δt · λ/(1 − λ)). On a stationary
//! material that costs nothing; on one that softens as palpation goes on (the `foam` preset)
//! the master renders it stiffer than the tool will find it.
//!
//! **Rate.** Over the valid updates i of the current contact, at slave times tᵢ, an
//! exponentially weighted least-squares line (weights e^(−(t − tᵢ)/τ), τ = `trend_window_s`)
//! through yᵢ = ln Kᵢ and through nᵢ (Hunt-Crossley) gives the slopes ρ_K = d ln K/dt and
//! ρ_n = dn/dt. The rendered force's log then changes at the depth p by
//! r(p) = ρ_K + ρ_n ln p, the same for the elastic and the damping term. Hunt-Crossley only:
//! a Kelvin-Voigt model's own error on a non-linear material is signed and persistent by
//! construction (a line through a curve), not the sign of a changing material — with it a
//! still hand on `tissue` sank (`lab/tests/hold.rs`, kv at 1000 ms).
//!
//! **Extrapolation.** The model the master renders is the newest update's with K and B
//! scaled by s = exp(clamp(h · r(p̄), ln(1 − c₋), ln(1 + c₊))), n unchanged — the newest
//! model's force moved along its trend at the depth p̄ the stylus has been palpating at (its
//! mean penetration over τ), by the horizon h = RTT + (sent − sample) + Δt_s · λ̄/(1 − λ̄), at
//! most `trend_horizon_max_ms`, and by at most a fraction c₋ = `trend_soften_max` softer and
//! c₊ = `trend_stiffen_max` stiffer (0 by default: only a softening is extrapolated).
//! λ̄ is the mean forgetting factor over the updates (through 1 − λ, over τ), Δt_s the
//! updates' spacing. Until the line spans τ/2 of updates, without an RTT yet, or while the
//! rate is not significant (|r| below twice its standard error, the scatter of the updates
//! about the line), or while the error does not say the material changes — the updates'
//! mean estimation error ē (e = F_s − F_model, weighted over τ) within a dead band e₀
//! (`trend_dead_band_n`), or of the sign the rate would not correct — s = 1: on a stationary
//! material the model is rendered as sent.
//!
//! The extrapolated model goes to the energy tank like any estimate: a stiffer one is paid
//! for, a softer one returns what it stored (`teleop_control::tank`).

use teleop_control::model::{Model, Params};

/// The trend's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrendConfig {
    /// τ, the time constant of the weighted line, s (> 0).
    pub window_s: f64,
    /// The longest horizon h, s.
    pub horizon_max_s: f64,
    /// c₋, the largest relative softening of the force (a fraction < 1).
    pub soften_max: f64,
    /// c₊, the largest relative stiffening of the force (a fraction).
    pub stiffen_max: f64,
    /// e₀, N: the model is extrapolated only while the mean estimation error the slave
    /// reports is beyond it, of the sign the trend would correct.
    pub dead_band_n: f64,
}

/// Exponentially weighted least squares of two lines through (tᵢ − t_newest, y⁽ʲ⁾ᵢ), j = 0
/// (ln K) and 1 (n), with the cross sums, so that the slope of any combination y⁽⁰⁾ + l y⁽¹⁾
/// and its standard error follow.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Lines {
    s0: f64,
    st: f64,
    stt: f64,
    sy: [f64; 2],
    sty: [f64; 2],
    /// Σ w y⁽⁰⁾y⁽⁰⁾, Σ w y⁽⁰⁾y⁽¹⁾, Σ w y⁽¹⁾y⁽¹⁾.
    syy: [f64; 3],
}

impl Lines {
    /// Moves the origin `delta` later and weighs the past by `w`, then adds (0, y).
    fn push(&mut self, delta: f64, w: f64, y: [f64; 2]) {
        let l = *self;
        // u' = u − δ for every past point.
        let st = l.st - delta * l.s0;
        let stt = l.stt - 2.0 * delta * l.st + delta * delta * l.s0;
        let sty = [0, 1].map(|j| l.sty[j] - delta * l.sy[j]);
        *self = Lines {
            s0: w * l.s0 + 1.0,
            st: w * st,
            stt: w * stt,
            sy: [0, 1].map(|j| w * l.sy[j] + y[j]),
            sty: sty.map(|v| w * v),
            syy: [
                w * l.syy[0] + y[0] * y[0],
                w * l.syy[1] + y[0] * y[1],
                w * l.syy[2] + y[1] * y[1],
            ],
        };
    }

    /// The slope of y⁽⁰⁾ + l y⁽¹⁾ against t and its squared standard error (the scatter about
    /// the line, n − 2 degrees of freedom), or `None` while the times do not spread.
    fn slope(&self, l: f64) -> Option<(f64, f64)> {
        let n = self.s0;
        if n < 3.0 {
            return None;
        }
        let mt = self.st / n;
        let var_t = self.stt / n - mt * mt;
        if var_t <= 0.0 {
            return None;
        }
        let my = (self.sy[0] + l * self.sy[1]) / n;
        let cov = (self.sty[0] + l * self.sty[1]) / n - mt * my;
        let syy = self.syy[0] + 2.0 * l * self.syy[1] + l * l * self.syy[2];
        let var_y = (syy / n - my * my).max(0.0);
        let slope = cov / var_t;
        let resid = (var_y - slope * cov).max(0.0) * n / (n - 2.0);
        Some((slope, resid / (var_t * n)))
    }
}

/// The trend of the received model over the current contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trend {
    cfg: TrendConfig,
    model: Option<Model>,
    /// The newest update's slave time, s, and the first's.
    newest_s: f64,
    first_s: f64,
    lines: Lines,
    /// The weighted means of 1 − λ and of the updates' spacing, over τ.
    one_minus_lambda: f64,
    spacing_s: f64,
    /// The stylus's mean penetration over τ, mm (NaN: none yet).
    depth_mm: f64,
    /// ē, the weighted mean of the updates' estimation error e_est over τ, N.
    e_mean_n: f64,
}

impl Trend {
    /// A trend with no updates yet.
    pub fn new(cfg: TrendConfig) -> Self {
        Trend {
            cfg,
            model: None,
            newest_s: f64::NAN,
            first_s: f64::NAN,
            lines: Lines::default(),
            one_minus_lambda: f64::NAN,
            spacing_s: f64::NAN,
            depth_mm: f64::NAN,
            e_mean_n: 0.0,
        }
    }

    /// Forgets every update (the contact ended, the model is not valid, a new session).
    pub fn reset(&mut self) {
        *self = Trend {
            depth_mm: self.depth_mm,
            ..Trend::new(self.cfg)
        };
    }

    /// One valid update: `params` estimated from the slave sample at `t_s` (slave clock, s)
    /// with the forgetting factor `lambda` and the estimation error `e_est_n` (N). An update
    /// older than the newest, of another model, after a gap of more than τ, or with a
    /// non-positive or non-finite K restarts the line at it.
    pub fn observe(&mut self, t_s: f64, params: &Params, lambda: f64, e_est_n: f64) {
        // Hunt-Crossley only: Kelvin-Voigt's own error on a non-linear material is signed and
        // persistent by construction (a line through a curve), not the sign of a drift.
        let ok = params.k > 0.0
            && params.k.is_finite()
            && t_s.is_finite()
            && params.model == Model::Hc
            && params.n.is_finite();
        if !ok {
            self.reset();
            return;
        }
        let delta = t_s - self.newest_s;
        let continues = self.model == Some(params.model)
            && delta.is_finite()
            && delta >= 0.0
            && delta <= self.cfg.window_s;
        if !continues {
            self.reset();
            self.model = Some(params.model);
            self.first_s = t_s;
            self.newest_s = t_s;
            self.lines.push(0.0, 0.0, Self::y(params));
            self.one_minus_lambda = (1.0 - lambda).clamp(0.0, 1.0);
            self.e_mean_n = if e_est_n.is_finite() { e_est_n } else { 0.0 };
            return;
        }
        let w = (-delta / self.cfg.window_s).exp();
        self.newest_s = t_s;
        self.lines.push(delta, w, Self::y(params));
        let a = 1.0 - w;
        let oml = if lambda.is_finite() {
            (1.0 - lambda).clamp(0.0, 1.0)
        } else {
            self.one_minus_lambda
        };
        self.one_minus_lambda += a * (oml - self.one_minus_lambda);
        if e_est_n.is_finite() {
            self.e_mean_n += a * (e_est_n - self.e_mean_n);
        }
        self.spacing_s = if self.spacing_s.is_finite() {
            self.spacing_s + a * (delta - self.spacing_s)
        } else {
            delta
        };
    }

    /// The stylus's penetration past the rendered surface this tick, mm, `dt_s` after the
    /// last: its mean over τ while inside is the depth p̄ the trend is evaluated at.
    pub fn observe_depth(&mut self, p_mm: f64, dt_s: f64) {
        if !(p_mm > 0.0 && p_mm.is_finite()) {
            return;
        }
        if self.depth_mm.is_finite() {
            let a = 1.0 - (-dt_s / self.cfg.window_s).exp();
            self.depth_mm += a * (p_mm - self.depth_mm);
        } else {
            self.depth_mm = p_mm;
        }
    }

    /// (ln K, n) of `params`; n = 0 for Kelvin-Voigt.
    fn y(params: &Params) -> [f64; 2] {
        let n = if params.model == Model::Hc {
            params.n
        } else {
            0.0
        };
        [params.k.ln(), n]
    }

    /// The rate of the rendered force's log at the depth p̄, r(p̄) = ρ_K + ρ_n ln p̄, 1/s, when
    /// it is significant (|r| above twice its standard error) and the error agrees: the
    /// updates' mean estimation error ē beyond the dead band e₀, of the sign the rate
    /// corrects (e = F_s − F_model < 0, a model stiffer than the measurement, with r < 0).
    /// ln K and n are estimated together and their errors are anti-correlated: the scatter
    /// of ln F(p̄) itself bounds the rate's error.
    pub fn rate_per_s(&self) -> Option<f64> {
        if self.newest_s - self.first_s < 0.5 * self.cfg.window_s || !self.depth_mm.is_finite() {
            return None;
        }
        let l = match self.model? {
            Model::Kv => 0.0,
            Model::Hc => self.depth_mm.max(1e-3).ln(),
        };
        let (rate, var) = self.lines.slope(l)?;
        let agrees = self.e_mean_n.abs() > self.cfg.dead_band_n && rate * self.e_mean_n > 0.0;
        (rate.is_finite() && rate * rate > 4.0 * var && agrees).then_some(rate)
    }

    /// The horizon h for an update that waited `waited_s` at the slave, with the round trip
    /// `rtt_s`, s: the round trip, the wait and the estimator's lag, at most the configured
    /// longest.
    pub fn horizon_s(&self, rtt_s: f64, waited_s: f64) -> f64 {
        let oml = self.one_minus_lambda;
        let lag = if oml > 0.0 && self.spacing_s.is_finite() {
            self.spacing_s * (1.0 - oml) / oml
        } else {
            self.cfg.horizon_max_s
        };
        (rtt_s + waited_s.max(0.0) + lag).clamp(0.0, self.cfg.horizon_max_s)
    }

    /// `params` extrapolated over the horizon `horizon_s` (s): K and B scaled by
    /// s = exp(clamp(h · r, ln(1 − c₋), ln(1 + c₊))), or `params` as they are without a
    /// significant rate.
    pub fn extrapolate(&self, params: Params, horizon_s: f64) -> Params {
        let Some(rate) = self.rate_per_s() else {
            return params;
        };
        if self.model != Some(params.model) || !horizon_s.is_finite() {
            return params;
        }
        let lo = (1.0 - self.cfg.soften_max).ln();
        let hi = (1.0 + self.cfg.stiffen_max).ln();
        let s = (rate * horizon_s).clamp(lo, hi).exp();
        Params {
            k: params.k * s,
            b: params.b * s,
            ..params
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CFG: TrendConfig = TrendConfig {
        window_s: 0.5,
        horizon_max_s: 2.0,
        soften_max: 0.15,
        stiffen_max: 0.0,
        dead_band_n: 0.01,
    };

    /// A trend fed updates every 5 ms for `secs` with K = K₀ e^(ρ t), n = 1.5, λ = 0.99 and
    /// the error `e_n`, palpated at 5 mm.
    fn fed(rho: f64, e_n: f64, secs: f64) -> Trend {
        let mut t = Trend::new(CFG);
        t.observe_depth(5.0, 0.001);
        for i in 0..(secs * 200.0) as usize {
            let ts = i as f64 * 0.005;
            t.observe(
                ts,
                &Params::hc(0.2 * (rho * ts).exp(), 1e-4, 1.5),
                0.99,
                e_n,
            );
        }
        t
    }

    #[test]
    fn the_rate_of_an_exact_exponential_is_found_and_the_extrapolation_bounded() {
        let t = fed(-0.05, -0.05, 2.0);
        let r = t.rate_per_s().expect("a significant, agreeing rate");
        assert!((r + 0.05).abs() < 1e-9, "{r}");
        // Horizon: RTT 0.6 s + 0.005 s wait + Δt λ/(1 − λ) = 0.495 s.
        let h = t.horizon_s(0.6, 0.005);
        assert!((h - 1.1).abs() < 1e-6, "{h}");
        let p = Params::hc(0.1, 1e-4, 1.5);
        let x = t.extrapolate(p, h);
        assert!(
            (x.k / p.k - (-0.05 * h).exp()).abs() < 1e-9,
            "{}",
            x.k / p.k
        );
        assert!((x.b / x.k - p.b / p.k).abs() < 1e-15 && x.n == p.n);
        // A long horizon is bounded: at most 15 % softer.
        assert!((t.extrapolate(p, 100.0).k / p.k - 0.85).abs() < 1e-12);
        assert!(t.horizon_s(10.0, 0.0) == 2.0);
    }

    #[test]
    fn no_extrapolation_without_an_agreeing_error_or_a_softening() {
        let p = Params::hc(0.1, 1e-4, 1.5);
        // The error within the dead band, or saying the model is too soft: none.
        assert_eq!(fed(-0.05, -0.005, 2.0).rate_per_s(), None);
        assert_eq!(fed(-0.05, 0.05, 2.0).extrapolate(p, 1.0), p);
        // Stiffening with a model too soft: a rate, but never stiffer by default.
        let up = fed(0.05, 0.05, 2.0);
        assert!(up.rate_per_s().is_some());
        assert_eq!(up.extrapolate(p, 1.0), p);
        // Too short a line (under τ/2), or a restart after an invalid K: none.
        assert_eq!(fed(-0.05, -0.05, 0.2).rate_per_s(), None);
        let mut t = fed(-0.05, -0.05, 2.0);
        t.observe(2.0, &Params::hc(f64::NAN, 1e-4, 1.5), 0.99, -0.05);
        assert_eq!(t.rate_per_s(), None);
        // A Kelvin-Voigt model ends it (its error is signed by construction).
        let mut t = fed(-0.05, -0.05, 2.0);
        t.observe(2.0, &Params::kv(0.3, 0.01), 0.99, -0.05);
        assert_eq!(t.rate_per_s(), None);
    }
}
