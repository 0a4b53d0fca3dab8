//! Study 2, thesis §5.1–5.2 (Tables 5.2–5.5, Fig. 5.13): the four feedback modes compared.
//!
//! The palpation operator (press into the foam to ≈ 2.9 N, palpate, retract; §5.1.1) in
//! `direct`, `spring`, `kv` and `hc`. The thesis adds no network delay: its only lag is the
//! robot's own response ("200–400 ms", §5.1.2), which the simulated robot has too; so 0 ms
//! one-way, and 300 ms one-way beside it. The thesis's conditions otherwise: λ = 0.995 static
//! (Table 5.1); in kv and hc x, ẋ and F filtered at 5 Hz at the slave and the master (§5.1.4);
//! in direct and spring the slave force filtered at 3 Hz at the master (§5.1.2–5.1.3, the
//! master's default). Its "three trials of varying length and teleoperation motion styles" are
//! three seeds here: the seed draws every stroke's amplitude (1–4 mm) and frequency (0.5–2 Hz).
//! All figures are over the palpation phase, as in the thesis.

use super::tables::{fixed, mean_pm, mean_std, raw, thesis, Table};
use super::{thin, Finding};
use crate::report::{plot_force_indentation, ForceIndentation, ReportError};
use crate::trial::{EnvChoice, TrialConfig, TrialOutput};
use std::path::Path;
use teleop_control::metrics::fit::optimal_solution;
use teleop_control::metrics::rmse;
use teleop_control::model::Model;
use teleop_control::record::Record;
use teleop_sim::operator::OperatorKind;
use teleop_wire::Mode;

/// The modes, in the thesis's order.
pub const MODES: [Mode; 4] = [Mode::Direct, Mode::Spring, Mode::Kv, Mode::Hc];
/// One-way delays, ms: the thesis's (robot lag only) and 300 ms.
pub const DELAYS_MS: [f64; 2] = [0.0, 300.0];
/// The static λ of Table 5.1.
pub const LAMBDA: f64 = 0.995;
/// The filter cut-off of §5.1.4–5.1.5 on x, ẋ, F at both stations, Hz.
pub const FILTER_HZ: f64 = 5.0;

/// The figures of one trial, over its palpation phase.
#[derive(Debug, Clone)]
pub struct ModeTrial {
    /// The mode.
    pub mode: Mode,
    /// One-way delay, ms.
    pub delay_ms: f64,
    /// The seed (the trial style).
    pub seed: u64,
    /// The palpation phase, s (None: the trial ended before palpation began).
    pub palpation_s: Option<(f64, f64)>,
    /// Prediction RMSE, N.
    pub prediction_rmse_palpation_n: f64,
    /// Estimation RMSE over the updates during palpation, N (kv, hc; NaN otherwise).
    pub estimation_rmse_n: f64,
    /// RMS slave speed during palpation, mm/s.
    pub rms_speed_mm_s: f64,
    /// Largest measured force during palpation, N.
    pub max_force_n: f64,
    /// Optimal-solution RMSE (N) and R² of the mode's model on the palpation samples (kv, hc).
    pub optimal: Option<(f64, f64)>,
    /// Whether every estimator update used the static λ asked for (kv, hc).
    pub lambda_static_honoured: Option<bool>,
    /// Force–indentation over the palpation phase (kept for seed 1 only).
    pub profile: Option<ForceIndentation>,
}

/// The model the slave estimates in `mode`, if the mode renders one.
pub fn model_of(mode: Mode) -> Option<Model> {
    match mode {
        Mode::Kv => Some(Model::Kv),
        Mode::Hc => Some(Model::Hc),
        _ => None,
    }
}

/// A trial at the thesis's conditions.
pub fn trial_config(
    mode: Mode,
    delay_ms: f64,
    seed: u64,
    duration_s: f64,
) -> Result<TrialConfig, String> {
    let mut c = TrialConfig::new(
        mode,
        delay_ms,
        EnvChoice::load("foam")?,
        OperatorKind::Palpation,
        seed,
    );
    c.duration_s = duration_s;
    c.slave.lambda_static = Some(LAMBDA);
    if model_of(mode).is_some() {
        c.slave.filter_hz = FILTER_HZ;
        c.master.filter_x_hz = Some(FILTER_HZ);
        c.master.filter_xdot_hz = Some(FILTER_HZ);
    }
    Ok(c)
}

