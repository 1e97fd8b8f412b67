//! A minimal CSV writer with a fixed schema, flushed per row.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

/// One CSV cell.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    /// An integer.
    Int(i64),
    /// A float, written with Rust's shortest round-trip formatting; non-finite values as `nan`/`inf`.
    Float(f64),
    /// Text (quoted when it holds a comma, quote or newline).
    Text(String),
    /// Nothing (an empty cell, e.g. a loss before training starts).
    Empty,
}

impl From<f64> for Cell {
    fn from(v: f64) -> Self {
        Cell::Float(v)
    }
}
impl From<f32> for Cell {
    fn from(v: f32) -> Self {
        Cell::Float(v as f64)
    }
}
impl From<u64> for Cell {
    fn from(v: u64) -> Self {
        Cell::Int(v as i64)
    }
}
impl From<bool> for Cell {
    fn from(v: bool) -> Self {
        Cell::Int(v as i64)
    }
}
impl From<&str> for Cell {
    fn from(v: &str) -> Self {
        Cell::Text(v.to_string())
    }
}
impl<T: Into<Cell>> From<Option<T>> for Cell {
    fn from(v: Option<T>) -> Self {
        v.map_or(Cell::Empty, Into::into)
    }
}

/// A CSV file whose columns are fixed when it opens.
#[derive(Debug)]
pub struct CsvWriter {
    out: BufWriter<File>,
    columns: usize,
    line: String,
}

impl CsvWriter {
    /// Creates `path` (which must not exist) and writes the header.
    pub fn create(path: &Path, header: &[&str]) -> io::Result<Self> {
        let file = File::options().write(true).create_new(true).open(path)?;
        let mut w = CsvWriter { out: BufWriter::new(file), columns: header.len(), line: String::new() };
        w.out.write_all(header.join(",").as_bytes())?;
        w.out.write_all(b"\n")?;
        w.out.flush()?;
        Ok(w)
    }

    /// Checks, before [`CsvWriter::resume`] cuts any file, that `path` is a readable log with
    /// at least `rows` data rows.
    pub fn check_rows(path: &Path, rows: u64) -> io::Result<()> {
        if !path.is_file() {
            let name = path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned());
            return Err(io::Error::new(io::ErrorKind::NotFound, format!("it has no {name}")));
        }
        let found = crate::read_text(path)?.lines().skip(1).count() as u64;
        if found < rows {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!("{} has {found} rows, the checkpoint expects {rows}", path.display()),
            ));
        }
        Ok(())
    }

    /// Reopens `path` to continue a run: checks the header, keeps the first `rows` data rows
    /// (dropping any written after the checkpoint being resumed), and appends from there.
    pub fn resume(path: &Path, header: &[&str], rows: u64) -> io::Result<Self> {
        let text = crate::read_text(path)?;
        let mut lines = text.lines();
        let want = header.join(",");
        if lines.next() != Some(want.as_str()) {
            return Err(io::Error::new(io::ErrorKind::InvalidData, format!("{} does not start with the header `{want}`", path.display())));
        }
        let kept: Vec<&str> = lines.take(rows as usize).collect();
        if (kept.len() as u64) < rows {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!("{} has {} rows, the checkpoint expects {rows}", path.display(), kept.len()),
            ));
        }
        let mut body = want;
        body.push('\n');
        kept.iter().for_each(|l| {
            body.push_str(l);
            body.push('\n');
        });
        let tmp = path.with_extension("csv.tmp");
        std::fs::write(&tmp, body)?;
        std::fs::rename(&tmp, path)?;
        let file = File::options().append(true).open(path)?;
        Ok(CsvWriter { out: BufWriter::new(file), columns: header.len(), line: String::new() })
    }

    /// Appends one row (exactly one cell per column) and flushes it.
    pub fn row(&mut self, cells: &[Cell]) -> io::Result<()> {
        assert_eq!(cells.len(), self.columns, "row width differs from the header");
        self.line.clear();
        for (i, c) in cells.iter().enumerate() {
            if i > 0 {
                self.line.push(',');
            }
            match c {
                Cell::Int(v) => self.line.push_str(&v.to_string()),
                Cell::Float(v) => self.line.push_str(&format_float(*v)),
                Cell::Text(s) if s.contains([',', '"', '\n']) => {
                    self.line.push('"');
                    self.line.push_str(&s.replace('"', "\"\""));
                    self.line.push('"');
                }
                Cell::Text(s) => self.line.push_str(s),
                Cell::Empty => {}
            }
        }
        self.line.push('\n');
        self.out.write_all(self.line.as_bytes())?;
        self.out.flush()
    }
}

fn format_float(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf".into() } else { "-inf".into() }
    } else {
        format!("{v}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_written_with_quoting_and_empty_cells_and_refuse_to_overwrite() {
        let dir = std::env::temp_dir().join(format!("crest-csv-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.csv");
        let mut w = CsvWriter::create(&p, &["a", "b", "c"]).unwrap();
        w.row(&[Cell::Int(1), Cell::Empty, "x,y".into()]).unwrap();
        w.row(&[0.5f64.into(), f64::NAN.into(), None::<f64>.into()]).unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "a,b,c\n1,,\"x,y\"\n0.5,nan,\n");
        assert!(CsvWriter::create(&p, &["a"]).is_err());
        drop(w);
        let mut r = CsvWriter::resume(&p, &["a", "b", "c"], 1).unwrap();
        r.row(&[Cell::Int(2), Cell::Int(3), Cell::Int(4)]).unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "a,b,c\n1,,\"x,y\"\n2,3,4\n");
        assert!(CsvWriter::resume(&p, &["x"], 0).is_err(), "a different header is refused");
        assert!(CsvWriter::resume(&p, &["a", "b", "c"], 9).is_err(), "missing rows are refused");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
