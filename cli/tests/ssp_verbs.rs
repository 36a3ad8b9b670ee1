//! SSPs wherever a system file goes, and the packages around them (issue 27): `tune` and
//! `compare` read an exported `.ssp` (item 4); an exported system's parameter sets take
//! effect in fmpy with the README's recipe, and `export-ssp` says fmpy needs it (item 5);
//! the two-rotors example's own `.ssd`, zipped with its FMU, imports and runs as its
//! system file (item 6); a misspelt attribute of proper's annotation stops `run` (item
//! 17); a truncated `.ssp` is refused as truncated (item 20).
//!
//! Needs the FMUs (`PROPER_FMUS` or target/fmus, from `cargo xtask fmus`); the fmpy test
//! needs `PROPER_PYTHON` (`cargo xtask venv`). Without them a test prints why and
//! returns, or fails under `PROPER_STRICT`.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::Output;

use crate::common::{proper, read_csv, stderr};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The FMU folder, if it holds `needed`.
fn fmus(needed: &[&str]) -> Option<PathBuf> {
    let dir = std::env::var_os("PROPER_FMUS")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join("target/fmus"));
    match needed
        .iter()
        .find(|f| !dir.join(format!("{f}.fmu")).is_file())
    {
        None => Some(std::fs::canonicalize(dir).unwrap()),
        Some(missing) => {
            skip_or_fail!(
                "skipping: no {missing}.fmu in {} (run `cargo xtask fmus` or set PROPER_FMUS)",
                dir.display()
            );
            None
        }
    }
}

fn python() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("PROPER_PYTHON") {
        return Some(PathBuf::from(p));
    }
    let venv = repo().join("target/venv/bin/python");
    if venv.exists() {
        return Some(venv);
    }
    skip_or_fail!(
        "skipping the fmpy check: set PROPER_PYTHON to a python with fmpy (`cargo xtask venv`)"
    );
    None
}

