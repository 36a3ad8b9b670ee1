//! Safe extraction of an `.fmu` archive into a private temporary directory.
//!
//! Every entry is checked before anything is written: no parent-directory components
//! (zip slip), no absolute paths or drive letters, no symlinks or other special files,
//! a bounded number of entries and a bounded total size. While writing, the bytes
//! actually decompressed are counted too, so an archive that lies about its sizes is
//! still stopped at the limit. On any error the temporary directory is removed.

use std::fs;
use std::io::{self, BufReader, Read};
use std::path::{Component, Path, PathBuf};

use tempfile::TempDir;
use zip::ZipArchive;

use crate::ImportError;

/// Limits and location for extracting an `.fmu`; `OpenOptions::default()` is what
/// `Fmu::open` uses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OpenOptions {
    /// Directory in which the private extraction directory is created
    /// (default: the system temporary directory, i.e. `$TMPDIR` or `/tmp`).
    pub temp_root: Option<PathBuf>,
    /// Largest total uncompressed size accepted, in bytes (default 2 GiB).
    pub max_total_bytes: u64,
    /// Largest number of archive entries accepted (default 100 000).
    pub max_entries: usize,
}

impl Default for OpenOptions {
    fn default() -> Self {
        OpenOptions {
            temp_root: None,
            max_total_bytes: 2 << 30,
            max_entries: 100_000,
        }
    }
}

impl OpenOptions {
    /// The defaults (2 GiB, 100 000 entries, system temporary directory).
    pub fn new() -> Self {
        Self::default()
    }
    /// Extracts under `dir` instead of the system temporary directory.
    pub fn temp_root(mut self, dir: impl Into<PathBuf>) -> Self {
        self.temp_root = Some(dir.into());
        self
    }
    /// Sets the largest total uncompressed size, in bytes.
    pub fn max_total_bytes(mut self, bytes: u64) -> Self {
        self.max_total_bytes = bytes;
        self
    }
    /// Sets the largest number of archive entries.
    pub fn max_entries(mut self, entries: usize) -> Self {
        self.max_entries = entries;
        self
    }
}

const S_IFMT: u32 = 0o170000;
const S_IFLNK: u32 = 0o120000;
const S_IFREG: u32 = 0o100000;
const S_IFDIR: u32 = 0o040000;

/// Where an entry goes, decided before anything is written.
struct PlannedEntry {
    relative: PathBuf,
    is_dir: bool,
}

/// Extracts `archive` into a new private directory (mode 0700) under the configured root.
pub(crate) fn extract(archive: &Path, options: &OpenOptions) -> Result<TempDir, ImportError> {
    let file = fs::File::open(archive).map_err(|source| ImportError::Io {
        path: archive.to_owned(),
        source,
    })?;
    let mut zip = ZipArchive::new(BufReader::new(file)).map_err(|e| ImportError::NotAZip {
        path: archive.to_owned(),
        detail: e.to_string(),
    })?;

    if zip.len() > options.max_entries {
        return Err(ImportError::TooManyEntries {
            archive: archive.to_owned(),
            count: zip.len(),
            limit: options.max_entries,
        });
    }
    let plan = plan_entries(archive, &mut zip, options.max_total_bytes)?;

    let root = match &options.temp_root {
        Some(root) => root.clone(),
        None => std::env::temp_dir(),
    };
    let dir = tempfile::Builder::new()
        .prefix("proper-fmu-")
        .tempdir_in(&root)
        .map_err(|source| ImportError::Io {
            path: root.clone(),
            source,
        })?;
    // `dir` is dropped (and removed) if anything below fails.
    write_entries(
        archive,
        &mut zip,
        &plan,
        dir.path(),
        options.max_total_bytes,
    )?;
    Ok(dir)
}

/// Checks every entry's name, type and declared size.
fn plan_entries<R: Read + io::Seek>(
    archive: &Path,
    zip: &mut ZipArchive<R>,
    limit: u64,
) -> Result<Vec<PlannedEntry>, ImportError> {
    let mut plan = Vec::with_capacity(zip.len());
    let mut declared_total: u64 = 0;
    for index in 0..zip.len() {
        let entry = zip.by_index_raw(index).map_err(|e| ImportError::NotAZip {
            path: archive.to_owned(),
            detail: e.to_string(),
        })?;
        let name = entry.name().to_owned();
        let unsafe_entry = |reason| ImportError::UnsafeEntry {
            archive: archive.to_owned(),
            entry: name.clone(),
            reason,
        };
        let relative = safe_relative_path(&name).map_err(unsafe_entry)?;
        let mut is_dir = entry.is_dir();
        if let Some(mode) = entry.unix_mode() {
            match mode & S_IFMT {
                S_IFLNK => {
                    return Err(unsafe_entry(
                        "symbolic link (only plain files and directories are extracted)",
                    ));
                }
                S_IFDIR => is_dir = true,
                0 | S_IFREG => {}
                _ => return Err(unsafe_entry("special file (device, FIFO or socket)")),
            }
        }
        declared_total = declared_total.saturating_add(entry.size());
        if entry.size() > limit {
            return Err(ImportError::TooLarge {
                archive: archive.to_owned(),
                what: format!("entry '{name}'"),
                limit,
            });
        }
        if declared_total > limit {
            return Err(ImportError::TooLarge {
                archive: archive.to_owned(),
                what: "total uncompressed size".to_owned(),
                limit,
            });
        }
        plan.push(PlannedEntry { relative, is_dir });
    }
    Ok(plan)
}

