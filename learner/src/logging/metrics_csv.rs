//! `metrics.csv`: one row per learner iteration, columns fixed when the run starts. A resumed run
//! appends to the same file after checking that the header matches, so a run's history stays in one
//! table whatever the number of restarts. A file written before columns were added at the end
//! (its header a prefix of this run's) is widened first, the old rows padded with `NaN`.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum MetricsCsvError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: header {found:?} does not match this run's columns {expected:?}")]
    HeaderMismatch { path: PathBuf, found: String, expected: String },
    #[error("{path}: row has {got} values, expected {expected}")]
    RowLength { path: PathBuf, got: usize, expected: usize },
}

pub struct MetricsCsv {
    path: PathBuf,
    columns: Vec<String>,
    out: BufWriter<File>,
}

impl MetricsCsv {
    /// Opens `path` for appending; writes the header if the file is new or empty.
    pub fn open(path: &Path, columns: &[&str]) -> Result<Self, MetricsCsvError> {
        let io = |source| MetricsCsvError::Io { path: path.to_path_buf(), source };
        let header = columns.join(",");
        if path.exists() {
            let mut first = String::new();
            BufReader::new(File::open(path).map_err(io)?).read_line(&mut first).map_err(io)?;
            let first = first.trim_end();
            if !first.is_empty() && header.starts_with(&format!("{first},")) {
                widen(path, first.split(',').count(), columns).map_err(io)?;
            } else if !first.is_empty() && first != header {
                return Err(MetricsCsvError::HeaderMismatch {
                    path: path.to_path_buf(),
                    found: first.to_string(),
                    expected: header,
                });
            }
        }
        let fresh = std::fs::metadata(path).map(|m| m.len() == 0).unwrap_or(true);
        let file = OpenOptions::new().create(true).append(true).open(path).map_err(io)?;
        let mut out = BufWriter::new(file);
        if fresh {
            writeln!(out, "{header}").map_err(io)?;
            out.flush().map_err(io)?;
        }
        Ok(Self { path: path.to_path_buf(), columns: columns.iter().map(|c| c.to_string()).collect(), out })
    }

    pub fn columns(&self) -> &[String] {
        &self.columns
    }

    /// Appends one row and flushes it, so a crash loses at most the row being written.
    pub fn append(&mut self, values: &[f64]) -> Result<(), MetricsCsvError> {
        if values.len() != self.columns.len() {
            return Err(MetricsCsvError::RowLength {
                path: self.path.clone(),
                got: values.len(),
                expected: self.columns.len(),
            });
        }
        let row: Vec<String> = values.iter().map(|v| format!("{v}")).collect();
        let io = |source| MetricsCsvError::Io { path: self.path.clone(), source };
        writeln!(self.out, "{}", row.join(",")).map_err(io)?;
        self.out.flush().map_err(io)
    }
}

/// Rewrites `path` (a header of `old_width` columns) under `columns`, padding each row with `NaN`
/// for the new trailing columns; atomic (a temporary file renamed over the old one).
fn widen(path: &Path, old_width: usize, columns: &[&str]) -> std::io::Result<()> {
    let text = std::fs::read_to_string(path)?;
    let pad = ",NaN".repeat(columns.len().saturating_sub(old_width));
    let mut out = columns.join(",");
    out.push('\n');
    for line in text.lines().skip(1).filter(|l| !l.trim().is_empty()) {
        out.push_str(line);
        out.push_str(&pad);
        out.push('\n');
    }
    let tmp = path.with_extension("csv.widen");
    std::fs::write(&tmp, out)?;
    std::fs::rename(&tmp, path)
}

/// Reads a metrics file back as (columns, rows); used for plots and the report command.
pub fn read_metrics_csv(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>), MetricsCsvError> {
    let io = |source| MetricsCsvError::Io { path: path.to_path_buf(), source };
    let text = std::fs::read_to_string(path).map_err(io)?;
    let mut lines = text.lines();
    let columns: Vec<String> = lines.next().unwrap_or("").split(',').map(str::to_string).collect();
    let rows = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split(',').map(|v| v.trim().parse::<f64>().unwrap_or(f64::NAN)).collect())
        .collect();
    Ok((columns, rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resumed_run_appends_under_the_same_header() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("metrics.csv");
        MetricsCsv::open(&path, &["iteration", "return"]).unwrap().append(&[1.0, 0.5]).unwrap();
        MetricsCsv::open(&path, &["iteration", "return"]).unwrap().append(&[2.0, 0.75]).unwrap();
        let (cols, rows) = read_metrics_csv(&path).unwrap();
        assert_eq!(cols, vec!["iteration", "return"]);
        assert_eq!(rows, vec![vec![1.0, 0.5], vec![2.0, 0.75]]);
    }

    #[test]
    fn a_file_from_before_new_trailing_columns_is_widened_and_kept() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("metrics.csv");
        MetricsCsv::open(&path, &["iteration", "return"]).unwrap().append(&[1.0, 0.5]).unwrap();
        MetricsCsv::open(&path, &["iteration", "return", "share"]).unwrap().append(&[2.0, 0.75, 0.25]).unwrap();
        let (cols, rows) = read_metrics_csv(&path).unwrap();
        assert_eq!(cols, vec!["iteration", "return", "share"]);
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0][..2], [1.0, 0.5]);
        assert!(rows[0][2].is_nan());
        assert_eq!(rows[1], vec![2.0, 0.75, 0.25]);
        // A header that is not a prefix (a column renamed) is still refused.
        let err = MetricsCsv::open(&path, &["iteration", "loss", "share"]).err().unwrap();
        assert!(matches!(err, MetricsCsvError::HeaderMismatch { .. }), "{err}");
    }

    #[test]
    fn a_different_header_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("metrics.csv");
        MetricsCsv::open(&path, &["iteration", "return"]).unwrap();
        let err = MetricsCsv::open(&path, &["iteration", "loss"]).err().unwrap();
        assert!(matches!(err, MetricsCsvError::HeaderMismatch { .. }), "{err}");
    }
}
