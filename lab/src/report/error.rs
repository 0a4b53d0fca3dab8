//! The one error type of the report layer.

use crate::io::InputError;
use std::path::PathBuf;

/// Everything that can go wrong while reading, merging or writing results, reports and plots.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A file could not be read, written, created or listed.
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        /// What was being done: "read", "write", "create directory", "list", ...
        action: &'static str,
        /// The file or directory.
        path: PathBuf,
        /// The operating system's reason.
        #[source]
        source: std::io::Error,
    },

    /// A bad `results.csv`: names the file, line, column, what was found and what was expected.
    #[error(transparent)]
    Input(Box<InputError>),

    /// A text field that cannot be written to `results.csv` as one plain cell.
    #[error("cannot write {field} `{value}` to results.csv: {reason}")]
    Unwritable {
        /// The column ("mode", "env", "delay_ms" or "wall_ms").
        field: &'static str,
        /// The offending value.
        value: String,
        /// Why it cannot be written.
        reason: String,
    },

    /// Two rows of one sweep share the same (mode, delay_ms, seed, env).
    #[error("{0}")]
    Duplicate(Box<DuplicateTrial>),

    /// The parallel vectors of a time series have different lengths.
    #[error("series {series}: field `{field}` has {found} samples, expected {expected} (as many as `{reference}`)")]
    SeriesLength {
        /// The series type, e.g. "ParamsTrace".
        series: &'static str,
        /// The field whose length is wrong.
        field: &'static str,
        /// The field the length is compared with.
        reference: &'static str,
        /// Its length.
        found: usize,
        /// The reference field's length.
        expected: usize,
    },

    /// plotters failed while drawing (or the embedded font could not be loaded).
    #[error("cannot draw {}: {message}", path.display())]
    Plot {
        /// The SVG file being drawn.
        path: PathBuf,
        /// plotters' description of the failure.
        message: String,
    },

    /// A call that needs input got none (e.g. `merge` with no shard directories).
    #[error("{0}")]
    NoInput(String),
}

/// The same trial twice: where each occurrence is.
#[derive(Debug, Clone, PartialEq)]
pub struct DuplicateTrial {
    /// The trial's mode.
    pub mode: String,
    /// The trial's delay, as written in the CSV.
    pub delay_ms: String,
    /// The trial's seed.
    pub seed: u64,
    /// The trial's environment.
    pub env: String,
    /// The file the first occurrence came from.
    pub first_file: PathBuf,
    /// 1-based line of the first occurrence.
    pub first_line: usize,
    /// The file the second occurrence came from (may equal `first_file`).
    pub second_file: PathBuf,
    /// 1-based line of the second occurrence.
    pub second_line: usize,
}

impl std::fmt::Display for DuplicateTrial {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "duplicate trial (mode {}, delay_ms {}, seed {}, env {}): {} line {} and {} line {}",
            self.mode,
            self.delay_ms,
            self.seed,
            self.env,
            self.first_file.display(),
            self.first_line,
            self.second_file.display(),
            self.second_line
        )
    }
}

impl From<InputError> for ReportError {
    fn from(e: InputError) -> Self {
        ReportError::Input(Box::new(e))
    }
}

impl ReportError {
    /// An I/O error on `path`.
    pub fn io(action: &'static str, path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        ReportError::Io {
            action,
            path: path.into(),
            source,
        }
    }
}
