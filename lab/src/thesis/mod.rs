//! # `teleop-lab thesis`: the thesis's comparisons, reproduced in simulation
//!
//! Three studies, each beside the thesis's own numbers:
//!
//! - [`filter_study`]: §4.3, Tables 4.3–4.4, Fig. 4.6–4.10 — filtering and the estimates;
//! - [`modes_study`]: §5.1–5.2, Tables 5.2–5.5, Fig. 5.13 — direct, spring, kv and hc;
//! - [`forgetting_study`]: §6.2, Table 6.3, Fig. 6.14–6.15 — adaptive against static λ.
//!
//! [`run`] runs every trial (in parallel, results in a fixed order, so the output is
//! deterministic), [`render`] writes `thesis.md`, and [`write_outputs`] writes it with every
//! table as CSV and the SVG figures. The thesis's numbers live in [`tables::thesis`].

pub mod cli;
pub mod filter_study;
pub mod forgetting_study;
pub mod modes_study;
pub mod tables;

use crate::report::plots::canvas::{
    axis_range, caption_style, draw_legend, draw_no_data, extent, panel_chart,
    render as render_svg, segments, LegendEntry, LEGEND_WIDTH,
};
use crate::report::{Progress, ReportError};
use crate::trial::TrialConfig;
use filter_study::FilterStudy;
use forgetting_study::{ForgettingStudy, ForgettingTrial, Lambda};
use modes_study::{ModeTrial, ModesStudy};
use plotters::prelude::*;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use tables::Table;

/// The report's file name.
pub const REPORT_FILE: &str = "thesis.md";
/// The most samples a plotted series keeps.
pub const MAX_POINTS: usize = 4000;

/// One of the thesis's findings and whether the simulation shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct Finding {
    /// What the thesis found.
    pub claim: String,
    /// The thesis's figures for it.
    pub thesis: String,
    /// Ours.
    pub ours: String,
    /// Whether ours shows it (None: not measurable here).
    pub reproduced: Option<bool>,
}

/// The settings of a thesis run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Seeds 1..=seeds per condition of the modes and forgetting studies.
    pub seeds: u64,
    /// Trial length, s.
    pub duration_s: f64,
}

/// Everything the studies found.
#[derive(Debug, Clone)]
pub struct ThesisReport {
    /// The settings.
    pub settings: Settings,
    /// Study 1.
    pub filter: FilterStudy,
    /// Study 2.
    pub modes: ModesStudy,
    /// Study 3.
    pub forgetting: ForgettingStudy,
}

/// One trial to run and what to keep of it.
#[derive(Debug, Clone)]
enum Job {
    Filter(TrialConfig),
    Mode(TrialConfig),
    Forgetting(Lambda, TrialConfig),
}

enum Done {
    Filter(Box<FilterStudy>),
    Mode(Box<ModeTrial>),
    Forgetting(Box<ForgettingTrial>),
}

impl Job {
    fn label(&self) -> String {
        match self {
            Job::Filter(_) => "filter study: sine trial".into(),
            Job::Mode(c) => format!("modes: {} {} ms seed {}", c.mode, c.delay_ms, c.seed),
            Job::Forgetting(l, c) => format!("forgetting: {} seed {}", l.tag(), c.seed),
        }
    }

    fn run(&self) -> Result<Done, String> {
        match self {
            Job::Filter(c) => {
                let out = crate::trial::run(c)?;
                Ok(Done::Filter(Box::new(filter_study::analyse(
                    &out.records.slave,
                    c.slave.rate_hz,
                )?)))
            }
            Job::Mode(c) => {
                let out = crate::trial::run(c)?;
                Ok(Done::Mode(Box::new(modes_study::measure(c, &out))))
            }
            Job::Forgetting(l, c) => {
                let out = crate::trial::run(c)?;
                Ok(Done::Forgetting(Box::new(forgetting_study::measure(
                    *l, c, &out,
                )?)))
            }
        }
    }
}

