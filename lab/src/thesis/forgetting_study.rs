//! Study 3, thesis §6.2 (Table 6.3, Fig. 6.14–6.15): adaptive against static forgetting.
//!
//! The palpation operator presses into the foam, palpates and retracts; the foam is swapped
//! for the simulated tissue (the `foam-to-tissue` preset, at 30 s) and the operator repeats the
//! protocol. hc mode, no network delay (the thesis adds none), Table 6.2's settings: slave x, ẋ,
//! F filtered at 10 Hz, master x, ẋ at 3 Hz, λ adaptive with SF 10, λ_min 0.985 and
//! e_max 0.1/0.2/0.3 N, or static λ 0.985/0.990/0.995. Per material: the estimation RMSE over
//! its contact, the prediction RMSE over its palpation, the peak of the 1 s moving RMSE at the
//! transition (the first 10 s of tissue contact, Fig. 6.11/6.18) and the spread (std) of K, B
//! and n over the last 10 s of its palpation (Fig. 6.22).

use super::tables::{fixed, mean_pm, mean_std, raw, sci, thesis, Table};
use super::{thin, Finding};
use crate::report::{plot_params, ParamsTrace, ReportError};
use crate::trial::{
    master_frame, slave_records_in, EnvChoice, ParamsRow, SlaveRow, TrialConfig, TrialOutput,
};
use std::path::Path;
use teleop_control::estimator::{Estimator, Sample};
use teleop_control::filter::FilterBank;
use teleop_control::forgetting::Forgetting;
use teleop_control::metrics::prediction::DEFAULT_WINDOW_S;
use teleop_control::metrics::rmse;
use teleop_control::model::Model;
use teleop_sim::environment::presets::FOAM_TO_TISSUE_AT_S;
use teleop_sim::operator::OperatorKind;
use teleop_wire::Mode;

/// The shortest trial that holds both materials, s.
pub const MIN_DURATION_S: f64 = 60.0;
/// The window of the parameter spread, s (Fig. 6.22: "the final 10 s").
pub const SPREAD_WINDOW_S: f64 = 10.0;
/// The moving RMSE window, s (Fig. 6.11, 6.18).
pub const MOVING_WINDOW_S: f64 = 1.0;
/// How long after first touching the tissue the transition peak is searched, s.
pub const TRANSITION_S: f64 = 10.0;
/// A stroke is a lift of at least this much, mm (palpation strokes lift 1–4 mm).
pub const STROKE_MM: f64 = 0.5;

/// A forgetting condition of Table 6.3.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Lambda {
    /// Eq. 6.7 with this e_max (N), SF 10, λ_min 0.985.
    Adaptive(f64),
    /// A static λ.
    Static(f64),
}

/// The six conditions, in Table 6.3's column order.
pub const CONDITIONS: [Lambda; 6] = [
    Lambda::Adaptive(0.1),
    Lambda::Adaptive(0.2),
    Lambda::Adaptive(0.3),
    Lambda::Static(0.985),
    Lambda::Static(0.990),
    Lambda::Static(0.995),
];

impl Lambda {
    /// The file-name tag: `emax_0.1`, `static_0.985`.
    pub fn tag(self) -> String {
        match self {
            Lambda::Adaptive(e) => format!("emax_{e}"),
            Lambda::Static(l) => format!("static_{l:.3}"),
        }
    }
}

/// The trial of one condition.
pub fn trial_config(cond: Lambda, seed: u64, duration_s: f64) -> Result<TrialConfig, String> {
    let mut c = TrialConfig::new(
        Mode::Hc,
        0.0,
        EnvChoice::load("foam-to-tissue")?,
        OperatorKind::Palpation,
        seed,
    );
    c.duration_s = duration_s.max(MIN_DURATION_S);
    c.slave.filter_hz = 10.0;
    c.slave.sf = 10.0;
    c.slave.lambda_min = 0.985;
    c.master.filter_x_hz = Some(3.0);
    c.master.filter_xdot_hz = Some(3.0);
    match cond {
        Lambda::Adaptive(e) => c.slave.e_max_n = e,
        Lambda::Static(l) => c.slave.lambda_static = Some(l),
    }
    Ok(c)
}

/// Where the estimates of a static condition came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// The slave station's own estimator during the closed-loop trial.
    Online,
    /// The slave station ignored the static λ; its slave record was re-estimated offline with
    /// the station's estimator settings and the static λ (prediction then not available).
    Offline,
}

