//! The tables of `thesis.md`: a small table type written as Markdown and as CSV, number
//! formatting, and the thesis's own numbers, quoted verbatim (as strings, so "0.080" stays
//! "0.080") from the thesis text.

use crate::io::fmt_f64;

/// One table: a caption, a header row and body rows of already formatted cells.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// File stem of the CSV (`DIR/STEM.csv`).
    pub stem: String,
    /// The caption printed above the Markdown table.
    pub caption: String,
    /// Column names.
    pub header: Vec<String>,
    /// Rows of cells, each as long as `header`.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// An empty table with these columns.
    pub fn new(stem: &str, caption: &str, header: &[&str]) -> Table {
        Table {
            stem: stem.to_string(),
            caption: caption.to_string(),
            header: header.iter().map(|h| h.to_string()).collect(),
            rows: Vec::new(),
        }
    }

    /// Appends a row (padded with empty cells or cut to the header's width).
    pub fn push(&mut self, row: Vec<String>) {
        let mut row = row;
        row.resize(self.header.len(), String::new());
        self.rows.push(row);
    }

    /// The table as GitHub Markdown, caption first.
    pub fn to_markdown(&self) -> String {
        let esc = |c: &str| c.replace('|', "\\|");
        let mut s = format!("**{}**\n\n", self.caption);
        s += &format!(
            "| {} |\n",
            self.header
                .iter()
                .map(|h| esc(h))
                .collect::<Vec<_>>()
                .join(" | ")
        );
        s += &format!("|{}\n", "---|".repeat(self.header.len()));
        for r in &self.rows {
            s += &format!(
                "| {} |\n",
                r.iter().map(|c| esc(c)).collect::<Vec<_>>().join(" | ")
            );
        }
        s
    }

    /// The table as CSV (RFC 4180 quoting where a cell needs it).
    pub fn to_csv(&self) -> String {
        let cell = |c: &str| {
            if c.contains([',', '"', '\n']) {
                format!("\"{}\"", c.replace('"', "\"\""))
            } else {
                c.to_string()
            }
        };
        let line = |r: &[String]| r.iter().map(|c| cell(c)).collect::<Vec<_>>().join(",");
        let mut s = line(&self.header) + "\n";
        for r in &self.rows {
            s += &(line(r) + "\n");
        }
        s
    }
}

/// A number with `digits` decimals; "–" when it is not finite (not measured).
pub fn fixed(v: f64, digits: usize) -> String {
    if v.is_finite() {
        format!("{v:.digits$}")
    } else {
        "–".to_string()
    }
}

/// A number in scientific notation with 2 significant decimals (damping coefficients span
/// 1e-6 … 1e-2), e.g. `-5.90e-3`; "–" when not finite.
pub fn sci(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.2e}")
    } else {
        "–".to_string()
    }
}

