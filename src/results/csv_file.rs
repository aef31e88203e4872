//! CSV files of a results folder, written and read with the `csv` crate, one number format:
//!
//! * a float is written in Rust's shortest round-trip form with a decimal point always present
//!   (`150.0`, `0.1`, `0.000012`, never `150` nor `1e-5`), so every column that holds numbers has one
//!   dtype (float) in every run, and parsing a cell gives back the very f64 that was written;
//! * a value that is absent or not finite is an empty cell (never `NaN` or `inf`);
//! * a text cell is quoted by the `csv` crate only when it holds a comma, a quote or a line break.
//!
//! [`CsvReader`] streams a file row by row (metrics.csv may have 10⁶ rows); [`CsvTable`] holds a
//! small one in memory. Both check that every row has the header's number of cells and name the
//! file, the line and the column in their errors ([`ResultsError`]).

use std::collections::VecDeque;
use std::fs::File;
use std::io::{self, BufReader, Read, Write};
use std::path::{Path, PathBuf};

use super::atomic::write_atomic_with;
use super::error::ResultsError;

/// A float as a CSV cell: shortest round-trip digits with a decimal point (`0.0`, `150.0`,
/// `0.1`); empty when `x` is NaN or infinite.
pub fn float_cell(x: f64) -> String {
    if !x.is_finite() {
        return String::new();
    }
    // Display never uses an exponent and is the shortest form that parses back to `x`.
    let mut s = format!("{x}");
    if !s.contains('.') {
        s.push_str(".0");
    }
    s
}

/// [`float_cell`] of a value that may be absent (empty cell).
pub fn opt_float_cell(x: Option<f64>) -> String {
    x.map(float_cell).unwrap_or_default()
}

/// A cell that is neither empty nor a number (the caller names file, line and column).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NotAFloat;

/// A cell as a float: `Ok(None)` for an empty cell, `Ok(Some(NaN))` (or ±∞) for the `NaN`/`inf`
/// spellings other tools write, [`NotAFloat`] for anything else.
pub fn parse_float(cell: &str) -> Result<Option<f64>, NotAFloat> {
    let c = cell.trim();
    if c.is_empty() {
        return Ok(None);
    }
    c.parse::<f64>().map(Some).map_err(|_| NotAFloat)
}

fn csv_error(path: &Path, e: csv::Error) -> ResultsError {
    let line = e.position().map_or(0, |p| p.line());
    if e.is_io_error() {
        return ResultsError::Io {
            path: path.to_path_buf(),
            source: io::Error::from(e),
        };
    }
    ResultsError::MalformedCsv {
        path: path.to_path_buf(),
        line,
        reason: e.to_string(),
    }
}

fn reader_builder() -> csv::ReaderBuilder {
    let mut b = csv::ReaderBuilder::new();
    // The header is read as the first record (to report an empty file), and row lengths are
    // checked here so the error can say which line and how many cells.
    b.has_headers(false).flexible(true);
    b
}

/// Counts the line breaks of what the CSV parser reads, so that a row's line is the file's line
/// (the `csv` crate does not count the blank lines it skips).
struct LineCounter<R> {
    inner: R,
    /// Bytes read so far.
    offset: u64,
    /// Offsets of the line breaks (`\n`) read but not yet passed by a row, and whether a `\r`
    /// came just before each.
    breaks: VecDeque<(u64, bool)>,
    /// Whether the last byte read was `\r`.
    last_cr: bool,
    /// Line breaks before the current row.
    passed: u64,
}

impl<R: Read> Read for LineCounter<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = self.inner.read(buf)?;
        for (i, &b) in buf[..n].iter().enumerate() {
            if b == b'\n' {
                self.breaks
                    .push_back((self.offset + i as u64, self.last_cr));
            }
            self.last_cr = b == b'\r';
        }
        self.offset += n as u64;
        Ok(n)
    }
}

impl<R> LineCounter<R> {
    /// The 1-based line of a row the parser started at byte `offset` (offsets only grow from call
    /// to call). The parser's start includes the blank lines it skipped before the row.
    fn line_at(&mut self, offset: u64) -> u64 {
        while self.breaks.front().is_some_and(|&(b, _)| b < offset) {
            self.breaks.pop_front();
            self.passed += 1;
        }
        let mut at = offset;
        while let Some(&(b, cr)) = self.breaks.front() {
            if b == at || (cr && b == at + 1) {
                self.breaks.pop_front();
                self.passed += 1;
                at = b + 1;
            } else {
                break;
            }
        }
        self.passed + 1
    }
}

/// A CSV file read row by row: [`CsvReader::advance`], then the accessors of the current row.
pub struct CsvReader<R: Read> {
    path: PathBuf,
    inner: csv::Reader<LineCounter<R>>,
    header: Vec<String>,
    record: csv::StringRecord,
    line: u64,
}

