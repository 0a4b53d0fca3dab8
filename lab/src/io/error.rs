//! The one error type for bad input: it names the file, line, column, what was found and what
//! was expected.

use std::fmt;

/// Bad input data or arguments. `teleop-lab` exits with status 2 on it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputError {
    /// The file (or argument) the bad value came from.
    pub source: String,
    /// 1-based line number, when the input is a file.
    pub line: Option<usize>,
    /// 1-based column number and the column's name, when known.
    pub column: Option<(usize, String)>,
    /// What was found, quoted as in the input.
    pub found: String,
    /// What was expected.
    pub expected: String,
}

impl InputError {
    /// An error about a whole source (e.g. an empty file or an argument).
    pub fn whole(
        source: impl Into<String>,
        found: impl Into<String>,
        expected: impl Into<String>,
    ) -> Self {
        InputError {
            source: source.into(),
            line: None,
            column: None,
            found: found.into(),
            expected: expected.into(),
        }
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.source)?;
        if let Some(line) = self.line {
            write!(f, ", line {line}")?;
        }
        if let Some((col, name)) = &self.column {
            write!(f, ", column {col} ({name})")?;
        }
        write!(f, ": found {}, expected {}", self.found, self.expected)
    }
}

impl std::error::Error for InputError {}

/// Checks a numeric argument; `what` says what is expected.
pub(crate) fn check_arg(name: &str, v: f64, ok: bool, what: &str) -> Result<f64, InputError> {
    if ok && v.is_finite() {
        Ok(v)
    } else {
        Err(InputError::whole(name, format!("{v}"), what))
    }
}
