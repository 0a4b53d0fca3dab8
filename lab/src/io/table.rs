//! What every CSV reader of the lab shares: numbered data lines and a checked header. Errors
//! name the file, line, column, what was found and what was expected.

use super::InputError;

/// The non-blank lines of `text`, numbered from 1, with a trailing `\r` removed.
pub fn lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r')))
        .filter(|(_, l)| !l.trim().is_empty())
}

/// An error at `line` (and column `col`, 1-based, named from `columns`) of `source`.
pub fn cell_error(
    source: &str,
    columns: &[&str],
    line: usize,
    col: Option<usize>,
    found: String,
    expected: String,
) -> InputError {
    InputError {
        source: source.to_string(),
        line: Some(line),
        column: col.map(|c| (c, columns.get(c - 1).map_or("extra", |v| v).to_string())),
        found,
        expected,
    }
}

/// Reads the header line of `source` from `lines` and checks that it begins with `columns`
/// (`exact`: and has no more). Returns the header's line number.
pub fn header<'a>(
    source: &str,
    lines: &mut impl Iterator<Item = (usize, &'a str)>,
    columns: &[&str],
    exact: bool,
) -> Result<usize, InputError> {
    let want = columns.join(",");
    let rule = if exact { "must be" } else { "must begin" };
    let Some((hline, header)) = lines.next() else {
        return Err(InputError::whole(
            source,
            "an empty file",
            format!("a header line `{want}`"),
        ));
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let err = |col, found, expected| cell_error(source, columns, hline, col, found, expected);
    for (i, w) in columns.iter().enumerate() {
        match names.get(i) {
            Some(got) if got == w => {}
            Some(got) => {
                return Err(err(
                    Some(i + 1),
                    format!("header `{got}`"),
                    format!("`{w}` (the header {rule} `{want}`)"),
                ))
            }
            None => {
                return Err(err(
                    None,
                    format!("the header `{header}` with {} column(s)", names.len()),
                    if exact {
                        format!("the {}-column header `{want}`", columns.len())
                    } else {
                        format!("a header beginning `{want}`")
                    },
                ))
            }
        }
    }
    if exact && names.len() > columns.len() {
        return Err(err(
            Some(columns.len() + 1),
            format!("header `{}` after the last column", names[columns.len()]),
            format!("exactly the header `{want}`"),
        ));
    }
    Ok(hline)
}
