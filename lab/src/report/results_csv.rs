//! `results.csv`: one row per trial, header [`RESULTS_HEADER`], floats at full round-trip
//! precision with `nan` for NaN. The reader validates the header and every cell and names the
//! file, line, column, what it found and what it expected.

use super::order::MODES;
use super::{write_atomic, ReportError};
use crate::io::{fmt_f64, InputError};
use crate::summary::{FirstContact, TrialSummary, RESULTS_HEADER};
use std::fmt::Write as _;
use std::path::Path;

/// The number of columns of `results.csv`.
pub const RESULTS_COLUMNS: usize = 21;

fn column_name(col: usize) -> &'static str {
    RESULTS_HEADER.split(',').nth(col - 1).unwrap_or("extra")
}

/// Writes `rows`, in the order given, to `path` (replaced atomically).
///
/// Fails without touching `path` if a row could not be read back: a mode that is not one of
/// [`MODES`], a delay that is negative or not finite, a negative or non-finite `wall_ms`, or an
/// env that is empty, has surrounding blanks, or holds a comma, quote or line break.
pub fn write_results(path: &Path, rows: &[TrialSummary]) -> Result<(), ReportError> {
    write_atomic(path, results_to_string(rows)?.as_bytes())
}

/// The text [`write_results`] writes.
pub fn results_to_string(rows: &[TrialSummary]) -> Result<String, ReportError> {
    let mut out = String::with_capacity(64 * (rows.len() + 1));
    out.push_str(RESULTS_HEADER);
    out.push('\n');
    for r in rows {
        check_writable(r)?;
        writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.mode,
            fmt_f64(r.delay_ms),
            r.seed,
            r.env,
            fmt_f64(r.prediction_rmse_palpation_n),
            fmt_f64(r.prediction_bias_palpation_n),
            fmt_f64(r.prediction_rmse_all_n),
            fmt_f64(r.estimation_rmse_n),
            fmt_f64(r.max_force_n),
            fmt_f64(r.rms_speed_mm_s),
            fmt_f64(r.energy_absorbed_mj),
            fmt_f64(r.passivity_min_mj),
            fmt_f64(r.uplink_packets_per_s),
            fmt_f64(r.first_contact.unmodelled_peak_n),
            fmt_f64(r.first_contact.first_contact_peak_n),
            fmt_f64(r.first_contact.overshoot_mm),
            fmt_f64(r.first_contact.felt_after_s),
            fmt_f64(r.first_contact.palpation_surface_error_mm),
            fmt_f64(r.first_contact.palpation_offset_mm),
            fmt_f64(r.first_contact.insertion_e_est_max_n),
            fmt_f64(r.wall_ms),
        )
        .expect("writing to a String cannot fail");
    }
    Ok(out)
}

fn check_writable(r: &TrialSummary) -> Result<(), ReportError> {
    let bad = |field: &'static str, value: String, reason: String| {
        Err(ReportError::Unwritable {
            field,
            value,
            reason,
        })
    };
    if !MODES.contains(&r.mode.as_str()) {
        return bad(
            "mode",
            r.mode.clone(),
            format!("not one of {}", MODES.join(", ")),
        );
    }
    if let Some(reason) = text_problem(&r.env) {
        return bad("env", r.env.clone(), reason.to_string());
    }
    if !(r.delay_ms.is_finite() && r.delay_ms >= 0.0) {
        return bad(
            "delay_ms",
            fmt_f64(r.delay_ms),
            "a delay must be finite and non-negative".to_string(),
        );
    }
    if !(r.wall_ms.is_finite() && r.wall_ms >= 0.0) {
        return bad(
            "wall_ms",
            fmt_f64(r.wall_ms),
            "a wall time must be finite and non-negative".to_string(),
        );
    }
    Ok(())
}

/// Why `s` cannot be one plain CSV cell, if it cannot.
fn text_problem(s: &str) -> Option<&'static str> {
    if s.is_empty() {
        Some("it is empty")
    } else if s.trim() != s {
        Some("it has leading or trailing blanks")
    } else if s.contains([',', '"', '\n', '\r']) {
        Some("it contains a comma, quote or line break")
    } else {
        None
    }
}

/// Reads and validates `path`. A file with a header and no rows is an empty sweep (`Ok(vec![])`).
pub fn read_results(path: &Path) -> Result<Vec<TrialSummary>, ReportError> {
    Ok(read_results_numbered(path)?
        .into_iter()
        .map(|(_, r)| r)
        .collect())
}

/// Like [`read_results`], each row with its 1-based line number.
pub fn read_results_numbered(path: &Path) -> Result<Vec<(usize, TrialSummary)>, ReportError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| {
        InputError::whole(
            &name,
            format!("a file that cannot be read ({e})"),
            "a readable UTF-8 results.csv",
        )
    })?;
    Ok(parse_results(&name, &text)?)
}

/// Parses and validates `results.csv` text; `source` names it in errors.
pub fn read_results_from_str(source: &str, text: &str) -> Result<Vec<TrialSummary>, InputError> {
    Ok(parse_results(source, text)?
        .into_iter()
        .map(|(_, r)| r)
        .collect())
}

