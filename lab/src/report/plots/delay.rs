//! A metric against delay, one line per mode: the mean over seeds with ± 1 std error bars.

use super::canvas::{
    axis_range, draw_legend, draw_no_data, extent, framed_chart, label_style, mode_color, render,
    segments, union, usable, LegendEntry, LEGEND_WIDTH, SIZE,
};
use crate::report::stats::{cells, Metric, Stats};
use crate::report::ReportError;
use crate::summary::TrialSummary;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// Writes prediction RMSE against one-way delay for environment `env` to `path` as SVG: one
/// line per mode (mean over seeds), ± 1 sample std as error bars.
pub fn plot_rmse_vs_delay(
    path: &Path,
    rows: &[TrialSummary],
    env: &str,
) -> Result<(), ReportError> {
    plot_metric_vs_delay(path, rows, env, Metric::PredictionRmse)
}

struct ModeLine<'a> {
    mode: &'a str,
    /// (delay_ms, statistics over seeds), by delay.
    points: Vec<(f64, Stats)>,
}

/// Like [`plot_rmse_vs_delay`] for any [`Metric`]. Rows of other environments are ignored;
/// NaN values are left out of the means (a mode with none at all is listed as "no data").
pub fn plot_metric_vs_delay(
    path: &Path,
    rows: &[TrialSummary],
    env: &str,
    metric: Metric,
) -> Result<(), ReportError> {
    let mut lines: Vec<ModeLine<'_>> = Vec::new();
    for c in cells(rows).into_iter().filter(|c| c.env == env) {
        let point = (c.delay_ms, c.stats(metric));
        match lines.last_mut() {
            Some(l) if l.mode == c.mode => l.points.push(point),
            _ => lines.push(ModeLine {
                mode: c.mode,
                points: vec![point],
            }),
        }
    }
    let label = metric.label();
    let title = format!(
        "{}{} vs delay — {env}",
        label[..1].to_uppercase(),
        &label[1..]
    );
    let y_desc = format!("{label} ({}), mean ± std over seeds", metric.unit());

    let plotted = |l: &ModeLine<'_>| l.points.iter().any(|(d, s)| usable(*d) && usable(s.mean));
    let entries: Vec<LegendEntry> = lines
        .iter()
        .map(|l| {
            let seeds = l.points.iter().map(|(_, s)| s.n).max().unwrap_or(0);
            LegendEntry {
                label: if plotted(l) {
                    format!(
                        "{} ({seeds} seed{})",
                        l.mode,
                        if seeds == 1 { "" } else { "s" }
                    )
                } else {
                    format!("{} (no data)", l.mode)
                },
                color: mode_color(l.mode),
                marker: true,
            }
        })
        .collect();

    let mut xe = None;
    let mut ye = None;
    for (d, s) in lines.iter().flat_map(|l| &l.points) {
        if usable(*d) && usable(s.mean) {
            xe = union(xe, extent([*d]));
            ye = union(ye, extent([s.mean]));
            if usable(s.std) {
                ye = union(ye, extent([s.mean - s.std, s.mean + s.std]));
            }
        }
    }
    let (Some((x0, x1)), Some((y0, y1))) = (xe, ye) else {
        let note = if lines.is_empty() {
            format!("no data: no trials for env {env}")
        } else {
            format!("no data: no finite {} for env {env}", metric.column())
        };
        return render(path, SIZE, |root| {
            draw_no_data(root, &title, &note)?;
            let (_, side) = root.split_horizontally(SIZE.0 - LEGEND_WIDTH);
            draw_legend(&side, 70, &entries)
        });
    };
    // Delays are non-negative: start the axis at 0 delay.
    let xr = axis_range(x0, x1, true);
    let yr = axis_range(y0, y1, true);

    render(path, SIZE, |root| {
        let (plot, side) = root.split_horizontally(SIZE.0 - LEGEND_WIDTH);
        let mut chart = framed_chart(&plot, &title, (&xr, &yr), "one-way delay (ms)", &y_desc)?;
        if yr.start < 0.0 && yr.end > 0.0 {
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(xr.start, 0.0), (xr.end, 0.0)],
                RGBColor(120, 120, 120).stroke_width(1),
            )))?;
        }
        for l in &lines {
            let color = mode_color(l.mode);
            let means: Vec<(f64, f64)> = l.points.iter().map(|(d, s)| (*d, s.mean)).collect();
            chart.draw_series(
                segments(&means)
                    .into_iter()
                    .map(|s| PathElement::new(s, color.stroke_width(2))),
            )?;
            let bars: Vec<(f64, f64, f64)> = l
                .points
                .iter()
                .filter(|(d, s)| usable(*d) && usable(s.mean) && usable(s.std))
                .map(|(d, s)| (*d, s.mean - s.std, s.mean + s.std))
                .collect();
            chart.draw_series(bars.iter().map(|&(d, lo, hi)| {
                PathElement::new(vec![(d, lo), (d, hi)], color.stroke_width(1))
            }))?;
            chart.draw_series(bars.iter().flat_map(|&(d, lo, hi)| {
                [lo, hi].map(|y| {
                    EmptyElement::at((d, y))
                        + PathElement::new(vec![(-5, 0), (5, 0)], color.stroke_width(1))
                })
            }))?;
            chart.draw_series(
                means
                    .iter()
                    .filter(|(d, m)| usable(*d) && usable(*m))
                    .map(|&p| Circle::new(p, 4, color.filled())),
            )?;
        }
        draw_legend(&side, 70, &entries)?;
        let note = label_style().pos(Pos::new(HPos::Left, VPos::Center));
        let y = 70 + 22 * entries.len() as i32 + 10;
        side.draw_text("bars: ± 1 std", &note, (8, y))?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::plots::svgcheck::{polyline_points, read_svg, texts};
    use crate::report::testutil::trial;

    fn sweep() -> Vec<TrialSummary> {
        let mut rows = Vec::new();
        for (mode, slope) in [("direct", 0.004), ("hc", 0.001)] {
            for delay in [0.0, 50.0, 150.0, 300.0] {
                for seed in 1..=3u64 {
                    let mut t = trial(mode, delay, seed, "foam");
                    t.prediction_rmse_palpation_n = 0.05 + slope * delay + 0.01 * seed as f64;
                    rows.push(t);
                }
            }
        }
        let mut other = trial("kv", 150.0, 1, "tissue");
        other.prediction_rmse_palpation_n = 99.0;
        rows.push(other);
        rows
    }

    #[test]
    fn one_line_per_mode_with_error_bars_legend_and_units() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("rmse.svg");
        let mut rows = sweep();
        rows.reverse(); // input order must not matter
        plot_rmse_vs_delay(&p, &rows, "foam").unwrap();
        let s = read_svg(&p);
        let t = texts(&s);
        for want in [
            "Prediction RMSE vs delay — foam",
            "direct (3 seeds)",
            "hc (3 seeds)",
            "one-way delay (ms)",
            "prediction RMSE (N), mean ± std over seeds",
            "bars: ± 1 std",
        ] {
            assert!(t.iter().any(|x| x == want), "missing {want:?} in {t:?}");
        }
        assert!(
            !t.iter().any(|x| x.starts_with("kv")),
            "other envs are left out"
        );
        // Mean lines: 4 delays each, the direct line (red) rising faster than hc (blue).
        let direct = line_with_color(&s, "#D62728", 4);
        let hc = line_with_color(&s, "#1F77B4", 4);
        // SVG y grows downwards: a larger RMSE is a smaller y.
        assert!(direct[3].1 < hc[3].1, "{direct:?} {hc:?}");
        assert_eq!(direct[0].0, hc[0].0);
        for w in direct.windows(2) {
            assert!(
                w[1].0 > w[0].0 && w[1].1 < w[0].1,
                "rising with delay: {direct:?}"
            );
        }
        // Error bars: 2 modes × 4 delays vertical bars of 2 points at the line's x positions.
        let bars: Vec<Vec<(f64, f64)>> = polyline_points(&s)
            .into_iter()
            .filter(|p| p.len() == 2 && p[0].0 == p[1].0 && p[0].1 != p[1].1)
            .collect();
        assert!(bars.len() >= 8, "{}", bars.len());
        assert!(bars.iter().any(|b| b[0].0 == direct[2].0));
    }

    /// The first polyline of `n` points stroked in `color`.
    fn line_with_color(s: &str, color: &str, n: usize) -> Vec<(f64, f64)> {
        let idx = s
            .split("<polyline")
            .skip(1)
            .position(|p| {
                p[..p.find("/>").unwrap()].contains(&format!("stroke=\"{color}\""))
                    && p.split("points=\"")
                        .nth(1)
                        .unwrap()
                        .split('"')
                        .next()
                        .unwrap()
                        .split_whitespace()
                        .count()
                        == n
            })
            .unwrap_or_else(|| panic!("no {n}-point {color} line"));
        polyline_points(s)[idx].clone()
    }

    #[test]
    fn is_deterministic_and_survives_nan_and_missing_envs() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.svg"), dir.path().join("b.svg"));
        let mut rows = sweep();
        for t in rows.iter_mut().filter(|t| t.mode == "hc") {
            t.prediction_rmse_palpation_n = f64::NAN;
        }
        plot_rmse_vs_delay(&a, &rows, "foam").unwrap();
        plot_rmse_vs_delay(&b, &rows, "foam").unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
        let t = texts(&read_svg(&a));
        assert!(t.contains(&"hc (no data)".to_string()), "{t:?}");
        assert!(t.contains(&"direct (3 seeds)".to_string()));

        let none = dir.path().join("none.svg");
        plot_rmse_vs_delay(&none, &rows, "granite").unwrap();
        let t = texts(&read_svg(&none));
        assert!(
            t.contains(&"no data: no trials for env granite".to_string()),
            "{t:?}"
        );
        plot_rmse_vs_delay(&none, &[], "foam").unwrap();
        read_svg(&none);
    }

    #[test]
    fn a_negative_metric_gets_a_zero_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("passivity.svg");
        let mut rows = sweep();
        for t in &mut rows {
            t.passivity_min_mj = -t.delay_ms / 10.0 + 1.0;
        }
        plot_metric_vs_delay(&p, &rows, "foam", Metric::PassivityMin).unwrap();
        let s = read_svg(&p);
        assert!(texts(&s).contains(&"Passivity min E(t) vs delay — foam".to_string()));
        assert!(s.contains("stroke=\"#787878\""), "zero reference line");
    }
}