/// Mean and sample standard deviation of the finite values (NaN when there are none; the std
/// is 0 for a single value).
pub fn mean_std(values: &[f64]) -> (f64, f64) {
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let s = if v.len() > 1 {
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    (m, s)
}

/// Population standard deviation of the finite values (NaN when there are none).
pub fn std_dev(values: &[f64]) -> f64 {
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt()
}

/// "m ± s" with `digits` decimals, or just "m" for one seed.
pub fn mean_pm(values: &[f64], digits: usize) -> String {
    let (m, s) = mean_std(values);
    if !m.is_finite() {
        "–".to_string()
    } else if values.iter().filter(|v| v.is_finite()).count() > 1 {
        format!("{m:.digits$} ± {s:.digits$}")
    } else {
        format!("{m:.digits$}")
    }
}

/// "yes" / "**no**" for a finding check; "–" when it could not be evaluated.
pub fn holds(ok: Option<bool>) -> String {
    match ok {
        Some(true) => "yes".to_string(),
        Some(false) => "**no**".to_string(),
        None => "–".to_string(),
    }
}

/// Full precision for the CSV copies of raw values.
pub fn raw(v: f64) -> String {
    fmt_f64(v)
}

/// The thesis's numbers, verbatim from the text.
pub mod thesis {
    /// The five filter conditions of Tables 4.3–4.4, in the thesis's column order.
    pub const FILTERS: [&str; 5] = ["Unfiltered", "5 Hz PVF", "2 Hz PVF", "5 Hz VF", "2 Hz VF"];
    /// Table 4.3, Hunt-Crossley estimation RMSE (N).
    pub const T4_3_HC: [&str; 5] = ["0.214", "0.217", "0.202", "0.201", "0.188"];
    /// Table 4.3, Kelvin-Voigt estimation RMSE (N).
    pub const T4_3_KV: [&str; 5] = ["0.344", "0.325", "0.278", "0.321", "0.272"];
    /// Table 4.4, Hunt-Crossley optimal-solution RMSE (N).
    pub const T4_4_HC: [&str; 5] = ["0.096", "0.080", "0.082", "0.075", "0.082"];
    /// Table 4.4, Kelvin-Voigt optimal-solution RMSE (N).
    pub const T4_4_KV: [&str; 5] = ["0.346", "0.327", "0.281", "0.324", "0.276"];
    /// §4.3.2 text: converged B_KV (N s/mm) per filter condition ("" = not printed; the PVF
    /// values are only plotted, Fig. 4.8–4.10).
    pub const B_KV: [&str; 5] = ["≈ 4.7e-3", "", "", "−5.2e-4 … 8.5e-4", "≈ −5.9e-3"];
    /// §4.3.2 text: converged B_HC (printed as N s/mm; N s/mm^(n+1) is meant).
    pub const B_HC: [&str; 5] = ["≈ 9.0e-6", "", "", "≈ −1.2e-5", "≈ −6.8e-5"];

    /// A chapter 5 table: (metric, [trial 1, trial 2, trial 3]) rows, verbatim.
    pub type ModeTable = &'static [(&'static str, [&'static str; 3])];

    /// Table 5.2 (direct force feedback).
    pub const T5_2_DIRECT: ModeTable = &[
        ("Prediction RMSE (N)", ["0.694", "0.571", "0.560"]),
        ("RMS speed of motion (mm/s)", ["3.9", "4.2", "4.0"]),
        ("Max. environmental force (N)", ["2.58", "3.12", "2.91"]),
    ];
    /// Table 5.3 (spring adaptor).
    pub const T5_3_SPRING: ModeTable = &[
        ("Prediction RMSE (N)", ["0.427", "0.452", "0.392"]),
        ("RMS speed of motion (mm/s)", ["3.1", "4.2", "3.1"]),
        ("Max. environmental force (N)", ["2.9", "2.8", "2.7"]),
    ];
    /// Table 5.4 (Kelvin-Voigt virtual environment).
    pub const T5_4_KV: ModeTable = &[
        ("Prediction RMSE (N)", ["0.356", "0.628", "0.606"]),
        ("Estimation RMSE (N)", ["0.262", "0.448", "0.399"]),
        ("RMS speed of motion (mm/s)", ["3.9", "5.6", "3.9"]),
        ("Max. environmental force (N)", ["2.5", "3.3", "3.4"]),
        ("Optimal RMSE (N)", ["0.349", "0.480", "0.458"]),
        ("Optimal R²", ["0.603", "0.618", "0.568"]),
    ];
    /// Table 5.5 (Hunt-Crossley virtual environment; the thesis labels its speed row "Mean").
    pub const T5_5_HC: ModeTable = &[
        ("Prediction RMSE (N)", ["0.076", "0.115", "0.103"]),
        ("Estimation RMSE (N)", ["0.034", "0.032", "0.054"]),
        ("RMS speed of motion (mm/s)", ["2.3", "2.4", "3.9"]),
        ("Max. environmental force (N)", ["2.69", "2.30", "2.48"]),
        ("Optimal RMSE (N)", ["0.052", "0.098", "0.115"]),
        ("Optimal R²", ["0.986", "0.939", "0.944"]),
    ];
    /// §5.2 / Fig. 5.13: average prediction RMSE per mode (N), as the summary text states it
    /// (kv: no average printed, "notable inconsistency between individual trials").
    pub const FIG5_13: [(&str, &str); 4] = [
        ("direct", "0.60"),
        ("spring", "0.43"),
        ("kv", ""),
        ("hc", "0.10"),
    ];

    /// The six chapter 6 conditions, in Table 6.3's column order.
    pub const FORGETTING: [&str; 6] = [
        "adaptive e_max 0.1",
        "adaptive e_max 0.2",
        "adaptive e_max 0.3",
        "static λ 0.985",
        "static λ 0.990",
        "static λ 0.995",
    ];
    /// Table 6.3 rows: (block, row, six values), verbatim.
    pub const T6_3: [(&str, &str, [&str; 6]); 6] = [
        (
            "Estimation RMSE (N)",
            "Polyurethane foam",
            ["0.043", "0.068", "0.083", "0.026", "0.026", "0.045"],
        ),
        (
            "Estimation RMSE (N)",
            "Transition (peak)",
            ["0.230", "0.200", "0.310", "0.200", "0.300", "0.500"],
        ),
        (
            "Estimation RMSE (N)",
            "Simulated tissue",
            ["0.055", "0.072", "0.095", "0.040", "0.065", "0.110"],
        ),
        (
            "Prediction RMSE (N)",
            "Polyurethane foam",
            ["0.117", "0.131", "0.158", "0.135", "0.100", "0.115"],
        ),
        (
            "Prediction RMSE (N)",
            "Transition (peak)",
            ["0.300", "0.320", "0.420", "0.580", "0.380", "0.700"],
        ),
        (
            "Prediction RMSE (N)",
            "Simulated tissue",
            ["0.135", "0.145", "0.182", "0.150", "0.135", "0.185"],
        ),
    ];
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markdown_and_csv_quote_what_needs_it() {
        let mut t = Table::new("t", "Caption", &["a", "b"]);
        t.push(vec!["1|2".into(), "x,y".into()]);
        t.push(vec!["only".into()]);
        let md = t.to_markdown();
        assert!(
            md.starts_with("**Caption**\n\n| a | b |\n|---|---|\n"),
            "{md}"
        );
        assert!(md.contains("| 1\\|2 | x,y |"));
        assert_eq!(t.to_csv(), "a,b\n1|2,\"x,y\"\nonly,\n");
    }

    #[test]
    fn number_formats() {
        assert_eq!(fixed(0.12345, 3), "0.123");
        assert_eq!(fixed(f64::NAN, 3), "–");
        assert_eq!(sci(-0.0059), "-5.90e-3");
        assert_eq!(mean_pm(&[1.0, 3.0], 1), "2.0 ± 1.4");
        assert_eq!(mean_pm(&[1.0, f64::NAN], 2), "1.00");
        assert!((std_dev(&[1.0, 3.0]) - 1.0).abs() < 1e-15);
        assert_eq!(holds(Some(false)), "**no**");
    }
}