/// The figures of one material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Contact with this material, s.
    pub contact_s: Option<(f64, f64)>,
    /// Palpation of this material, s.
    pub palpation_s: Option<(f64, f64)>,
    /// Estimation RMSE over the updates during contact, N.
    pub estimation_rmse_n: f64,
    /// Prediction RMSE over palpation, N.
    pub prediction_rmse_palpation_n: f64,
    /// std of K, B, n over the last 10 s of palpation.
    pub spread: [f64; 3],
    /// Mean λ over the updates during contact.
    pub mean_lambda: f64,
}

/// What one source of estimates shows in one trial.
#[derive(Debug, Clone)]
pub struct View {
    /// Where the estimates came from.
    pub source: Source,
    /// Foam, then tissue.
    pub materials: [Material; 2],
    /// Peak 1 s moving estimation RMSE in the first 10 s of tissue contact, N.
    pub estimation_peak_n: f64,
    /// Peak 1 s moving prediction RMSE in the first 10 s of tissue contact, N.
    pub prediction_peak_n: f64,
    /// The estimates over time (seed 1 only).
    pub trace: Option<ParamsTrace>,
}

/// One trial's figures, from the station's own estimates and from the offline re-estimate.
#[derive(Debug, Clone)]
pub struct ForgettingTrial {
    /// The condition.
    pub cond: Lambda,
    /// The seed.
    pub seed: u64,
    /// Whether the slave station ran the condition's λ (a static λ may be ignored).
    pub honoured: bool,
    /// The slave station's estimates in the closed loop.
    pub online: View,
    /// The slave record re-estimated offline with the station's settings and the condition's
    /// λ; its prediction RMSE is the closed loop's when the station honoured the λ, else NaN.
    pub offline: View,
}

/// Contact of each material: foam before the swap, tissue after.
fn contact_windows(slave: &[SlaveRow]) -> [Option<(f64, f64)>; 2] {
    let win = |f: &dyn Fn(f64) -> bool| {
        let mut it = slave
            .iter()
            .filter(|r| r.in_contact && f(r.time_s))
            .map(|r| r.time_s);
        let first = it.next()?;
        Some((first, it.last().unwrap_or(first)))
    };
    [
        win(&|t| t < FOAM_TO_TISSUE_AT_S),
        win(&|t| t >= FOAM_TO_TISSUE_AT_S),
    ]
}

/// Palpation within a contact window: from the end of the insertion (the deepest point before
/// the first lift of at least [`STROKE_MM`]) to the start of the retraction (the deepest point
/// after the last such lift).
pub fn palpation_window(slave: &[SlaveRow], contact: (f64, f64)) -> Option<(f64, f64)> {
    let rows: Vec<&SlaveRow> = slave
        .iter()
        .filter(|r| r.time_s >= contact.0 && r.time_s <= contact.1)
        .collect();
    let deepest_before_lift = |it: &mut dyn Iterator<Item = &&SlaveRow>| {
        let mut best: Option<&SlaveRow> = None;
        for r in it {
            match best {
                Some(b) if r.x_mm < b.x_mm - STROKE_MM => return Some(b.time_s),
                Some(b) if r.x_mm <= b.x_mm => {}
                _ => best = Some(r),
            }
        }
        None
    };
    let from = deepest_before_lift(&mut rows.iter())?;
    let to = deepest_before_lift(&mut rows.iter().rev())?;
    (from < to).then_some((from, to))
}

/// Peak RMSE over any [`MOVING_WINDOW_S`] window ending in `[from + 1 s, from + 10 s]`.
fn moving_peak(points: &[(f64, f64)], from: f64) -> f64 {
    let mut peak = f64::NAN;
    let mut lo = 0;
    let mut sum = 0.0;
    for (hi, &(t, e)) in points.iter().enumerate() {
        sum += e * e;
        while points[lo].0 <= t - MOVING_WINDOW_S {
            sum -= points[lo].1 * points[lo].1;
            lo += 1;
        }
        if t >= from + MOVING_WINDOW_S && t <= from + TRANSITION_S {
            let v = (sum.max(0.0) / (hi + 1 - lo) as f64).sqrt();
            if peak.is_nan() || v > peak {
                peak = v;
            }
        }
    }
    peak
}

