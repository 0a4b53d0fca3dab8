//! Force against indentation, master and slave (thesis Fig. 5.2, 5.5, 5.8, 5.11).

use super::lines::{plot_lines, slave_and_master, Axes};
use crate::report::series::ForceIndentation;
use crate::report::ReportError;
use std::path::Path;

/// Writes the force–indentation profile `fi` to `path` as SVG: the slave's measured force and
/// the master's feedback force against penetration, titled with `fi.label`.
pub fn plot_force_indentation(path: &Path, fi: &ForceIndentation) -> Result<(), ReportError> {
    let title = if fi.label.is_empty() {
        "Force–indentation".to_string()
    } else {
        format!("Force–indentation: {}", fi.label)
    };
    plot_lines(
        path,
        &Axes {
            title: &title,
            x_desc: "indentation x (mm)",
            y_desc: "force F (N)",
            x_zero: true,
            y_zero: true,
        },
        &slave_and_master(&fi.slave, &fi.master, "master F_m (feedback)"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::plots::svgcheck::{polyline_points, polylines, read_svg, texts};

    fn profile() -> ForceIndentation {
        // A palpation: slave force K x^n with hysteresis, the master leading it.
        let mut fi = ForceIndentation {
            label: "hc, 150 ms".to_string(),
            ..Default::default()
        };
        for i in 0..200 {
            let ph = i as f64 / 200.0 * std::f64::consts::TAU;
            let x = 2.0 + 1.5 * ph.sin();
            fi.slave.push((x, 0.3 * x * x + 0.2 * ph.cos()));
            fi.master.push((x + 0.1, 0.3 * (x + 0.1).powi(2)));
        }
        fi
    }

    #[test]
    fn writes_a_titled_svg_with_both_lines_and_a_legend_and_is_deterministic() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.svg"), dir.path().join("b.svg"));
        let fi = profile();
        plot_force_indentation(&a, &fi).unwrap();
        plot_force_indentation(&b, &fi).unwrap();
        let s = read_svg(&a);
        assert_eq!(
            s,
            std::fs::read_to_string(&b).unwrap(),
            "same input, same bytes"
        );
        let t = texts(&s);
        for want in [
            "Force–indentation: hc, 150 ms",
            "slave F_s (measured)",
            "master F_m (feedback)",
            "indentation x (mm)",
            "force F (N)",
        ] {
            assert!(t.iter().any(|x| x == want), "missing {want:?} in {t:?}");
        }
        // Two data lines of 200 points each (besides grid lines and legend keys).
        let long: Vec<_> = polyline_points(&s)
            .into_iter()
            .filter(|p| p.len() > 100)
            .collect();
        assert_eq!(long.len(), 2, "one polyline per series");
        assert!(s.contains("stroke=\"#D62728\"") && s.contains("stroke=\"#1F77B4\""));
    }

    #[test]
    fn nan_samples_leave_gaps_and_empty_input_says_no_data() {
        let dir = tempfile::tempdir().unwrap();
        let mut fi = profile();
        fi.slave[50].1 = f64::NAN;
        fi.slave[120].0 = f64::INFINITY;
        let p = dir.path().join("gap.svg");
        plot_force_indentation(&p, &fi).unwrap();
        let s = read_svg(&p);
        let lens: Vec<usize> = polyline_points(&s)
            .iter()
            .map(Vec::len)
            .filter(|n| *n > 20)
            .collect();
        // The slave line breaks into three runs (0..50, 51..120, 121..200); the master is whole.
        assert_eq!(lens, [50, 69, 79, 200]);

        let empty = dir.path().join("empty.svg");
        let nan_only = ForceIndentation {
            label: "kv".into(),
            master: vec![(f64::NAN, 1.0)],
            slave: vec![],
        };
        plot_force_indentation(&empty, &nan_only).unwrap();
        let s = read_svg(&empty);
        let t = texts(&s);
        assert!(t.contains(&"no data".to_string()), "{t:?}");
        assert!(t.contains(&"Force–indentation: kv".to_string()));
        assert!(t.contains(&"master F_m (feedback) (no data)".to_string()));
        assert!(polylines(&s) >= 1, "legend keys are polylines");
    }

    #[test]
    fn degenerate_and_extreme_inputs_still_draw() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.svg");
        let cases = [
            // One lone point between gaps: drawn as a marker.
            vec![(f64::NAN, 0.0), (1.0, 1.0), (f64::NAN, 0.0)],
            // All samples equal.
            vec![(2.0, 3.0); 5],
            // Subnormal and huge magnitudes (beyond 1e150 counts as a gap).
            vec![(1e-310, 5e-311), (2e-310, 1e-310)],
            vec![(-1e149, 1e149), (1e149, -1e149), (1e300, 0.0)],
        ];
        for (i, slave) in cases.into_iter().enumerate() {
            let fi = ForceIndentation {
                label: "edge".into(),
                master: vec![],
                slave: slave.clone(),
            };
            plot_force_indentation(&p, &fi).unwrap();
            let s = read_svg(&p);
            assert!(s.contains("<polyline"), "{slave:?}");
            if i == 0 {
                assert!(s.contains("<circle"), "a lone sample is marked");
            }
        }
    }
}
