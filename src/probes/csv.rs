//! Consumes the probes' readings and produces the run's `NAME_probes.csv`:
//! a header `time,<probe>...,<probe>_filtered...,<gauge>...` (the filtered
//! column of each probe with a `filter`, in the probes' order), then one
//! row per reading, every number in Rust's shortest round-trip form, so a
//! number read back is the number written, bit for bit. Pressures are in
//! Pa, heights in m, times in s.
//!
//! [`Log`] is the file as a run appends to it (rank 0 alone), flushed at
//! every frame; resuming truncates it after the checkpoint's time and
//! replays the rows kept through the moving averages. [`ProbeTable`] reads
//! a file back for analysis.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use super::{MovingAverage, Probes, Reading};
use crate::error::{Error, Result};
use crate::io::write_atomic;

pub use crate::scene::FILTERED_SUFFIX;

/// The file's columns, `time` first.
pub fn columns(probes: &Probes) -> Vec<String> {
    std::iter::once("time".to_string())
        .chain(probes.probes.iter().map(|p| p.name.clone()))
        .chain(
            probes
                .filtered()
                .map(|p| format!("{}{FILTERED_SUFFIX}", p.name)),
        )
        .chain(probes.gauges.iter().map(|g| g.name.clone()))
        .collect()
}

/// The header line, with its newline.
pub fn header(probes: &Probes) -> String {
    columns(probes).join(",") + "\n"
}

/// The probes file as a run writes it: the header, then a row per reading,
/// buffered and flushed at each frame ([`Log::flush`]). A write that fails
/// is kept and reported by the next flush, so a reading between frames
/// never stops the ranks apart; the rows before it stay on disk.
#[derive(Debug)]
pub struct Log {
    path: PathBuf,
    writer: BufWriter<File>,
    /// The moving averages of the filtered probes, with each one's index
    /// among the probes, in column order.
    filters: Vec<(usize, MovingAverage)>,
    /// Columns of a row (for checking the rows read back).
    width: usize,
    /// The first write that failed since the last flush.
    failed: Option<std::io::Error>,
}

impl Log {
    /// Creates `path` with the header of `probes` (replacing any file
    /// there) and opens it for the run's rows.
    pub fn create(path: &Path, probes: &Probes) -> Result<Log> {
        write_atomic(path, |w| w.write_all(header(probes).as_bytes()))?;
        Log::open(path, probes)
    }

    /// The log of a run resumed at time `time` (s): the rows of `path` up
    /// to `time` kept (the file rewritten without the later ones, which
    /// the resumed run writes again) and replayed through the moving
    /// averages. Fails, naming the file and line, when the file is missing,
    /// its header is not that of `probes`, or a kept row is malformed; an
    /// unfinished last line (a run killed while writing) is dropped.
    pub fn resume(path: &Path, probes: &Probes, time: f64) -> Result<Log> {
        let problem = |line: Option<usize>, message: String| Error::ProbesFile {
            path: path.to_path_buf(),
            line,
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| {
            problem(
                None,
                format!(
                    "cannot read it to resume ({e}): its rows up to the checkpoint (t = {time} \
                     s) rebuild the moving averages; start the run afresh"
                ),
            )
        })?;
        let expected = header(probes);
        if !text.starts_with(&expected) {
            return Err(problem(
                Some(1),
                format!(
                    "the header is not the scene's probes' {:?}: the file belongs to another \
                     run; start the run afresh",
                    expected.trim_end()
                ),
            ));
        }
        let (width, mut filters) = (columns(probes).len(), filters_of(probes));
        let mut kept = expected.clone();
        for (n, line) in text[expected.len()..].split_inclusive('\n').enumerate() {
            let Some(line) = line.strip_suffix('\n') else {
                break;
            };
            let values = parse_row(line, width).map_err(|m| problem(Some(n + 2), m))?;
            if values[0] > time {
                break;
            }
            for (k, filter) in &mut filters {
                filter.add(values[0], values[1 + *k]);
            }
            kept.push_str(line);
            kept.push('\n');
        }
        write_atomic(path, |w| w.write_all(kept.as_bytes()))?;
        let mut log = Log::open(path, probes)?;
        log.filters = filters;
        Ok(log)
    }

    /// Opens `path` for appending, the moving averages empty.
    fn open(path: &Path, probes: &Probes) -> Result<Log> {
        let file = OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| Error::io(path, e))?;
        Ok(Log {
            path: path.to_path_buf(),
            writer: BufWriter::new(file),
            filters: filters_of(probes),
            width: columns(probes).len(),
            failed: None,
        })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends the row of `reading`, its moving averages updated.
    pub fn record(&mut self, reading: &Reading) {
        let mut row = reading.time.to_string();
        let number = |row: &mut String, v: f64| {
            row.push(',');
            row.push_str(&v.to_string());
        };
        for &p in &reading.pressure {
            number(&mut row, p);
        }
        for (k, filter) in &mut self.filters {
            filter.add(reading.time, reading.pressure[*k]);
            number(&mut row, filter.value());
        }
        for &h in &reading.height {
            number(&mut row, h);
        }
        row.push('\n');
        debug_assert_eq!(row.split(',').count(), self.width);
        if self.failed.is_none()
            && let Err(e) = self.writer.write_all(row.as_bytes())
        {
            self.failed = Some(e);
        }
    }

    /// Writes the buffered rows to the file; reports the first write that
    /// failed since the last flush.
    pub fn flush(&mut self) -> Result<()> {
        if let Some(e) = self.failed.take() {
            return Err(Error::io(&self.path, e));
        }
        self.writer.flush().map_err(|e| Error::io(&self.path, e))
    }
}