/// The slave station's estimator, with the given λ policy, run offline over a slave record: its
/// coherent filter, its robust options, updates only while it is in contact.
pub fn offline_estimates(
    cfg: &TrialConfig,
    slave: &[SlaveRow],
    forgetting: Forgetting,
) -> Result<Vec<ParamsRow>, String> {
    let s = &cfg.slave;
    let mut bank = FilterBank::coherent(s.filter_hz, s.rate_hz).map_err(|e| e.to_string())?;
    let mut est =
        Estimator::new(s.estimator_config(Model::Hc, forgetting)).map_err(|e| e.to_string())?;
    let mut rows = Vec::new();
    for r in slave {
        let f = bank.filter(&Sample {
            x_mm: r.x_mm,
            xdot_mm_s: r.xdot_mm_s,
            force_n: r.force_n,
        });
        if r.in_contact {
            rows.push(ParamsRow::from_estimate(r.time_s, &est.step(&f)));
        }
    }
    Ok(rows)
}

/// The figures of a finished trial.
pub fn measure(
    cond: Lambda,
    cfg: &TrialConfig,
    out: &TrialOutput,
) -> Result<ForgettingTrial, String> {
    let r = &out.records;
    let (honoured, forgetting) = match cond {
        Lambda::Static(l) => (
            r.params.iter().filter(|p| p.updated).all(|p| p.lambda == l),
            Forgetting::fixed(l).map_err(|e| e.to_string())?,
        ),
        Lambda::Adaptive(_) => (true, cfg.slave.forgetting().map_err(|e| e.to_string())?),
    };
    let online = view(Source::Online, &r.params, cfg, out, honoured);
    let offline_params = offline_estimates(cfg, &r.slave, forgetting)?;
    let mut offline = view(Source::Offline, &offline_params, cfg, out, false);
    if honoured {
        for (m, o) in offline.materials.iter_mut().zip(&online.materials) {
            m.prediction_rmse_palpation_n = o.prediction_rmse_palpation_n;
        }
        offline.prediction_peak_n = online.prediction_peak_n;
    }
    Ok(ForgettingTrial {
        cond,
        seed: cfg.seed,
        honoured,
        online,
        offline,
    })
}

fn view(
    source: Source,
    params: &[ParamsRow],
    cfg: &TrialConfig,
    out: &TrialOutput,
    with_prediction: bool,
) -> View {
    let r = &out.records;
    let master = master_frame(&r.master);
    let slave_in = |w: (f64, f64)| slave_records_in(&r.slave, w);
    let contacts = contact_windows(&r.slave);
    let material = |c: Option<(f64, f64)>| -> Material {
        let Some(c) = c else {
            return Material {
                contact_s: None,
                palpation_s: None,
                estimation_rmse_n: f64::NAN,
                prediction_rmse_palpation_n: f64::NAN,
                spread: [f64::NAN; 3],
                mean_lambda: f64::NAN,
            };
        };
        let palp = palpation_window(&r.slave, c);
        let upd = || {
            params
                .iter()
                .filter(|p| p.updated && p.time_s >= c.0 && p.time_s <= c.1)
        };
        let pred = match palp {
            Some(w) if with_prediction => {
                master
                    .prediction_error(&slave_in(w), w.0, DEFAULT_WINDOW_S)
                    .rmse_n
            }
            _ => f64::NAN,
        };
        let spread = palp.map_or([f64::NAN; 3], |w| {
            let tail: Vec<&ParamsRow> = params
                .iter()
                .filter(|p| p.time_s >= w.1 - SPREAD_WINDOW_S && p.time_s <= w.1)
                .collect();
            let sd = |f: fn(&ParamsRow) -> f64| {
                super::tables::std_dev(&tail.iter().map(|p| f(p)).collect::<Vec<_>>())
            };
            [sd(|p| p.k), sd(|p| p.b), sd(|p| p.n)]
        });
        let lambdas: Vec<f64> = upd().map(|p| p.lambda).collect();
        Material {
            contact_s: Some(c),
            palpation_s: palp,
            estimation_rmse_n: rmse(upd().map(|p| p.e_est_n)),
            prediction_rmse_palpation_n: pred,
            spread,
            mean_lambda: mean_std(&lambdas).0,
        }
    };
    let materials = [material(contacts[0]), material(contacts[1])];
    let (estimation_peak_n, prediction_peak_n) = match contacts[1] {
        Some(c) => {
            let est: Vec<(f64, f64)> = params
                .iter()
                .filter(|p| p.updated && p.time_s >= c.0 && p.time_s <= c.1)
                .map(|p| (p.time_s, p.e_est_n))
                .collect();
            let pred = if with_prediction {
                let pe = master.prediction_error(&slave_in(c), c.0, DEFAULT_WINDOW_S);
                let pts: Vec<(f64, f64)> = pe
                    .points
                    .iter()
                    .filter(|p| p.k_m.is_some())
                    .map(|p| (p.time_s, p.e_pred_n))
                    .collect();
                moving_peak(&pts, c.0)
            } else {
                f64::NAN
            };
            (moving_peak(&est, c.0), pred)
        }
        None => (f64::NAN, f64::NAN),
    };
    let trace = (cfg.seed == 1).then(|| {
        let idx: Vec<(f64, f64)> = (0..params.len()).map(|i| (i as f64, 0.0)).collect();
        let pick: Vec<&ParamsRow> = thin(&idx)
            .iter()
            .map(|&(i, _)| &params[i as usize])
            .collect();
        ParamsTrace {
            t_s: pick.iter().map(|p| p.time_s).collect(),
            k: pick.iter().map(|p| p.k).collect(),
            b: pick.iter().map(|p| p.b).collect(),
            n: pick.iter().map(|p| p.n).collect(),
            lambda: pick.iter().map(|p| p.lambda).collect(),
        }
    });
    View {
        source,
        materials,
        estimation_peak_n,
        prediction_peak_n,
        trace,
    }
}

