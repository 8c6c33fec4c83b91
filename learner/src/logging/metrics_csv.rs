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
/// for the new trailing columns; atomic.
fn widen(path: &Path, old_width: usize, columns: &[&str]) -> std::io::Result<()> {
    let text = std::fs::read_to_string(path)?;
    let pad = ",NaN".repeat(columns.len().saturating_sub(old_width));
    let rows = text.lines().skip(1).filter(|l| !l.trim().is_empty()).map(|l| format!("{l}{pad}"));
    replace_file(path, &table_text(Some(&columns.join(",")), rows))
}

/// A header (if any) and rows, one per line.
fn table_text(header: Option<&str>, rows: impl IntoIterator<Item = impl AsRef<str>>) -> String {
    let mut out = header.map(|h| format!("{h}\n")).unwrap_or_default();
    for row in rows {
        out.push_str(row.as_ref());
        out.push('\n');
    }
    out
}

/// Replaces `path` with `text` atomically (a temporary file beside it renamed over it).
fn replace_file(path: &Path, text: &str) -> std::io::Result<()> {
    let tmp = path.with_extension("csv.rewrite");
    std::fs::write(&tmp, text)?;
    std::fs::rename(&tmp, path)
}

/// Rolls `path` back to the rows of iterations up to `last_kept` (the first column), for a run
/// resumed from a checkpoint older than its last rows: a learner killed between checkpoints wrote
/// rows of updates whose weights were lost, and the resumed run does those iterations again.
/// Without this the file held two rows per such iteration and every later row's env_steps and
/// wall_seconds counted the lost ones too. A torn row (a learner killed while writing it: another
/// number of fields) goes as well. The dropped rows are appended to `<stem>.rolled_back.csv`
/// beside it, so nothing is lost, and a warning says so; the rewrite is atomic. Returns how many
/// rows went.
pub fn roll_back(path: &Path, last_kept: u64) -> Result<usize, MetricsCsvError> {
    let io = |source| MetricsCsvError::Io { path: path.to_path_buf(), source };
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(io(e)),
    };
    let mut lines = text.lines();
    let Some(header) = lines.next() else { return Ok(0) };
    let width = header.split(',').count();
    let kept_row = |line: &str| {
        let iteration = line.split(',').next().and_then(|v| v.trim().parse::<f64>().ok());
        line.split(',').count() == width && iteration.is_some_and(|i| i <= last_kept as f64)
    };
    let (kept, dropped): (Vec<&str>, Vec<&str>) = lines.filter(|l| !l.trim().is_empty()).partition(|l| kept_row(l));
    if dropped.is_empty() {
        return Ok(0);
    }
    let aside = path.with_extension("rolled_back.csv");
    let aside_text = table_text((!aside.exists()).then_some(header), &dropped);
    let aside_io = |source| MetricsCsvError::Io { path: aside.clone(), source };
    OpenOptions::new()
        .create(true)
        .append(true)
        .open(&aside)
        .and_then(|mut f| f.write_all(aside_text.as_bytes()))
        .map_err(aside_io)?;
    replace_file(path, &table_text(Some(header), kept)).map_err(io)?;
    tracing::warn!(
        file = %path.display(),
        rows = dropped.len(),
        last_kept,
        aside = %aside.display(),
        "rolled back to the checkpoint a run resumes from; the dropped rows are kept aside"
    );
    Ok(dropped.len())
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
    fn a_resume_from_an_older_checkpoint_rolls_the_lost_iterations_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("metrics.csv");
        let mut csv = MetricsCsv::open(&path, &["iteration", "env_steps"]).unwrap();
        for i in 1..=5 {
            csv.append(&[f64::from(i), f64::from(i * 100)]).unwrap();
        }
        drop(csv);
        // The learner was killed while writing iteration 6's row.
        OpenOptions::new().append(true).open(&path).unwrap().write_all(b"6,6").unwrap();
        assert_eq!(roll_back(&path, 3).unwrap(), 3, "rows 4, 5 and the torn one");
        let (_, rows) = read_metrics_csv(&path).unwrap();
        assert_eq!(rows, vec![vec![1.0, 100.0], vec![2.0, 200.0], vec![3.0, 300.0]]);
        let (cols, aside) = read_metrics_csv(&dir.path().join("metrics.rolled_back.csv")).unwrap();
        assert_eq!(cols, vec!["iteration", "env_steps"]);
        assert_eq!(aside[..2], [vec![4.0, 400.0], vec![5.0, 500.0]]);
        // The resumed run appends after iteration 3, once per iteration.
        MetricsCsv::open(&path, &["iteration", "env_steps"]).unwrap().append(&[4.0, 400.0]).unwrap();
        let (_, rows) = read_metrics_csv(&path).unwrap();
        assert_eq!(rows.iter().map(|r| r[0]).collect::<Vec<_>>(), [1.0, 2.0, 3.0, 4.0]);
        assert_eq!(roll_back(&path, 4).unwrap(), 0, "nothing past the checkpoint: untouched");
        assert_eq!(roll_back(&dir.path().join("absent.csv"), 4).unwrap(), 0);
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
