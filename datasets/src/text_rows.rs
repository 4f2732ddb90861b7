//! The field and row checks shared by the text adapters (ETH-UCY `frame ped x y`, SocialVAE NBA
//! `frame agent x y group`): numbers, integer ids, finite coordinates, one row per (frame, id).
//! Every error names the file, the line and the column.

use std::collections::HashMap;
use std::path::Path;

use crate::error::{LineError, Result, line_err};
use crate::recording::{Recording, Row};

/// A decimal number.
pub(crate) fn number(path: &Path, line: usize, column: &'static str, field: &str) -> Result<f64> {
    field.parse::<f64>().map_err(|_| {
        line_err(
            path,
            line,
            LineError::NotNumeric {
                column,
                field: field.to_string(),
            },
        )
    })
}

/// An id or frame number, written as an integer or an integral float (`780`, `1.0`).
pub(crate) fn integer(path: &Path, line: usize, column: &'static str, field: &str) -> Result<i64> {
    let v = number(path, line, column, field)?;
    // A fraction would be silently truncated; beyond 9e15 an f64 no longer holds every integer
    // (and frame arithmetic could overflow i64).
    if !v.is_finite() || v.fract() != 0.0 || v.abs() > 9.0e15 {
        return Err(line_err(
            path,
            line,
            LineError::NotInteger {
                column,
                field: field.to_string(),
            },
        ));
    }
    Ok(v as i64)
}

/// A coordinate that is finite as an `f32`.
pub(crate) fn coordinate(
    path: &Path,
    line: usize,
    column: &'static str,
    field: &str,
) -> Result<f32> {
    let f = number(path, line, column, field)? as f32;
    if !f.is_finite() {
        return Err(line_err(
            path,
            line,
            LineError::NonFinite {
                column,
                field: field.to_string(),
            },
        ));
    }
    Ok(f)
}

/// The rows of one recording, at most one per (frame, id).
pub(crate) struct Rows {
    rows: Vec<Row>,
    seen: HashMap<(i64, i64), usize>,
}

impl Rows {
    pub(crate) fn with_capacity(n: usize) -> Self {
        Self {
            rows: Vec::with_capacity(n),
            seen: HashMap::with_capacity(n),
        }
    }

    /// Adds the row read on `line`; a second row of the same agent in the same frame is an
    /// error naming both lines.
    pub(crate) fn push(&mut self, path: &Path, line: usize, row: Row) -> Result<()> {
        let (frame, id) = (row.frame, row.id);
        if let Some(first_line) = self.seen.insert((frame, id), line) {
            return Err(line_err(
                path,
                line,
                LineError::Duplicate {
                    frame,
                    id,
                    first_line,
                },
            ));
        }
        self.rows.push(row);
        Ok(())
    }

    pub(crate) fn into_recording(self, path: &Path) -> Recording {
        Recording {
            path: path.into(),
            rows: self.rows,
        }
    }
}
