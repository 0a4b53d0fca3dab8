//! Study 1, thesis §4.3 (Tables 4.3–4.4, Fig. 4.6–4.10): what filtering does to the estimates.
//!
//! One trial drives the slave along the eq. 4.11 sine in the foam (hc mode, no delay; the
//! trajectory is open-loop, so force feedback plays no part, as in the thesis). Its slave record
//! (x, ẋ, measured F at 200 Hz) is then re-estimated offline with the reference estimator of
//! `docs/ESTIMATION.md` (Table 4.2: K = 0.5, B = 0.01, n = 2, P₀ = I, static λ = 0.999), for
//! Hunt-Crossley and Kelvin-Voigt, under five filter conditions: unfiltered; a first-order
//! Butterworth at 5 or 2 Hz on x, ẋ and F alike (PVF, [`FilterBank::coherent`]); or on ẋ and F
//! only (VF, [`FilterBank::velocity_force_only`]). For each: the estimation RMSE (Table 4.3),
//! the optimal solution fitted to the same filtered samples (Table 4.4) and the estimates
//! averaged over the last 5 s (Fig. 4.10), where VF filtering drives the damping negative.

use super::tables::{fixed, holds, raw, sci, thesis, Table};
use super::{plot_panels, thin, Finding, Line, Panel};
use crate::report::ReportError;
use crate::trial::{EnvChoice, SlaveRow, TrialConfig};
use plotters::style::RGBColor;
use std::path::Path;
use teleop_control::estimator::{Estimate, Estimator, EstimatorConfig, Sample};
use teleop_control::filter::FilterBank;
use teleop_control::forgetting::Forgetting;
use teleop_control::metrics::estimation_rmse;
use teleop_control::metrics::fit::{optimal_solution, Fit};
use teleop_control::model::Model;
use teleop_sim::operator::OperatorKind;
use teleop_wire::Mode;

/// The static forgetting factor of Table 4.2.
pub const LAMBDA: f64 = 0.999;
/// The window the final estimates are averaged over, s (§4.3.2: "the final 5 s").
pub const FINAL_WINDOW_S: f64 = 5.0;
/// The figures start here, s: the first second or two only show the estimator leaving the
/// Table 4.2 initial values, and their swing would hide the differences between filters.
pub const PLOT_FROM_S: f64 = 2.0;
/// The models, in the thesis's row order.
pub const MODELS: [Model; 2] = [Model::Hc, Model::Kv];

/// The filter bank of condition `i` (the order of [`thesis::FILTERS`]) at `fs_hz`.
pub fn filter_bank(i: usize, fs_hz: f64) -> Result<FilterBank, String> {
    let bank = match i {
        0 => Ok(FilterBank::passthrough()),
        1 => FilterBank::coherent(5.0, fs_hz),
        2 => FilterBank::coherent(2.0, fs_hz),
        3 => FilterBank::velocity_force_only(5.0, fs_hz),
        4 => FilterBank::velocity_force_only(2.0, fs_hz),
        _ => return Err(format!("no filter condition {i}")),
    };
    bank.map_err(|e| e.to_string())
}

/// One (model, filter) re-estimation.
#[derive(Debug, Clone)]
pub struct FilterCase {
    /// The model estimated.
    pub model: Model,
    /// Index into [`thesis::FILTERS`].
    pub filter: usize,
    /// Estimation RMSE over the gated samples, N.
    pub estimation_rmse_n: f64,
    /// The optimal solution on the same filtered samples (None when it cannot be fitted).
    pub optimal: Option<Fit>,
    /// K, B, n averaged over the last [`FINAL_WINDOW_S`] (n NaN for KV).
    pub final_kbn: [f64; 3],
    /// (t, K, B, n) after every sample.
    pub trace: Vec<(f64, f64, f64, f64)>,
}

/// The whole study.
#[derive(Debug, Clone)]
pub struct FilterStudy {
    /// Length of the sine trial, s.
    pub duration_s: f64,
    /// Samples re-estimated.
    pub samples: usize,
    /// Range of the slave penetration, mm.
    pub x_range_mm: (f64, f64),
    /// Largest measured force, N.
    pub max_force_n: f64,
    /// Every case, model-major in [`MODELS`] order, filters in [`thesis::FILTERS`] order.
    pub cases: Vec<FilterCase>,
}

