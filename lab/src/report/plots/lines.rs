//! The two-axis line chart behind the force–indentation and force–time plots.

use super::canvas::{
    axis_range, draw_legend, draw_no_data, extent, framed_chart, render, segments, union,
    LegendEntry, LEGEND_WIDTH, MASTER_COLOR, SIZE, SLAVE_COLOR,
};
use crate::report::ReportError;
use plotters::prelude::*;
use std::path::Path;

/// One series of a line chart.
pub struct Line<'a> {
    /// Its legend entry (label and colour).
    pub entry: LegendEntry,
    /// Its samples (x, y); non-finite ones leave gaps.
    pub points: &'a [(f64, f64)],
    /// Stroke width, px.
    pub width: u32,
}

/// The two series of the force plots: the slave's measured force (thin) under the master's
/// force, labelled `master_label` (thick).
pub fn slave_and_master<'a>(
    slave: &'a [(f64, f64)],
    master: &'a [(f64, f64)],
    master_label: &str,
) -> [Line<'a>; 2] {
    [
        Line {
            entry: LegendEntry {
                label: "slave F_s (measured)".to_string(),
                color: SLAVE_COLOR,
                marker: false,
            },
            points: slave,
            width: 1,
        },
        Line {
            entry: LegendEntry {
                label: master_label.to_string(),
                color: MASTER_COLOR,
                marker: false,
            },
            points: master,
            width: 2,
        },
    ]
}

/// The axes of a line chart.
pub struct Axes<'a> {
    /// Caption.
    pub title: &'a str,
    /// x-axis description, with unit.
    pub x_desc: &'a str,
    /// y-axis description, with unit.
    pub y_desc: &'a str,
    /// Whether the x axis must show 0.
    pub x_zero: bool,
    /// Whether the y axis must show 0.
    pub y_zero: bool,
}

/// Draws `lines`, in order (later ones on top), on one pair of axes and writes the SVG.
pub fn plot_lines(path: &Path, axes: &Axes<'_>, lines: &[Line<'_>]) -> Result<(), ReportError> {
    let segs: Vec<Vec<Vec<(f64, f64)>>> = lines.iter().map(|l| segments(l.points)).collect();
    let all = || segs.iter().flatten().flatten();
    let xe = all().fold(None, |acc, p| union(acc, extent([p.0])));
    let ye = all().fold(None, |acc, p| union(acc, extent([p.1])));
    let (Some((x0, x1)), Some((y0, y1))) = (xe, ye) else {
        return render(path, SIZE, |root| {
            draw_no_data(root, axes.title, "no data")?;
            let entries: Vec<LegendEntry> = lines
                .iter()
                .map(|l| LegendEntry {
                    label: format!("{} (no data)", l.entry.label),
                    ..l.entry
                })
                .collect();
            let (_, side) = root.split_horizontally(SIZE.0 - LEGEND_WIDTH);
            draw_legend(&side, 70, &entries)
        });
    };
    let xr = axis_range(x0, x1, axes.x_zero);
    let yr = axis_range(y0, y1, axes.y_zero);
    render(path, SIZE, |root| {
        let (plot, side) = root.split_horizontally(SIZE.0 - LEGEND_WIDTH);
        let mut chart = framed_chart(&plot, axes.title, (&xr, &yr), axes.x_desc, axes.y_desc)?;
        for (line, segs) in lines.iter().zip(&segs) {
            let style = line.entry.color.stroke_width(line.width);
            chart.draw_series(segs.iter().map(|s| PathElement::new(s.clone(), style)))?;
            // A lone sample between gaps has no line: mark it.
            chart.draw_series(
                segs.iter()
                    .filter(|s| s.len() == 1)
                    .map(|s| Circle::new(s[0], 2, line.entry.color.filled())),
            )?;
        }
        let entries: Vec<LegendEntry> = lines
            .iter()
            .zip(&segs)
            .map(|(l, s)| LegendEntry {
                label: if s.is_empty() {
                    format!("{} (no data)", l.entry.label)
                } else {
                    l.entry.label.clone()
                },
                ..l.entry
            })
            .collect();
        draw_legend(&side, 70, &entries)
    })
}