fn jobs(s: &Settings) -> Result<Vec<Job>, String> {
    let mut jobs = vec![Job::Filter(filter_study::trial_config(s.duration_s)?)];
    for mode in modes_study::MODES {
        for d in modes_study::DELAYS_MS {
            for seed in 1..=s.seeds {
                jobs.push(Job::Mode(modes_study::trial_config(
                    mode,
                    d,
                    seed,
                    s.duration_s,
                )?));
            }
        }
    }
    for l in forgetting_study::CONDITIONS {
        for seed in 1..=s.seeds {
            jobs.push(Job::Forgetting(
                l,
                forgetting_study::trial_config(l, seed, s.duration_s)?,
            ));
        }
    }
    Ok(jobs)
}

/// The number of trials [`run`] runs.
pub fn trial_count(s: &Settings) -> u64 {
    1 + (modes_study::MODES.len() * modes_study::DELAYS_MS.len()) as u64 * s.seeds
        + forgetting_study::CONDITIONS.len() as u64 * s.seeds
}

/// Runs every trial of the three studies on all cores, counting them on `progress`.
pub fn run(s: &Settings, progress: &Progress) -> Result<ThesisReport, String> {
    let jobs = jobs(s)?;
    let results: Mutex<Vec<Option<Result<Done, String>>>> =
        Mutex::new((0..jobs.len()).map(|_| None).collect());
    let next = AtomicUsize::new(0);
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(jobs.len());
    std::thread::scope(|sc| {
        for _ in 0..workers {
            sc.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(job) = jobs.get(i) else { break };
                progress.set_message(job.label());
                let r = job.run().map_err(|e| format!("{}: {e}", job.label()));
                results.lock().unwrap_or_else(|e| e.into_inner())[i] = Some(r);
                progress.inc();
            });
        }
    });
    let mut filter = None;
    let mut modes = Vec::new();
    let mut forgetting = Vec::new();
    for r in results.into_inner().unwrap_or_else(|e| e.into_inner()) {
        match r.ok_or("a trial did not run")?? {
            Done::Filter(f) => filter = Some(*f),
            Done::Mode(m) => modes.push(*m),
            Done::Forgetting(f) => forgetting.push(*f),
        }
    }
    Ok(ThesisReport {
        settings: *s,
        filter: filter.ok_or("the filter study did not run")?,
        modes: ModesStudy {
            seeds: s.seeds,
            trials: modes,
        },
        forgetting: ForgettingStudy {
            seeds: s.seeds,
            trials: forgetting,
        },
    })
}

/// Every table of the report, in order: (study number, table).
pub fn all_tables(r: &ThesisReport) -> Vec<(u8, Table)> {
    let mut v: Vec<(u8, Table)> = Vec::new();
    v.extend(filter_study::tables(&r.filter).into_iter().map(|t| (1, t)));
    v.push((1, filter_study::raw_table(&r.filter)));
    v.extend(modes_study::tables(&r.modes).into_iter().map(|t| (2, t)));
    v.push((2, modes_study::raw_table(&r.modes)));
    v.extend(
        forgetting_study::tables(&r.forgetting)
            .into_iter()
            .map(|t| (3, t)),
    );
    v.push((3, forgetting_study::raw_table(&r.forgetting)));
    v
}

fn findings_md(f: &[Finding]) -> String {
    let mut t = Table::new(
        "",
        "Findings",
        &["Thesis finding", "Thesis", "Ours", "Reproduced"],
    );
    for x in f {
        t.push(vec![
            x.claim.clone(),
            x.thesis.clone(),
            x.ours.clone(),
            tables::holds(x.reproduced),
        ]);
    }
    let yes = f.iter().filter(|x| x.reproduced == Some(true)).count();
    let no = f.iter().filter(|x| x.reproduced == Some(false)).count();
    format!(
        "{}\n**In short:** {yes} of {} findings reproduced, {no} not{}.\n",
        t.to_markdown(),
        f.len(),
        if no > 0 {
            format!(
                " ({})",
                f.iter()
                    .filter(|x| x.reproduced == Some(false))
                    .map(|x| x.claim.as_str())
                    .collect::<Vec<_>>()
                    .join("; ")
            )
        } else {
            String::new()
        }
    )
}

