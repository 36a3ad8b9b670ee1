//! Systems as SSP 1.0 (issue 12), through the library: a system file exported with
//! `ssp::export` and imported with `ssp::import` is the same
//! system (every key of the system file survives; the truck runs bit for bit as its
//! system file does), the package is deterministic, and its `SystemStructure.ssd` and
//! `.ssv` files validate against the SSP 1.0 schemas (fmpy's copies, checked with lxml in
//! the pinned venv). The CLI side (export-ssp, run, reduce --ssp, fmpy's SSP runner,
//! third-party packages, bad input) is in cli/tests/ssp.rs.

use std::path::{Path, PathBuf};

use orchestrator::spec::{SystemSpec, TableSpec};
use orchestrator::{RunOptions, System};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// TableSource FMUs from the packaged one, as `proper export-ssp` makes them.
fn table_fmus(table: &TableSpec, csv: &Path) -> Result<Vec<u8>, String> {
    let binary = table_source::template_binary(&crate::common::fmu("TableSource"))?;
    table_source::fmu_bytes(&table.name, &binary, csv, table.interpolation)
}

/// The system file at `path` exported into `dir/<name>.ssp`.
fn export(path: &Path, dir: &Path, name: &str) -> PathBuf {
    let spec = SystemSpec::read(path).unwrap();
    let bytes = ssp::export(&spec, path.parent().unwrap(), name, &table_fmus).unwrap();
    let out = dir.join(format!("{name}.ssp"));
    std::fs::write(&out, bytes).unwrap();
    out
}

/// The spec without FMU paths and with table files reduced to their names (an import
/// puts each unit's FMU in resources/<unit>.fmu, and the tables in tables/).
fn without_paths(mut spec: SystemSpec) -> SystemSpec {
    for u in &mut spec.units {
        u.fmu = PathBuf::new();
    }
    for t in &mut spec.tables {
        t.file = t.file.file_name().unwrap().into();
    }
    spec
}

/// Every key of the system file, at values other than its defaults, comes back from the
/// SSP as it was: units (parameters, start values, step multiple, isolation, step
/// timeout), a table, connections with scale and offset (ssc:LinearTransformation), a
/// bond with a port and an explicitly spelt-out side, record patterns, outputs of
/// interest, [[elements]], display units, and the experiment with its variable step.
#[test]
fn every_system_file_key_survives_export_and_import() {
    let file = root().join("tests/systems/ssp-all-keys/system.toml");
    let original = SystemSpec::read(&file).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let package = export(&file, dir.path(), "all-keys");
    let imported = ssp::import(&package, None).unwrap();
    assert_eq!(
        without_paths(imported.spec.clone()),
        without_paths(original.clone()),
        "imported system file:\n{}",
        std::fs::read_to_string(&imported.system_file).unwrap()
    );
    // The written system file says the same, and its files are where it says.
    let written = SystemSpec::read(&imported.system_file).unwrap();
    assert_eq!(written, imported.spec);
    for (u, o) in written.units.iter().zip(&original.units) {
        assert_eq!(
            std::fs::read(imported.dir().join(&u.fmu)).unwrap(),
            std::fs::read(file.parent().unwrap().join(&o.fmu)).unwrap(),
            "unit {}: the FMU is carried byte for byte",
            u.name
        );
    }
    assert_eq!(
        std::fs::read(imported.dir().join(&written.tables[0].file)).unwrap(),
        std::fs::read(file.parent().unwrap().join("torque.csv")).unwrap(),
        "the table's CSV is carried byte for byte"
    );
    let start = &written.units[2].start["torque"];
    assert!(
        matches!(start, orchestrator::spec::TomlValue::Real(x) if x.to_bits() == (-0.0f64).to_bits()),
        "a start value of -0.0 keeps its sign through the .ssv: {start:?}"
    );
    let folder = imported.dir().to_path_buf();
    drop(imported);
    assert!(!folder.exists(), "the temporary import is removed");
}

fn run(path: &Path) -> orchestrator::RunResult {
    System::load(path)
        .unwrap()
        .run(RunOptions::default())
        .unwrap()
}

/// Issue 12's round trip: system.toml -> .ssp -> run gives results bit-identical to
/// running the system file, for the truck (bonds, a table as a TableSource FMU in the
/// SSP, restored as a table) and for a system with parameter values and a step table.
#[test]
fn exported_systems_run_bit_for_bit_as_their_system_files() {
    for name in ["Engine", "Drivetrain", "VehiclePitch", "Driver", "Rotor"] {
        crate::common::fmu(name);
    }
    let dir = tempfile::tempdir().unwrap();
    for (system, stem) in [
        ("systems/class6-truck/system.toml", "truck"),
        ("tests/systems/rotor-sampled/system.toml", "rotor"),
    ] {
        let file = root().join(system);
        let package = export(&file, dir.path(), stem);
        let imported = ssp::import(&package, None).unwrap();
        let (a, b) = (run(&file), run(&imported.system_file));
        assert_eq!(a.names, b.names, "{stem}");
        assert!(a.time.len() > 100, "{stem}: {} rows", a.time.len());
        assert_eq!(bits(&a.time), bits(&b.time), "{stem}: time");
        for (n, (x, y)) in a.names.iter().zip(a.columns.iter().zip(&b.columns)) {
            assert_eq!(bits(x), bits(y), "{stem}: column {n}");
        }
        for (n, (x, y)) in a
            .bond_names
            .iter()
            .zip(a.bond_columns.iter().zip(&b.bond_columns))
        {
            assert_eq!(bits(x), bits(y), "{stem}: bond column {n}");
        }
    }
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Deterministic bytes: the same system exported twice (into different folders) gives
/// the same package, byte for byte (sorted entries, fixed timestamps, no dates).
#[test]
fn the_same_system_exports_to_the_same_bytes() {
    let file = root().join("systems/class6-truck/system.toml");
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let x = std::fs::read(export(&file, a.path(), "truck")).unwrap();
    let y = std::fs::read(export(&file, b.path(), "truck")).unwrap();
    assert!(
        x == y,
        "two exports differ ({} and {} bytes)",
        x.len(),
        y.len()
    );
}

/// The written SystemStructure.ssd and .ssv files validate against the SSP 1.0 XSD
/// (SSP 1.0 section 3: "shall be valid according to the schemas"), for the truck and for
/// the system with every key (parameter sets, linear transformations, an explicit bond).
#[test]
fn written_ssd_and_ssv_files_validate_against_the_ssp_1_0_schemas() {
    let dir = tempfile::tempdir().unwrap();
    let truck = export(
        &root().join("systems/class6-truck/system.toml"),
        dir.path(),
        "truck",
    );
    let all = export(
        &root().join("tests/systems/ssp-all-keys/system.toml"),
        dir.path(),
        "all-keys",
    );
    let (truck, all) = (truck.display().to_string(), all.display().to_string());
    let report = crate::common::run_python("ssp_validate.py", &[&truck, &all]);
    for entry in [
        format!("{truck}: SystemStructure.ssd: valid"),
        format!("{all}: SystemStructure.ssd: valid"),
        format!("{all}: resources/Motor.ssv: valid"),
        format!("{all}: resources/Decay.ssv: valid"),
    ] {
        assert!(
            report.lines().any(|l| l == entry),
            "{entry} not in:\n{report}"
        );
    }
}