impl FilterStudy {
    /// The case of `model` under filter `filter`.
    pub fn case(&self, model: Model, filter: usize) -> &FilterCase {
        self.cases
            .iter()
            .find(|c| c.model == model && c.filter == filter)
            .expect("every (model, filter) is estimated")
    }

    /// Final B of `model` under filter `filter`.
    pub fn final_b(&self, model: Model, filter: usize) -> f64 {
        self.case(model, filter).final_kbn[1]
    }
}

/// The sine trial: eq. 4.11 in the foam, hc mode, no delay, seed 1.
pub fn trial_config(duration_s: f64) -> Result<TrialConfig, String> {
    let mut c = TrialConfig::new(
        Mode::Hc,
        0.0,
        EnvChoice::load("foam")?,
        OperatorKind::Sine,
        1,
    );
    c.duration_s = duration_s;
    Ok(c)
}

/// Re-estimates one slave record under every model and filter condition (`fs_hz` its rate).
pub fn analyse(slave: &[SlaveRow], fs_hz: f64) -> Result<FilterStudy, String> {
    let mut cases = Vec::new();
    for model in MODELS {
        for filter in 0..thesis::FILTERS.len() {
            cases.push(estimate(slave, fs_hz, model, filter)?);
        }
    }
    let xs = slave.iter().map(|r| r.x_mm);
    Ok(FilterStudy {
        duration_s: slave.last().map_or(0.0, |r| r.time_s),
        samples: slave.len(),
        x_range_mm: (
            xs.clone().fold(f64::INFINITY, f64::min),
            xs.fold(f64::NEG_INFINITY, f64::max),
        ),
        max_force_n: slave.iter().map(|r| r.force_n).fold(0.0, f64::max),
        cases,
    })
}

fn estimate(
    slave: &[SlaveRow],
    fs_hz: f64,
    model: Model,
    filter: usize,
) -> Result<FilterCase, String> {
    let mut bank = filter_bank(filter, fs_hz)?;
    let forgetting = Forgetting::fixed(LAMBDA).map_err(|e| e.to_string())?;
    let mut est =
        Estimator::new(EstimatorConfig::reference(model, forgetting)).map_err(|e| e.to_string())?;
    let mut samples = Vec::with_capacity(slave.len());
    let mut estimates: Vec<Estimate> = Vec::with_capacity(slave.len());
    let mut trace = Vec::with_capacity(slave.len());
    for r in slave {
        let s = bank.filter(&Sample {
            x_mm: r.x_mm,
            xdot_mm_s: r.xdot_mm_s,
            force_n: r.force_n,
        });
        let e = est.step(&s);
        trace.push((r.time_s, e.params.k, e.params.b, e.params.n));
        samples.push(s);
        estimates.push(e);
    }
    let t_end = slave.last().map_or(0.0, |r| r.time_s);
    let tail: Vec<&(f64, f64, f64, f64)> = trace
        .iter()
        .filter(|p| p.0 > t_end - FINAL_WINDOW_S)
        .collect();
    let mean = |f: fn(&(f64, f64, f64, f64)) -> f64| {
        if tail.is_empty() {
            f64::NAN
        } else {
            tail.iter().map(|p| f(p)).sum::<f64>() / tail.len() as f64
        }
    };
    Ok(FilterCase {
        model,
        filter,
        estimation_rmse_n: estimation_rmse(&estimates),
        optimal: optimal_solution(&samples, model).ok(),
        final_kbn: [mean(|p| p.1), mean(|p| p.2), mean(|p| p.3)],
        trace,
    })
}

/// Runs the sine trial and the offline re-estimation.
pub fn run(duration_s: f64) -> Result<FilterStudy, String> {
    let cfg = trial_config(duration_s)?;
    let out = crate::trial::run(&cfg)?;
    analyse(&out.records.slave, cfg.slave.rate_hz)
}

fn opt_rmse(c: &FilterCase) -> f64 {
    c.optimal.map_or(f64::NAN, |f| f.rmse_n)
}