/// The figures of a finished trial.
pub fn measure(cfg: &TrialConfig, out: &TrialOutput) -> ModeTrial {
    let r = &out.records;
    let (from, to) = out.palpation_s.unwrap_or((f64::NAN, f64::NAN));
    let inside = |t: f64| t >= from && t <= to;
    let slave = crate::trial::slave_records(out, from, to);
    let model = model_of(cfg.mode);
    let pred =
        crate::trial::prediction_over(out, (from, to), crate::trial::lab_scoring(cfg.delay_ms));
    let updates = || r.params.iter().filter(|p| p.updated && inside(p.time_s));
    let lambda = cfg.slave.lambda_static.unwrap_or(f64::NAN);
    let profile = (cfg.seed == 1).then(|| ForceIndentation {
        label: format!(
            "{}, {} ms one-way, foam, seed {}",
            cfg.mode, cfg.delay_ms, cfg.seed
        ),
        master: thin(
            &r.master
                .iter()
                .filter(|m| inside(m.time_s))
                .map(|m| (m.x_mm, m.force_n))
                .collect::<Vec<_>>(),
        ),
        slave: thin(
            &slave
                .iter()
                .map(|s| (s.x_mm, s.force_n))
                .collect::<Vec<_>>(),
        ),
    });
    ModeTrial {
        mode: cfg.mode,
        delay_ms: cfg.delay_ms,
        seed: cfg.seed,
        palpation_s: out.palpation_s,
        prediction_rmse_palpation_n: if slave.is_empty() {
            f64::NAN
        } else {
            pred.rmse_n
        },
        estimation_rmse_n: if model.is_some() {
            rmse(updates().map(|p| p.e_est_n))
        } else {
            f64::NAN
        },
        rms_speed_mm_s: rmse(slave.iter().map(|s| s.xdot_mm_s)),
        max_force_n: if slave.is_empty() {
            f64::NAN
        } else {
            slave.iter().map(|s| s.force_n).fold(0.0, f64::max)
        },
        optimal: model.and_then(|m| {
            let samples: Vec<_> = slave.iter().map(Record::sample).collect();
            optimal_solution(&samples, m).ok().map(|f| (f.rmse_n, f.r2))
        }),
        lambda_static_honoured: model.map(|_| updates().all(|p| p.lambda == lambda)),
        profile,
    }
}

/// The whole study: every (mode, delay, seed).
#[derive(Debug, Clone)]
pub struct ModesStudy {
    /// Seeds per condition.
    pub seeds: u64,
    /// Trials, in (mode, delay, seed) order.
    pub trials: Vec<ModeTrial>,
}

impl ModesStudy {
    /// The values of `f` over the seeds of (mode, delay).
    pub fn values(&self, mode: Mode, delay_ms: f64, f: impl Fn(&ModeTrial) -> f64) -> Vec<f64> {
        self.trials
            .iter()
            .filter(|t| t.mode == mode && t.delay_ms == delay_ms)
            .map(f)
            .collect()
    }

    /// Mean prediction RMSE of (mode, delay), N.
    pub fn mean_prediction(&self, mode: Mode, delay_ms: f64) -> f64 {
        mean_std(&self.values(mode, delay_ms, |t| t.prediction_rmse_palpation_n)).0
    }

    /// Whether the slave ran the static λ in every kv/hc trial (None: no such trial).
    pub fn lambda_static_honoured(&self) -> Option<bool> {
        let v: Vec<bool> = self
            .trials
            .iter()
            .filter_map(|t| t.lambda_static_honoured)
            .collect();
        (!v.is_empty()).then(|| v.iter().all(|&b| b))
    }
}

fn thesis_table(mode: Mode) -> (&'static str, thesis::ModeTable) {
    match mode {
        Mode::Direct => ("5.2", thesis::T5_2_DIRECT),
        Mode::Spring => ("5.3", thesis::T5_3_SPRING),
        Mode::Kv => ("5.4", thesis::T5_4_KV),
        _ => ("5.5", thesis::T5_5_HC),
    }
}

