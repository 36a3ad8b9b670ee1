//! Where `proper` writes its results, and how: one policy for every verb that writes
//! files (`run`, `simulate`, `plot`, `activity`, `reduce`, and the SSP export), so that
//! nothing the user had is overwritten or lost.
//!
//! - **Folders** (`run --out DIR`, `activity --out DIR`, `reduce --out DIR`): DIR may be
//!   missing (it is created), empty, or an earlier `proper` output — a folder holding a
//!   [`MARKER_FILE`] whose `"tool"` is `"proper"`. Anything else is refused unless
//!   `--force`. Only the files `proper` writes are replaced; nothing is deleted.
//! - **The marker**: a verb that has no richer summary writes [`write_marker`] as soon as
//!   the folder is accepted (status `"running"`) and again when it ends (`"ok"` or
//!   `"failed"` with the error), so a failed verb leaves a folder the next try accepts.
//! - **What a run replaces**: the marker lists the files the verb wrote (`"files"`); the
//!   next verb into the folder removes those of the earlier run's that it did not write
//!   again ([`remove_earlier`]), so a figure or table of an earlier run never sits beside
//!   the new results. System files and FMUs, and files the marker does not list (the
//!   user's), are left alone.
//! - **One verb at a time**: [`lock_dir`] takes an advisory lock (`flock`) on
//!   [`LOCK_FILE`] in the folder for the verb's lifetime; a second verb into the same
//!   folder is refused, naming the first. The kernel releases the lock when its process
//!   ends, however it ends, so a stale lock file never blocks.
//! - **Files** (`simulate --out FILE`, `plot --out FILE`): an existing FILE is refused
//!   unless `--force` ([`check_file`]).
//! - **Every file** is written to a temporary sibling and renamed over the target
//!   ([`write_atomic`]): a crash never leaves a half-written file in place of an old one.
//!   The file is created with the process's umask (as any other program's), not 0600.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// The file that marks a folder as `proper` output.
pub const MARKER_FILE: &str = "summary.json";

/// The lock file of a folder a verb is writing into (hidden; removed when it ends).
pub const LOCK_FILE: &str = ".proper.lock";

/// Why output could not be written.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum OutputError {
    /// Writing would replace something that is not ours (the CLI's exit code 2).
    #[error("{0}")]
    Refused(String),
    /// An I/O error (the CLI's exit code 3).
    #[error("{0}")]
    Io(String),
}

/// What a verb's marker says about the folder's contents.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// The verb is writing (or was interrupted while writing).
    Running,
    /// The verb finished.
    Ok,
    /// The verb failed; the marker carries the error.
    Failed,
    /// The verb was interrupted (Ctrl-C) and stopped early.
    Interrupted,
}

impl Status {
    /// The word written into the marker.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Running => "running",
            Status::Ok => "ok",
            Status::Failed => "failed",
            Status::Interrupted => "interrupted",
        }
    }
}

/// Checks (and creates) an output folder; returns it as an absolute path, so that paths
/// derived from it stay right whatever folder they are later resolved against.
pub fn prepare_dir(dir: &Path, force: bool) -> Result<PathBuf, OutputError> {
    let absolute = std::path::absolute(dir)
        .map_err(|e| OutputError::Io(format!("--out {}: {e}", dir.display())))?;
    if dir.exists() {
        if !dir.is_dir() {
            return Err(OutputError::Refused(format!(
                "--out {}: exists and is not a folder",
                dir.display()
            )));
        }
        let mut entries = std::fs::read_dir(dir)
            .map_err(|e| OutputError::Io(format!("cannot read folder {}: {e}", dir.display())))?;
        // A lock file alone (of a verb killed at its start) leaves the folder empty.
        let empty = entries.all(|e| e.is_ok_and(|e| e.file_name() == LOCK_FILE));
        if empty || force || is_proper_output(dir) {
            remove_stale_temporaries(dir);
            return Ok(absolute);
        }
        return Err(OutputError::Refused(format!(
            "--out {}: the folder is not empty and does not look like an earlier proper output (no {MARKER_FILE} written by proper); choose another folder or pass --force to write into it",
            dir.display()
        )));
    }
    std::fs::create_dir_all(dir)
        .map_err(|e| OutputError::Io(format!("cannot create folder {}: {e}", dir.display())))?;
    Ok(absolute)
}