fn tables_md(r: &ThesisReport, study: u8) -> String {
    all_tables(r)
        .into_iter()
        .filter(|(s, t)| *s == study && !t.stem.ends_with("_raw") && !t.stem.ends_with("_trials"))
        .map(|(_, t)| format!("{}\nCSV: [{1}.csv]({1}.csv)\n", t.to_markdown(), t.stem))
        .collect::<Vec<_>>()
        .join("\n")
}

fn figures_md(names: &[String]) -> String {
    names.iter().map(|n| format!("- [{n}]({n})\n")).collect()
}

/// The figure files of each study (the names [`write_outputs`] gives them).
#[derive(Debug, Clone, Default)]
pub struct Figures {
    /// Study 1.
    pub filter: Vec<String>,
    /// Study 2.
    pub modes: Vec<String>,
    /// Study 3.
    pub forgetting: Vec<String>,
}

/// `thesis.md`: intro, tables, figures and findings per study. The same report gives the same
/// text.
pub fn render(r: &ThesisReport, figs: &Figures) -> String {
    let s = &r.settings;
    let f = &r.filter;
    let mut md = String::new();
    md += "# The thesis's comparisons, reproduced in simulation\n\n";
    md += &format!(
        "Made by `teleop-lab thesis --seeds {} --duration-s {}`. Every trial runs the real master and slave station cores in virtual time against the simulated Phantom Omni, robot, force sensor and material (docs/ARCHITECTURE.md); the thesis's numbers are quoted verbatim from its text. “–” marks a value that could not be measured; “not printed” a value the thesis only plots. Seeds 1–{} stand for the thesis's trials.\n\n",
        s.seeds, s.duration_s, s.seeds
    );
    md += "## 1. Filter study (§4.3, Tables 4.3–4.4, Fig. 4.6–4.10)\n\n";
    md += &format!(
        "**The thesis** drove the slave along the eq. 4.11 sine in a polyurethane foam, without force feedback, and estimated Hunt-Crossley and Kelvin-Voigt parameters with EWRLS (λ = 0.999, Table 4.2) from the slave's x, ẋ and F — unfiltered, or through a first-order Butterworth at 5 or 2 Hz on all three signals (PVF) or on ẋ and F only (VF). Filtering ẋ and F but not x delays them against x; the estimator blames the damping, which goes negative.\n\n**We simulate** one {:.0} s sine trial in the `foam` preset (hc mode, 0 ms; {} samples at 200 Hz, x {:.2}…{:.2} mm, F up to {:.2} N) and re-estimate its slave record offline with the reference estimator of docs/ESTIMATION.md under the same five filter conditions, for both models; the optimal solution is fitted to the same filtered samples. **Where it differs:** the foam is a model (Hunt-Crossley law plus an air-expulsion state), so its force noise is the simulated sensor's (quantised at 0.0625 N) rather than the real foam's; the robot's own lag shrinks the commanded sine as the real robot's did; and the `foam` preset softens as palpation expels its air (§5.1.2), so one optimal parameter set fits the whole record worse than the thesis's foam (our optimal RMSE exceeds our estimation RMSE, the reverse of Tables 4.3–4.4).\n\n",
        f.duration_s, f.samples, f.x_range_mm.0, f.x_range_mm.1, f.max_force_n
    );
    md += &tables_md(r, 1);
    md += "\nFigures (estimates over time per filter condition):\n\n";
    md += &figures_md(&figs.filter);
    md += "\n";
    md += &findings_md(&filter_study::findings(f));
    md += "\n## 2. Feedback modes (§5.1–5.2, Tables 5.2–5.5, Fig. 5.13)\n\n";
    md += &format!(
        "**The thesis** pressed the slave into the foam to about 2.9 N through the master, palpated for several tens of seconds and retracted, in three trials of different length and motion style per mode: direct force feedback, the spring adaptor, and the Kelvin-Voigt and Hunt-Crossley virtual environments (λ = 0.995; x, ẋ, F at 5 Hz in kv and hc; the slave force at 3 Hz in direct and spring). It added no network delay: the master–slave lag was the robot's own (“200–400 ms”, §5.1.2). All figures are over palpation.\n\n**We simulate** the palpation operator on the `foam` preset in each mode at 0 ms one-way (the simulated robot's lag only, as in the thesis) and at 300 ms, with seeds 1–{} as the trials (the seed draws every stroke's amplitude, 1–4 mm, and frequency, 0.5–2 Hz), {} s per trial. **Where it differs:** the three thesis trials differ in style in ways the text only sketches (trial 1: shorter, faster strokes); a seed changes the strokes but not the operator's style, because the trial harness builds `OperatorParams::default()` — per-trial stroke ranges would need a `TrialConfig` field passed to `Operator::new` in `lab/src/trial/harness.rs`. The thesis's Table 5.5 reports the *mean* speed, the others the RMS speed; we report the RMS speed throughout.\n\n",
        s.seeds, s.duration_s
    );
    if let Some(n) = modes_study::lambda_note(&r.modes) {
        md += &format!("**Note:** {n}\n\n");
    }
    md += &tables_md(r, 2);
    md += "\nFigures (the Fig. 5.13 bar chart, then force–indentation over palpation, master predicted vs slave measured, seed 1; thesis Fig. 5.2, 5.5, 5.8, 5.11):\n\n";
    md += &figures_md(&figs.modes);
    md += "\n";
    md += &findings_md(&modes_study::findings(&r.modes));
    md += "\n## 3. Adaptive against static forgetting (§6.2, Table 6.3, Fig. 6.14–6.15)\n\n";
    md += &format!(
        "**The thesis** palpated the foam, swapped it for a simulated tissue (TSC-10) and palpated again, in hc with the adaptive forgetting factor of eq. 6.7 (SF 10, λ_min 0.985, e_max 0.1, 0.2, 0.3 N) and with static λ 0.985, 0.990, 0.995 (Table 6.2: slave x, ẋ, F at 10 Hz, master x, ẋ at 3 Hz). Table 6.3 gives the final estimation and prediction RMSE per material and the peak at the transition; Fig. 6.22 shows that the static λ lets the parameters wander more.\n\n**We simulate** the `foam-to-tissue` preset (tissue from {} s) with the palpation operator doing two insert–palpate–retract cycles, hc, 0 ms, {} s per trial (at least {} s), seeds 1–{}. Estimation RMSE is over each material's contact, prediction RMSE over its palpation (from the end of the insertion to the start of the retraction, found from the slave's depth), the transition peak is the largest 1 s moving RMSE in the first {} s of tissue contact, and the spread is the std of K, B, n over the last {} s of each material's palpation. **Where it differs:** our materials are models with fixed laws (the foam's softening aside), so there is less hysteresis and restitution for a fast λ to chase; the thesis's single runs had palpation phases of different lengths.\n\n",
        teleop_sim::environment::presets::FOAM_TO_TISSUE_AT_S,
        s.duration_s.max(forgetting_study::MIN_DURATION_S),
        forgetting_study::MIN_DURATION_S,
        s.seeds,
        forgetting_study::TRANSITION_S,
        forgetting_study::SPREAD_WINDOW_S
    );
    if let Some(n) = forgetting_study::offline_note(&r.forgetting) {
        md += &format!("**Note:** {n}\n\n");
    }
    md += &tables_md(r, 3);
    md += "\nFigures (estimates and λ over time, seed 1):\n\n";
    md += &figures_md(&figs.forgetting);
    md += "\n";
    md += &findings_md(&forgetting_study::findings(&r.forgetting));
    md += "\nEvery trial at full precision: [filter_study_raw.csv](filter_study_raw.csv), [modes_study_trials.csv](modes_study_trials.csv), [forgetting_study_trials.csv](forgetting_study_trials.csv).\n";
    md
}