/// The mean of three thesis numbers, to one more decimal than they have.
fn thesis_mean(v: &[&str; 3]) -> String {
    let nums: Vec<f64> = v.iter().filter_map(|s| s.parse().ok()).collect();
    let digits = v[0].split('.').nth(1).map_or(0, str::len) + 1;
    fixed(nums.iter().sum::<f64>() / nums.len() as f64, digits)
}

/// Tables 5.2–5.5 (one per mode) and the Fig. 5.13 summary.
pub fn tables(s: &ModesStudy) -> Vec<Table> {
    let mut out = Vec::new();
    for mode in MODES {
        let (no, rows) = thesis_table(mode);
        let mut t = Table::new(
            &format!("table_{}_{}", no.replace('.', "_"), mode),
            &format!(
                "Table {no} — {mode} during palpation: thesis trials 1–3 beside ours (mean ± std over {} seed(s))",
                s.seeds
            ),
            &["Metric", "Thesis trial 1(*)", "Thesis trial 2", "Thesis trial 3", "Thesis mean", "Ours 0 ms", "Ours 300 ms"],
        );
        for (metric, th) in rows.iter() {
            let f: fn(&ModeTrial) -> f64 = match *metric {
                "Prediction RMSE (N)" => |t| t.prediction_rmse_palpation_n,
                "Estimation RMSE (N)" => |t| t.estimation_rmse_n,
                "RMS speed of motion (mm/s)" => |t| t.rms_speed_mm_s,
                "Max. environmental force (N)" => |t| t.max_force_n,
                "Optimal RMSE (N)" => |t| t.optimal.map_or(f64::NAN, |o| o.0),
                _ => |t| t.optimal.map_or(f64::NAN, |o| o.1),
            };
            let digits = if metric.contains("speed") {
                1
            } else if metric.contains("force") {
                2
            } else {
                3
            };
            t.push(vec![
                metric.to_string(),
                th[0].into(),
                th[1].into(),
                th[2].into(),
                thesis_mean(th),
                mean_pm(&s.values(mode, DELAYS_MS[0], f), digits),
                mean_pm(&s.values(mode, DELAYS_MS[1], f), digits),
            ]);
        }
        out.push(t);
    }
    let mut sum = Table::new(
        "table_5_13_prediction_summary",
        "Fig. 5.13 — mean prediction RMSE (N) per mode",
        &[
            "Mode",
            "Thesis (§5.2 text)",
            "Thesis (mean of its table)",
            "Ours 0 ms",
            "Ours 300 ms",
        ],
    );
    for (mode, (_, th)) in MODES.iter().zip(thesis::FIG5_13) {
        let (_, rows) = thesis_table(*mode);
        sum.push(vec![
            mode.to_string(),
            if th.is_empty() {
                "not printed".into()
            } else {
                th.into()
            },
            thesis_mean(&rows[0].1),
            mean_pm(
                &s.values(*mode, DELAYS_MS[0], |t| t.prediction_rmse_palpation_n),
                3,
            ),
            mean_pm(
                &s.values(*mode, DELAYS_MS[1], |t| t.prediction_rmse_palpation_n),
                3,
            ),
        ]);
    }
    out.push(sum);
    out
}

/// Every trial at full precision.
pub fn raw_table(s: &ModesStudy) -> Table {
    let mut t = Table::new(
        "modes_study_trials",
        "Modes study, every trial",
        &[
            "mode",
            "delay_ms",
            "seed",
            "palpation_from_s",
            "palpation_to_s",
            "prediction_rmse_palpation_n",
            "estimation_rmse_n",
            "rms_speed_mm_s",
            "max_force_n",
            "optimal_rmse_n",
            "optimal_r2",
        ],
    );
    for r in &s.trials {
        let (a, b) = r.palpation_s.unwrap_or((f64::NAN, f64::NAN));
        t.push(vec![
            r.mode.to_string(),
            raw(r.delay_ms),
            r.seed.to_string(),
            raw(a),
            raw(b),
            raw(r.prediction_rmse_palpation_n),
            raw(r.estimation_rmse_n),
            raw(r.rms_speed_mm_s),
            raw(r.max_force_n),
            raw(r.optimal.map_or(f64::NAN, |o| o.0)),
            raw(r.optimal.map_or(f64::NAN, |o| o.1)),
        ]);
    }
    t
}