/// Decompresses the planned entries, counting the bytes really produced.
fn write_entries<R: Read + io::Seek>(
    archive: &Path,
    zip: &mut ZipArchive<R>,
    plan: &[PlannedEntry],
    dest: &Path,
    limit: u64,
) -> Result<(), ImportError> {
    let io_error = |path: &Path| {
        let path = path.to_owned();
        move |source| ImportError::Io { path, source }
    };
    let mut written: u64 = 0;
    for (index, planned) in plan.iter().enumerate() {
        if planned.relative.as_os_str().is_empty() {
            continue;
        }
        let target = dest.join(&planned.relative);
        if planned.is_dir {
            fs::create_dir_all(&target).map_err(io_error(&target))?;
            continue;
        }
        if let Some(parent) = target.parent() {
            fs::create_dir_all(parent).map_err(io_error(parent))?;
        }
        let mut entry = zip.by_index(index).map_err(|e| ImportError::NotAZip {
            path: archive.to_owned(),
            detail: e.to_string(),
        })?;
        let name = entry.name().to_owned();
        let mut out = fs::File::create(&target).map_err(io_error(&target))?;
        let budget = limit - written;
        // One byte more than the budget, so that exceeding it is detected.
        let copied =
            io::copy(&mut (&mut entry).take(budget.saturating_add(1)), &mut out).map_err(|e| {
                ImportError::CorruptEntry {
                    archive: archive.to_owned(),
                    entry: name.clone(),
                    detail: e.to_string(),
                }
            })?;
        written += copied;
        if written > limit {
            return Err(ImportError::TooLarge {
                archive: archive.to_owned(),
                what: "total uncompressed size (actual, larger than the archive declares)"
                    .to_owned(),
                limit,
            });
        }
    }
    Ok(())
}

/// The entry name as a relative path inside the extraction directory, or why it is unsafe.
/// Both `/` and `\` count as separators: archives written on Windows use either.
pub(crate) fn safe_relative_path(name: &str) -> Result<PathBuf, &'static str> {
    if name.is_empty() {
        return Err("empty entry name");
    }
    if name.contains('\0') {
        return Err("NUL byte in entry name");
    }
    if name.starts_with('/') || name.starts_with('\\') {
        return Err("absolute path (entries must be relative to the FMU root)");
    }
    let bytes = name.as_bytes();
    if bytes.len() >= 2 && bytes[0].is_ascii_alphabetic() && bytes[1] == b':' {
        return Err("absolute path with a drive letter (entries must be relative to the FMU root)");
    }
    let mut relative = PathBuf::new();
    for part in name.split(['/', '\\']) {
        match part {
            "" | "." => {}
            ".." => {
                return Err(
                    "parent-directory component '..' (zip slip: it would be written outside the FMU)",
                );
            }
            part => relative.push(part),
        }
    }
    // Belt and braces: what we built must be a plain relative path.
    if relative
        .components()
        .any(|c| !matches!(c, Component::Normal(_)))
    {
        return Err("path component that is not a plain name");
    }
    Ok(relative)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_names_become_relative_paths() {
        assert_eq!(
            safe_relative_path("binaries/linux64/a.so").unwrap(),
            PathBuf::from("binaries/linux64/a.so")
        );
        assert_eq!(
            safe_relative_path("./resources\\x.txt").unwrap(),
            PathBuf::from("resources/x.txt")
        );
        assert_eq!(
            safe_relative_path("documentation/").unwrap(),
            PathBuf::from("documentation")
        );
        assert_eq!(
            safe_relative_path("a..b/c").unwrap(),
            PathBuf::from("a..b/c")
        );
    }

    #[test]
    fn escaping_names_are_rejected_with_the_reason() {
        assert!(
            safe_relative_path("../evil")
                .unwrap_err()
                .contains("zip slip")
        );
        assert!(
            safe_relative_path("a/../../evil")
                .unwrap_err()
                .contains("zip slip")
        );
        assert!(
            safe_relative_path("a\\..\\..\\evil")
                .unwrap_err()
                .contains("zip slip")
        );
        assert!(
            safe_relative_path("/etc/passwd")
                .unwrap_err()
                .contains("absolute")
        );
        assert!(
            safe_relative_path("\\evil")
                .unwrap_err()
                .contains("absolute")
        );
        assert!(
            safe_relative_path("C:/evil")
                .unwrap_err()
                .contains("drive letter")
        );
        assert!(safe_relative_path("").is_err());
        assert!(safe_relative_path("a\0b").is_err());
    }
}
