//! Safe extraction of an `.fmu` archive into a private temporary directory.
//!
//! Every entry is checked before anything is written: no parent-directory components
//! (zip slip), no absolute paths or drive letters, no symlinks or other special files,
//! a bounded number of entries and a bounded total size. While writing, the bytes
//! actually decompressed are counted too, so an archive that lies about its sizes is
//! still stopped at the limit. On any error the temporary directory is removed.

use std::fs;
use std::io::{self, BufReader, Read, Write};
use std::path::{Component, Path, PathBuf};

use tempfile::TempDir;
use zip::{CompressionMethod, ZipArchive};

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

/// `Err` with a readable name of `method` unless this reader decompresses it (stored or
/// deflate, which is what FMUs use). Names follow the zip APPNOTE (section 4.4.5).
pub fn check_compression(method: CompressionMethod) -> Result<(), String> {
    if matches!(
        method,
        CompressionMethod::Stored | CompressionMethod::Deflated
    ) {
        return Ok(());
    }
    #[allow(deprecated)] // The numeric code is what a user can look up.
    let code = method.to_u16();
    let name = match code {
        9 => "deflate64",
        12 => "bzip2",
        14 => "LZMA",
        93 => "zstd",
        95 => "xz",
        98 => "PPMd",
        99 => "AES encryption",
        _ => "unknown",
    };
    Err(format!("{name}, zip method {code}"))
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

/// Extraction directories are `proper-fmu-<pid>-<random>`: the process id tells a later
/// run whether the directory's owner is gone (killed before it could clean up).
pub const EXTRACTION_PREFIX: &str = "proper-fmu-";

/// Whether process `pid` is running (Linux: `/proc/<pid>` exists). Elsewhere every
/// process counts as running, so nothing is removed.
fn process_alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") {
        Path::new("/proc").join(pid.to_string()).exists()
    } else {
        true
    }
}

