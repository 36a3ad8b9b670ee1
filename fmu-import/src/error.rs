//! The importer's error type: one variant per way an FMU can fail to open or run, each
//! naming the file, entry, symbol or variable involved and what was expected.

use std::path::PathBuf;

/// Why an FMU could not be opened or driven.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// Reading or writing a file failed.
    #[error("{}: {source}", .path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is neither a directory nor a readable zip archive.
    #[error("{} is not an FMU: expected a zip archive or an extracted FMU directory ({detail})", .path.display())]
    NotAZip {
        /// The file given to `Fmu::open`.
        path: PathBuf,
        /// What the zip reader said.
        detail: String,
    },
    /// A zip archive whose end is missing: the last central directory in the file is that
    /// of an archive starting inside it (an FMU stored in a truncated SSP), so its entries
    /// are not this archive's.
    #[error("{}: the archive is truncated or corrupt: {detail}", .path.display())]
    Truncated {
        /// The archive.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// An archive entry whose contents cannot be decompressed (bad CRC, truncated data).
    #[error("{}: entry '{entry}' is corrupt: {detail}", .archive.display())]
    CorruptEntry {
        /// The archive.
        archive: PathBuf,
        /// The entry name as stored in the archive.
        entry: String,
        /// What the zip reader said.
        detail: String,
    },
    /// An archive entry compressed with a method this reader does not decompress (LZMA,
    /// bzip2, zstd, ...). FMUs use stored or deflate entries.
    #[error("{}: entry '{entry}' is compressed with an unsupported method ({method}); an FMU's entries must be stored or deflate-compressed", .archive.display())]
    UnsupportedCompression {
        /// The archive.
        archive: PathBuf,
        /// The entry name as stored in the archive.
        entry: String,
        /// The compression method the entry declares.
        method: String,
    },
    /// The file system ran out of space while the FMU was extracted.
    #[error("no space left while extracting {} into {}", .archive.display(), .dir.display())]
    NoSpace {
        /// The archive.
        archive: PathBuf,
        /// The extraction directory's parent (`OpenOptions::temp_root` or `$TMPDIR`).
        dir: PathBuf,
    },
    /// An archive entry that would be written outside the extraction directory or that is
    /// not a plain file or directory.
    #[error("{}: refusing unsafe entry '{entry}': {reason}", .archive.display())]
    UnsafeEntry {
        /// The archive.
        archive: PathBuf,
        /// The entry name as stored in the archive.
        entry: String,
        /// Why it is unsafe (parent-directory component, absolute path, symlink, ...).
        reason: &'static str,
    },
    /// The archive (or one entry) decompresses to more bytes than allowed.
    #[error("{}: {what} exceeds the limit of {limit} bytes", .archive.display())]
    TooLarge {
        /// The archive.
        archive: PathBuf,
        /// What is too large: `entry '<name>'` or `total uncompressed size`.
        what: String,
        /// The limit in bytes (see `OpenOptions::max_total_bytes`).
        limit: u64,
    },
    /// The archive has more entries than allowed.
    #[error("{}: {count} entries, more than the limit of {limit}", .archive.display())]
    TooManyEntries {
        /// The archive.
        archive: PathBuf,
        /// Number of entries found.
        count: usize,
        /// The limit (see `OpenOptions::max_entries`).
        limit: usize,
    },
    /// No `modelDescription.xml` at the FMU's root.
    #[error("{}: no modelDescription.xml at the root of the FMU", .path.display())]
    MissingModelDescription {
        /// The FMU.
        path: PathBuf,
    },
    /// `modelDescription.xml` is not valid UTF-8.
    #[error("{}: modelDescription.xml is not UTF-8 text: {detail}", .path.display())]
    DescriptionNotUtf8 {
        /// The FMU.
        path: PathBuf,
        /// Where the first bad byte is.
        detail: String,
    },
    /// `modelDescription.xml` is not a readable FMI 2.0 model description.
    #[error("{}: in modelDescription.xml: {source}", .path.display())]
    Description {
        /// The FMU.
        path: PathBuf,
        /// Line, column and what was expected.
        source: model_description::ParseError,
    },
    /// `modelDescription.xml` parsed, but a value in it cannot be used.
    #[error("{}: modelDescription.xml: {detail}", .path.display())]
    InvalidDescription {
        /// The FMU.
        path: PathBuf,
        /// Which attribute and what is wrong with it.
        detail: String,
    },
    /// `fmiVersion` (or the binary's `fmi2GetVersion`) is not `2.0`.
    #[error("{}: fmiVersion is \"{found}\" but only FMI \"2.0\" is supported", .path.display())]
    WrongFmiVersion {
        /// The FMU (or the shared library, if the binary reported the version).
        path: PathBuf,
        /// The version found.
        found: String,
    },
    /// The binary's `fmi2GetTypesPlatform` is not `default`.
    #[error("{}: fmi2GetTypesPlatform returned \"{found}\" but only \"default\" is supported", .library.display())]
    WrongTypesPlatform {
        /// The shared library.
        library: PathBuf,
        /// The platform string it returned.
        found: String,
    },
    /// The description has no `CoSimulation` element.
    #[error("{}: modelDescription.xml has no <CoSimulation> element{}; only co-simulation FMUs can be imported", .path.display(), if *.model_exchange { " (the FMU is Model Exchange only)" } else { "" })]
    NotCoSimulation {
        /// The FMU.
        path: PathBuf,
        /// Whether it has a `ModelExchange` element instead.
        model_exchange: bool,
    },
    /// `modelIdentifier` is not usable as a file name.
    #[error("{}: CoSimulation modelIdentifier \"{identifier}\" is not a plain file name", .path.display())]
    BadModelIdentifier {
        /// The FMU.
        path: PathBuf,
        /// The identifier.
        identifier: String,
    },
    /// The shared library for this platform is not in the FMU.
    #[error("{}: no binary for this platform: expected {expected}, found {}", .path.display(), if .found.is_empty() { "no binaries at all".to_owned() } else { .found.join(", ") })]
    MissingBinary {
        /// The FMU.
        path: PathBuf,
        /// The expected path inside the FMU, e.g. `binaries/linux64/Rotor.so`.
        expected: String,
        /// Files found under `binaries/` (paths inside the FMU).
        found: Vec<String>,
    },
    /// `dlopen` failed; `detail` is the loader's own message (e.g. `undefined symbol: _Py_NoneStruct`).
    #[error("cannot load {}: {detail}", .path.display())]
    LoadLibrary {
        /// The shared library.
        path: PathBuf,
        /// The loader's message (`dlerror()` text).
        detail: String,
    },
    /// A required FMI 2.0 function is not exported by the library.
    #[error("{}: missing required symbol {symbol} ({detail})", .library.display())]
    MissingSymbol {
        /// The symbol, e.g. `fmi2DoStep`.
        symbol: &'static str,
        /// The shared library.
        library: PathBuf,
        /// The loader's message.
        detail: String,
    },
    /// `fmi2Instantiate` returned null.
    #[error("fmi2Instantiate returned NULL for instance '{instance}'{}", format_log_or_silence(.log))]
    InstantiateFailed {
        /// The instance name.
        instance: String,
        /// Everything the FMU logged during the call.
        log: Vec<String>,
    },
    /// A variable name that is not in the description.
    #[error("unknown variable '{name}'{}", format_nearest(.nearest))]
    UnknownVariable {
        /// The name asked for.
        name: String,
        /// The closest existing names (edit distance), best first.
        nearest: Vec<String>,
    },
    /// A call refused before reaching the FMU: mismatched slice lengths, a NUL byte in a
    /// string, a state taken from another instance.
    #[error("{function} on instance '{instance}': {detail}")]
    InvalidArgument {
        /// The FMI function that was about to be called.
        function: &'static str,
        /// The instance name.
        instance: String,
        /// What was wrong and what was expected.
        detail: String,
    },
    /// A call refused because an earlier call returned `fmi2Fatal` (or an invalid status):
    /// the FMU is corrupted and only dropping the instance is allowed.
    #[error(
        "{function} refused on instance '{instance}': an earlier call returned fmi2Fatal (or an invalid status); only dropping the instance is allowed"
    )]
    Unusable {
        /// The FMI function that was refused.
        function: &'static str,
        /// The instance name.
        instance: String,
    },
    /// The FMU broke the FMI 2.0 calling convention: a status outside `fmi2Status`, or a
    /// null pointer where a value was promised. The instance is treated as after `fmi2Fatal`
    /// when the status itself was invalid.
    #[error("{function} on instance '{instance}': {detail}{}", format_log(.log))]
    Protocol {
        /// The FMI function.
        function: &'static str,
        /// The instance name.
        instance: String,
        /// What the FMU did and what the standard requires.
        detail: String,
        /// The FMU's last log messages.
        log: Vec<String>,
    },
    /// An FMI call returned Discard, Error, Fatal or Pending.
    #[error("{function} returned {status:?} for instance '{instance}'{}", format_log(.log))]
    Call {
        /// The FMI function, e.g. `fmi2DoStep`.
        function: &'static str,
        /// Status returned.
        status: fmi2_sys::fmi2Status,
        /// Instance name.
        instance: String,
        /// The FMU's last log messages (category: message).
        log: Vec<String>,
    },
}

fn format_log(log: &[String]) -> String {
    if log.is_empty() {
        String::new()
    } else {
        format!(": {}", log.join("; "))
    }
}

fn format_log_or_silence(log: &[String]) -> String {
    if log.is_empty() {
        " (the FMU logged nothing)".to_owned()
    } else {
        format_log(log)
    }
}

fn format_nearest(nearest: &[String]) -> String {
    match nearest {
        [] => String::new(),
        [one] => format!("; did you mean '{one}'?"),
        many => format!(
            "; did you mean one of {}?",
            many.iter()
                .map(|n| format!("'{n}'"))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}
