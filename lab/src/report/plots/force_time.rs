//! Forces over time: the slave's measured force and the master's force (thesis Fig. 5.3, 5.9).

use super::lines::{plot_lines, slave_and_master, Axes};
use crate::report::series::ForceTime;
use crate::report::ReportError;
use std::path::Path;

/// Writes `ft` to `path` as SVG under the caption `title`: slave measured force and master
/// force against time.
pub fn plot_force_time(path: &Path, ft: &ForceTime, title: &str) -> Result<(), ReportError> {
    plot_lines(
        path,
        &Axes {
            title,
            x_desc: "time t (s)",
            y_desc: "force F (N)",
            x_zero: false,
            y_zero: true,
        },
        &slave_and_master(&ft.slave, &ft.master, "master F_m"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::plots::svgcheck::{polyline_points, read_svg, texts};

    #[test]
    fn plots_both_forces_on_their_own_time_bases_deterministically() {
        let slave: Vec<(f64, f64)> = (0..100).map(|i| (i as f64 * 0.005, 1.0)).collect();
        let master: Vec<(f64, f64)> = (0..500).map(|i| (i as f64 * 0.001, 1.2)).collect();
        let ft = ForceTime { slave, master };
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.svg"), dir.path().join("b.svg"));
        plot_force_time(&a, &ft, "Forces — direct, 150 ms").unwrap();
        plot_force_time(&b, &ft, "Forces — direct, 150 ms").unwrap();
        let s = read_svg(&a);
        assert_eq!(s.as_bytes(), std::fs::read(&b).unwrap());
        let t = texts(&s);
        for want in [
            "Forces — direct, 150 ms",
            "slave F_s (measured)",
            "master F_m",
            "time t (s)",
        ] {
            assert!(t.iter().any(|x| x == want), "missing {want:?} in {t:?}");
        }
        let lines = polyline_points(&s);
        let slave_line = lines.iter().find(|p| p.len() == 100).expect("slave line");
        let master_line = lines.iter().find(|p| p.len() == 500).expect("master line");
        // Both start at t = 0 and the master (1.2 N) is drawn above the slave (1 N): smaller y.
        assert_eq!(slave_line[0].0, master_line[0].0);
        assert!(master_line[0].1 < slave_line[0].1);
        // The slave ends at 0.495 s, the master at 0.499 s: the slave line stops short.
        assert!(slave_line[99].0 < master_line[499].0);
    }

    #[test]
    fn empty_series_write_a_valid_no_data_svg() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("e.svg");
        plot_force_time(&p, &ForceTime::default(), "Forces").unwrap();
        let s = read_svg(&p);
        assert!(texts(&s).contains(&"no data".to_string()));
    }
}