/// Tables 4.3, 4.4 and the final estimates (Fig. 4.10, §4.3.2's damping values).
pub fn tables(s: &FilterStudy) -> Vec<Table> {
    let mut t43 = Table::new(
        "table_4_3_estimation_rmse",
        "Table 4.3 — estimation RMSE (N) of the EWRLS estimator (λ = 0.999) per filter condition",
        &[
            "Filter",
            "HC ours",
            "HC thesis",
            "KV ours",
            "KV thesis",
            "HC < KV (ours)",
        ],
    );
    let mut t44 = Table::new(
        "table_4_4_optimal_rmse",
        "Table 4.4 — RMSE (N) of the optimal solution on the same filtered samples",
        &[
            "Filter",
            "HC ours",
            "HC thesis",
            "KV ours",
            "KV thesis",
            "HC fits better than KV (ours)",
        ],
    );
    let mut tb = Table::new(
        "table_4_10_final_damping",
        "§4.3.2 / Fig. 4.10 — final damping B (mean of the last 5 s); HC in N·s/mm^(n+1), KV in N·s/mm",
        &["Filter", "B_HC ours", "B_HC thesis", "B_KV ours", "B_KV thesis", "Finding", "Holds (ours)"],
    );
    for (i, name) in thesis::FILTERS.iter().enumerate() {
        let (hc, kv) = (s.case(Model::Hc, i), s.case(Model::Kv, i));
        let cmp = |a: f64, b: f64| (a.is_finite() && b.is_finite()).then_some(a < b);
        t43.push(vec![
            name.to_string(),
            fixed(hc.estimation_rmse_n, 3),
            thesis::T4_3_HC[i].into(),
            fixed(kv.estimation_rmse_n, 3),
            thesis::T4_3_KV[i].into(),
            holds(cmp(hc.estimation_rmse_n, kv.estimation_rmse_n)),
        ]);
        t44.push(vec![
            name.to_string(),
            fixed(opt_rmse(hc), 3),
            thesis::T4_4_HC[i].into(),
            fixed(opt_rmse(kv), 3),
            thesis::T4_4_KV[i].into(),
            holds(cmp(opt_rmse(hc), opt_rmse(kv))),
        ]);
        let (bh, bk) = (hc.final_kbn[1], kv.final_kbn[1]);
        let (finding, ok) = damping_finding(s, i);
        let th = |v: &str| {
            if v.is_empty() {
                "not printed".to_string()
            } else {
                v.to_string()
            }
        };
        tb.push(vec![
            name.to_string(),
            sci(bh),
            th(thesis::B_HC[i]),
            sci(bk),
            th(thesis::B_KV[i]),
            finding,
            holds(ok),
        ]);
    }
    let mut tp = Table::new(
        "table_4_10_final_vs_optimal",
        "Fig. 4.10 — final estimates (mean of the last 5 s) against the optimal solution (the thesis plots these; it prints no values)",
        &["Model", "Filter", "K est", "K opt", "B est", "B opt", "n est", "n opt", "opt R²"],
    );
    for c in &s.cases {
        let o = c.optimal;
        let hc = c.model == Model::Hc;
        tp.push(vec![
            c.model.to_string(),
            thesis::FILTERS[c.filter].to_string(),
            fixed(c.final_kbn[0], 4),
            o.map_or("–".into(), |f| fixed(f.params.k, 4)),
            sci(c.final_kbn[1]),
            o.map_or("–".into(), |f| sci(f.params.b)),
            if hc {
                fixed(c.final_kbn[2], 3)
            } else {
                "–".into()
            },
            o.filter(|_| hc)
                .map_or("–".into(), |f| fixed(f.params.n, 3)),
            o.map_or("–".into(), |f| fixed(f.r2, 3)),
        ]);
    }
    vec![t43, t44, tb, tp]
}

/// The thesis's finding about the damping under filter `i`, and whether ours shows it.
fn damping_finding(s: &FilterStudy, i: usize) -> (String, Option<bool>) {
    let b = |m, f| s.final_b(m, f);
    let all = |f: &dyn Fn(Model) -> bool| Some(MODELS.iter().all(|&m| f(m)));
    match i {
        0 => ("B > 0 (HC and KV)".into(), all(&|m| b(m, 0) > 0.0)),
        1 | 2 => (
            format!(
                "B ≥ 0 and B_PVF ≥ B_VF at {} Hz (HC and KV)",
                if i == 1 { 5 } else { 2 }
            ),
            all(&|m| b(m, i) >= 0.0 && b(m, i) >= b(m, i + 2)),
        ),
        3 => (
            "B_VF < B_unfiltered (HC and KV)".into(),
            all(&|m| b(m, 3) < b(m, 0)),
        ),
        _ => (
            "B_VF < B_unfiltered and B < 0 (HC and KV)".into(),
            all(&|m| b(m, 4) < b(m, 0) && b(m, 4) < 0.0),
        ),
    }
}