fn ok(o: &Output, what: &str) {
    assert!(
        o.status.success(),
        "{what} failed ({:?}):\n{}{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        stderr(o)
    );
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A system file of the repository copied into `dir` as `name`, its relative paths
/// (`files`: as written, then where they are from the repository root) made absolute.
fn copy_system(dir: &Path, name: &str, from: &str, files: &[(&str, PathBuf)]) -> PathBuf {
    let mut text = std::fs::read_to_string(repo().join(from)).unwrap();
    for (written, path) in files {
        text = text.replace(&format!("\"{written}\""), &format!("{:?}", s(path)));
    }
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// The two-rotor chain of systems/examples/two-rotors (every parameter and the driving
/// torque are values of the system file), with `extra` appended.
fn two_rotors(fmus: &Path, dir: &Path, extra: &str) -> PathBuf {
    let path = copy_system(
        dir,
        "two-rotors.toml",
        "systems/examples/two-rotors/system.toml",
        &[("../../../target/fmus/Rotor.fmu", fmus.join("Rotor.fmu"))],
    );
    let mut text = std::fs::read_to_string(&path).unwrap();
    text.push_str(extra);
    std::fs::write(&path, text).unwrap();
    path
}

/// `proper export-ssp system --out <dir>/<name>`; returns the package and the stderr.
fn export(system: &Path, dir: &Path, name: &str) -> (PathBuf, String) {
    let out = dir.join(name);
    let o = proper(&["export-ssp", s(system), "--out", s(&out)], dir);
    ok(&o, "export-ssp");
    (out, stderr(&o))
}

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// Every entry of the zip at `path`, in order.
fn zip_entries(path: &Path) -> Vec<(String, Vec<u8>)> {
    let mut zip = zip::ZipArchive::new(std::fs::File::open(path).unwrap()).unwrap();
    (0..zip.len())
        .map(|i| {
            let mut entry = zip.by_index(i).unwrap();
            let mut bytes = Vec::new();
            entry.read_to_end(&mut bytes).unwrap();
            (entry.name().to_string(), bytes)
        })
        .collect()
}

fn write_zip(path: &Path, entries: &[(String, Vec<u8>)]) {
    let mut zip = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
    for (name, bytes) in entries {
        zip.start_file(
            name.as_str(),
            zip::write::SimpleFileOptions::default()
                .compression_method(zip::CompressionMethod::Stored),
        )
        .unwrap();
        zip.write_all(bytes).unwrap();
    }
    zip.finish().unwrap();
}

/// Item 4: `tune` and `compare` refused an `.ssp` ("stream did not contain valid UTF-8":
/// they read it as TOML). Both now open it as `run`, `activity` and `reduce` do. The
/// exported two-mass system (its parameters in the package's parameter set, its force
/// table a TableSource FMU) compares with its system file at zero error, named by the
/// package's path; `tune` of the package writes a full-tuned.toml that still runs after
/// the command ended, its FMUs unpacked into DIR/input/.
#[test]
fn tune_and_compare_read_an_exported_ssp() {
    let Some(fmus) = fmus(&["TwoMass", "TableSource"]) else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let original = repo().join("tests/systems/two-mass");
    let system = copy_system(
        d.path(),
        "two-mass.toml",
        "tests/systems/two-mass/system.toml",
        &[
            ("../../../target/fmus/TwoMass.fmu", fmus.join("TwoMass.fmu")),
            ("force.csv", original.join("force.csv")),
        ],
    );
    let (package, said) = export(&system, d.path(), "two-mass.ssp");
    // Item 5: the export says where the values are and that fmpy does not apply them.
    assert!(
        said.contains("note: the parameter and start values of TwoMass are in the package's parameter sets (resources/<unit>.ssv); fmpy's simulate_ssp does not apply parameter sets")
            && said.contains("systems/examples/fmpy_ssp.py"),
        "{said}"
    );

    let cmp = d.path().join("cmp");
    let o = proper(
        &[
            "compare",
            s(&package),
            "--with",
            &format!("toml={}", s(&system)),
            "--stop-time",
            "0.5",
            "--timing-rounds",
            "1",
            "--out",
            s(&cmp),
        ],
        d.path(),
    );
    ok(&o, "compare two-mass.ssp --with toml=two-mass.toml");
    let r = json(&cmp.join("comparison.json"));
    assert_eq!(r["models"][0]["system"], s(&package), "{}", r["models"][0]);
    assert_eq!(r["models"][1]["system"], s(&system));
    let outputs = r["models"][1]["accuracy"]["outputs"].as_array().unwrap();
    assert_eq!(outputs.len(), 2, "both outputs of interest: {outputs:?}");
    for o in outputs {
        for key in ["rms", "max_abs", "nrms", "final_error"] {
            assert_eq!(o[key], 0.0, "{} {key}: {o}", o["name"]);
        }
        assert!(
            o["final_full"].as_f64().unwrap().abs() > 1e-3,
            "it moved: {o}"
        );
    }
    // The package as the compared system too.
    let o = proper(
        &[
            "compare",
            s(&system),
            "--with",
            &format!("ssp={}", s(&package)),
            "--stop-time",
            "0.2",
            "--timing-rounds",
            "1",
            "--out",
            s(&d.path().join("cmp2")),
            "-q",
        ],
        d.path(),
    );
    ok(&o, "compare two-mass.toml --with ssp=two-mass.ssp");

    let tuned = d.path().join("tuned");
    let o = proper(
        &[
            "tune",
            s(&package),
            "--stop-time",
            "0.5",
            "--timing-rounds",
            "1",
            "--out",
            s(&tuned),
        ],
        d.path(),
    );
    ok(&o, "tune two-mass.ssp");
    assert!(tuned.join("input/system.toml").is_file());
    let o = proper(
        &[
            "run",
            s(&tuned.join("full-tuned.toml")),
            "--stop-time",
            "0.5",
            "--out",
            s(&d.path().join("run-tuned")),
            "-q",
        ],
        d.path(),
    );
    ok(&o, "run tuned/full-tuned.toml");
}

/// Item 6: systems/examples/two-rotors/two-rotors.ssd, zipped with the Rotor FMU, was
/// refused ("the units differ ('rad/s' to 'N.m') and no ssc:Unit definitions"): R1's
/// speed drives R2's torque as it is. The example now says so as SSP does
/// (`suppressUnitConversion="true"` on the connection: no conversion, SSP 1.0 section
/// 5.3.4), carries the system file's parameters as inline parameter values, and runs bit
/// for bit as its system.toml.
#[test]
fn the_two_rotors_example_ssd_zipped_with_its_fmu_imports_and_runs_as_its_system_file() {
    let Some(fmus) = fmus(&["Rotor"]) else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let example = repo().join("systems/examples/two-rotors");
    let package = d.path().join("two-rotors.ssp");
    write_zip(
        &package,
        &[
            (
                "SystemStructure.ssd".into(),
                std::fs::read(example.join("two-rotors.ssd")).unwrap(),
            ),
            (
                "resources/Rotor.fmu".into(),
                std::fs::read(fmus.join("Rotor.fmu")).unwrap(),
            ),
        ],
    );
    let system = two_rotors(&fmus, d.path(), "");
    let run = |path: &Path, out: &str, extra: &[&str]| {
        let mut args = vec!["run", s(path), "--stop-time", "2", "--out", out, "-q"];
        args.extend(extra);
        ok(&proper(&args, d.path()), &format!("run {}", path.display()));
        read_csv(&d.path().join(out).join("results.csv"))
    };
    // The .ssd has no proper annotation: the algorithm is given as the system file's.
    let (ssp_header, ssp_rows) = run(&package, "ssp", &["--algorithm", "jacobi"]);
    let (toml_header, toml_rows) = run(&system, "toml", &[]);
    assert_eq!(ssp_rows.len(), 2001);
    assert_eq!(ssp_rows.len(), toml_rows.len());
    for name in ["R1.speed", "R2.speed"] {
        let col = |h: &[String]| h.iter().position(|c| c == name).unwrap();
        let (a, b) = (col(&ssp_header), col(&toml_header));
        for (x, y) in ssp_rows.iter().zip(&toml_rows) {
            assert_eq!(x[a].to_bits(), y[b].to_bits(), "{name} at t = {}", x[0]);
        }
    }
    // R1 spins up under its torque of 1 N.m (J = b = 0.5): 2 (1 - e^(-t)) rad/s.
    let r1 = ssp_rows.last().unwrap()[ssp_header.iter().position(|c| c == "R1.speed").unwrap()];
    assert!(
        (r1 - 2.0 * (1.0 - (-2.0f64).exp())).abs() < 1e-3,
        "R1.speed {r1}"
    );
}

/// Item 5: a system exported with its parameters in the package's `.ssv` files ran in
/// fmpy at the FMUs' defaults (fmpy 0.3.32's simulate_ssp never applies parameter
/// bindings; here R1 would not turn at all). With the README's recipe
/// (systems/examples/fmpy_ssp.py, through tests/python/fmpy_ssp.py) they take effect:
/// the two-rotor chain, whose masses, damping and torque are all in its parameter sets,
/// agrees with `proper run --algorithm jacobi` of the same package to 1e-12.
#[test]
fn fmpy_applies_an_exported_systems_parameter_sets_with_the_readme_recipe() {
    let (Some(fmus), Some(python)) = (fmus(&["Rotor"]), python()) else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    // R2.speed an output of interest, so the package has a connector fmpy records.
    let system = two_rotors(
        &fmus,
        d.path(),
        "\n[outputs_of_interest]\nvariables = [\"R1.speed\", \"R2.speed\"]\n",
    );
    let (package, said) = export(&system, d.path(), "two-rotors.ssp");
    assert!(said.contains("values of R1, R2 are in"), "{said}");
    let o = proper(
        &[
            "run",
            s(&package),
            "--stop-time",
            "2",
            "--out",
            "ours",
            "-q",
        ],
        d.path(),
    );
    ok(&o, "run two-rotors.ssp");
    let (header, ours) = read_csv(&d.path().join("ours/results.csv"));
    let theirs_csv = d.path().join("fmpy.csv");
    let o = std::process::Command::new(&python)
        .arg(repo().join("tests/python/fmpy_ssp.py"))
        .args([
            s(&package),
            "2",
            "1e-3",
            s(&theirs_csv),
            "R1.speed",
            "R2.speed",
        ])
        .output()
        .expect("python runs");
    ok(&o, "fmpy_ssp.py");
    let (_, theirs) = read_csv(&theirs_csv);
    // fmpy's row k holds the values after its step k, at (k + 1) h.
    let mut worst = 0.0f64;
    for (k, row) in ours.iter().enumerate().skip(1) {
        for (j, name) in ["R1.speed", "R2.speed"].iter().enumerate() {
            let ours = row[header.iter().position(|c| c == name).unwrap()];
            worst = worst.max((theirs[k - 1][1 + j] - ours).abs());
        }
    }
    eprintln!("max |fmpy - proper (jacobi)| over 2 s of R1.speed, R2.speed: {worst:.3e}");
    assert!(worst <= 1e-12, "fmpy and proper differ by {worst:e}");
    let last = ours[2000][header.iter().position(|c| c == "R2.speed").unwrap()];
    assert!(last > 0.5, "R2 turned: {last}");
}

/// Item 17 from the command line: `isolaton="process"` in the exported package's
/// annotation ran the unit in-process; `run` now refuses it with exit 2, naming the
/// attribute, the element, the file and line, and writes nothing.
#[test]
fn run_refuses_a_package_with_a_misspelt_annotation_attribute() {
    let Some(fmus) = fmus(&["Rotor"]) else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let system = two_rotors(&fmus, d.path(), "");
    let text = std::fs::read_to_string(&system).unwrap().replace(
        "name = \"R2\"\n",
        "name = \"R2\"\nisolation = \"process\"\n",
    );
    std::fs::write(&system, text).unwrap();
    let (package, _) = export(&system, d.path(), "isolated.ssp");
    let mut entries = zip_entries(&package);
    let ssd = &mut entries
        .iter_mut()
        .find(|(n, _)| n == "SystemStructure.ssd")
        .unwrap()
        .1;
    let text = String::from_utf8(ssd.clone()).unwrap();
    assert!(text.contains("isolation=\"process\""), "{text}");
    let line = 1 + text[..text.find("isolation=\"process\"").unwrap()]
        .matches('\n')
        .count();
    *ssd = text
        .replace("isolation=\"process\"", "isolaton=\"process\"")
        .into_bytes();
    let misspelt = d.path().join("misspelt.ssp");
    write_zip(&misspelt, &entries);
    let out = d.path().join("out");
    let o = proper(&["run", s(&misspelt), "--out", s(&out)], d.path());
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains(&format!("misspelt.ssp: SystemStructure.ssd:{line}:"))
            && e.contains(
                "<proper:Unit name=\"R2\">: unknown attribute `isolaton` (did you mean 'isolation'?)"
            ),
        "{e}"
    );
    assert!(!out.exists(), "wrote {}", out.display());
}

/// Item 20: an `.ssp` cut short after one of its FMUs (stored, as export-ssp stores them)
/// was read as that FMU ("no SystemStructure.ssd at the root of the archive (found:
/// binaries, modelDescription.xml, ...)"). It is refused naming the package as truncated,
/// exit 2, nothing written.
#[test]
fn a_truncated_ssp_is_refused_as_truncated_not_read_as_the_fmu_inside() {
    let Some(fmus) = fmus(&["Rotor"]) else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let system = two_rotors(&fmus, d.path(), "");
    let (package, _) = export(&system, d.path(), "two-rotors.ssp");
    let bytes = std::fs::read(&package).unwrap();
    let fmu = std::fs::read(fmus.join("Rotor.fmu")).unwrap();
    let start = bytes
        .windows(64)
        .position(|w| w == &fmu[..64])
        .expect("the FMU is stored in the package");
    assert_eq!(&bytes[start..start + fmu.len()], fmu.as_slice());
    let truncated = d.path().join("truncated.ssp");
    std::fs::write(&truncated, &bytes[..start + fmu.len()]).unwrap();
    for verb in ["run", "activity", "reduce", "tune"] {
        let out = d.path().join("out");
        let o = proper(&[verb, s(&truncated), "--out", s(&out)], d.path());
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{verb}: {e}");
        assert!(
            e.contains("truncated.ssp: the archive is truncated or corrupt"),
            "{verb}: {e}"
        );
        assert!(!e.contains("modelDescription.xml"), "{verb}: {e}");
        assert!(!out.exists(), "{verb} wrote {}", out.display());
    }
}