impl CsvReader<BufReader<File>> {
    /// Opens `path` and reads its header.
    pub fn open(path: &Path) -> Result<Self, ResultsError> {
        let f = File::open(path).map_err(|e| ResultsError::Io {
            path: path.to_path_buf(),
            source: e,
        })?;
        Self::from_reader(path, BufReader::with_capacity(1 << 20, f))
    }
}

impl<R: Read> CsvReader<R> {
    /// Reads the header from `r`; `path` names the file in errors.
    pub fn from_reader(path: &Path, r: R) -> Result<Self, ResultsError> {
        let mut inner = reader_builder().from_reader(LineCounter {
            inner: r,
            offset: 0,
            breaks: VecDeque::new(),
            last_cr: false,
            passed: 0,
        });
        let mut record = csv::StringRecord::new();
        let got = inner
            .read_record(&mut record)
            .map_err(|e| csv_error(path, e))?;
        if !got || record.iter().all(|c| c.trim().is_empty()) {
            return Err(ResultsError::Empty {
                path: path.to_path_buf(),
            });
        }
        Ok(Self {
            path: path.to_path_buf(),
            header: record.iter().map(String::from).collect(),
            inner,
            record,
            line: 1,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The column names, in file order.
    pub fn header(&self) -> &[String] {
        &self.header
    }

    /// The index of column `name`, if the file has it.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// The index of column `name`, or an error naming the file and its columns.
    pub fn require_column(&self, name: &str) -> Result<usize, ResultsError> {
        self.column(name)
            .ok_or_else(|| ResultsError::MissingColumn {
                path: self.path.clone(),
                column: name.to_string(),
                columns: self.header.clone(),
            })
    }

    /// Moves to the next row (blank lines are skipped); `false` at the end of the file. A row with
    /// another number of cells than the header is an error.
    pub fn advance(&mut self) -> Result<bool, ResultsError> {
        let got = self
            .inner
            .read_record(&mut self.record)
            .map_err(|e| csv_error(&self.path, e))?;
        if !got {
            return Ok(false);
        }
        let start = self.record.position().map_or(0, |p| p.byte());
        self.line = self.inner.get_mut().line_at(start);
        if self.record.len() != self.header.len() {
            return Err(ResultsError::CellCount {
                path: self.path.clone(),
                line: self.line,
                found: self.record.len(),
                expected: self.header.len(),
            });
        }
        Ok(true)
    }

    /// The line of the current row (1 is the header).
    pub fn line(&self) -> u64 {
        self.line
    }

    /// Cell `c` of the current row.
    pub fn cell(&self, c: usize) -> &str {
        self.record.get(c).unwrap_or("")
    }

    /// The cells of the current row.
    pub fn cells(&self) -> impl Iterator<Item = &str> {
        self.record.iter()
    }

    /// The current row as owned cells.
    pub fn row(&self) -> Vec<String> {
        self.record.iter().map(String::from).collect()
    }

    /// Cell `c` of the current row as a float ([`parse_float`]); an error names file, line and
    /// column.
    pub fn float(&self, c: usize) -> Result<Option<f64>, ResultsError> {
        let cell = self.cell(c);
        parse_float(cell).map_err(|NotAFloat| ResultsError::NotANumber {
            path: self.path.clone(),
            line: self.line,
            column: self.header.get(c).cloned().unwrap_or_default(),
            cell: cell.to_string(),
        })
    }
}

/// A small CSV file held in memory as text cells (pareto.csv, slip_table.csv, …).
#[derive(Clone, Debug)]
pub struct CsvTable {
    pub path: PathBuf,
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
    /// The file line of each row (for errors).
    pub lines: Vec<u64>,
}

impl CsvTable {
    /// Reads all of `path`; every row must have the header's number of cells.
    pub fn read(path: &Path) -> Result<Self, ResultsError> {
        let mut r = CsvReader::open(path)?;
        let (mut rows, mut lines) = (Vec::new(), Vec::new());
        while r.advance()? {
            rows.push(r.row());
            lines.push(r.line());
        }
        Ok(Self {
            path: path.to_path_buf(),
            header: r.header.clone(),
            rows,
            lines,
        })
    }

    /// The index of column `name`, or an error naming the file and its columns.
    pub fn col(&self, name: &str) -> Result<usize, ResultsError> {
        self.header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| ResultsError::MissingColumn {
                path: self.path.clone(),
                column: name.to_string(),
                columns: self.header.clone(),
            })
    }

    /// The number in row `r`, column `c`; `None` for an empty cell.
    pub fn float(&self, r: usize, c: usize) -> Result<Option<f64>, ResultsError> {
        let cell = &self.rows[r][c];
        parse_float(cell).map_err(|NotAFloat| ResultsError::NotANumber {
            path: self.path.clone(),
            line: self.lines[r],
            column: self.header[c].clone(),
            cell: cell.clone(),
        })
    }
}

/// Writes a header and rows of cells as CSV into `w` (a cell with a comma, quote or line break is
/// quoted).
pub fn write_records<W: Write, S: AsRef<str>>(
    w: W,
    header: &[S],
    rows: impl IntoIterator<Item = Vec<String>>,
) -> io::Result<()> {
    let mut cw = csv::WriterBuilder::new().from_writer(w);
    cw.write_record(header.iter().map(|h| h.as_ref()))?;
    for r in rows {
        cw.write_record(&r)?;
    }
    cw.flush()
}

/// A header and rows as CSV text.
pub fn csv_text<S: AsRef<str>>(
    header: &[S],
    rows: impl IntoIterator<Item = Vec<String>>,
) -> String {
    let mut buf = Vec::new();
    write_records(&mut buf, header, rows).expect("writing to memory");
    String::from_utf8(buf).expect("cells are UTF-8")
}

/// Writes a header and rows to `path` as CSV, atomically.
pub fn write_csv<S: AsRef<str>>(
    path: &Path,
    header: &[S],
    rows: impl IntoIterator<Item = Vec<String>>,
) -> Result<(), ResultsError> {
    write_atomic_with(path, |w| {
        write_records(w, header, rows).map_err(|e| ResultsError::Io {
            path: path.to_path_buf(),
            source: e,
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats_always_have_a_decimal_point_and_round_trip() {
        assert_eq!(float_cell(0.0), "0.0");
        assert_eq!(float_cell(-0.0), "-0.0");
        assert_eq!(float_cell(150.0), "150.0");
        assert_eq!(float_cell(0.1), "0.1");
        assert_eq!(float_cell(1e-5), "0.00001");
        assert_eq!(float_cell(1e21), "1000000000000000000000.0");
        assert_eq!(float_cell(f64::NAN), "");
        assert_eq!(float_cell(f64::INFINITY), "");
        assert_eq!(opt_float_cell(None), "");
        for x in [
            1.0 / 3.0,
            1e-300,
            6.02214076e23,
            -2.5e-7,
            1100.0,
            f64::MIN_POSITIVE,
        ] {
            let c = float_cell(x);
            assert!(c.contains('.'), "{c}");
            assert_eq!(c.parse::<f64>().unwrap().to_bits(), x.to_bits(), "{c}");
        }
    }

    #[test]
    fn reader_names_file_line_and_column() {
        let p = Path::new("m.csv");
        let text = "a,b\n1.0,2.0\n\n3.0,x\n4.0\n";
        // A tiny buffer (line breaks arrive in pieces), blank lines and CRLF.
        let small = std::io::BufReader::with_capacity(3, text.as_bytes());
        let mut r2 = CsvReader::from_reader(p, small).unwrap();
        let mut lines = Vec::new();
        while let Ok(true) = r2.advance() {
            lines.push(r2.line());
        }
        assert_eq!(lines, [2, 4]);
        let crlf = "a,b\r\n1.0,2.0\r\n\r\n\r\n3.0,4.0\r\n\"x\ny\",1.0\r\n5.0,6.0\r\n";
        let mut r3 = CsvReader::from_reader(p, crlf.as_bytes()).unwrap();
        let mut lines = Vec::new();
        while let Ok(true) = r3.advance() {
            lines.push(r3.line());
        }
        assert_eq!(
            lines,
            [2, 5, 6, 8],
            "a quoted line break counts for the next row"
        );
        let mut r = CsvReader::from_reader(p, text.as_bytes()).unwrap();
        assert_eq!(r.header(), ["a", "b"]);
        assert!(r.advance().unwrap());
        assert_eq!((r.line(), r.float(1).unwrap()), (2, Some(2.0)));
        assert!(r.advance().unwrap(), "the blank line is skipped");
        assert_eq!(r.line(), 4);
        let e = r.float(1).unwrap_err().to_string();
        assert_eq!(e, "m.csv:4: column `b`: `x` is not a number");
        let e = r.advance().unwrap_err().to_string();
        assert_eq!(e, "m.csv:5: 1 cells, expected 2");
        let e = CsvReader::from_reader(p, "".as_bytes())
            .err()
            .unwrap()
            .to_string();
        assert_eq!(e, "m.csv is empty (no header)");
    }

    #[test]
    fn written_text_cells_are_quoted_only_when_needed_and_read_back() {
        let rows = vec![
            vec!["plain".to_string(), float_cell(2.0), String::new()],
            vec!["with, comma".to_string(), float_cell(0.5), "x".into()],
        ];
        let text = csv_text(&["name", "value", "note"], rows.clone());
        assert_eq!(text, "name,value,note\nplain,2.0,\n\"with, comma\",0.5,x\n");
        let mut r = CsvReader::from_reader(Path::new("t.csv"), text.as_bytes()).unwrap();
        let mut back = Vec::new();
        while r.advance().unwrap() {
            back.push(r.row());
        }
        assert_eq!(back, rows);
    }
}
