//! File formats: the `docs/ESTIMATION.md` record CSV in, estimator and analysis CSVs out.

mod error;
mod number;
mod record_csv;
pub mod table;

pub(crate) use error::check_arg;
pub use error::InputError;
pub use number::fmt_f64;
pub use record_csv::{read_records, read_records_from_str, write_records, RECORD_HEADER};

use std::io::Write;
use std::path::Path;

/// Opens `path` for writing, or stdout when `path` is `None`, buffered.
pub fn output(path: Option<&Path>) -> anyhow::Result<Box<dyn Write>> {
    use anyhow::Context;
    Ok(match path {
        Some(p) => Box::new(std::io::BufWriter::new(
            std::fs::File::create(p).with_context(|| format!("cannot create {}", p.display()))?,
        )),
        None => Box::new(std::io::BufWriter::new(std::io::stdout().lock())),
    })
}
