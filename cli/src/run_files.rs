//! Results streamed to disk while the run makes them (bounded memory): each CSV is
//! written to a temporary file beside its final name and renamed over it when the run
//! ends (completed, terminated, interrupted or failed), so an old result is never
//! half-overwritten. After a write error (a full disk) what was streamed is kept, cut
//! at its last complete row ([`RunFiles::commit_partial`]); after a second Ctrl-C the
//! handler thread closes the files itself ([`RunFiles::closer`]).

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use orchestrator::{CsvRows, RowSink, Table, VarType};

use crate::common::Failure;
use crate::output;

/// Maps a recorded column name to the name written, or `None` to leave it out.
pub type Rename = Box<dyn Fn(&str) -> Option<String> + Send + Sync>;

struct Streamed {
    path: PathBuf,
    tmp: PathBuf,
    writer: BufWriter<File>,
    rows: CsvRows,
    /// Which of the recorded columns are written.
    keep: Vec<bool>,
    values: Vec<f64>,
}

impl Streamed {
    fn create(
        path: &Path,
        names: &[String],
        types: &[VarType],
        keep: Vec<bool>,
    ) -> Result<Self, String> {
        let tmp = output::temp_name(path);
        let io = |e: std::io::Error| format!("cannot write {}: {e}", path.display());
        let mut writer = BufWriter::with_capacity(1 << 16, File::create(&tmp).map_err(io)?);
        let kept_names: Vec<String> = names.to_vec();
        let kept_types: Vec<VarType> = types
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(t, _)| *t)
            .collect();
        let rows = CsvRows::begin(&mut writer, &kept_names, &kept_types).map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            io(e)
        })?;
        let n = kept_types.len();
        Ok(Streamed {
            path: path.to_path_buf(),
            tmp,
            writer,
            rows,
            keep,
            values: Vec::with_capacity(n),
        })
    }

    fn row(&mut self, time: f64, values: &[f64]) -> Result<(), String> {
        self.values.clear();
        self.values.extend(
            values
                .iter()
                .zip(&self.keep)
                .filter(|(_, k)| **k)
                .map(|(v, _)| *v),
        );
        self.rows
            .row(&mut self.writer, time, &self.values)
            .map_err(|e| format!("cannot write {}: {e}", self.path.display()))
    }

    /// Flushes, syncs and renames into place.
    fn commit(self) -> Result<(), String> {
        let Streamed {
            path, tmp, writer, ..
        } = self;
        let done = (|| {
            let file = writer.into_inner().map_err(|e| e.into_error())?;
            file.sync_all()?;
            std::fs::rename(&tmp, &path)
        })();
        done.map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            format!("cannot write {}: {e}", path.display())
        })
    }

    /// After a write error: renames into place what reached the file, cut after its
    /// last complete line (a full disk may have taken part of a row); the time of that
    /// last row, `None` when only the header is there.
    fn commit_partial(self) -> Result<Option<f64>, String> {
        let Streamed {
            path, tmp, writer, ..
        } = self;
        // What is still buffered cannot be written: drop it, do not flush it.
        let (file, _) = writer.into_parts();
        let done = (|| -> std::io::Result<Option<f64>> {
            let (len, last) = last_complete_line(&tmp)?;
            file.set_len(len)?;
            let _ = file.sync_all();
            std::fs::rename(&tmp, &path)?;
            Ok(last)
        })();
        done.map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            format!("cannot keep the partial {}: {e}", path.display())
        })
    }

    fn discard(self) {
        let _ = std::fs::remove_file(&self.tmp);
    }
}