/// Removes extraction directories under `root` left by `proper` processes that are gone
/// (a SIGKILL or a crash skips the cleanup on drop). Only directories of our own naming
/// whose process id is not running are touched; errors are ignored (another process
/// may be removing the same one).
pub(crate) fn remove_stale_extractions(root: &Path) {
    let Ok(entries) = fs::read_dir(root) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name
            .to_str()
            .and_then(|n| n.strip_prefix(EXTRACTION_PREFIX))
            .and_then(|rest| rest.split_once('-'))
            .and_then(|(pid, _)| pid.parse::<u32>().ok())
        else {
            continue;
        };
        let is_dir = entry.file_type().is_ok_and(|t| t.is_dir());
        if is_dir && pid != std::process::id() && !process_alive(pid) {
            let _ = fs::remove_dir_all(entry.path());
        }
    }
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
    // The zip reader takes the last end-of-central-directory record it finds. In a file
    // cut short, that can be the end of an archive stored inside it (an FMU in an SSP),
    // whose entries would then pass for the file's own: an archive (FMI 2.0 section 1.2:
    // an FMU is a zip file) starts at the file's first byte.
    if zip.offset() != 0 {
        return Err(ImportError::Truncated {
            path: archive.to_owned(),
            detail: format!(
                "its last central directory describes an archive starting {} bytes into the file (one stored inside it), not the file's own",
                zip.offset()
            ),
        });
    }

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
    remove_stale_extractions(&root);
    let dir = tempfile::Builder::new()
        .prefix(&format!("{EXTRACTION_PREFIX}{}-", std::process::id()))
        .tempdir_in(&root)
        .map_err(|source| {
            if is_no_space(&source) {
                ImportError::NoSpace {
                    archive: archive.to_owned(),
                    dir: root.clone(),
                }
            } else {
                ImportError::Io {
                    path: root.clone(),
                    source,
                }
            }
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
        if let Err(method) = check_compression(entry.compression()) {
            return Err(ImportError::UnsupportedCompression {
                archive: archive.to_owned(),
                entry: name,
                method,
            });
        }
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

/// Decompresses the planned entries, counting the bytes really produced. A full file
/// system is reported as such ([`ImportError::NoSpace`]), not as a corrupt entry.
fn write_entries<R: Read + io::Seek>(
    archive: &Path,
    zip: &mut ZipArchive<R>,
    plan: &[PlannedEntry],
    dest: &Path,
    limit: u64,
) -> Result<(), ImportError> {
    let io_error = |path: &Path| {
        let path = path.to_owned();
        move |source: io::Error| {
            if is_no_space(&source) {
                no_space(archive, dest)
            } else {
                ImportError::Io { path, source }
            }
        }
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
        let copied = copy(&mut (&mut entry).take(budget.saturating_add(1)), &mut out).map_err(
            |e| match e {
                CopyError::Read(e) => ImportError::CorruptEntry {
                    archive: archive.to_owned(),
                    entry: name.clone(),
                    detail: e.to_string(),
                },
                CopyError::Write(e) => io_error(&target)(e),
            },
        )?;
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

/// Which side of a copy failed.
#[derive(Debug)]
enum CopyError {
    /// Decompressing the entry (bad data).
    Read(io::Error),
    /// Writing the extracted file (full disk, permissions).
    Write(io::Error),
}

/// `io::copy` that tells a read error (a corrupt entry) from a write error.
fn copy(reader: &mut impl Read, writer: &mut impl Write) -> Result<u64, CopyError> {
    let mut buffer = [0u8; 64 * 1024];
    let mut total = 0u64;
    loop {
        let n = match reader.read(&mut buffer) {
            Ok(0) => return Ok(total),
            Ok(n) => n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(CopyError::Read(e)),
        };
        writer.write_all(&buffer[..n]).map_err(CopyError::Write)?;
        total += n as u64;
    }
}

/// Whether an I/O error means the file system is full (ENOSPC, or a quota: EDQUOT).
fn is_no_space(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::StorageFull | io::ErrorKind::QuotaExceeded
    )
}

fn no_space(archive: &Path, dest: &Path) -> ImportError {
    ImportError::NoSpace {
        archive: archive.to_owned(),
        dir: dest.parent().unwrap_or(dest).to_owned(),
    }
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

    /// Issue 13: after a SIGKILL, `proper-fmu-*` folders stayed in TMPDIR (68 after a
    /// probe) and a later run did not remove them.
    #[test]
    fn extraction_folders_of_dead_processes_are_removed_and_live_ones_kept() {
        let root = tempfile::tempdir().unwrap();
        // A pid above the kernel's maximum (4194304) cannot be running.
        let dead = root.path().join(format!("{EXTRACTION_PREFIX}4294967-abc"));
        let live = root.path().join(format!("{EXTRACTION_PREFIX}1-abc")); // init
        let mine = root
            .path()
            .join(format!("{EXTRACTION_PREFIX}{}-abc", std::process::id()));
        let foreign = root.path().join("proper-fmu-notapid");
        for d in [&dead, &live, &mine, &foreign] {
            fs::create_dir(d).unwrap();
            fs::write(d.join("f"), b"x").unwrap();
        }
        remove_stale_extractions(root.path());
        assert!(!dead.exists(), "a dead process's folder is removed");
        assert!(live.exists() && mine.exists() && foreign.exists());
    }

    /// A writer on a full file system.
    struct Full;
    impl Write for Full {
        fn write(&mut self, _: &[u8]) -> io::Result<usize> {
            Err(io::Error::from(io::ErrorKind::StorageFull))
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    /// Issue 13: a full TMPDIR reported "entry 'binaries/linux64/Driver.so' is corrupt: No
    /// space left on device". The copy tells the writing side's error from the reading one.
    #[test]
    fn a_full_disk_is_a_write_error_not_a_corrupt_entry() {
        let e = copy(&mut &b"some bytes"[..], &mut Full).unwrap_err();
        assert!(matches!(&e, CopyError::Write(w) if is_no_space(w)), "{e:?}");
        let message = no_space(Path::new("Driver.fmu"), Path::new("/tmp/proper-fmu-x")).to_string();
        assert_eq!(
            message,
            "no space left while extracting Driver.fmu into /tmp"
        );
        struct Broken;
        impl Read for Broken {
            fn read(&mut self, _: &mut [u8]) -> io::Result<usize> {
                Err(io::Error::new(io::ErrorKind::InvalidData, "bad crc"))
            }
        }
        let e = copy(&mut Broken, &mut Vec::new()).unwrap_err();
        assert!(matches!(e, CopyError::Read(_)), "{e:?}");
        assert_eq!(copy(&mut &b"abc"[..], &mut Vec::new()).unwrap(), 3);
    }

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