/// The empty moving averages of the filtered probes of `probes`, each with
/// its probe's index.
fn filters_of(probes: &Probes) -> Vec<(usize, MovingAverage)> {
    probes
        .probes
        .iter()
        .enumerate()
        .filter(|(_, p)| p.filter > 0.0)
        .map(|(k, p)| (k, MovingAverage::new(p.filter)))
        .collect()
}

/// The numbers of a row of `width` columns.
fn parse_row(line: &str, width: usize) -> Result<Vec<f64>, String> {
    let values = line
        .split(',')
        .map(|f| f.parse::<f64>())
        .collect::<Result<Vec<f64>, _>>()
        .map_err(|e| format!("expected numbers, got {line:?} ({e})"))?;
    if values.len() != width {
        return Err(format!(
            "expected {width} columns as the header has, got {}",
            values.len()
        ));
    }
    Ok(values)
}

/// A probes file read back: its columns and rows.
#[derive(Clone, Debug, PartialEq)]
pub struct ProbeTable {
    /// The header's names, `time` first.
    pub columns: Vec<String>,
    /// The rows, each as wide as `columns`, in time order.
    pub rows: Vec<Vec<f64>>,
}

impl ProbeTable {
    /// Parses a probes file's text (a last line without its newline, as a
    /// run killed mid-write leaves it, is dropped).
    pub fn parse(text: &str) -> Result<ProbeTable, String> {
        let mut lines = text.split_inclusive('\n');
        let header = lines.next().ok_or("the file is empty")?;
        let columns: Vec<String> = header.trim_end().split(',').map(String::from).collect();
        if columns.first().map(String::as_str) != Some("time") {
            return Err(format!(
                "line 1: expected a header starting with `time`, got {header:?}"
            ));
        }
        let mut rows = Vec::new();
        for (n, line) in lines.enumerate() {
            let Some(line) = line.strip_suffix('\n') else {
                break;
            };
            rows.push(parse_row(line, columns.len()).map_err(|m| format!("line {}: {m}", n + 2))?);
        }
        Ok(ProbeTable { columns, rows })
    }

    /// Reads the probes file at `path`.
    pub fn read(path: &Path) -> Result<ProbeTable> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        ProbeTable::parse(&text).map_err(|message| Error::ProbesFile {
            path: path.to_path_buf(),
            line: None,
            message,
        })
    }

    /// The column `name` as `(time, value)` pairs; `None` when the file has
    /// no such column.
    pub fn series(&self, name: &str) -> Option<Vec<(f64, f64)>> {
        let k = self.columns.iter().position(|c| c == name)?;
        Some(self.rows.iter().map(|r| (r[0], r[k])).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::probes::{Gauge, Probe};
    use glam::DVec3;

    fn probes() -> Probes {
        let probe = |name: &str, filter| Probe {
            name: name.into(),
            position: DVec3::ZERO,
            filter,
        };
        Probes {
            probes: vec![probe("a", 0.0), probe("b", 0.002)],
            gauges: vec![Gauge {
                name: "g".into(),
                position: DVec3::ZERO,
            }],
            interval: None,
        }
    }

    fn reading(k: u32) -> Reading {
        Reading {
            time: k as f64 * 0.0007,
            pressure: vec![k as f64 / 3.0, (k as f64).sin() * 1e4],
            height: vec![0.1 + k as f64 * 1e-3],
        }
    }

    #[test]
    fn a_resumed_log_writes_the_rows_the_uninterrupted_one_did() {
        let dir = tempfile::tempdir().unwrap();
        let (whole, part) = (dir.path().join("whole.csv"), dir.path().join("part.csv"));
        let mut log = Log::create(&whole, &probes()).unwrap();
        (0..40).for_each(|k| log.record(&reading(k)));
        log.flush().unwrap();
        let mut log = Log::create(&part, &probes()).unwrap();
        (0..25).for_each(|k| log.record(&reading(k)));
        log.flush().unwrap();
        drop(log);
        // A resume at reading 17's time: the rows after it are written again.
        let mut log = Log::resume(&part, &probes(), reading(17).time).unwrap();
        (18..40).for_each(|k| log.record(&reading(k)));
        log.flush().unwrap();
        let (a, b) = (
            std::fs::read(&whole).unwrap(),
            std::fs::read(&part).unwrap(),
        );
        assert!(
            a == b,
            "{}\n---\n{}",
            String::from_utf8_lossy(&a),
            String::from_utf8_lossy(&b)
        );
        let table = ProbeTable::read(&whole).unwrap();
        assert_eq!(table.columns, ["time", "a", "b", "b_filtered", "g"]);
        assert_eq!(table.rows.len(), 40);
        assert_eq!(
            table.series("a").unwrap()[7].1.to_bits(),
            (7.0f64 / 3.0).to_bits()
        );
    }

    #[test]
    fn resuming_a_file_of_other_probes_names_the_file_and_the_header() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run_probes.csv");
        std::fs::write(&path, "time,x\n0,1\n").unwrap();
        let e = Log::resume(&path, &probes(), 1.0).unwrap_err().to_string();
        assert!(
            e.contains("run_probes.csv:1") && e.contains("header"),
            "{e}"
        );
        std::fs::write(&path, header(&probes()) + "0,1,2\n").unwrap();
        let e = Log::resume(&path, &probes(), 1.0).unwrap_err().to_string();
        assert!(
            e.contains("run_probes.csv:2") && e.contains("5 columns"),
            "{e}"
        );
    }

    #[test]
    fn an_unfinished_last_line_is_dropped() {
        let t = ProbeTable::parse("time,a\n0,1\n0.5,2\n1,3").unwrap();
        assert_eq!(t.rows, vec![vec![0.0, 1.0], vec![0.5, 2.0]]);
    }
}