/// The length of `path` up to and with its last newline, and the first field (time) of
/// the last complete line when it is a number (not the header).
fn last_complete_line(path: &Path) -> std::io::Result<(u64, Option<f64>)> {
    use std::io::{Read, Seek, SeekFrom};
    let mut f = File::open(path)?;
    let size = f.metadata()?.len();
    let tail_len = size.min(1 << 20);
    f.seek(SeekFrom::Start(size - tail_len))?;
    let mut tail = Vec::with_capacity(tail_len as usize);
    f.read_to_end(&mut tail)?;
    let Some(end) = tail.iter().rposition(|&b| b == b'\n') else {
        return Ok((0, None));
    };
    let start = tail[..end]
        .iter()
        .rposition(|&b| b == b'\n')
        .map_or(0, |i| i + 1);
    let line = String::from_utf8_lossy(&tail[start..end]);
    let time = line.split(',').next().and_then(|t| t.trim().parse().ok());
    Ok((size - tail_len + end as u64 + 1, time))
}

#[derive(Default)]
struct Files {
    results: Option<Streamed>,
    bonds: Option<Streamed>,
    written: Vec<String>,
    /// The first write error (the run stops at it).
    error: Option<String>,
    /// The time of the last results row written.
    last_time: Option<f64>,
}

impl Files {
    /// Renames every streamed file into place (the results to `results`, the bonds to
    /// `bonds`, written with a `time` column only when the system has none); the names
    /// of the files written.
    fn commit(&mut self, results: &Path, bonds: Option<&Path>) -> Result<Vec<String>, Failure> {
        let io = |message: String| Failure { code: 3, message };
        let mut written = std::mem::take(&mut self.written);
        if let Some(streamed) = self.results.take() {
            streamed.commit().map_err(io)?;
            written.insert(0, file_name(results));
        }
        if let Some(bonds_path) = bonds {
            match self.bonds.take() {
                Some(b) => b.commit().map_err(io)?,
                None => output::write_atomic(bonds_path, |w| writeln!(w, "time"))?,
            }
            written.push(file_name(bonds_path));
        }
        Ok(written)
    }
}

/// Where a run writes: `results` (with a units sidecar `units`) and optionally `bonds`.
pub struct RunFiles {
    results: PathBuf,
    units: PathBuf,
    display: Arc<std::collections::BTreeMap<String, String>>,
    bonds: Option<PathBuf>,
    rename: Arc<Rename>,
    files: Arc<Mutex<Files>>,
}

struct Sink {
    results: PathBuf,
    units: PathBuf,
    display: Arc<std::collections::BTreeMap<String, String>>,
    bonds: Option<PathBuf>,
    rename: Arc<Rename>,
    files: Arc<Mutex<Files>>,
}

impl RunFiles {
    /// Files `results`, its units sidecar `units`, and `bonds` (if given); `rename` picks
    /// and names the result columns.
    pub fn new(results: PathBuf, units: PathBuf, bonds: Option<PathBuf>, rename: Rename) -> Self {
        RunFiles {
            results,
            units,
            display: Arc::default(),
            bonds,
            rename: Arc::new(rename),
            files: Arc::default(),
        }
    }

    /// Display units (`Unit.variable` -> unit) to note in the units sidecar.
    pub fn with_display_units(
        mut self,
        display: std::collections::BTreeMap<String, String>,
    ) -> Self {
        self.display = Arc::new(display);
        self
    }

    /// The sink to hand to the run.
    pub fn sink(&self) -> Box<dyn RowSink> {
        Box::new(Sink {
            results: self.results.clone(),
            units: self.units.clone(),
            display: Arc::clone(&self.display),
            bonds: self.bonds.clone(),
            rename: Arc::clone(&self.rename),
            files: Arc::clone(&self.files),
        })
    }

    /// Renames every streamed file into place; the names of the files written. A bonds
    /// file is written even when the system has no bonds (a `time` column only).
    pub fn commit(self) -> Result<Vec<String>, Failure> {
        let mut files = self.files.lock().unwrap_or_else(|p| p.into_inner());
        files.commit(&self.results, self.bonds.as_deref())
    }

