//! Errors of reading a run folder.
//!
//! Owns [`ReadError`], the one typed error of [`crate::read_run`]: every
//! variant names the file and, where there is one, the 1-based line, so a user
//! can open the file at the right place (`trajectory.csv:57: ...`).

use std::path::PathBuf;

/// What went wrong while reading a run folder.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be opened or read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// The file has no header line (or nothing at all).
    #[error("{}: empty file (expected a header line)", path.display())]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The header lacks a column this crate needs.
    #[error("{}:1: header has no column `{column}` (header: `{header}`)", path.display())]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The missing column.
        column: String,
        /// The header as found.
        header: String,
    },
    /// A line has the wrong number of comma-separated fields.
    #[error("{}:{line}: expected {expected} fields, found {found}", path.display())]
    FieldCount {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// Fields in the header.
        expected: usize,
        /// Fields on this line.
        found: usize,
    },
    /// A field is not a number of the expected kind.
    #[error("{}:{line}: column `{column}`: `{text}` is not {expected}", path.display())]
    BadNumber {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// The column name.
        column: String,
        /// The offending text.
        text: String,
        /// What would be valid ("a finite number", "an unsigned integer").
        expected: &'static str,
    },
    /// A line is well formed but contradicts the lines before it
    /// (ticks going backwards, an agent id out of range or repeated, ...).
    #[error("{}:{line}: {message}", path.display())]
    Inconsistent {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong and what would be valid.
        message: String,
    },
    /// A line of a JSON-lines file is not a JSON object with the required keys.
    #[error("{}:{line}: {message}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// `scenario.toml` does not parse as TOML (the message carries toml's
    /// line and column).
    #[error("{}: {message}", path.display())]
    Toml {
        /// The file.
        path: PathBuf,
        /// toml's rendering of the error, with line and column.
        message: String,
    },
    /// `scenario.toml` lacks a key or has a value of the wrong kind.
    #[error("{}: key `{key}`: {message}", path.display())]
    Key {
        /// The file.
        path: PathBuf,
        /// Dotted key, e.g. `agent.body_radius`.
        key: String,
        /// What is wrong and what would be valid.
        message: String,
    },
    /// The file parsed but holds no complete record.
    #[error("{}: no complete data line", path.display())]
    NoData {
        /// The file.
        path: PathBuf,
    },
}