/// The findings of §4.3.2, each checked against ours.
pub fn findings(s: &FilterStudy) -> Vec<Finding> {
    let b = |m, f| s.final_b(m, f);
    let mut out = Vec::new();
    for m in MODELS {
        out.push(Finding {
            claim: format!("{m}: filtering only ẋ and F at 2 Hz drives the damping negative"),
            thesis: format!(
                "B unfiltered {} → 2 Hz VF {}",
                if m == Model::Hc {
                    thesis::B_HC[0]
                } else {
                    thesis::B_KV[0]
                },
                if m == Model::Hc {
                    thesis::B_HC[4]
                } else {
                    thesis::B_KV[4]
                }
            ),
            ours: format!("B unfiltered {} → 2 Hz VF {}", sci(b(m, 0)), sci(b(m, 4))),
            reproduced: Some(b(m, 4) < b(m, 0) && b(m, 4) < 0.0),
        });
        out.push(Finding {
            claim: format!(
                "{m}: filtering x, ẋ and F alike keeps the damping non-negative (PVF ≥ VF)"
            ),
            thesis: "PVF coefficients \"no longer converge to a negative value\" (Fig. 4.8–4.9)"
                .into(),
            ours: format!(
                "B 5 Hz PVF {} vs VF {}; 2 Hz PVF {} vs VF {}",
                sci(b(m, 1)),
                sci(b(m, 3)),
                sci(b(m, 2)),
                sci(b(m, 4))
            ),
            reproduced: Some(
                b(m, 1) >= b(m, 3) && b(m, 2) >= b(m, 4) && b(m, 1) >= 0.0 && b(m, 2) >= 0.0,
            ),
        });
    }
    out.push(Finding {
        claim: "KV: a more aggressive PVF filter makes the damping converge higher".into(),
        thesis: "Fig. 4.8 (\"converges higher with a more aggressive filter\")".into(),
        ours: format!(
            "B_KV unfiltered {}, 5 Hz PVF {}, 2 Hz PVF {}",
            sci(b(Model::Kv, 0)),
            sci(b(Model::Kv, 1)),
            sci(b(Model::Kv, 2))
        ),
        reproduced: Some(b(Model::Kv, 2) > b(Model::Kv, 1) && b(Model::Kv, 1) > b(Model::Kv, 0)),
    });
    for m in MODELS {
        let v: Vec<f64> = (0..5).map(|i| s.case(m, i).estimation_rmse_n).collect();
        let (lo, hi) = (
            v.iter().copied().fold(f64::INFINITY, f64::min),
            v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        );
        let argmin = (0..5).min_by(|&a, &b| v[a].total_cmp(&v[b])).unwrap_or(0);
        let th: [&str; 5] = if m == Model::Hc {
            thesis::T4_3_HC
        } else {
            thesis::T4_3_KV
        };
        out.push(Finding {
            claim: format!("{m}: the estimation error varies little across the filter conditions (max/min < 1.5)"),
            thesis: format!(
                "Table 4.3: {} … {} N",
                th.iter().min().unwrap_or(&""),
                th.iter().max().unwrap_or(&"")
            ),
            ours: format!("{} … {} N (max/min {:.2})", fixed(lo, 3), fixed(hi, 3), hi / lo),
            reproduced: Some(hi / lo < 1.5),
        });
        out.push(Finding {
            claim: format!(
                "{m}: the estimation error is lowest with 2 Hz VF (the force smoothed most)"
            ),
            thesis: format!("Table 4.3: {} N at 2 Hz VF", th[4]),
            ours: format!("lowest {} N at {}", fixed(lo, 3), thesis::FILTERS[argmin]),
            reproduced: Some(argmin == 4),
        });
    }
    let hc_better = (0..5).all(|i| opt_rmse(s.case(Model::Hc, i)) < opt_rmse(s.case(Model::Kv, i)));
    out.push(Finding {
        claim: "the optimal HC solution fits the foam far better than the optimal KV one".into(),
        thesis: format!(
            "Table 4.4: HC {} vs KV {} N unfiltered",
            thesis::T4_4_HC[0],
            thesis::T4_4_KV[0]
        ),
        ours: format!(
            "HC {} vs KV {} N unfiltered",
            fixed(opt_rmse(s.case(Model::Hc, 0)), 3),
            fixed(opt_rmse(s.case(Model::Kv, 0)), 3)
        ),
        reproduced: Some(hc_better),
    });
    let k_lower = (0..5).all(|i| {
        let c = s.case(Model::Hc, i);
        c.optimal.is_some_and(|f| c.final_kbn[0] < f.params.k)
    });
    out.push(Finding {
        claim: "HC: the estimated stiffness stays below the optimal one (slow λ = 0.999, three parameters)".into(),
        thesis: "Fig. 4.10 (\"consistently lower than the optimal value\")".into(),
        ours: format!(
            "unfiltered K_est {} vs K_opt {}",
            fixed(s.case(Model::Hc, 0).final_kbn[0], 4),
            s.case(Model::Hc, 0)
                .optimal
                .map_or("–".into(), |f| fixed(f.params.k, 4))
        ),
        reproduced: Some(k_lower),
    });
    out
}

