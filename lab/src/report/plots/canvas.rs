//! What every plot shares: the embedded font, the SVG canvas and its file, axis ranges and tick
//! labels, gaps at non-finite samples, the side legend, the "no data" page and the colours.

use crate::report::{write_atomic, ReportError};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::error::Error;
use std::ops::Range;
use std::path::Path;
use std::sync::OnceLock;

/// The family every text element uses. The font behind it is embedded (DejaVu Sans), so text
/// layout does not depend on the fonts installed; the SVG says `font-family="sans-serif"`.
pub const FONT: &str = "sans-serif";

/// DejaVu Sans 2.37 (Bitstream Vera licence, see `lab/assets/DejaVuSans-LICENSE.txt`).
static DEJAVU_SANS: &[u8] = include_bytes!("../../../assets/DejaVuSans.ttf");

/// Registers the embedded font with plotters, once per process.
pub fn ensure_font() -> Result<(), String> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            plotters::style::register_font(FONT, FontStyle::Normal, DEJAVU_SANS)
                .map_err(|_| "the embedded DejaVu Sans font cannot be parsed".to_string())
        })
        .clone()
}

/// A drawing area of the SVG canvas.
pub type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

/// What drawing code returns: plotters' errors, boxed.
pub type DrawResult = Result<(), Box<dyn Error>>;

/// Draws a `size` canvas with `draw` on a white background and writes it to `path`.
pub fn render(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&Area<'_>) -> DrawResult,
) -> Result<(), ReportError> {
    let plot_err = |message: String| ReportError::Plot {
        path: path.to_path_buf(),
        message,
    };
    ensure_font().map_err(plot_err)?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(e.to_string()))?;
        draw(&root).map_err(|e| plot_err(e.to_string()))?;
        root.present().map_err(|e| plot_err(e.to_string()))?;
    }
    write_atomic(path, svg.as_bytes())
}

/// Canvas size of single-panel plots, px.
pub const SIZE: (u32, u32) = (960, 560);
/// Width of the legend column on the right, px.
pub const LEGEND_WIDTH: u32 = 240;

/// Caption text style.
pub fn caption_style() -> TextStyle<'static> {
    (FONT, 22).into_font().color(&BLACK)
}

/// Tick label text style.
pub fn label_style() -> TextStyle<'static> {
    (FONT, 14).into_font().color(&BLACK)
}

/// Axis description text style.
pub fn desc_style() -> TextStyle<'static> {
    (FONT, 16).into_font().color(&BLACK)
}

/// Whether a sample can be plotted: finite and not so large that pixel arithmetic breaks.
pub fn usable(v: f64) -> bool {
    v.is_finite() && v.abs() < 1e150
}