/// Writes `thesis.md`, every table as CSV and the figures into `dir` (created).
pub fn write_outputs(dir: &Path, r: &ThesisReport) -> Result<Figures, ReportError> {
    std::fs::create_dir_all(dir).map_err(|e| ReportError::io("create directory", dir, e))?;
    let figs = Figures {
        filter: filter_study::write_figures(dir, &r.filter)?,
        modes: modes_study::write_figures(dir, &r.modes)?,
        forgetting: forgetting_study::write_figures(dir, &r.forgetting)?,
    };
    for (_, t) in all_tables(r) {
        crate::report::write_atomic(&dir.join(format!("{}.csv", t.stem)), t.to_csv().as_bytes())?;
    }
    crate::report::write_atomic(&dir.join(REPORT_FILE), render(r, &figs).as_bytes())?;
    Ok(figs)
}

/// Keeps at most [`MAX_POINTS`] of `points`, every k-th (the last one always).
pub fn thin(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    if points.len() <= MAX_POINTS {
        return points.to_vec();
    }
    let k = points.len().div_ceil(MAX_POINTS);
    let mut v: Vec<(f64, f64)> = points.iter().step_by(k).copied().collect();
    if (points.len() - 1) % k != 0 {
        v.push(points[points.len() - 1]);
    }
    v
}