/// Whether process `pid` is running (Linux: `/proc/<pid>` exists; elsewhere every
/// process counts as running, so nothing is removed).
fn process_alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") {
        Path::new("/proc").join(pid.to_string()).exists()
    } else {
        true
    }
}

/// Removes temporary files of [`temp_name`]'s naming (`.<name>.tmp-<pid>-<n>`) in `dir`
/// whose process is gone: a run killed by SIGKILL or a crash leaves its streamed
/// results there (up to hundreds of MB). Other files, and those of running processes,
/// are left alone; errors are ignored.
pub fn remove_stale_temporaries(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name
            .to_str()
            .filter(|n| n.starts_with('.'))
            .and_then(|n| n.rsplit_once(".tmp-"))
            .and_then(|(_, rest)| rest.split_once('-'))
            .filter(|(_, counter)| counter.bytes().all(|b| b.is_ascii_digit()))
            .and_then(|(pid, _)| pid.parse::<u32>().ok())
        else {
            continue;
        };
        let is_file = entry.file_type().is_ok_and(|t| t.is_file());
        if is_file && pid != std::process::id() && !process_alive(pid) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// Whether `dir` holds a marker written by `proper`.
pub fn is_proper_output(dir: &Path) -> bool {
    let Ok(text) = std::fs::read_to_string(dir.join(MARKER_FILE)) else {
        return false;
    };
    serde_json::from_str::<serde_json::Value>(&text)
        .ok()
        .and_then(|v| {
            v.get("tool")
                .and_then(|t| t.as_str())
                .map(|t| t == "proper")
        })
        .unwrap_or(false)
}

/// Writes the marker of a verb without a richer summary:
/// `{"tool": "proper", "command": ..., "status": ...}` plus `"error"` when failed.
pub fn write_marker(
    dir: &Path,
    command: &str,
    status: Status,
    error: Option<&str>,
) -> Result<(), OutputError> {
    write_marker_with_files(dir, command, status, error, None)
}

/// [`write_marker`] with the list of the files the verb wrote (`"files"`).
fn write_marker_with_files(
    dir: &Path,
    command: &str,
    status: Status,
    error: Option<&str>,
    files: Option<&[String]>,
) -> Result<(), OutputError> {
    let mut marker = serde_json::json!({
        "tool": "proper",
        "command": command,
        "status": status.as_str(),
    });
    if let Some(e) = error {
        marker["error"] = serde_json::Value::String(e.to_string());
    }
    if let Some(files) = files {
        marker["files"] = serde_json::json!(files);
    }
    write_bytes(&dir.join(MARKER_FILE), marker.to_string().as_bytes())
}

/// The files an earlier proper output in `dir` lists in its marker (`"files"`): plain
/// names of files in `dir` itself, the marker left out. Empty when there is none.
pub fn earlier_files(dir: &Path) -> Vec<String> {
    let Ok(text) = std::fs::read_to_string(dir.join(MARKER_FILE)) else {
        return Vec::new();
    };
    let Ok(marker) = serde_json::from_str::<serde_json::Value>(&text) else {
        return Vec::new();
    };
    if marker.get("tool").and_then(|t| t.as_str()) != Some("proper") {
        return Vec::new();
    }
    marker
        .get("files")
        .and_then(|f| f.as_array())
        .into_iter()
        .flatten()
        .filter_map(|f| f.as_str())
        .filter(|f| {
            !f.is_empty() && *f != MARKER_FILE && !f.starts_with('.') && !f.contains(['/', '\\'])
        })
        .map(str::to_string)
        .collect()
}

/// Removes the files of an earlier run (`earlier`, from [`earlier_files`]) that this
/// verb did not write again (`written`): what is left in the folder is this run's, or
/// the user's. Only regular files are removed, and never a system file or FMU (an
/// earlier `reduce`'s system.toml may be what this verb runs); errors are ignored.
pub fn remove_earlier(dir: &Path, earlier: &[String], written: &[String]) {
    let system_file = |n: &str| {
        [".toml", ".ssp", ".ssd", ".fmu"]
            .iter()
            .any(|ext| n.to_ascii_lowercase().ends_with(ext))
    };
    for name in earlier
        .iter()
        .filter(|e| !written.contains(e) && !system_file(e))
    {
        let path = dir.join(name);
        if std::fs::symlink_metadata(&path).is_ok_and(|m| m.is_file()) {
            let _ = std::fs::remove_file(path);
        }
    }
}

/// The regular files directly in `dir` with their size and modification time.
fn file_stamps(dir: &Path) -> Vec<(String, u64, Option<std::time::SystemTime>)> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut stamps: Vec<_> = entries
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().into_string().ok()?;
            let meta = e.metadata().ok().filter(std::fs::Metadata::is_file)?;
            (!name.starts_with('.') && name != MARKER_FILE)
                .then(|| (name, meta.len(), meta.modified().ok()))
        })
        .collect();
    stamps.sort();
    stamps
}