fn parse_results(source: &str, text: &str) -> Result<Vec<(usize, TrialSummary)>, InputError> {
    let err = |line: usize, col: Option<usize>, found: String, expected: String| InputError {
        source: source.to_string(),
        line: Some(line),
        column: col.map(|c| (c, column_name(c).to_string())),
        found,
        expected,
    };
    let columns: Vec<&str> = RESULTS_HEADER.split(',').collect();
    let mut lines = crate::io::table::lines(text);
    crate::io::table::header(source, &mut lines, &columns, true)?;

    let mut out = Vec::new();
    for (ln, line) in lines {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells.len() != RESULTS_COLUMNS {
            return Err(err(
                ln,
                None,
                format!("{} column(s) in `{line}`", cells.len()),
                format!("{RESULTS_COLUMNS} columns: {RESULTS_HEADER}"),
            ));
        }
        let cell_err = |c: usize, expected: &str| {
            err(
                ln,
                Some(c),
                format!("`{}`", cells[c - 1]),
                expected.to_string(),
            )
        };
        // Any f64, including nan and ±inf (a metric that could not be computed).
        let metric = |c: usize| -> Result<f64, InputError> {
            cells[c - 1]
                .parse::<f64>()
                .map_err(|_| cell_err(c, "a number (or nan)"))
        };
        let non_negative = |c: usize, what: &str| -> Result<f64, InputError> {
            match cells[c - 1].parse::<f64>() {
                Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
                _ => Err(cell_err(c, what)),
            }
        };

        let mode = cells[0];
        if !MODES.contains(&mode) {
            return Err(cell_err(
                1,
                &format!("a feedback mode: one of {}", MODES.join(", ")),
            ));
        }
        let delay_ms = non_negative(2, "a finite, non-negative delay in ms")?;
        let seed: u64 = cells[2]
            .parse()
            .map_err(|_| cell_err(3, "a seed: an integer from 0 to 18446744073709551615"))?;
        let env = cells[3];
        if env.is_empty() {
            return Err(cell_err(4, "an environment name"));
        }
        let row = TrialSummary {
            mode: mode.to_string(),
            delay_ms,
            seed,
            env: env.to_string(),
            prediction_rmse_palpation_n: metric(5)?,
            prediction_bias_palpation_n: metric(6)?,
            prediction_rmse_all_n: metric(7)?,
            estimation_rmse_n: metric(8)?,
            max_force_n: metric(9)?,
            rms_speed_mm_s: metric(10)?,
            energy_absorbed_mj: metric(11)?,
            passivity_min_mj: metric(12)?,
            uplink_packets_per_s: metric(13)?,
            first_contact: FirstContact {
                unmodelled_peak_n: metric(14)?,
                first_contact_peak_n: metric(15)?,
                overshoot_mm: metric(16)?,
                felt_after_s: metric(17)?,
                palpation_surface_error_mm: metric(18)?,
                palpation_offset_mm: metric(19)?,
                insertion_e_est_max_n: metric(20)?,
            },
            wall_ms: non_negative(21, "a finite, non-negative wall time in ms")?,
        };
        out.push((ln, row));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::testutil::trial;

    fn same(a: &TrialSummary, b: &TrialSummary) -> bool {
        // Bitwise float comparison, so NaN == NaN and -0 != +0.
        let bits = |t: &TrialSummary| {
            [
                t.delay_ms,
                t.prediction_rmse_palpation_n,
                t.prediction_bias_palpation_n,
                t.prediction_rmse_all_n,
                t.estimation_rmse_n,
                t.max_force_n,
                t.rms_speed_mm_s,
                t.energy_absorbed_mj,
                t.passivity_min_mj,
                t.uplink_packets_per_s,
                t.first_contact.unmodelled_peak_n,
                t.first_contact.first_contact_peak_n,
                t.first_contact.overshoot_mm,
                t.first_contact.felt_after_s,
                t.first_contact.palpation_surface_error_mm,
                t.first_contact.palpation_offset_mm,
                t.first_contact.insertion_e_est_max_n,
                t.wall_ms,
            ]
            .map(f64::to_bits)
        };
        a.mode == b.mode && a.seed == b.seed && a.env == b.env && bits(a) == bits(b)
    }

    #[test]
    fn round_trips_bit_for_bit_through_a_file_including_nan_and_inf() {
        let mut a = trial("hc", 150.0, 3, "foam");
        a.prediction_rmse_palpation_n = 1.0 / 3.0;
        a.estimation_rmse_n = f64::NAN;
        a.max_force_n = 2.345_678_901_234_568;
        a.energy_absorbed_mj = -1.5e-300;
        a.passivity_min_mj = f64::NEG_INFINITY;
        a.uplink_packets_per_s = f64::INFINITY;
        a.first_contact.overshoot_mm = f64::NAN;
        a.first_contact.felt_after_s = 1.0 / 7.0;
        a.wall_ms = 12_345.678_9;
        let mut b = trial("direct", 0.0, u64::MAX, "tissue-2");
        b.delay_ms = 0.1 + 0.2;
        let rows = vec![a, b];

        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("results.csv");
        write_results(&path, &rows).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.starts_with(&format!("{RESULTS_HEADER}\n")));
        assert!(text.contains(",nan,"), "NaN is spelled nan: {text}");
        assert!(
            text.contains("0.30000000000000004"),
            "full precision: {text}"
        );
        let back = read_results(&path).unwrap();
        assert_eq!(back.len(), 2);
        for (x, y) in rows.iter().zip(&back) {
            assert!(same(x, y), "{x:?} != {y:?}");
        }
        // Writing what was read gives the same bytes.
        assert_eq!(results_to_string(&back).unwrap(), text);
    }

    #[test]
    fn header_only_is_an_empty_sweep_and_crlf_and_blank_lines_are_accepted() {
        assert!(read_results_from_str("r", &format!("{RESULTS_HEADER}\n"))
            .unwrap()
            .is_empty());
        let text =
            format!("{RESULTS_HEADER}\r\n\r\nkv,50,1,foam,0.1,-0.05,0.15,0.2,0.3,0.4,0.5,0.6,0.7,1,2,3,4,5,6,7,0.8\r\n\n");
        let rows = read_results_from_str("r", &text).unwrap();
        assert_eq!(rows.len(), 1);
        assert_eq!(rows[0].mode, "kv");
        assert_eq!(rows[0].wall_ms, 0.8);
    }

    fn bad(text: &str) -> InputError {
        read_results_from_str("shard/results.csv", text).unwrap_err()
    }

    #[test]
    fn every_error_names_file_line_column_found_and_expected() {
        let ok = "kv,50,1,foam,0.1,-0.05,0.15,0.2,0.3,0.4,0.5,0.6,0.7,1,2,3,4,5,6,7,0.8";
        let row = |col: usize, value: &str| {
            let mut cells: Vec<&str> = ok.split(',').collect();
            cells[col - 1] = value;
            format!("{RESULTS_HEADER}\n{ok}\n{}\n", cells.join(","))
        };
        let cases: &[(usize, &str, &str)] = &[
            (1, "bogus", "feedback mode"),
            (2, "-5", "non-negative delay"),
            (2, "nan", "non-negative delay"),
            (2, "abc", "non-negative delay"),
            (3, "1.5", "seed"),
            (3, "-1", "seed"),
            (4, "", "environment name"),
            (5, "x", "a number"),
            (6, "y", "a number"),
            (12, "", "a number"),
            (13, "x", "a number"),
            (19, "", "a number"),
            (20, "", "a number"),
            (21, "nan", "wall time"),
        ];
        for &(col, value, expected) in cases {
            let e = bad(&row(col, value));
            assert_eq!(e.source, "shard/results.csv");
            assert_eq!(e.line, Some(3), "{e}");
            let name = RESULTS_HEADER.split(',').nth(col - 1).unwrap();
            assert_eq!(e.column, Some((col, name.to_string())), "{e}");
            assert_eq!(e.found, format!("`{value}`"));
            assert!(e.expected.contains(expected), "{col} {value}: {e}");
            let msg = e.to_string();
            assert!(msg.contains("shard/results.csv, line 3, column"), "{msg}");
        }
    }

    #[test]
    fn rejects_bad_headers_and_ragged_rows() {
        let e = bad("");
        assert_eq!((e.line, e.found.as_str()), (None, "an empty file"));

        let e = bad(&RESULTS_HEADER.replace("seed", "sid"));
        assert_eq!(e.line, Some(1));
        assert_eq!(e.column, Some((3, "seed".to_string())));
        assert_eq!(e.found, "header `sid`");

        let e = bad("mode,delay_ms\n");
        assert_eq!(e.line, Some(1));
        assert!(e.found.contains("2 column(s)"), "{e}");

        let e = bad(&format!("{RESULTS_HEADER},extra\n"));
        assert_eq!(e.column, Some((22, "extra".to_string())));

        let e = bad(&format!("\n\n{RESULTS_HEADER}\nkv,50,1\n"));
        assert_eq!(e.line, Some(4));
        assert_eq!(e.column, None);
        assert!(e.found.contains("3 column(s)"), "{e}");
    }

    #[test]
    fn an_unreadable_file_names_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("missing.csv");
        let e = read_results(&path).unwrap_err();
        assert!(e.to_string().contains("missing.csv"), "{e}");
    }

    #[test]
    fn refuses_to_write_rows_that_would_not_read_back_and_leaves_the_file_alone() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("results.csv");
        std::fs::write(&path, "old").unwrap();
        let cases = [
            (trial("kv", 1.0, 1, "a,b"), "env"),
            (trial("kv", 1.0, 1, " foam"), "env"),
            (trial("kv", 1.0, 1, ""), "env"),
            (trial("kv", -1.0, 1, "foam"), "delay_ms"),
            (trial("KV", 1.0, 1, "foam"), "mode"),
        ];
        for (row, field) in cases {
            match write_results(&path, &[row]) {
                Err(ReportError::Unwritable { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{field}: {other:?}"),
            }
        }
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
    }
}
