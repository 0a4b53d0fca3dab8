//! SVG plots, drawn with plotters' SVG backend and the embedded DejaVu Sans font: every plot has
//! a caption, axis descriptions with units and a legend; non-finite samples leave gaps; a plot
//! without data is still a valid SVG that says "no data". The same input gives the same bytes.

pub mod canvas;
mod delay;
mod force_indentation;
mod force_time;
mod lines;
mod params;

pub use delay::{plot_metric_vs_delay, plot_rmse_vs_delay};
pub use force_indentation::plot_force_indentation;
pub use force_time::plot_force_time;
pub use params::plot_params;

#[cfg(test)]
pub(crate) mod svgcheck {
    //! Test helpers: an SVG written by a plot, checked as far as plain text allows.

    use std::path::Path;

    /// Reads `path`, checks it is one well-nested `<svg>` element, and returns its text.
    pub fn read_svg(path: &Path) -> String {
        let s = std::fs::read_to_string(path).unwrap();
        assert!(s.starts_with("<svg "), "{}", &s[..s.len().min(80)]);
        assert!(s.contains("xmlns=\"http://www.w3.org/2000/svg\""));
        assert!(s.trim_end().ends_with("</svg>"));
        check_nesting(&s);
        s
    }

    /// Every opened tag is closed in order (plotters writes one tag per line, self-closing or not).
    fn check_nesting(s: &str) {
        let mut stack: Vec<String> = Vec::new();
        let mut rest = s;
        while let Some(i) = rest.find('<') {
            rest = &rest[i + 1..];
            let end = rest.find('>').expect("unterminated tag");
            let tag = &rest[..end];
            let name: String = tag
                .trim_start_matches('/')
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric())
                .collect();
            if let Some(stripped) = tag.strip_prefix('/') {
                let top = stack.pop().unwrap_or_else(|| panic!("stray </{stripped}>"));
                assert_eq!(top, name, "mismatched </{name}>");
            } else if !tag.ends_with('/') {
                stack.push(name);
            }
            rest = &rest[end + 1..];
        }
        assert!(stack.is_empty(), "unclosed tags {stack:?}");
    }

    /// The number of `<polyline` elements (lines, error bars, legend keys).
    pub fn polylines(s: &str) -> usize {
        s.matches("<polyline").count()
    }

    /// The text contents of the `<text>` elements.
    pub fn texts(s: &str) -> Vec<String> {
        s.split("<text")
            .skip(1)
            .filter_map(|t| {
                let body = &t[t.find('>')? + 1..];
                Some(body[..body.find("</text>")?].trim().to_string())
            })
            .collect()
    }

    /// The points of every polyline, in order, as numbers.
    pub fn polyline_points(s: &str) -> Vec<Vec<(f64, f64)>> {
        s.split("<polyline")
            .skip(1)
            .map(|p| {
                let start = p.find("points=\"").unwrap() + 8;
                let body = &p[start..];
                body[..body.find('"').unwrap()]
                    .split_whitespace()
                    .map(|xy| {
                        let (x, y) = xy.split_once(',').unwrap();
                        (x.parse().unwrap(), y.parse().unwrap())
                    })
                    .collect()
            })
            .collect()
    }
}