/// The findings of §5.1–5.2, each checked against ours.
pub fn findings(s: &ModesStudy) -> Vec<Finding> {
    let mut out = Vec::new();
    for d in DELAYS_MS {
        let m = |mode| s.mean_prediction(mode, d);
        let (h, k, sp, di) = (m(Mode::Hc), m(Mode::Kv), m(Mode::Spring), m(Mode::Direct));
        out.push(Finding {
            claim: format!("prediction RMSE ranks hc < spring < direct ({d} ms one-way)"),
            thesis: "0.10 < 0.43 < 0.60 N (Fig. 5.13)".into(),
            ours: format!(
                "hc {} · spring {} · direct {} N",
                fixed(h, 3),
                fixed(sp, 3),
                fixed(di, 3)
            ),
            reproduced: Some(h < sp && sp < di),
        });
        out.push(Finding {
            claim: format!("hc gives the lowest prediction RMSE of the four modes ({d} ms)"),
            thesis: "hc 0.10 N; kv 0.356–0.628 N".into(),
            ours: format!("hc {} · kv {} N", fixed(h, 3), fixed(k, 3)),
            reproduced: Some(h < k && h < sp && h < di),
        });
    }
    let spread = |mode| {
        let v = s.values(mode, DELAYS_MS[0], |t| t.prediction_rmse_palpation_n);
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    };
    if s.seeds > 1 {
        let ((kl, kh), (hl, hh)) = (spread(Mode::Kv), spread(Mode::Hc));
        out.push(Finding {
            claim: "kv is inconsistent between trials, hc consistent (range of prediction RMSE over the trials, 0 ms)".into(),
            thesis: "kv 0.356–0.628 N, hc 0.076–0.115 N".into(),
            ours: format!("kv {}–{} N, hc {}–{} N", fixed(kl, 3), fixed(kh, 3), fixed(hl, 3), fixed(hh, 3)),
            reproduced: Some(kh - kl > hh - hl),
        });
    }
    for mode in [Mode::Kv, Mode::Hc] {
        let est = mean_std(&s.values(mode, DELAYS_MS[0], |t| t.estimation_rmse_n)).0;
        let opt =
            mean_std(&s.values(mode, DELAYS_MS[0], |t| t.optimal.map_or(f64::NAN, |o| o.0))).0;
        let (_, rows) = thesis_table(mode);
        out.push(Finding {
            claim: format!("{mode}: the online estimates beat the optimal solution (estimation RMSE < optimal RMSE, 0 ms)"),
            thesis: format!("estimation {} vs optimal {} N (means)", thesis_mean(&rows[1].1), thesis_mean(&rows[4].1)),
            ours: format!("estimation {} vs optimal {} N", fixed(est, 3), fixed(opt, 3)),
            reproduced: (est.is_finite() && opt.is_finite()).then_some(est < opt),
        });
    }
    let forces: Vec<f64> = s
        .trials
        .iter()
        .filter(|t| t.delay_ms == DELAYS_MS[0])
        .map(|t| t.max_force_n)
        .collect();
    let (lo, hi) = (
        forces.iter().copied().fold(f64::INFINITY, f64::min),
        forces.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    out.push(Finding {
        claim: "the operator keeps the peak force near 2.9 N in every mode (0 ms, the thesis's condition)".into(),
        thesis: "max environmental force 2.30–3.40 N (Tables 5.2–5.5)".into(),
        ours: format!("{}–{} N over the 0 ms trials", fixed(lo, 2), fixed(hi, 2)),
        reproduced: (lo.is_finite()).then_some(lo >= 2.0 && hi <= 3.6),
    });
    out
}

/// The file name of the Fig. 5.13 bar chart.
pub const FIG5_13_FILE: &str = "prediction_rmse_by_mode.svg";

/// Fig. 5.13: mean prediction RMSE per mode, the thesis's (mean of its three trials) beside
/// ours at 0 and 300 ms. Bars above the axis's 1 N cap are cut there and labelled.
pub fn plot_fig5_13(path: &Path, s: &ModesStudy) -> Result<(), ReportError> {
    use crate::report::plots::canvas::{
        caption_style, desc_style, draw_legend, label_style, render, LegendEntry, LEGEND_WIDTH,
        SIZE,
    };
    use plotters::prelude::*;
    const CAP_N: f64 = 1.0;
    let groups: Vec<[f64; 3]> = MODES
        .iter()
        .map(|&m| {
            let th: Vec<f64> = thesis_table(m).1[0]
                .1
                .iter()
                .filter_map(|v| v.parse().ok())
                .collect();
            [
                th.iter().sum::<f64>() / th.len() as f64,
                s.mean_prediction(m, DELAYS_MS[0]),
                s.mean_prediction(m, DELAYS_MS[1]),
            ]
        })
        .collect();
    let colors = [
        RGBColor(127, 127, 127),
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
    ];
    let labels = [
        "thesis (mean of 3 trials)",
        "ours, 0 ms one-way",
        "ours, 300 ms one-way",
    ];
    let top = groups
        .iter()
        .flatten()
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max)
        .min(CAP_N)
        * 1.15;
    let top = if top > 0.0 { top } else { 1.0 };
    render(path, SIZE, |root| {
        let (plot, side) = root.split_horizontally(SIZE.0 - LEGEND_WIDTH);
        let mut chart = ChartBuilder::on(&plot)
            .caption(
                "Fig. 5.13 (simulated): prediction RMSE per feedback mode, foam",
                caption_style(),
            )
            .margin(12)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(0f64..MODES.len() as f64, 0f64..top)?;
        let names: Vec<String> = MODES.iter().map(|m| m.to_string()).collect();
        let xf = |v: &f64| {
            let i = (v - 0.5).round();
            if (v - 0.5 - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < names.len() {
                names[i as usize].clone()
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(2 * MODES.len() + 1)
            .x_label_formatter(&xf)
            .y_label_formatter(&|v: &f64| format!("{v:.2}"))
            .x_desc("feedback mode")
            .y_desc("prediction RMSE (N)")
            .label_style(label_style())
            .axis_desc_style(desc_style())
            .light_line_style(RGBColor(238, 238, 238))
            .bold_line_style(RGBColor(210, 210, 210))
            .draw()?;
        for (g, vals) in groups.iter().enumerate() {
            for (k, &v) in vals.iter().enumerate() {
                if !v.is_finite() {
                    continue;
                }
                let x0 = g as f64 + 0.15 + 0.24 * k as f64;
                let h = v.min(CAP_N);
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(x0, 0.0), (x0 + 0.22, h)],
                    colors[k].filled(),
                )))?;
                chart.draw_series(std::iter::once(Text::new(
                    if v > CAP_N {
                        format!("{v:.2} ↑")
                    } else {
                        format!("{v:.2}")
                    },
                    (x0, h + 0.02 * top),
                    label_style(),
                )))?;
            }
        }
        let entries: Vec<LegendEntry> = labels
            .iter()
            .zip(colors)
            .map(|(l, c)| LegendEntry {
                label: l.to_string(),
                color: c,
                marker: false,
            })
            .collect();
        draw_legend(&side, 70, &entries)
    })
}

/// Fig. 5.2/5.5/5.8/5.11: force–indentation per mode and delay (seed 1), and Fig. 5.13.
/// Returns the file names.
pub fn write_figures(dir: &Path, s: &ModesStudy) -> Result<Vec<String>, ReportError> {
    plot_fig5_13(&dir.join(FIG5_13_FILE), s)?;
    let mut names = vec![FIG5_13_FILE.to_string()];
    for t in s.trials.iter().filter(|t| t.seed == 1) {
        if let Some(p) = &t.profile {
            let name = format!("force_indentation_{}_{}ms.svg", t.mode, t.delay_ms);
            plot_force_indentation(&dir.join(&name), p)?;
            names.push(name);
        }
    }
    Ok(names)
}

/// Whether the λ finding must be qualified: the text for thesis.md.
pub fn lambda_note(s: &ModesStudy) -> Option<String> {
    match s.lambda_static_honoured() {
        Some(false) => Some(format!(
            "The slave station did not apply the static λ = {LAMBDA} asked for (`SlaveConfig::lambda_static` is not yet used by `SlaveConfig::forgetting`): kv and hc ran with the adaptive λ (e_max 0.1 N, SF 10, λ_min 0.985) instead."
        )),
        _ => None,
    }
}