/// The whole study.
#[derive(Debug, Clone)]
pub struct ForgettingStudy {
    /// Seeds per condition.
    pub seeds: u64,
    /// Trials, condition-major.
    pub trials: Vec<ForgettingTrial>,
}

impl ForgettingStudy {
    /// Whether the slave station ignored a static λ in any trial. Then every condition is
    /// reported from the offline re-estimates, so that all six are estimated alike.
    pub fn offline(&self) -> bool {
        self.trials.iter().any(|t| !t.honoured)
    }

    /// The view the tables use: offline for all when [`Self::offline`], else the station's.
    pub fn view<'a>(&self, t: &'a ForgettingTrial) -> &'a View {
        if self.offline() {
            &t.offline
        } else {
            &t.online
        }
    }

    /// The values of `f` over the seeds of condition `i`.
    pub fn values(&self, i: usize, f: impl Fn(&View) -> f64) -> Vec<f64> {
        self.trials
            .iter()
            .filter(|t| t.cond == CONDITIONS[i])
            .map(|t| f(self.view(t)))
            .collect()
    }

    /// The mean of `f` over the seeds of condition `i`.
    pub fn mean(&self, i: usize, f: impl Fn(&View) -> f64) -> f64 {
        mean_std(&self.values(i, f)).0
    }
}

/// Table 6.3 (estimation, prediction) and the parameter spread of Fig. 6.22.
pub fn tables(s: &ForgettingStudy) -> Vec<Table> {
    type Get = fn(&View) -> f64;
    let blocks: [(&str, &str, usize, [Get; 3]); 2] = [
        (
            "table_6_3_estimation_rmse",
            "Table 6.3 (top) — estimation RMSE (N)",
            0,
            [
                |t| t.materials[0].estimation_rmse_n,
                |t| t.estimation_peak_n,
                |t| t.materials[1].estimation_rmse_n,
            ],
        ),
        (
            "table_6_3_prediction_rmse",
            "Table 6.3 (bottom) — prediction RMSE (N)",
            3,
            [
                |t| t.materials[0].prediction_rmse_palpation_n,
                |t| t.prediction_peak_n,
                |t| t.materials[1].prediction_rmse_palpation_n,
            ],
        ),
    ];
    let mut out = Vec::new();
    for (stem, caption, row0, gets) in blocks {
        let mut t = Table::new(
            stem,
            &format!(
                "{caption}, mean ± std over {} seed(s); “transition” is the peak 1 s moving RMSE",
                s.seeds
            ),
            &[
                "Condition",
                "Foam ours",
                "Foam thesis",
                "Transition ours",
                "Transition thesis",
                "Tissue ours",
                "Tissue thesis",
                "Estimates",
            ],
        );
        for (i, name) in thesis::FORGETTING.iter().enumerate() {
            let honoured = s
                .trials
                .iter()
                .filter(|t| t.cond == CONDITIONS[i])
                .all(|t| t.honoured);
            let src = match (s.offline(), honoured) {
                (false, _) => "slave station",
                (true, true) => "offline (prediction: closed loop)",
                (true, false) => "offline (λ not applied by the slave)",
            };
            let mut row = vec![name.to_string()];
            for (j, g) in gets.iter().enumerate() {
                row.push(mean_pm(&s.values(i, g), 3));
                row.push(thesis::T6_3[row0 + j].2[i].to_string());
            }
            row.push(src.into());
            t.push(row);
        }
        out.push(t);
    }
    let mut sp = Table::new(
        "table_6_22_parameter_spread",
        "Fig. 6.22 — spread (std) of the estimates over the last 10 s of each material's palpation (the thesis plots these; it prints no values)",
        &["Condition", "Material", "std K (N/mm^n)", "std B (N·s/mm^(n+1))", "std n", "mean λ in contact"],
    );
    for (i, name) in thesis::FORGETTING.iter().enumerate() {
        for (m, mat) in ["foam", "tissue"].iter().enumerate() {
            sp.push(vec![
                name.to_string(),
                mat.to_string(),
                sci(s.mean(i, |t| t.materials[m].spread[0])),
                sci(s.mean(i, |t| t.materials[m].spread[1])),
                sci(s.mean(i, |t| t.materials[m].spread[2])),
                fixed(s.mean(i, |t| t.materials[m].mean_lambda), 4),
            ]);
        }
    }
    out.push(sp);
    out
}

