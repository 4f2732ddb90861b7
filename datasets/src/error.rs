//! Errors of the dataset adapters. Every variant names the file and, where there is one, the line
//! (text formats) or the header field (npy), so that a bad input can be found and fixed by hand.

use std::fmt;
use std::path::PathBuf;

/// What is wrong with one line of a text file.
#[derive(Debug, Clone, PartialEq)]
pub enum LineError {
    /// The line does not have the expected number of fields.
    ColumnCount {
        /// Fields the format has.
        expected: usize,
        /// Fields found on the line.
        found: usize,
    },
    /// A field that must be a number is not one.
    NotNumeric {
        /// Name of the column (`frame`, `x`, …).
        column: &'static str,
        /// The text found there.
        field: String,
    },
    /// A coordinate is NaN or infinite.
    NonFinite {
        /// Name of the column.
        column: &'static str,
        /// The text found there.
        field: String,
    },
    /// An id column holds a number that is not an integer.
    NotInteger {
        /// Name of the column.
        column: &'static str,
        /// The text found there.
        field: String,
    },
    /// The same (frame, id) pair occurs twice.
    Duplicate {
        /// Frame id.
        frame: i64,
        /// Agent id.
        id: i64,
        /// Line of the first occurrence (1-based).
        first_line: usize,
    },
    /// The line is not valid JSON or not one of the expected objects.
    Json(String),
    /// A field has a value outside what the format allows.
    Invalid(String),
}

impl fmt::Display for LineError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LineError::ColumnCount { expected, found } => {
                write!(
                    f,
                    "wrong column count: expected {expected} fields, found {found}"
                )
            }
            LineError::NotNumeric { column, field } => {
                write!(f, "non-numeric field in column `{column}`: {field:?}")
            }
            LineError::NonFinite { column, field } => {
                write!(f, "non-finite coordinate in column `{column}`: {field:?}")
            }
            LineError::NotInteger { column, field } => {
                write!(f, "id column `{column}` is not an integer: {field:?}")
            }
            LineError::Duplicate {
                frame,
                id,
                first_line,
            } => write!(
                f,
                "duplicate (frame, id) pair ({frame}, {id}); first seen on line {first_line}"
            ),
            LineError::Json(msg) => write!(f, "invalid JSON record: {msg}"),
            LineError::Invalid(msg) => write!(f, "{msg}"),
        }
    }
}

/// One file that failed `verify`.
#[derive(Debug, Clone, PartialEq)]
pub struct VerifyFailure {
    /// The file.
    pub path: PathBuf,
    /// What is wrong with it.
    pub problem: String,
}

/// Every error the crate returns.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A line of a text file is malformed.
    #[error("{}:{line}: {kind}", path.display())]
    Line {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        kind: LineError,
    },
    /// An npy header field does not match the expected array.
    #[error("{}: npy header field `{field}`: {msg}", path.display())]
    NpyHeader {
        /// The file.
        path: PathBuf,
        /// Header field: `magic`, `descr`, `fortran_order`, `shape`.
        field: &'static str,
        /// Expected and found values.
        msg: String,
    },
    /// A value inside an npy array is invalid.
    #[error("{}: npy element [{sample}, {t}, {agent}, {axis}]: {msg}", path.display())]
    NpyValue {
        /// The file.
        path: PathBuf,
        /// Index along the first axis.
        sample: usize,
        /// Time step.
        t: usize,
        /// Agent.
        agent: usize,
        /// 0 = x, 1 = y.
        axis: usize,
        /// What is wrong.
        msg: String,
    },
    /// The file ends early.
    #[error("{}: truncated file: {msg}", path.display())]
    Truncated {
        /// The file.
        path: PathBuf,
        /// How much was expected.
        msg: String,
    },
    /// A split or part holds no files or no sequences.
    #[error("empty split: {what} ({})", dir.display())]
    EmptySplit {
        /// Which split/part.
        what: String,
        /// The directory that was read.
        dir: PathBuf,
    },
    /// A file the split constants require is missing, or an unexpected file is present.
    #[error("{}: {msg}", path.display())]
    Layout {
        /// The file or directory.
        path: PathBuf,
        /// What was expected.
        msg: String,
    },
    /// Files failed checksum verification.
    #[error("{} file(s) failed verification in {}:\n{}", failures.len(), dir.display(), format_failures(failures))]
    Verify {
        /// The dataset directory.
        dir: PathBuf,
        /// One entry per bad file.
        failures: Vec<VerifyFailure>,
    },
    /// A download failed; the message says what to fetch by hand.
    #[error("download failed: {url}: {reason}\n{manual}")]
    Download {
        /// The URL.
        url: String,
        /// The transport or HTTP error.
        reason: String,
        /// What to download by hand and where to put it.
        manual: String,
    },
    /// A tar archive could not be unpacked.
    #[error("{}: archive: {msg}", path.display())]
    Archive {
        /// The archive.
        path: PathBuf,
        /// What is wrong.
        msg: String,
    },
    /// A configuration value is out of range.
    #[error("invalid configuration: {0}")]
    Config(String),
}

fn format_failures(failures: &[VerifyFailure]) -> String {
    failures
        .iter()
        .map(|f| format!("  {}: {}", f.path.display(), f.problem))
        .collect::<Vec<_>>()
        .join("\n")
}

/// `Result` with [`DataError`].
pub type Result<T, E = DataError> = std::result::Result<T, E>;

pub(crate) fn io_err(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> DataError {
    let path = path.into();
    move |source| DataError::Io { path, source }
}

pub(crate) fn line_err(path: &std::path::Path, line: usize, kind: LineError) -> DataError {
    DataError::Line {
        path: path.to_path_buf(),
        line,
        kind,
    }
}

/// Reads a text file; bytes that are not UTF-8 are an error naming the line they are on.
pub(crate) fn read_text(path: &std::path::Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(io_err(path))?;
    String::from_utf8(bytes).map_err(|e| {
        let valid = e.utf8_error().valid_up_to();
        let line = e.as_bytes()[..valid]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1;
        line_err(path, line, LineError::Invalid("not UTF-8 text".into()))
    })
}
