//! The per-trial detail figures of a sweep, for one trial per (env, mode): the representative
//! delay (closest to 300 ms), the first seed.
//!
//! - `force_indentation_ENV_MODE_Dms.svg`: master and slave force against penetration over the
//!   palpation phase (thesis Fig. 5.2, 5.5, 5.8, 5.11);
//! - `force_time_ENV_MODE_Dms.svg`: both forces over the whole trial (Fig. 5.3, 5.9);
//! - `params_ENV_MODE_Dms.svg`: the slave's estimates K, B, n and λ over time, for hc and auto on
//!   an environment that switches (foam-to-tissue, Fig. 6.14, 6.15).
//!
//! The series are taken from the records in the worker that ran the trial (so the records need
//! not be kept) and thinned to at most [`MAX_POINTS`] samples each, by taking every k-th.

use crate::io::fmt_f64;
use crate::report::{
    plot_force_indentation, plot_force_time, plot_params, ForceIndentation, ForceTime, ParamsTrace,
    ReportError,
};
use crate::trial::TrialOutput;
use std::path::{Path, PathBuf};
use teleop_wire::Mode;

/// The file-name prefixes of the detail figures (the aggregate ones are the report layer's).
pub const DETAIL_PREFIXES: [&str; 3] = ["force_indentation_", "force_time_", "params_"];

/// The most samples a plotted series keeps.
pub const MAX_POINTS: usize = 4000;

/// Whether `name` is a detail figure's file name.
pub fn is_detail_figure(name: &str) -> bool {
    name.ends_with(".svg") && DETAIL_PREFIXES.iter().any(|p| name.starts_with(p))
}

/// What the detail figures of one trial show.
#[derive(Debug, Clone, PartialEq)]
pub struct DetailSeries {
    /// The file-name middle: `ENV_MODE_Dms`.
    pub stem: String,
    /// The human description: "hc, 400 ms one-way, foam, seed 1".
    pub label: String,
    /// Force against penetration over the palpation phase.
    pub force_indentation: ForceIndentation,
    /// Forces over the trial.
    pub force_time: ForceTime,
    /// Estimates over the trial (hc/auto on a switching environment only).
    pub params: Option<ParamsTrace>,
}

/// The `stem` of a detail figure: `ENVSTEM_MODE_Dms`.
pub fn figure_stem(env_stem: &str, mode: Mode, delay_ms: f64) -> String {
    format!("{env_stem}_{mode}_{}ms", fmt_f64(delay_ms))
}

/// Every k-th element, k chosen so that at most [`MAX_POINTS`] remain (the last is kept).
fn thin<T: Copy>(v: &[T]) -> Vec<T> {
    if v.len() <= MAX_POINTS {
        return v.to_vec();
    }
    let k = v.len().div_ceil(MAX_POINTS - 1);
    let mut out: Vec<T> = v.iter().copied().step_by(k).collect();
    if (v.len() - 1) % k != 0 {
        out.push(v[v.len() - 1]);
    }
    out
}

/// The detail series of a trial. `switches`: whether the environment changes during the trial
/// (then hc and auto also get the parameter trace).
pub fn detail_series(
    env_name: &str,
    env_stem: &str,
    switches: bool,
    mode: Mode,
    delay_ms: f64,
    seed: u64,
    out: &TrialOutput,
) -> DetailSeries {
    let r = &out.records;
    let label = format!(
        "{mode}, {} ms one-way, {env_name}, seed {seed}",
        fmt_f64(delay_ms)
    );
    let (from, to) = out
        .palpation_s
        .unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
    let inside = |t: f64| t >= from && t <= to;
    let fi_master: Vec<(f64, f64)> = r
        .master
        .iter()
        .filter(|m| inside(m.time_s))
        .map(|m| (m.x_mm, m.force_n))
        .collect();
    let fi_slave: Vec<(f64, f64)> = r
        .slave
        .iter()
        .filter(|s| inside(s.time_s))
        .map(|s| (s.x_mm, s.force_n))
        .collect();
    let phase = match out.palpation_s {
        Some((a, b)) => format!(", palpation {a:.1}–{b:.1} s"),
        None => String::new(),
    };
    let force_indentation = ForceIndentation {
        label: format!("{label}{phase}"),
        master: thin(&fi_master),
        slave: thin(&fi_slave),
    };
    let ft_master: Vec<(f64, f64)> = r.master.iter().map(|m| (m.time_s, m.force_n)).collect();
    let ft_slave: Vec<(f64, f64)> = r.slave.iter().map(|s| (s.time_s, s.force_n)).collect();
    let force_time = ForceTime {
        slave: thin(&ft_slave),
        master: thin(&ft_master),
    };
    let params = (switches && matches!(mode, Mode::Hc | Mode::Auto)).then(|| {
        let p = thin(&r.params);
        ParamsTrace {
            t_s: p.iter().map(|p| p.time_s).collect(),
            k: p.iter().map(|p| p.k).collect(),
            b: p.iter().map(|p| p.b).collect(),
            n: p.iter().map(|p| p.n).collect(),
            lambda: p.iter().map(|p| p.lambda).collect(),
        }
    });
    DetailSeries {
        stem: figure_stem(env_stem, mode, delay_ms),
        label,
        force_indentation,
        force_time,
        params,
    }
}