/// The runs of consecutive plottable points; a non-plottable point (NaN, ±inf) ends a run, so
/// lines show a gap there instead of joining across it.
pub fn segments(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur = Vec::new();
    for &(x, y) in points {
        if usable(x) && usable(y) {
            cur.push((x, y));
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// The smallest and largest plottable values, if any.
pub fn extent(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .into_iter()
        .filter(|v| usable(*v))
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// Merges two optional extents.
pub fn union(a: Option<(f64, f64)>, b: Option<(f64, f64)>) -> Option<(f64, f64)> {
    match (a, b) {
        (Some((a0, a1)), Some((b0, b1))) => Some((a0.min(b0), a1.max(b1))),
        (x, None) | (None, x) => x,
    }
}

/// An axis range around `[lo, hi]` with 5 % padding; with `include_zero` it also spans 0 (and
/// starts exactly at 0 when all data are non-negative). A degenerate extent is widened.
pub fn axis_range(lo: f64, hi: f64, include_zero: bool) -> Range<f64> {
    let (lo, hi) = if include_zero {
        (lo.min(0.0), hi.max(0.0))
    } else {
        (lo, hi)
    };
    let span = hi - lo;
    let scale = lo.abs().max(hi.abs());
    if span <= 1e-9 * scale || span == 0.0 {
        let pad = if scale > 0.0 { 0.1 * scale } else { 1.0 };
        let low = if include_zero && lo == 0.0 {
            0.0
        } else {
            lo - pad
        };
        return low..hi + pad;
    }
    let pad = 0.05 * span;
    let low = if include_zero && lo == 0.0 {
        0.0
    } else {
        lo - pad
    };
    low..hi + pad
}

/// A tick label formatter for an axis spanning `range`: about three significant digits of the
/// span, no exponent between 1e-4 and 1e6, never `-0`.
pub fn tick_formatter(range: &Range<f64>) -> impl Fn(&f64) -> String {
    let span = (range.end - range.start).abs();
    let scale = range.start.abs().max(range.end.abs());
    let scientific = !(1e-4..1e6).contains(&scale) && scale > 0.0;
    let decimals = if span > 0.0 {
        (2 - span.log10().floor() as i32).clamp(0, 10) as usize
    } else {
        2
    };
    move |v: &f64| {
        let s = if scientific {
            format!("{v:.2e}")
        } else {
            format!("{v:.decimals$}")
        };
        if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
            s[1..].to_string()
        } else {
            s
        }
    }
}

/// One line of the side legend.
pub struct LegendEntry {
    /// The text.
    pub label: String,
    /// The series colour.
    pub color: RGBColor,
    /// Whether the series has point markers.
    pub marker: bool,
}

/// Draws `entries` as a legend, top-aligned, in `area` (the right-hand column).
pub fn draw_legend(area: &Area<'_>, top: i32, entries: &[LegendEntry]) -> DrawResult {
    let style = label_style().pos(Pos::new(HPos::Left, VPos::Center));
    for (i, e) in entries.iter().enumerate() {
        let y = top + 22 * i as i32;
        area.draw(&PathElement::new(
            vec![(8, y), (36, y)],
            e.color.stroke_width(2),
        ))?;
        if e.marker {
            area.draw(&Circle::new((22, y), 3, e.color.filled()))?;
        }
        area.draw_text(&e.label, &style, (44, y))?;
    }
    Ok(())
}

/// Draws `title` at the top of `area` and `note` in its middle: the page of a plot without data.
pub fn draw_no_data(area: &Area<'_>, title: &str, note: &str) -> DrawResult {
    let (w, h) = area.dim_in_pixel();
    let top = caption_style().pos(Pos::new(HPos::Center, VPos::Top));
    area.draw_text(title, &top, (w as i32 / 2, 12))?;
    let mid = desc_style().pos(Pos::new(HPos::Center, VPos::Center));
    area.draw_text(note, &mid, (w as i32 / 2, h as i32 / 2))?;
    Ok(())
}

/// The colour of a feedback mode, the same in every plot.
pub fn mode_color(mode: &str) -> RGBColor {
    match mode {
        "direct" => RGBColor(214, 39, 40),
        "spring" => RGBColor(255, 127, 14),
        "kv" => RGBColor(44, 160, 44),
        "hc" => RGBColor(31, 119, 180),
        "wave" => RGBColor(148, 103, 189),
        "auto" => RGBColor(0, 0, 0),
        _ => {
            // Unknown modes: a fixed colour from the rest of the palette, by name.
            const REST: [RGBColor; 4] = [
                RGBColor(140, 86, 75),
                RGBColor(227, 119, 194),
                RGBColor(127, 127, 127),
                RGBColor(188, 189, 34),
            ];
            let h = mode
                .bytes()
                .fold(0usize, |h, b| h.wrapping_mul(31) + b as usize);
            REST[h % REST.len()]
        }
    }
}

/// The master's colour.
pub const MASTER_COLOR: RGBColor = RGBColor(31, 119, 180);
/// The slave's colour.
pub const SLAVE_COLOR: RGBColor = RGBColor(214, 39, 40);

/// A chart with f64 axes, as [`framed_chart`] and [`panel_chart`] build it.
pub type Chart<'a, 'b> =
    ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The mesh every chart draws: tick labels from the ranges, light and bold grid lines.
fn draw_mesh(
    chart: &mut Chart<'_, '_>,
    xr: &Range<f64>,
    yr: &Range<f64>,
    x_desc: Option<&str>,
    y_desc: &str,
    y_labels: Option<usize>,
) -> DrawResult {
    let xf = tick_formatter(xr);
    let yf = tick_formatter(yr);
    let mut mesh = chart.configure_mesh();
    mesh.y_desc(y_desc)
        .x_label_formatter(&xf)
        .y_label_formatter(&yf)
        .label_style(label_style())
        .axis_desc_style(desc_style())
        .light_line_style(RGBColor(238, 238, 238))
        .bold_line_style(RGBColor(210, 210, 210));
    if let Some(n) = y_labels {
        mesh.y_labels(n);
    }
    if let Some(d) = x_desc {
        mesh.x_desc(d);
    }
    mesh.draw()?;
    Ok(())
}

/// A full-size chart on `plot`: caption, margins, label areas and the mesh, drawn.
pub fn framed_chart<'a, 'b>(
    plot: &'a Area<'b>,
    title: &str,
    (xr, yr): (&Range<f64>, &Range<f64>),
    x_desc: &str,
    y_desc: &str,
) -> Result<Chart<'a, 'b>, Box<dyn Error>> {
    let mut chart = ChartBuilder::on(plot)
        .caption(title, caption_style())
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(xr.clone(), yr.clone())?;
    draw_mesh(&mut chart, xr, yr, Some(x_desc), y_desc, None)?;
    Ok(chart)
}

/// One panel of a stack of time plots sharing the x axis: only the `last` panel describes
/// time and has room for its labels.
pub fn panel_chart<'a, 'b>(
    area: &'a Area<'b>,
    (xr, yr): (&Range<f64>, &Range<f64>),
    y_desc: &str,
    last: bool,
) -> Result<Chart<'a, 'b>, Box<dyn Error>> {
    let mut chart = ChartBuilder::on(area)
        .margin_left(12)
        .margin_right(24)
        .margin_top(8)
        .margin_bottom(4)
        .x_label_area_size(if last { 50 } else { 28 })
        .y_label_area_size(90)
        .build_cartesian_2d(xr.clone(), yr.clone())?;
    let x_desc = last.then_some("time t (s)");
    draw_mesh(&mut chart, xr, yr, x_desc, y_desc, Some(5))?;
    Ok(chart)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_break_at_non_finite_points() {
        let p = [
            (0.0, 1.0),
            (1.0, f64::NAN),
            (2.0, 2.0),
            (3.0, 3.0),
            (f64::INFINITY, 0.0),
            (f64::NAN, f64::NAN),
        ];
        assert_eq!(
            segments(&p),
            vec![vec![(0.0, 1.0)], vec![(2.0, 2.0), (3.0, 3.0)]]
        );
        assert!(segments(&[]).is_empty());
    }

    #[test]
    fn axis_ranges_pad_widen_and_include_zero() {
        assert_eq!(axis_range(0.0, 10.0, true), 0.0..10.5);
        assert_eq!(axis_range(2.0, 10.0, true), 0.0..10.5);
        let r = axis_range(2.0, 4.0, false);
        assert!((r.start - 1.9).abs() < 1e-12 && (r.end - 4.1).abs() < 1e-12);
        // Degenerate: a constant 1 (λ held at 1), a constant 0.
        let r = axis_range(1.0, 1.0, false);
        assert!(r.start < 1.0 && r.end > 1.0, "{r:?}");
        let r = axis_range(0.0, 0.0, false);
        assert!(r.start < 0.0 && r.end > 0.0, "{r:?}");
        let r = axis_range(-3.0, -1.0, true);
        assert!(r.start < -3.0 && r.end > 0.0, "{r:?}");
    }

    #[test]
    fn extents_ignore_non_finite_values() {
        assert_eq!(
            extent([f64::NAN, 3.0, -1.0, f64::INFINITY]),
            Some((-1.0, 3.0))
        );
        assert_eq!(extent([f64::NAN]), None);
        assert_eq!(
            union(Some((0.0, 1.0)), Some((-1.0, 0.5))),
            Some((-1.0, 1.0))
        );
        assert_eq!(union(None, Some((2.0, 3.0))), Some((2.0, 3.0)));
    }

    #[test]
    fn tick_labels_fit_the_span() {
        let f = tick_formatter(&(0.985..1.0));
        assert_eq!(f(&0.99), "0.9900");
        let f = tick_formatter(&(0.0..2000.0));
        assert_eq!(f(&500.0), "500");
        let f = tick_formatter(&(-1.0..1.0));
        assert_eq!(f(&-0.0001), "0.00");
        let f = tick_formatter(&(0.0..3e-6));
        assert_eq!(f(&1e-6), "1.00e-6");
    }

    #[test]
    fn known_modes_have_distinct_colours() {
        let c: Vec<RGBColor> = crate::report::order::MODES
            .iter()
            .map(|m| mode_color(m))
            .collect();
        for i in 0..c.len() {
            for j in i + 1..c.len() {
                assert_ne!(c[i], c[j]);
            }
        }
        assert_eq!(mode_color("other"), mode_color("other"));
    }
}