/// Runs `work`, a verb writing into the prepared folder `dir`, under the marker: marked
/// `running` before, `ok` after, or `failed` with the error's text when `work` fails (that
/// last write is best effort: the error that ended the verb is the one returned). So a
/// verb that fails half-way leaves a folder the next try accepts without `--force`.
pub fn marked<T, E>(dir: &Path, command: &str, work: impl FnOnce() -> Result<T, E>) -> Result<T, E>
where
    E: std::fmt::Display + From<OutputError>,
{
    marked_with(dir, command, work, |_| false)
}

/// [`marked`], where an error for which `interrupted` holds marks the folder
/// `interrupted` instead of `failed`. The final marker lists the files the verb wrote
/// (new or changed in the folder), and the earlier run's files it did not write again
/// are removed ([`remove_earlier`]).
pub fn marked_with<T, E>(
    dir: &Path,
    command: &str,
    work: impl FnOnce() -> Result<T, E>,
    interrupted: impl FnOnce(&E) -> bool,
) -> Result<T, E>
where
    E: std::fmt::Display + From<OutputError>,
{
    let earlier = earlier_files(dir);
    let before = file_stamps(dir);
    write_marker(dir, command, Status::Running, None)?;
    let outcome = work();
    let written: Vec<String> = file_stamps(dir)
        .into_iter()
        .filter(|stamp| !before.contains(stamp))
        .map(|(name, ..)| name)
        .collect();
    remove_earlier(dir, &earlier, &written);
    let mut files = written;
    files.push(MARKER_FILE.to_string());
    match outcome {
        Ok(value) => {
            write_marker_with_files(dir, command, Status::Ok, None, Some(&files))?;
            Ok(value)
        }
        Err(e) => {
            let status = if interrupted(&e) {
                Status::Interrupted
            } else {
                Status::Failed
            };
            let _ =
                write_marker_with_files(dir, command, status, Some(&e.to_string()), Some(&files));
            Err(e)
        }
    }
}

/// The lock of a folder a verb writes into ([`lock_dir`]); released (and its file
/// removed) when dropped, or by the kernel when the process ends.
#[derive(Debug)]
pub struct DirLock {
    path: PathBuf,
    file: std::fs::File,
}