/// Writes the detail figures of `d` into `dir`; returns their paths.
pub fn write_detail(dir: &Path, d: &DetailSeries) -> Result<Vec<PathBuf>, ReportError> {
    let mut written = Vec::new();
    let fi = dir.join(format!("force_indentation_{}.svg", d.stem));
    plot_force_indentation(&fi, &d.force_indentation)?;
    written.push(fi);
    let ft = dir.join(format!("force_time_{}.svg", d.stem));
    plot_force_time(&ft, &d.force_time, &format!("Forces: {}", d.label))?;
    written.push(ft);
    if let Some(p) = &d.params {
        let path = dir.join(format!("params_{}.svg", d.stem));
        plot_params(
            &path,
            p,
            &format!("Estimated parameters and λ: {}", d.label),
        )?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trial::{MasterRow, ParamsRow, Records, SlaveRow};

    #[test]
    fn thinning_keeps_the_ends_and_at_most_max_points() {
        let v: Vec<usize> = (0..60_001).collect();
        let t = thin(&v);
        assert!(t.len() <= MAX_POINTS, "{}", t.len());
        assert_eq!((t[0], *t.last().unwrap()), (0, 60_000));
        assert!(t.windows(2).all(|w| w[0] < w[1]));
        let short: Vec<usize> = (0..10).collect();
        assert_eq!(thin(&short), short);
        for n in [MAX_POINTS + 1, 2 * MAX_POINTS, 3 * MAX_POINTS + 7] {
            let v: Vec<usize> = (0..n).collect();
            let t = thin(&v);
            assert!(t.len() <= MAX_POINTS && *t.last().unwrap() == n - 1, "{n}");
        }
    }

    fn output() -> TrialOutput {
        let mut records = Records::default();
        for i in 0..2000 {
            let t = i as f64 * 0.001;
            let x = (t * 3.0).sin() * 3.0;
            records.master.push(MasterRow {
                time_s: t,
                x_mm: x,
                xdot_mm_s: 0.0,
                force_n: x.max(0.0) * 0.3,
                rendered_n: 0.0,
                energy_mj: 0.0,
                blend_hc: 1.0,
                offset_mm: 0.0,
                surface_mm: f64::NAN,
                model: false,
                ..Default::default()
            });
            if i % 5 == 0 {
                records.slave.push(SlaveRow {
                    time_s: t,
                    x_mm: x,
                    xdot_mm_s: 0.0,
                    force_n: x.max(0.0) * 0.31,
                    target_mm: x,
                    in_contact: x > 0.0,
                    ..Default::default()
                });
                records.params.push(ParamsRow {
                    time_s: t,
                    k: 0.1,
                    b: 1e-4,
                    n: 1.5,
                    lambda: 0.99,
                    e_est_n: 0.0,
                    updated: true,
                });
            }
        }
        TrialOutput {
            records,
            palpation_s: Some((0.5, 1.5)),
            uplink_datagrams: 0,
            energy_mj: 0.0,
            energy_min_mj: 0.0,
            invalid: 0,
        }
    }

    #[test]
    fn series_follow_the_records_and_figures_are_written() {
        let out = output();
        let d = detail_series(
            "foam-to-tissue",
            "foam-to-tissue",
            true,
            Mode::Auto,
            400.0,
            1,
            &out,
        );
        assert_eq!(d.stem, "foam-to-tissue_auto_400ms");
        assert_eq!(d.label, "auto, 400 ms one-way, foam-to-tissue, seed 1");
        // Palpation phase only: 0.5 ..= 1.5 s.
        assert_eq!(d.force_indentation.master.len(), 1001);
        assert_eq!(d.force_indentation.slave.len(), 201);
        assert_eq!(d.force_time.master.len(), 2000);
        assert_eq!(d.params.as_ref().unwrap().t_s.len(), 400);
        let dir = tempfile::tempdir().unwrap();
        let files = write_detail(dir.path(), &d).unwrap();
        let names: Vec<String> = files
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            [
                "force_indentation_foam-to-tissue_auto_400ms.svg",
                "force_time_foam-to-tissue_auto_400ms.svg",
                "params_foam-to-tissue_auto_400ms.svg",
            ]
        );
        for (f, n) in files.iter().zip(&names) {
            assert!(is_detail_figure(n));
            assert!(std::fs::read_to_string(f).unwrap().starts_with("<svg"));
        }
        assert!(!is_detail_figure("rmse_vs_delay_foam.svg"));
        // Not a switching environment, or not a model mode: no parameter trace.
        assert!(detail_series("foam", "foam", false, Mode::Hc, 0.0, 1, &out)
            .params
            .is_none());
        assert!(detail_series("x", "x", true, Mode::Wave, 0.0, 1, &out)
            .params
            .is_none());
    }
}