/// A line broken into its finite runs.
type Segments = Vec<Vec<(f64, f64)>>;

/// One line of a panel.
#[derive(Debug, Clone)]
pub struct Line {
    /// Legend label.
    pub label: String,
    /// Colour.
    pub color: RGBColor,
    /// (t, value) samples; non-finite ones leave gaps.
    pub points: Vec<(f64, f64)>,
}

/// One panel of a stacked plot: its axis description (with unit) and its lines.
#[derive(Debug, Clone)]
pub struct Panel {
    /// y-axis description.
    pub desc: String,
    /// The lines, drawn in order.
    pub lines: Vec<Line>,
}

/// Stacked panels sharing the time axis, with one legend (the first panel's lines) on the right.
pub fn plot_panels(path: &Path, title: &str, panels: &[Panel]) -> Result<(), ReportError> {
    let height = 80 + 300 * panels.len().max(1) as u32;
    let size = (1000, height);
    let segs: Vec<Vec<Segments>> = panels
        .iter()
        .map(|p| p.lines.iter().map(|l| segments(&l.points)).collect())
        .collect();
    let Some((x0, x1)) = extent(segs.iter().flatten().flatten().flatten().map(|p| p.0)) else {
        return render_svg(path, size, |root| draw_no_data(root, title, "no data"));
    };
    let xr = axis_range(x0, x1, false);
    let entries: Vec<LegendEntry> = panels
        .first()
        .map(|p| {
            p.lines
                .iter()
                .map(|l| LegendEntry {
                    label: l.label.clone(),
                    color: l.color,
                    marker: false,
                })
                .collect()
        })
        .unwrap_or_default();
    render_svg(path, size, |root| {
        let body = root.titled(title, caption_style())?;
        let (plot, side) = body.split_horizontally(size.0 - LEGEND_WIDTH);
        let areas = plot.split_evenly((panels.len(), 1));
        let last = panels.len() - 1;
        for (i, ((area, panel), psegs)) in areas.iter().zip(panels).zip(&segs).enumerate() {
            let Some((y0, y1)) = extent(psegs.iter().flatten().flatten().map(|p| p.1)) else {
                continue;
            };
            let yr = axis_range(y0, y1, true);
            let mut chart = panel_chart(area, (&xr, &yr), panel.desc.as_str(), i == last)?;
            for (line, lsegs) in panel.lines.iter().zip(psegs) {
                chart.draw_series(
                    lsegs
                        .iter()
                        .map(|s| PathElement::new(s.clone(), line.color.stroke_width(2))),
                )?;
            }
        }
        draw_legend(&side, 70, &entries)
    })
}
