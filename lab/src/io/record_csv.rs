//! The record CSV of `docs/ESTIMATION.md`: header `time_s,x_mm,xdot_mm_s,force_n`, one row per
//! sample. Extra columns after the first four are allowed and ignored (station records carry
//! more). Every bad cell is reported with file, line, column, what was found and what was
//! expected; nothing is silently skipped except blank lines.

use super::{fmt_f64, table, InputError};
use std::io::Write;
use std::path::Path;
use teleop_control::record::Record;

/// The four leading columns of a record.
pub const RECORD_HEADER: [&str; 4] = ["time_s", "x_mm", "xdot_mm_s", "force_n"];

/// Reads and validates a record file.
pub fn read_records(path: &Path) -> Result<Vec<Record>, InputError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| {
        InputError::whole(
            &name,
            format!("a file that cannot be read ({e})"),
            "a readable UTF-8 CSV file",
        )
    })?;
    read_records_from_str(&name, &text)
}

/// Parses and validates record CSV text; `source` names it in errors.
pub fn read_records_from_str(source: &str, text: &str) -> Result<Vec<Record>, InputError> {
    let err = |line: usize, col: Option<usize>, found: String, expected: String| {
        table::cell_error(source, &RECORD_HEADER, line, col, found, expected)
    };
    let mut lines = table::lines(text);
    let hline = table::header(source, &mut lines, &RECORD_HEADER, false)?;
    let mut out: Vec<Record> = Vec::new();
    let mut prev_line = hline;
    for (ln, line) in lines {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells.len() < 4 {
            return Err(err(
                ln,
                None,
                format!("{} column(s) in `{line}`", cells.len()),
                "at least 4 columns: time_s,x_mm,xdot_mm_s,force_n".to_string(),
            ));
        }
        let mut v = [0.0f64; 4];
        for c in 0..4 {
            let cell = cells[c];
            let parsed: f64 = cell
                .parse()
                .map_err(|_| err(ln, Some(c + 1), format!("`{cell}`"), "a number".to_string()))?;
            if !parsed.is_finite() {
                return Err(err(
                    ln,
                    Some(c + 1),
                    format!("`{cell}`"),
                    "a finite number".to_string(),
                ));
            }
            v[c] = parsed;
        }
        if let Some(last) = out.last() {
            if v[0] <= last.time_s {
                return Err(err(
                    ln,
                    Some(1),
                    cells[0].to_string(),
                    format!(
                        "a time greater than {} (line {prev_line}): time must increase",
                        fmt_f64(last.time_s)
                    ),
                ));
            }
        }
        out.push(Record {
            time_s: v[0],
            x_mm: v[1],
            xdot_mm_s: v[2],
            force_n: v[3],
        });
        prev_line = ln;
    }
    if out.is_empty() {
        return Err(InputError::whole(
            source,
            "a header but no data rows",
            "at least one sample row",
        ));
    }
    Ok(out)
}

/// Writes records in the input format (used by `synth`).
pub fn write_records(w: &mut dyn Write, records: &[Record]) -> std::io::Result<()> {
    writeln!(w, "{}", RECORD_HEADER.join(","))?;
    for r in records {
        writeln!(
            w,
            "{},{},{},{}",
            fmt_f64(r.time_s),
            fmt_f64(r.x_mm),
            fmt_f64(r.xdot_mm_s),
            fmt_f64(r.force_n)
        )?;
    }
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(t: &str) -> Result<Vec<Record>, InputError> {
        read_records_from_str("in.csv", t)
    }

    #[test]
    fn reads_a_record_with_extra_columns_and_crlf() {
        let r = parse("time_s,x_mm,xdot_mm_s,force_n,force_rendered_n\r\n0,1,2,3,9\r\n0.005, 1.5 ,2,3.25,9\r\n\r\n").unwrap();
        assert_eq!(r.len(), 2);
        assert_eq!(
            r[1],
            Record {
                time_s: 0.005,
                x_mm: 1.5,
                xdot_mm_s: 2.0,
                force_n: 3.25
            }
        );
    }

    #[test]
    fn every_error_names_file_line_column_found_and_expected() {
        let cases = [
            ("", "in.csv: found an empty file, expected a header line `time_s,x_mm,xdot_mm_s,force_n`"),
            ("time_s,x_mm,xdot,force_n\n0,1,2,3\n", "in.csv, line 1, column 3 (xdot_mm_s): found header `xdot`, expected `xdot_mm_s` (the header must begin `time_s,x_mm,xdot_mm_s,force_n`)"),
            ("time_s,x_mm\n", "in.csv, line 1: found the header `time_s,x_mm` with 2 column(s), expected a header beginning `time_s,x_mm,xdot_mm_s,force_n`"),
            ("time_s,x_mm,xdot_mm_s,force_n\n", "in.csv: found a header but no data rows, expected at least one sample row"),
            ("time_s,x_mm,xdot_mm_s,force_n\n0,1,2,3\n0.1,1,abc,3\n", "in.csv, line 3, column 3 (xdot_mm_s): found `abc`, expected a number"),
            ("time_s,x_mm,xdot_mm_s,force_n\n0,1,2,NaN\n", "in.csv, line 2, column 4 (force_n): found `NaN`, expected a finite number"),
            ("time_s,x_mm,xdot_mm_s,force_n\n0,inf,2,1\n", "in.csv, line 2, column 2 (x_mm): found `inf`, expected a finite number"),
            ("time_s,x_mm,xdot_mm_s,force_n\n0,1,2,3\n0.2,1,2,3\n0.2,1,2,3\n", "in.csv, line 4, column 1 (time_s): found 0.2, expected a time greater than 0.2 (line 3): time must increase"),
            ("time_s,x_mm,xdot_mm_s,force_n\n0,1,2\n", "in.csv, line 2: found 3 column(s) in `0,1,2`, expected at least 4 columns: time_s,x_mm,xdot_mm_s,force_n"),
            ("time_s,x_mm,xdot_mm_s,force_n\n0,1,,3\n", "in.csv, line 2, column 3 (xdot_mm_s): found ``, expected a number"),
        ];
        for (text, want) in cases {
            assert_eq!(parse(text).unwrap_err().to_string(), want, "input {text:?}");
        }
    }

    #[test]
    fn written_records_read_back_exactly() {
        let recs = vec![
            Record {
                time_s: 0.0,
                x_mm: 1.0 / 3.0,
                xdot_mm_s: -2.0e-7,
                force_n: 0.0625,
            },
            Record {
                time_s: 0.005,
                x_mm: 4.5,
                xdot_mm_s: 31.4,
                force_n: 1.0,
            },
        ];
        let mut buf = Vec::new();
        write_records(&mut buf, &recs).unwrap();
        assert_eq!(parse(std::str::from_utf8(&buf).unwrap()).unwrap(), recs);
    }
}
