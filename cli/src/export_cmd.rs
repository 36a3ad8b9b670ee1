//! `proper export-ssp`: a system file written as an SSP 1.0 package (library:
//! `ssp::export`), its tables as TableSource FMUs made from the packaged
//! `TableSource.fmu` (`models/table-source`). Also the SSP side of `proper run`,
//! `activity` and `reduce`: an `.ssp` given as the system is imported first.

use std::path::{Path, PathBuf};

use clap::Args;
use orchestrator::spec::{SystemSpec, TableSpec};
use orchestrator::{FmuLoader, System};
use ssp::{Imported, SspError};

use crate::common::{Failure, bad, load_failure};
use crate::output;

/// `proper export-ssp`.
#[derive(Args)]
pub struct ExportArgs {
    /// The system file (TOML, see docs/system-file.md).
    pub system: PathBuf,
    /// The `.ssp` file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing file.
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub tables: TableFmuArgs,
}

/// Where the TableSource FMU comes from (for systems with tables).
#[derive(Args, Debug, Clone, Default)]
pub struct TableFmuArgs {
    /// The packaged TableSource.fmu whose binary plays the system's tables (default:
    /// $PROPER_FMUS/TableSource.fmu, else the fmus/ folder beside the folder of this
    /// program, i.e. target/fmus/ of a `cargo xtask fmus` build).
    #[arg(long, value_name = "FMU")]
    pub table_fmu: Option<PathBuf>,
}

impl From<SspError> for Failure {
    fn from(e: SspError) -> Self {
        Failure {
            code: e.exit_code(),
            message: e.to_string(),
        }
    }
}

/// The TableSource FMU: the one given, or the packaged one.
fn table_fmu_path(given: Option<&Path>) -> Result<PathBuf, String> {
    if let Some(p) = given {
        return Ok(p.to_path_buf());
    }
    let mut tried = Vec::new();
    if let Some(dir) = std::env::var_os("PROPER_FMUS") {
        tried.push(PathBuf::from(dir).join("TableSource.fmu"));
    }
    if let Some(target) = std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent()?.parent().map(Path::to_path_buf))
    {
        tried.push(target.join("fmus").join("TableSource.fmu"));
    }
    tried.iter().find(|p| p.is_file()).cloned().ok_or_else(|| {
        format!(
            "the system has tables, which become TableSource FMUs, and no TableSource.fmu was found (looked for {}); build it with `cargo xtask fmus` or pass --table-fmu",
            tried
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )
    })
}

/// Makes the TableSource FMU of each table from the packaged one (found on first use).
pub fn table_fmus(args: &TableFmuArgs) -> impl Fn(&TableSpec, &Path) -> Result<Vec<u8>, String> {
    let given = args.table_fmu.clone();
    let binary = std::cell::OnceCell::new();
    move |table: &TableSpec, csv: &Path| {
        let binary: &Vec<u8> = match binary.get() {
            Some(b) => b,
            None => {
                let b = table_source::template_binary(&table_fmu_path(given.as_deref())?)?;
                binary.get_or_init(|| b)
            }
        };
        table_source::fmu_bytes(&table.name, binary, csv, table.interpolation)
    }
}

/// Writes the system `spec` (from `base`) as the SSP `out` (replacing it only with
/// `force`); its name is the file's stem.
pub fn write_ssp(
    spec: &SystemSpec,
    base: &Path,
    out: &Path,
    force: bool,
    tables: &TableFmuArgs,
) -> Result<(), Failure> {
    output::check_file(out, force)?;
    let name = out.file_stem().map_or_else(
        || "system".to_string(),
        |s| s.to_string_lossy().into_owned(),
    );
    let bytes = ssp::export(spec, base, &name, &table_fmus(tables))?;
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Failure {
            code: 3,
            message: format!("cannot create folder {}: {e}", dir.display()),
        })?;
    }
    output::write_bytes(out, &bytes)?;
    Ok(())
}

/// What to tell an fmpy user about a package whose units carry `parameters` or `start`
/// values: they go into parameter sets (`.ssv`), which fmpy's SSP runner reads but never
/// applies (fmpy 0.3.32 sets only the `parameter_set` its caller passes), so there those
/// units would run at their FMUs' defaults. None when no unit has any.
pub fn fmpy_note(spec: &SystemSpec) -> Option<String> {
    let units: Vec<&str> = spec
        .units
        .iter()
        .filter(|u| !u.parameters.is_empty() || !u.start.is_empty())
        .map(|u| u.name.as_str())
        .collect();
    (!units.is_empty()).then(|| {
        format!(
            "note: the parameter and start values of {} are in the package's parameter sets (resources/<unit>.ssv); fmpy's simulate_ssp does not apply parameter sets and would run {} at the FMUs' defaults: pass them as its parameter_set, as systems/examples/fmpy_ssp.py does (docs/ssp.md)",
            units.join(", "),
            if units.len() == 1 { "it" } else { "them" }
        )
    })
}

/// Runs `proper export-ssp`.
pub fn export(args: &ExportArgs) -> Result<(), Failure> {
    if ssp::is_ssp(&args.system) {
        return Err(bad(format!(
            "{}: already an SSP; export-ssp reads a system file (TOML)",
            args.system.display()
        )));
    }
    let spec = SystemSpec::read(&args.system).map_err(|e| bad(e.to_string()))?;
    let base = args
        .system
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    // Only a system that loads is exported: every name, causality, type and bond checked
    // by the master's own loader.
    System::build(
        spec.clone(),
        &base,
        &args.system.display().to_string(),
        &mut FmuLoader::default(),
    )
    .map_err(load_failure)?;
    write_ssp(&spec, &base, &args.out, args.force, &args.tables)?;
    eprintln!(
        "{}: {} units, {} tables, {} connections, {} bonds; wrote {}",
        args.system.display(),
        spec.units.len(),
        spec.tables.len(),
        spec.connections.len(),
        spec.bonds.len(),
        args.out.display()
    );
    if let Some(note) = fmpy_note(&spec) {
        eprintln!("{note}");
    }
    Ok(())
}

/// A system file to load: the given one, or the `system.toml` an SSP was imported into
/// (kept until the value drops).
pub struct SystemSource {
    /// The system file.
    pub file: PathBuf,
    _imported: Option<Imported>,
}

impl SystemSource {
    /// `path` as a system file: an SSP (`.ssp`, `.ssd`, an unpacked folder) is imported
    /// into a temporary folder, or into `into` when given.
    pub fn open(path: &Path, into: Option<&Path>) -> Result<SystemSource, Failure> {
        if !ssp::is_ssp(path) {
            return Ok(SystemSource {
                file: path.to_path_buf(),
                _imported: None,
            });
        }
        let imported = ssp::import(path, into)?;
        Ok(SystemSource {
            file: imported.system_file.clone(),
            _imported: Some(imported),
        })
    }
}