impl Drop for DirLock {
    fn drop(&mut self) {
        // Removed while still locked: a verb that opened the file meanwhile finds, once
        // it gets the lock, that the path no longer names its file, and starts over.
        let _ = std::fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

#[cfg(unix)]
fn same_file(a: &std::fs::Metadata, b: &std::fs::Metadata) -> bool {
    use std::os::unix::fs::MetadataExt;
    a.ino() == b.ino() && a.dev() == b.dev()
}

#[cfg(not(unix))]
fn same_file(_: &std::fs::Metadata, _: &std::fs::Metadata) -> bool {
    true
}

/// Locks the output folder `dir` (it must exist) for this process, or refuses it when
/// another `proper` process holds it, naming the folder and that process (its id and
/// command line, from the lock file). A lock of a process that ended is free (the
/// kernel released it), whatever the lock file still says.
pub fn lock_dir(dir: &Path) -> Result<DirLock, OutputError> {
    use std::io::{Read, Seek};
    let path = dir.join(LOCK_FILE);
    let io = |e: std::io::Error| OutputError::Io(format!("cannot lock {}: {e}", path.display()));
    for _ in 0..100 {
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = file.read_to_string(&mut holder);
                let holder = holder.trim();
                return Err(OutputError::Refused(format!(
                    "--out {}: another proper run is writing into this folder ({}); wait for it to end or choose another folder",
                    dir.display(),
                    if holder.is_empty() {
                        "it is starting".to_string()
                    } else {
                        holder.replace('\n', ", ")
                    }
                )));
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(io(e)),
        }
        // The holder before us may have removed the file between our open and our lock.
        let same = std::fs::metadata(&path)
            .ok()
            .zip(file.metadata().ok())
            .is_some_and(|(on_disk, ours)| same_file(&on_disk, &ours));
        if !same {
            continue;
        }
        let args: Vec<String> = std::env::args().collect();
        let about = format!("pid {}\ncommand {}\n", std::process::id(), args.join(" "));
        file.set_len(0).map_err(io)?;
        file.rewind().map_err(io)?;
        file.write_all(about.as_bytes()).map_err(io)?;
        return Ok(DirLock { path, file });
    }
    Err(OutputError::Io(format!(
        "cannot lock {}: it keeps being replaced",
        path.display()
    )))
}

/// Refuses an existing file unless `force`, and a folder always.
pub fn check_file(path: &Path, force: bool) -> Result<(), OutputError> {
    if path.is_dir() {
        return Err(OutputError::Refused(format!(
            "--out {}: is a folder, expected a file name",
            path.display()
        )));
    }
    if path.exists() && !force {
        return Err(OutputError::Refused(format!(
            "--out {}: the file exists; pass --force to replace it",
            path.display()
        )));
    }
    Ok(())
}

/// A fresh temporary name beside `path` (same folder, hidden, with this process's id
/// and a counter): what `path` is written under before it is renamed into place.
pub fn temp_name(path: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    dir.join(format!(
        ".{name}.tmp-{}-{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ))
}

/// Writes `path` through a temporary file in the same folder, then renames it over
/// `path`. The folder must exist. On any error the temporary file is removed and
/// `path` is left as it was.
pub fn write_atomic(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), OutputError> {
    let tmp = temp_name(path);
    let result = (|| {
        // `create_new` with the default mode 0666: the umask decides, as for any file.
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)?;
        let mut w = std::io::BufWriter::new(file);
        fill(&mut w)?;
        w.flush()?;
        w.into_inner().map_err(|e| e.into_error())?.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(|e| OutputError::Io(format!("cannot write {}: {e}", path.display())))
}

/// [`write_atomic`] of a byte string.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    write_atomic(path, |w| w.write_all(bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 13: `.results.csv.tmp-PID` / `.bonds.csv.tmp-PID` (up to 410 MB) stayed in
    /// the output folder after a SIGKILL, and a later successful run did not remove them.
    #[test]
    fn stale_temporaries_of_dead_processes_go_when_the_folder_is_reused() {
        let d = tempfile::tempdir().unwrap();
        write_marker(d.path(), "run", Status::Ok, None).unwrap();
        // A pid above the kernel's maximum (4194304) cannot be running; 1 is init.
        let dead = d.path().join(".results.csv.tmp-4294967-3");
        let live = d.path().join(".bonds.csv.tmp-1-0");
        let mine = temp_name(&d.path().join("units.csv"));
        let user = d.path().join("notes.tmp-4294967-3");
        for f in [&dead, &live, &mine, &user] {
            std::fs::write(f, b"x").unwrap();
        }
        prepare_dir(d.path(), false).unwrap();
        assert!(!dead.exists(), "a dead run's temporary is removed");
        assert!(
            live.exists() && mine.exists(),
            "a running process's is kept"
        );
        assert!(user.exists(), "a file not of our naming is kept");
    }

    #[test]
    fn a_new_or_empty_folder_is_accepted_and_returned_absolute() {
        let d = tempfile::tempdir().unwrap();
        let new = d.path().join("a/b");
        assert_eq!(prepare_dir(&new, false).unwrap(), new);
        assert!(new.is_dir(), "created with its parents");
        assert_eq!(prepare_dir(&new, false).unwrap(), new, "empty: accepted");
        // A relative folder comes back absolute (resolved against the working folder).
        let rel = prepare_dir(Path::new("."), true).unwrap();
        assert!(rel.is_absolute(), "{}", rel.display());
        assert_eq!(
            rel.canonicalize().unwrap(),
            std::env::current_dir().unwrap().canonicalize().unwrap()
        );
    }

    #[test]
    fn a_folder_with_other_files_is_refused_unless_forced_and_is_left_alone() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("notes.txt"), "mine").unwrap();
        let err = prepare_dir(d.path(), false).unwrap_err();
        assert!(
            matches!(&err, OutputError::Refused(m) if m.contains("does not look like an earlier proper output") && m.contains("--force")),
            "{err:?}"
        );
        assert!(prepare_dir(d.path(), true).is_ok());
        assert_eq!(
            std::fs::read_to_string(d.path().join("notes.txt")).unwrap(),
            "mine"
        );
        // Someone else's summary.json is not a marker.
        std::fs::write(d.path().join(MARKER_FILE), r#"{"tool": "other"}"#).unwrap();
        assert!(!is_proper_output(d.path()));
        assert!(prepare_dir(d.path(), false).is_err());
        // A file where a folder is expected is refused even with --force.
        let file = d.path().join("notes.txt");
        assert!(matches!(
            prepare_dir(&file, true),
            Err(OutputError::Refused(m)) if m.contains("not a folder")
        ));
    }

    #[test]
    fn a_marked_folder_is_accepted_whatever_the_marker_status() {
        for status in [Status::Running, Status::Ok, Status::Failed] {
            let d = tempfile::tempdir().unwrap();
            std::fs::write(d.path().join("results.csv"), "time\n0\n").unwrap();
            assert!(prepare_dir(d.path(), false).is_err());
            let error = (status == Status::Failed).then_some("a unit failed");
            write_marker(d.path(), "reduce", status, error).unwrap();
            assert!(is_proper_output(d.path()), "{status:?}");
            assert!(prepare_dir(d.path(), false).is_ok(), "{status:?}");
            let marker: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(d.path().join(MARKER_FILE)).unwrap())
                    .unwrap();
            assert_eq!(marker["tool"], "proper");
            assert_eq!(marker["command"], "reduce");
            assert_eq!(marker["status"], status.as_str());
            assert_eq!(marker.get("error").and_then(|e| e.as_str()), error);
        }
    }

    #[test]
    fn a_verb_that_fails_half_way_leaves_a_marked_folder() {
        let d = tempfile::tempdir().unwrap();
        let marker = || -> serde_json::Value {
            serde_json::from_str(&std::fs::read_to_string(d.path().join(MARKER_FILE)).unwrap())
                .unwrap()
        };
        let err = marked(d.path(), "reduce", || -> Result<(), OutputError> {
            assert_eq!(marker()["status"], "running", "marked while it runs");
            std::fs::write(d.path().join("system.toml"), "half").unwrap();
            Err(OutputError::Refused(
                "no step of the ladder ran accurately".into(),
            ))
        })
        .unwrap_err();
        assert_eq!(err.to_string(), "no step of the ladder ran accurately");
        assert_eq!(marker()["status"], "failed");
        assert_eq!(marker()["error"], "no step of the ladder ran accurately");
        assert!(
            prepare_dir(d.path(), false).is_ok(),
            "the next try is accepted"
        );
        let v = marked(d.path(), "reduce", || Ok::<_, OutputError>(7)).unwrap();
        assert_eq!(v, 7);
        assert_eq!(marker()["status"], "ok");
        assert!(marker().get("error").is_none());
    }

    /// Issue 27 item 16: one verb at a time in a folder; the lock goes with its holder.
    #[test]
    fn a_locked_folder_is_refused_until_its_lock_is_dropped() {
        let d = tempfile::tempdir().unwrap();
        let lock = lock_dir(d.path()).unwrap();
        let err = lock_dir(d.path()).unwrap_err();
        assert!(
            matches!(&err, OutputError::Refused(m) if m.contains("another proper run is writing into this folder")
                && m.contains(&format!("pid {}", std::process::id()))),
            "{err:?}"
        );
        // The folder with only the lock file counts as empty.
        assert!(prepare_dir(d.path(), false).is_ok());
        drop(lock);
        assert!(!d.path().join(LOCK_FILE).exists(), "removed with the lock");
        // A lock file nobody holds (its process is gone) does not block.
        std::fs::write(d.path().join(LOCK_FILE), "pid 4294967\n").unwrap();
        let again = lock_dir(d.path()).unwrap();
        drop(again);
    }

    /// Issue 27 item 11: the earlier verb's files that this one does not write again go;
    /// files the marker does not list stay.
    #[test]
    fn a_marked_verb_removes_the_earlier_runs_files_it_does_not_rewrite() {
        let d = tempfile::tempdir().unwrap();
        marked(d.path(), "reduce", || -> Result<(), OutputError> {
            write_bytes(&d.path().join("speeds.png"), b"old")?;
            write_bytes(&d.path().join("system.toml"), b"reduced")?;
            write_bytes(&d.path().join("comparison.md"), b"old")
        })
        .unwrap();
        std::fs::write(d.path().join("notes.txt"), "mine").unwrap();
        marked(d.path(), "compare", || -> Result<(), OutputError> {
            write_bytes(&d.path().join("comparison.md"), b"new")
        })
        .unwrap();
        assert!(
            !d.path().join("speeds.png").exists(),
            "the earlier figure is gone"
        );
        assert_eq!(
            std::fs::read(d.path().join("comparison.md")).unwrap(),
            b"new"
        );
        assert_eq!(std::fs::read(d.path().join("notes.txt")).unwrap(), b"mine");
        assert_eq!(earlier_files(d.path()), ["comparison.md"]);
    }

    #[test]
    fn an_existing_file_is_refused_unless_forced() {
        let d = tempfile::tempdir().unwrap();
        let f = d.path().join("out.csv");
        assert!(check_file(&f, false).is_ok());
        std::fs::write(&f, "old").unwrap();
        assert!(matches!(
            check_file(&f, false),
            Err(OutputError::Refused(m)) if m.contains("the file exists; pass --force")
        ));
        assert!(check_file(&f, true).is_ok());
        assert!(matches!(
            check_file(d.path(), true),
            Err(OutputError::Refused(m)) if m.contains("is a folder")
        ));
    }

    #[test]
    fn a_failed_write_leaves_the_old_file_and_no_temporary() {
        let d = tempfile::tempdir().unwrap();
        let f = d.path().join("results.csv");
        write_bytes(&f, b"old").unwrap();
        let err = write_atomic(&f, |w| {
            w.write_all(b"half")?;
            Err(std::io::Error::other("disk full"))
        })
        .unwrap_err();
        assert!(
            matches!(&err, OutputError::Io(m) if m.contains("results.csv") && m.contains("disk full")),
            "{err:?}"
        );
        assert_eq!(std::fs::read_to_string(&f).unwrap(), "old");
        let names: Vec<_> = std::fs::read_dir(d.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["results.csv"], "no temporary left behind");
        // A missing folder is an I/O error naming the file.
        assert!(matches!(
            write_bytes(&d.path().join("no/such/file.csv"), b"x"),
            Err(OutputError::Io(m)) if m.contains("no/such/file.csv")
        ));
    }

    #[cfg(unix)]
    #[test]
    fn files_get_the_umask_mode_not_0600() {
        use std::os::unix::fs::PermissionsExt;
        let d = tempfile::tempdir().unwrap();
        let f = d.path().join("report.md");
        write_bytes(&f, b"x").unwrap();
        // What the umask makes of a plain `File::create` in the same folder.
        let probe = d.path().join("probe");
        std::fs::File::create(&probe).unwrap();
        let expected = std::fs::metadata(&probe).unwrap().permissions().mode() & 0o777;
        let mode = std::fs::metadata(&f).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, expected, "mode {mode:o}, umask gives {expected:o}");
    }
}