/// Every trial at full precision.
pub fn raw_table(s: &ForgettingStudy) -> Table {
    let mut t = Table::new(
        "forgetting_study_trials",
        "Forgetting study, every trial",
        &[
            "condition",
            "seed",
            "source",
            "material",
            "contact_from_s",
            "contact_to_s",
            "palpation_from_s",
            "palpation_to_s",
            "estimation_rmse_n",
            "prediction_rmse_palpation_n",
            "std_k",
            "std_b",
            "std_n",
            "mean_lambda",
            "estimation_peak_n",
            "prediction_peak_n",
        ],
    );
    for (r, v) in s
        .trials
        .iter()
        .flat_map(|r| [(r, &r.online), (r, &r.offline)])
    {
        for (m, mat) in v.materials.iter().enumerate() {
            let (ca, cb) = mat.contact_s.unwrap_or((f64::NAN, f64::NAN));
            let (pa, pb) = mat.palpation_s.unwrap_or((f64::NAN, f64::NAN));
            t.push(vec![
                r.cond.tag(),
                r.seed.to_string(),
                format!("{:?}", v.source).to_lowercase(),
                ["foam", "tissue"][m].to_string(),
                raw(ca),
                raw(cb),
                raw(pa),
                raw(pb),
                raw(mat.estimation_rmse_n),
                raw(mat.prediction_rmse_palpation_n),
                raw(mat.spread[0]),
                raw(mat.spread[1]),
                raw(mat.spread[2]),
                raw(mat.mean_lambda),
                raw(v.estimation_peak_n),
                raw(v.prediction_peak_n),
            ]);
        }
    }
    t
}