/// Fig. 4.6–4.9: K, B (and n) over time, one figure per model and filter family. Returns the
/// file names written.
pub fn write_figures(dir: &Path, s: &FilterStudy) -> Result<Vec<String>, ReportError> {
    const COLORS: [RGBColor; 3] = [
        RGBColor(0, 0, 0),
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
    ];
    let mut names = Vec::new();
    for (model, fig_vf, fig_pvf) in [(Model::Kv, "4.6", "4.8"), (Model::Hc, "4.7", "4.9")] {
        for (family, fig, idx) in [("vf", fig_vf, [0, 3, 4]), ("pvf", fig_pvf, [0, 1, 2])] {
            let name = format!("filter_{model}_{family}.svg");
            let units = if model == Model::Hc {
                ["K (N/mm^n)", "B (N·s/mm^(n+1))", "n (dimensionless)"]
            } else {
                ["K (N/mm)", "B (N·s/mm)", ""]
            };
            let mut panels = Vec::new();
            for (p, desc) in units.iter().enumerate().filter(|(_, d)| !d.is_empty()) {
                panels.push(Panel {
                    desc: desc.to_string(),
                    lines: idx
                        .iter()
                        .zip(COLORS)
                        .map(|(&i, color)| Line {
                            label: thesis::FILTERS[i].to_string(),
                            color,
                            points: thin(
                                &s.case(model, i)
                                    .trace
                                    .iter()
                                    .filter(|t| t.0 >= PLOT_FROM_S)
                                    .map(|t| (t.0, [t.1, t.2, t.3][p]))
                                    .collect::<Vec<_>>(),
                            ),
                        })
                        .collect(),
                });
            }
            let what = if family == "vf" {
                "ẋ and F filtered (VF)"
            } else {
                "x, ẋ and F filtered (PVF)"
            };
            plot_panels(
                &dir.join(&name),
                &format!(
                    "Fig. {fig} (simulated): {model} estimates, foam, {what}, from {PLOT_FROM_S} s"
                ),
                &panels,
            )?;
            names.push(name);
        }
    }
    Ok(names)
}

/// The CSV of every re-estimation's headline numbers at full precision.
pub fn raw_table(s: &FilterStudy) -> Table {
    let mut t = Table::new(
        "filter_study_raw",
        "Filter study, full precision",
        &[
            "model",
            "filter",
            "estimation_rmse_n",
            "optimal_rmse_n",
            "optimal_r2",
            "k_final",
            "b_final",
            "n_final",
        ],
    );
    for c in &s.cases {
        t.push(vec![
            c.model.to_string(),
            thesis::FILTERS[c.filter].to_string(),
            raw(c.estimation_rmse_n),
            raw(opt_rmse(c)),
            raw(c.optimal.map_or(f64::NAN, |f| f.r2)),
            raw(c.final_kbn[0]),
            raw(c.final_kbn[1]),
            raw(c.final_kbn[2]),
        ]);
    }
    t
}