    /// After a write error: keeps what was streamed, each file cut at its last complete
    /// row and renamed into place (so the folder holds this run's files, never an
    /// earlier run's beside this run's summary). The names of the files kept, and the
    /// time of the last row of the results; files that could not be kept are removed.
    pub fn commit_partial(self) -> (Vec<String>, Option<f64>) {
        let mut files = self.files.lock().unwrap_or_else(|p| p.into_inner());
        let mut written = std::mem::take(&mut files.written);
        let mut until = None;
        if let Some(results) = files.results.take()
            && let Ok(t) = results.commit_partial()
        {
            written.insert(0, file_name(&self.results));
            until = t;
        }
        if let Some(path) = &self.bonds {
            let kept = match files.bonds.take() {
                Some(b) => b.commit_partial().is_ok(),
                None => output::write_atomic(path, |w| writeln!(w, "time")).is_ok(),
            };
            if kept {
                written.push(file_name(path));
            }
        }
        (written, until)
    }

    /// What closes the files from another thread (the second Ctrl-C's handler, while the
    /// run may be stuck in a step): rows that come after it are dropped.
    pub fn closer(&self) -> Closer {
        Closer {
            results: self.results.clone(),
            bonds: self.bonds.clone(),
            files: Arc::clone(&self.files),
        }
    }

    /// Removes the temporary files (after a write error).
    pub fn discard(self) {
        let mut files = self.files.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(r) = files.results.take() {
            r.discard();
        }
        if let Some(b) = files.bonds.take() {
            b.discard();
        }
    }
}

/// [`RunFiles::closer`].
pub struct Closer {
    results: PathBuf,
    bonds: Option<PathBuf>,
    files: Arc<Mutex<Files>>,
}

impl Closer {
    /// Flushes and renames every streamed file into place; the names of the files
    /// written and the time of the last results row.
    pub fn commit(self) -> Result<(Vec<String>, Option<f64>), Failure> {
        let mut files = self.files.lock().unwrap_or_else(|p| p.into_inner());
        let written = files.commit(&self.results, self.bonds.as_deref())?;
        Ok((written, files.last_time))
    }
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

impl RowSink for Sink {
    fn begin(
        &mut self,
        table: Table,
        names: &[String],
        units: &[String],
        types: &[VarType],
    ) -> Result<(), String> {
        let mut files = self.files.lock().unwrap_or_else(|p| p.into_inner());
        match table {
            Table::Results => {
                let renamed: Vec<Option<String>> = names.iter().map(|n| (self.rename)(n)).collect();
                let keep: Vec<bool> = renamed.iter().map(Option::is_some).collect();
                let kept: Vec<String> = renamed.iter().flatten().cloned().collect();
                let kept_units: Vec<String> = units
                    .iter()
                    .zip(&keep)
                    .filter(|(_, k)| **k)
                    .map(|(u, _)| u.clone())
                    .collect();
                if self.display.is_empty() {
                    output::write_atomic(&self.units, |w| {
                        orchestrator::write_units_csv(w, &kept, &kept_units)
                    })
                } else {
                    output::write_atomic(&self.units, |w| {
                        writeln!(w, "name,unit,display")?;
                        writeln!(w, "time,s,")?;
                        for (n, u) in kept.iter().zip(&kept_units) {
                            let d = self.display.get(n).map(String::as_str).unwrap_or("");
                            writeln!(w, "{n},{u},{d}")?;
                        }
                        Ok(())
                    })
                }
                .map_err(|e| e.to_string())?;
                files.written.push(file_name(&self.units));
                files.results = Some(Streamed::create(&self.results, &kept, types, keep)?);
            }
            Table::Bonds => {
                if let Some(path) = &self.bonds {
                    files.bonds = Some(Streamed::create(
                        path,
                        names,
                        types,
                        vec![true; names.len()],
                    )?);
                }
            }
        }
        Ok(())
    }

    fn row(&mut self, table: Table, time: f64, values: &[f64]) -> Result<(), String> {
        let mut files = self.files.lock().unwrap_or_else(|p| p.into_inner());
        if table == Table::Results && files.results.is_some() {
            files.last_time = Some(time);
        }
        let file = match table {
            Table::Results => files.results.as_mut(),
            Table::Bonds => files.bonds.as_mut(),
        };
        match file {
            Some(f) => f.row(time, values).inspect_err(|e| {
                files.error.get_or_insert_with(|| e.clone());
            }),
            None => Ok(()),
        }
    }
}