/// The findings of §6.2.2, each checked against ours.
pub fn findings(s: &ForgettingStudy) -> Vec<Finding> {
    let est = |i: usize, m: usize| s.mean(i, |t| t.materials[m].estimation_rmse_n);
    let pred = |i: usize, m: usize| s.mean(i, |t| t.materials[m].prediction_rmse_palpation_n);
    let spread = |i: usize, m: usize, p: usize| s.mean(i, |t| t.materials[m].spread[p]);
    let mut out = Vec::new();
    let argmin = |f: &dyn Fn(usize) -> f64| {
        (0..6)
            .filter(|&i| f(i).is_finite())
            .min_by(|&a, &b| f(a).total_cmp(&f(b)))
    };
    for (m, mat) in ["foam", "tissue"].iter().enumerate() {
        let best = argmin(&|i| est(i, m));
        out.push(Finding {
            claim: format!("{mat}: static λ 0.985 gives the lowest estimation RMSE of the six"),
            thesis: format!(
                "{} N (Table 6.3)",
                thesis::T6_3[if m == 0 { 0 } else { 2 }].2[3]
            ),
            ours: format!(
                "static 0.985 {} N; lowest: {}",
                fixed(est(3, m), 3),
                best.map_or("–".to_string(), |b| format!(
                    "{} ({} N)",
                    thesis::FORGETTING[b],
                    fixed(est(b, m), 3)
                ))
            ),
            reproduced: best.map(|b| b == 3),
        });
        out.push(Finding {
            claim: format!("{mat}: adaptive λ — estimation RMSE grows with e_max"),
            thesis: {
                let r = thesis::T6_3[if m == 0 { 0 } else { 2 }].2;
                format!("{} < {} < {} N", r[0], r[1], r[2])
            },
            ours: format!(
                "{} · {} · {} N",
                fixed(est(0, m), 3),
                fixed(est(1, m), 3),
                fixed(est(2, m), 3)
            ),
            reproduced: Some(est(0, m) < est(1, m) && est(1, m) < est(2, m)),
        });
        out.push(Finding {
            claim: format!("{mat}: adaptive λ — prediction RMSE grows with e_max"),
            thesis: {
                let r = thesis::T6_3[if m == 0 { 3 } else { 5 }].2;
                format!("{} < {} < {} N", r[0], r[1], r[2])
            },
            ours: format!(
                "{} · {} · {} N",
                fixed(pred(0, m), 3),
                fixed(pred(1, m), 3),
                fixed(pred(2, m), 3)
            ),
            reproduced: Some(pred(0, m) < pred(1, m) && pred(1, m) < pred(2, m)),
        });
        let more = (0..3).all(|p| spread(3, m, p) > spread(0, m, p));
        out.push(Finding {
            claim: format!("{mat}: static λ 0.985 varies the parameters more than adaptive e_max 0.1 (last 10 s)"),
            thesis: "Fig. 6.22 (\"considerably more variation … static\")".into(),
            ours: format!(
                "std K {} vs {}, B {} vs {}, n {} vs {}",
                sci(spread(3, m, 0)),
                sci(spread(0, m, 0)),
                sci(spread(3, m, 1)),
                sci(spread(0, m, 1)),
                sci(spread(3, m, 2)),
                sci(spread(0, m, 2))
            ),
            reproduced: (0..3).all(|p| spread(3, m, p).is_finite() && spread(0, m, p).is_finite()).then_some(more),
        });
    }
    let ml = |i: usize| s.mean(i, |t| t.materials[0].mean_lambda);
    out.push(Finding {
        claim: "a smaller e_max pushes λ lower more often (mean λ in the foam)".into(),
        thesis: "Fig. 6.15".into(),
        ours: format!(
            "e_max 0.1: {} · 0.2: {} · 0.3: {}",
            fixed(ml(0), 4),
            fixed(ml(1), 4),
            fixed(ml(2), 4)
        ),
        reproduced: Some(ml(0) < ml(1) && ml(1) < ml(2)),
    });
    out
}

/// Fig. 6.14/6.15: K, B, n and λ over time for e_max 0.1 and static 0.985 (seed 1).
pub fn write_figures(dir: &Path, s: &ForgettingStudy) -> Result<Vec<String>, ReportError> {
    let mut names = Vec::new();
    for cond in [Lambda::Adaptive(0.1), Lambda::Static(0.985)] {
        if let Some(t) = s.trials.iter().find(|t| t.cond == cond && t.seed == 1) {
            // The station's own estimates wherever it ran the condition's λ.
            let v = if t.honoured { &t.online } else { &t.offline };
            if let Some(trace) = &v.trace {
                let name = format!("forgetting_params_{}.svg", cond.tag());
                let what = match cond {
                    Lambda::Adaptive(e) => format!("adaptive λ, e_max {e} N"),
                    Lambda::Static(l) => format!(
                        "static λ {l}{}",
                        if v.source == Source::Offline {
                            " (offline re-estimate)"
                        } else {
                            ""
                        }
                    ),
                };
                plot_params(
                    &dir.join(&name),
                    trace,
                    &format!("Fig. 6.14/6.15 (simulated): hc estimates, foam → tissue at {FOAM_TO_TISSUE_AT_S} s, {what}"),
                )?;
                names.push(name);
            }
        }
    }
    Ok(names)
}

/// The note for thesis.md when the static conditions were re-estimated offline.
pub fn offline_note(s: &ForgettingStudy) -> Option<String> {
    s.offline().then(|| {
        "The slave station did not apply the static λ asked for (`SlaveConfig::lambda_static` is not yet used by `SlaveConfig::forgetting`). So that all six conditions are estimated alike, the estimation figures of *every* condition below come from re-estimating each trial's slave record offline with the station's own estimator settings (10 Hz coherent filter, covariance bound, passivity projection, eq. 2.22a gate, updates only while in contact) and the condition's λ; x is then measured from the true surface, not the detected one, which makes the estimation error smaller than the station's own (its figures are in forgetting_study_trials.csv, source `online`). Prediction needs the closed loop: the adaptive conditions show the closed-loop prediction RMSE; the static ones are not available (–).".to_string()
    })
}
