//! Reading numbers out of CSV records with errors that name the file, the
//! line and the column (shared by `register` and `retarget`).

use anyhow::{bail, Context, Result};

/// Column `index` of `record` as a finite number; `at` names the file and
/// line, `header` the columns.
pub(crate) fn finite_number(
    record: &csv::StringRecord,
    header: &csv::StringRecord,
    index: usize,
    at: &str,
) -> Result<f64> {
    let text = record.get(index).unwrap_or("");
    let column = header.get(index).unwrap_or("?");
    let value: f64 = text
        .parse()
        .with_context(|| format!("{at}: column {column}: {text:?} is not a number"))?;
    if !value.is_finite() {
        bail!("{at}: column {column}: {text:?} is not a finite number");
    }
    Ok(value)
}
