//! Line records of the run folder's text files.
//!
//! Owns the rules shared by every CSV and JSON-lines file of a run folder:
//! a complete line ends with `\n`; a last line without one was torn by a
//! process killed mid-write and is dropped (and reported); blank lines are
//! skipped; anything else that does not parse is an error with its line number.
//! The CSV files hold numbers only, so a comma split is the whole grammar.

use std::path::{Path, PathBuf};

use crate::error::ReadError;

/// One line of a file with its 1-based number.
pub(crate) struct Line<'a> {
    pub number: usize,
    pub text: &'a str,
}

/// The complete lines of a file, and the number of a torn last line if any.
pub(crate) struct Lines<'a> {
    pub lines: Vec<Line<'a>>,
    pub torn: Option<usize>,
}

/// Reads a whole file, naming it in the error.
pub(crate) fn read_bytes(path: &Path) -> Result<Vec<u8>, ReadError> {
    std::fs::read(path).map_err(|source| ReadError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Splits `bytes` into lines; see the module docs for the rules.
pub(crate) fn split_lines<'a>(path: &Path, bytes: &'a [u8]) -> Result<Lines<'a>, ReadError> {
    let mut lines = Vec::new();
    let mut torn = None;
    let mut segments = bytes.split(|&b| b == b'\n').enumerate().peekable();
    while let Some((index, segment)) = segments.next() {
        let number = index + 1;
        let last = segments.peek().is_none();
        if last {
            // After the final '\n' split yields an empty segment: nothing torn.
            if !segment.is_empty() {
                torn = Some(number);
            }
            break;
        }
        let text = std::str::from_utf8(segment).map_err(|_| ReadError::Inconsistent {
            path: path.to_path_buf(),
            line: number,
            message: "line is not valid UTF-8".into(),
        })?;
        let text = text.strip_suffix('\r').unwrap_or(text);
        if text.trim().is_empty() {
            continue;
        }
        lines.push(Line { number, text });
    }
    Ok(Lines { lines, torn })
}

/// A CSV file: its header and complete data lines.
pub(crate) struct Table<'a> {
    pub path: PathBuf,
    header: Vec<&'a str>,
    header_text: &'a str,
    pub rows: Vec<Line<'a>>,
    pub torn: Option<usize>,
}

impl<'a> Table<'a> {
    /// Splits `bytes` into a header and data lines.
    pub fn parse(path: &Path, bytes: &'a [u8]) -> Result<Self, ReadError> {
        let Lines { mut lines, torn } = split_lines(path, bytes)?;
        if lines.is_empty() {
            return Err(ReadError::Empty {
                path: path.to_path_buf(),
            });
        }
        let header_line = lines.remove(0);
        let header = header_line.text.split(',').map(str::trim).collect();
        Ok(Self {
            path: path.to_path_buf(),
            header,
            header_text: header_line.text,
            rows: lines,
            torn,
        })
    }

    /// The index of a named column.
    pub fn column(&self, name: &str) -> Result<usize, ReadError> {
        self.header
            .iter()
            .position(|c| *c == name)
            .ok_or_else(|| ReadError::MissingColumn {
                path: self.path.clone(),
                column: name.into(),
                header: self.header_text.into(),
            })
    }

    /// The indices of several named columns, in the order given.
    pub fn columns<const N: usize>(&self, names: [&str; N]) -> Result<[usize; N], ReadError> {
        let mut out = [0; N];
        for (slot, name) in out.iter_mut().zip(names) {
            *slot = self.column(name)?;
        }
        Ok(out)
    }

    /// Splits one data line into exactly as many fields as the header has.
    pub fn fields<'l>(&'l self, line: &'l Line<'a>) -> Result<Fields<'l, 'a>, ReadError> {
        let values: Vec<&'a str> = line.text.split(',').map(str::trim).collect();
        if values.len() != self.header.len() {
            return Err(ReadError::FieldCount {
                path: self.path.clone(),
                line: line.number,
                expected: self.header.len(),
                found: values.len(),
            });
        }
        Ok(Fields {
            table: self,
            line,
            values,
        })
    }
}

/// The fields of one CSV line, with typed accessors that name the line on error.
pub(crate) struct Fields<'l, 'a> {
    table: &'l Table<'a>,
    line: &'l Line<'a>,
    values: Vec<&'a str>,
}

impl Fields<'_, '_> {
    fn bad(&self, column: usize, expected: &'static str) -> ReadError {
        ReadError::BadNumber {
            path: self.table.path.clone(),
            line: self.line.number,
            column: self.table.header[column].into(),
            text: self.values[column].into(),
            expected,
        }
    }

    /// A float; NaN and infinities are accepted (a metric may be undefined).
    pub fn f64(&self, column: usize) -> Result<f64, ReadError> {
        self.values[column]
            .parse()
            .map_err(|_| self.bad(column, "a number"))
    }

    /// A finite float.
    pub fn finite(&self, column: usize) -> Result<f64, ReadError> {
        match self.values[column].parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.bad(column, "a finite number")),
        }
    }

    /// Three consecutive-or-not finite floats.
    pub fn vec3(&self, columns: [usize; 3]) -> Result<[f64; 3], ReadError> {
        Ok([
            self.finite(columns[0])?,
            self.finite(columns[1])?,
            self.finite(columns[2])?,
        ])
    }

    /// An unsigned integer.
    pub fn u64(&self, column: usize) -> Result<u64, ReadError> {
        self.values[column]
            .parse()
            .map_err(|_| self.bad(column, "an unsigned integer"))
    }

    /// A non-negative whole number written either as `5` or `5.0`.
    pub fn count(&self, column: usize) -> Result<u32, ReadError> {
        if let Ok(v) = self.values[column].parse::<u32>() {
            return Ok(v);
        }
        match self.values[column].parse::<f64>() {
            Ok(v) if v >= 0.0 && v.fract() == 0.0 && v <= f64::from(u32::MAX) => Ok(v as u32),
            _ => Err(self.bad(column, "a non-negative whole number")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn torn_last_line_is_reported_not_returned() {
        let lines = split_lines(Path::new("f"), b"a\nb\nc,1").unwrap();
        assert_eq!(lines.lines.len(), 2);
        assert_eq!(lines.torn, Some(3));
    }

    #[test]
    fn complete_file_has_no_torn_line() {
        let lines = split_lines(Path::new("f"), b"a\r\n\nb\n").unwrap();
        let texts: Vec<_> = lines.lines.iter().map(|l| (l.number, l.text)).collect();
        assert_eq!(texts, vec![(1, "a"), (3, "b")]);
        assert_eq!(lines.torn, None);
    }
}
