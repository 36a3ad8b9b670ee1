//! Systems in and out as SSP 1.0 (System Structure and Parameterization, Modelica
//! Association): the exchange format for systems of FMUs that OMSimulator, fmpy,
//! libcosim and SSP-capable HIL tools read. The system file (TOML) stays the
//! human-friendly format; this crate converts.
//!
//! - [`export`]: a [`SystemSpec`](orchestrator::SystemSpec) and its folder to `.ssp` bytes
//!   (write them with [`orchestrator::output_dir::write_bytes`]). Tables become TableSource FMUs
//!   made by the caller.
//! - [`import`]: an `.ssp` (or an unpacked SSP folder, or an `.ssd` file) to a system
//!   folder with `system.toml`, which every verb then loads like any system file: one
//!   loader, one meaning. An exported system imports to the spec it was exported from
//!   (paths aside), so its runs are bit for bit those of the system file.
//!
//! `ssd` reads and writes the SSP files themselves; `annotation` is `proper`'s
//! annotation (bonds, tables, settings SSP has no words for). What `proper` does not
//! implement (nested systems, signal dictionaries, parameter mappings, system
//! connectors, mapping transformations, non-FMU components) is refused with the element
//! named, never skipped; only purely graphical elements are.

mod annotation;
mod export;
mod import;
mod ssd;

pub use export::{TableFmuMaker, export};
pub use import::{Imported, SYSTEM_FILE, import};

/// The default system structure description of an SSP (SSP 1.0 section 6).
pub const SSD_FILE: &str = "SystemStructure.ssd";

/// Whether `path` names an SSP rather than a system file: an `.ssp` or `.ssd` file, or a
/// folder holding `SystemStructure.ssd`.
pub fn is_ssp(path: &std::path::Path) -> bool {
    path.extension().is_some_and(|e| e == "ssp" || e == "ssd")
        || (path.is_dir() && path.join(SSD_FILE).is_file())
}

/// Why an SSP could not be read or written.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SspError {
    /// The input is not a system `proper` can exchange (bad input: the CLI's exit code
    /// 2); the message names the file, the element (with line and column) and what was
    /// expected.
    #[error("{0}")]
    Invalid(String),
    /// Writing would replace something that is not `proper`'s (exit code 2).
    #[error("{0}")]
    Refused(String),
    /// A file could not be written (exit code 3).
    #[error("{0}")]
    Write(String),
}

impl SspError {
    /// The `proper` exit code for this error (2 bad input, 3 not written).
    pub fn exit_code(&self) -> u8 {
        match self {
            SspError::Invalid(_) | SspError::Refused(_) => 2,
            SspError::Write(_) => 3,
        }
    }
}
