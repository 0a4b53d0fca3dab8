//! Estimated parameters and the forgetting factor over time, in stacked panels (thesis
//! Fig. 6.14, 6.15): K, B, n and λ against time.

use super::canvas::{
    axis_range, caption_style, desc_style, draw_no_data, extent, panel_chart, render, segments,
    usable,
};
use crate::report::series::ParamsTrace;
use crate::report::ReportError;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// Canvas size of the four-panel plot, px.
const PARAMS_SIZE: (u32, u32) = (900, 1000);

struct Panel<'a> {
    /// Axis description with unit; also the panel's legend.
    desc: &'static str,
    values: &'a [f64],
    color: RGBColor,
}

/// Writes `p` to `path` as SVG under the caption `title`: K, B, n and λ in four stacked panels
/// sharing the time axis. Units follow the model: Hunt-Crossley when any `n` is finite,
/// Kelvin-Voigt otherwise (its `n` panel then says "no data"). Fails only if the vectors of `p`
/// differ in length (or the file cannot be written).
pub fn plot_params(path: &Path, p: &ParamsTrace, title: &str) -> Result<(), ReportError> {
    p.check()?;
    let hc = p.n.iter().any(|v| usable(*v));
    let panels = [
        Panel {
            desc: if hc { "K (N/mm^n)" } else { "K (N/mm)" },
            values: &p.k,
            color: RGBColor(31, 119, 180),
        },
        Panel {
            desc: if hc {
                "B (N·s/mm^(n+1))"
            } else {
                "B (N·s/mm)"
            },
            values: &p.b,
            color: RGBColor(255, 127, 14),
        },
        Panel {
            desc: "n (dimensionless)",
            values: &p.n,
            color: RGBColor(44, 160, 44),
        },
        Panel {
            desc: "λ (forgetting factor)",
            values: &p.lambda,
            color: RGBColor(148, 103, 189),
        },
    ];
    let series: Vec<Vec<Vec<(f64, f64)>>> = panels
        .iter()
        .map(|panel| {
            let pts: Vec<(f64, f64)> = p
                .t_s
                .iter()
                .copied()
                .zip(panel.values.iter().copied())
                .collect();
            segments(&pts)
        })
        .collect();
    let xe = extent(series.iter().flatten().flatten().map(|p| p.0));
    let Some((x0, x1)) = xe else {
        return render(path, PARAMS_SIZE, |root| {
            draw_no_data(root, title, "no data")
        });
    };
    let xr = axis_range(x0, x1, false);

    render(path, PARAMS_SIZE, |root| {
        let body = root.titled(title, caption_style())?;
        let areas = body.split_evenly((panels.len(), 1));
        let last = panels.len() - 1;
        for (i, ((area, panel), segs)) in areas.iter().zip(&panels).zip(&series).enumerate() {
            let Some((y0, y1)) = extent(segs.iter().flatten().map(|p| p.1)) else {
                let (w, h) = area.dim_in_pixel();
                let style = desc_style().pos(Pos::new(HPos::Center, VPos::Center));
                area.draw_text(
                    &format!("{}: no data", panel.desc),
                    &style,
                    (w as i32 / 2, h as i32 / 2),
                )?;
                continue;
            };
            let yr = axis_range(y0, y1, false);
            let mut chart = panel_chart(area, (&xr, &yr), panel.desc, i == last)?;
            chart.draw_series(
                segs.iter()
                    .map(|s| PathElement::new(s.clone(), panel.color.stroke_width(2))),
            )?;
            chart.draw_series(
                segs.iter()
                    .filter(|s| s.len() == 1)
                    .map(|s| Circle::new(s[0], 2, panel.color.filled())),
            )?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::plots::svgcheck::{polyline_points, read_svg, texts};

    fn trace(n: usize, hc: bool) -> ParamsTrace {
        let t_s: Vec<f64> = (0..n).map(|i| i as f64 * 0.005).collect();
        ParamsTrace {
            k: t_s.iter().map(|t| 0.5 + 0.1 * t).collect(),
            b: t_s.iter().map(|t| 0.01 + 0.001 * t).collect(),
            n: t_s
                .iter()
                .map(|t| if hc { 2.0 - 0.01 * t } else { f64::NAN })
                .collect(),
            lambda: t_s
                .iter()
                .map(|t| 1.0 - 0.015 * (t * 3.0).sin().abs())
                .collect(),
            t_s,
        }
    }

    #[test]
    fn four_stacked_panels_with_units_and_the_title_deterministically() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.svg"), dir.path().join("b.svg"));
        let p = trace(400, true);
        plot_params(&a, &p, "Estimated parameters — hc, foam").unwrap();
        plot_params(&b, &p, "Estimated parameters — hc, foam").unwrap();
        let s = read_svg(&a);
        assert_eq!(s.as_bytes(), std::fs::read(&b).unwrap());
        let t = texts(&s);
        for want in [
            "Estimated parameters — hc, foam",
            "K (N/mm^n)",
            "B (N·s/mm^(n+1))",
            "n (dimensionless)",
            "λ (forgetting factor)",
            "time t (s)",
        ] {
            assert!(t.iter().any(|x| x == want), "missing {want:?} in {t:?}");
        }
        assert_eq!(
            t.iter().filter(|x| *x == "time t (s)").count(),
            1,
            "one shared x label"
        );
        let lines: Vec<Vec<(f64, f64)>> = polyline_points(&s)
            .into_iter()
            .filter(|l| l.len() == 400)
            .collect();
        assert_eq!(lines.len(), 4, "one line per panel");
        // Stacked top to bottom: K, B, n, λ.
        let top = |l: &Vec<(f64, f64)>| l.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        for w in lines.windows(2) {
            assert!(top(&w[0]) < top(&w[1]));
        }
        // K rises over time: its last point is higher (smaller y) than its first.
        assert!(lines[0][399].1 < lines[0][0].1);
    }

    #[test]
    fn kelvin_voigt_units_nan_n_and_empty_traces() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("kv.svg");
        plot_params(&p, &trace(50, false), "KV").unwrap();
        let t = texts(&read_svg(&p));
        assert!(t.contains(&"K (N/mm)".to_string()), "{t:?}");
        assert!(t.contains(&"B (N·s/mm)".to_string()));
        assert!(t.contains(&"n (dimensionless): no data".to_string()));

        plot_params(&p, &ParamsTrace::default(), "Empty").unwrap();
        let t = texts(&read_svg(&p));
        assert!(t.contains(&"no data".to_string()) && t.contains(&"Empty".to_string()));

        let bad = ParamsTrace {
            t_s: vec![0.0],
            ..Default::default()
        };
        assert!(matches!(
            plot_params(&p, &bad, "x"),
            Err(ReportError::SeriesLength { field: "k", .. })
        ));
    }
}
