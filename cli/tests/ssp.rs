//! Systems as SSP 1.0 from the command line (issue 12): `proper export-ssp` and `proper
//! reduce --ssp` write packages that `proper run`, `activity` and `reduce` read back as
//! the same system (bit-identical results) and that fmpy's SSP runner runs to the same
//! vehicle speed; a hand-written third-party package (two FMUs, a parameter set file, a
//! linear transformation, a unit conversion) imports and runs to its known answer; bad
//! packages are refused naming the element, with exit code 2 and nothing written.
//!
//! Needs the FMUs (`PROPER_FMUS` or target/fmus, from `cargo xtask fmus`); the fmpy test
//! needs `PROPER_PYTHON` (the pinned venv's python, set by `cargo xtask test`). Without
//! them a test prints why and returns, or fails under `PROPER_STRICT`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::OnceLock;

use crate::common::{proper, stderr};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn fmus() -> Option<PathBuf> {
    let dir = std::env::var_os("PROPER_FMUS")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join("target/fmus"));
    let needed = [
        "Engine.fmu",
        "Drivetrain.fmu",
        "VehiclePitch.fmu",
        "Driver.fmu",
        "Dahlquist.fmu",
        "TableSource.fmu",
    ];
    match needed.iter().find(|f| !dir.join(f).is_file()) {
        None => Some(std::fs::canonicalize(dir).unwrap()),
        Some(missing) => {
            skip_or_fail!(
                "skipping: no {missing} in {} (run `cargo xtask fmus` or set PROPER_FMUS)",
                dir.display()
            );
            None
        }
    }
}

macro_rules! need_fmus {
    () => {
        match fmus() {
            Some(d) => d,
            None => return,
        }
    };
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

/// The truck's system file, its export, and its reduction with --ssp (made once per test
/// binary; several tests read them).
struct Truck {
    dir: tempfile::TempDir,
}

impl Truck {
    fn system(&self) -> PathBuf {
        repo().join("systems/class6-truck/system.toml")
    }
    fn ssp(&self) -> PathBuf {
        self.dir.path().join("truck.ssp")
    }
    fn reduced(&self) -> PathBuf {
        self.dir.path().join("reduced")
    }
}

fn truck() -> &'static Truck {
    static TRUCK: OnceLock<Truck> = OnceLock::new();
    TRUCK.get_or_init(|| {
        let t = Truck {
            dir: tempfile::tempdir().unwrap(),
        };
        let d = t.dir.path();
        ok(
            &proper(&["export-ssp", s(&t.system()), "--out", s(&t.ssp())], d),
            "export-ssp",
        );
        // The reduction reads the package: it is unpacked into reduced/input/.
        let o = proper(
            &[
                "reduce",
                s(&t.ssp()),
                "--keep",
                "99.22",
                "--no-step-search",
                "--timing-rounds",
                "1",
                "--ssp",
                "--out",
                s(&t.reduced()),
            ],
            d,
        );
        ok(&o, "reduce --ssp");
        t
    })
}

/// `proper run` of `system` into `dir/out`; returns results.csv and bonds.csv.
fn run(system: &Path, out: &str, extra: &[&str]) -> (Vec<u8>, Vec<u8>) {
    let dir = truck().dir.path();
    let mut args = vec!["run", s(system), "--out", out, "-q"];
    args.extend(extra);
    ok(
        &proper(&args, dir),
        &format!("proper run {}", system.display()),
    );
    (
        std::fs::read(dir.join(out).join("results.csv")).unwrap(),
        std::fs::read(dir.join(out).join("bonds.csv")).unwrap(),
    )
}

/// Issue 12: system.toml -> .ssp -> run is bit-identical to running the system file, for
/// the truck and for the reduced truck `proper reduce --ssp` writes beside its
/// system.toml (and `reduce` itself read the .ssp).
#[test]
fn exported_and_reduced_ssp_run_bit_for_bit_as_their_system_files() {
    need_fmus!();
    let t = truck();
    let from_toml = run(&t.system(), "toml", &[]);
    let from_ssp = run(&t.ssp(), "ssp", &[]);
    assert!(
        from_toml.0.len() > 100_000,
        "results.csv is {} bytes",
        from_toml.0.len()
    );
    assert!(from_toml == from_ssp, "results.csv or bonds.csv differ");
    let reduced = t.reduced();
    for f in [
        "system.toml",
        "system.ssp",
        "report.md",
        "input/system.toml",
    ] {
        assert!(reduced.join(f).is_file(), "reduce --ssp wrote no {f}");
    }
    let header = std::fs::read_to_string(reduced.join("system.toml")).unwrap();
    assert!(
        header.contains("# removed (36)"),
        "{}",
        &header[..200.min(header.len())]
    );
    let a = run(&reduced.join("system.toml"), "reduced-toml", &[]);
    let b = run(&reduced.join("system.ssp"), "reduced-ssp", &[]);
    assert!(
        a == b,
        "the reduced system's .ssp runs differently from its system.toml"
    );
    assert!(a != from_toml, "the reduced truck is not the full one");
}

/// fmpy's SSP runner (fmpy 0.3.32 `simulate_ssp`, the pinned venv) runs the exported
/// truck, full and reduced, to the end of the 100 s cycle, and its vehicle speed agrees
/// with `proper run --algorithm jacobi` of the same package. What differs, and how the
/// comparison accounts for it:
/// - fmpy steps Jacobi as `--algorithm jacobi` does (every unit from the values at the
///   step's start; one step of delay per connection);
/// - its row k is labelled with the step's start time k h but holds the values after the
///   step, at (k+1) h: rows are compared at the time their values belong to;
/// - it starts every connector at 0 and does not read the outputs after initialization,
///   so in the first step the Drivetrain sees the engine at 0 rad/s instead of idling at
///   about 73 rad/s, the Engine no load torque, the Driver a speed reference of 0. That
///   start transient is the largest difference (about 8 rad/s of engine speed and
///   4e-3 m/s of vehicle speed at t = 0.2 to 0.35 s) and has decayed after 2 s; a fuel
///   offset of about 5e-5 kg (of 0.643 kg) stays from it.
/// - it sums its time (t += h); our FMUs keep their own n h clock and accept a time
///   within 1e-9 relative of it, so this changes nothing.
#[test]
fn fmpy_runs_the_exported_truck_full_and_reduced_and_agrees_with_jacobi() {
    need_fmus!();
    let Some(python) = python() else {
        return;
    };
    let t = truck();
    let dir = t.dir.path();
    for (package, label) in [
        (t.ssp(), "full"),
        (t.reduced().join("system.ssp"), "reduced"),
    ] {
        let out = format!("jacobi-{label}");
        run(&package, &out, &["--algorithm", "jacobi"]);
        let ours = read_csv(&dir.join(&out).join("results.csv"));
        let fmpy_csv = dir.join(format!("fmpy-{label}.csv"));
        let o = std::process::Command::new(&python)
            .arg(repo().join("tests/python/fmpy_ssp.py"))
            .args([s(&package), "100", "1e-3", s(&fmpy_csv)])
            .args(["VehiclePitch.speed", "Engine.speed", "Engine.fuel_mass"])
            .output()
            .expect("python runs");
        ok(&o, "fmpy_ssp.py");
        let theirs = read_csv(&fmpy_csv);
        let h = 1e-3;
        assert_eq!(theirs.rows.len(), 100_000, "{label}: fmpy ran to the end");
        let at = |k: usize, name: &str| theirs.rows[k][theirs.column(name)];
        let (mut worst, mut worst_late, mut sum2, mut n) = (0.0f64, 0.0f64, 0.0, 0);
        for row in ours.rows.iter().skip(1) {
            let time = row[0];
            let k = (time / h).round() as usize - 1;
            let d = at(k, "VehiclePitch.speed") - row[ours.column("VehiclePitch.speed")];
            worst = worst.max(d.abs());
            if time >= 2.0 {
                worst_late = worst_late.max(d.abs());
            }
            sum2 += d * d;
            n += 1;
        }
        let rms = (sum2 / n as f64).sqrt();
        let last = ours.rows.last().unwrap();
        let fuel = (at(99_999, "Engine.fuel_mass") - last[ours.column("Engine.fuel_mass")])
            / last[ours.column("Engine.fuel_mass")];
        eprintln!(
            "{label}: fmpy - proper (jacobi), vehicle speed: max {worst:.3e} m/s, after 2 s {worst_late:.3e} m/s, RMS {rms:.3e} m/s; final fuel {:+.4} %",
            100.0 * fuel
        );
        assert!(worst < 1e-2, "{label}: max |dv| = {worst:e} m/s");
        assert!(
            worst_late < 1e-3,
            "{label}: max |dv| after 2 s = {worst_late:e} m/s"
        );
        assert!(rms < 1e-3, "{label}: RMS dv = {rms:e} m/s");
        assert!(fuel.abs() < 1e-3, "{label}: final fuel differs by {fuel:e}");
    }
}

fn python() -> Option<PathBuf> {
    match std::env::var_os("PROPER_PYTHON") {
        Some(p) => Some(PathBuf::from(p)),
        None => {
            let venv = repo().join("target/venv/bin/python");
            if venv.exists() {
                return Some(venv);
            }
            skip_or_fail!(
                "skipping the fmpy SSP cross-check: set PROPER_PYTHON to a python with fmpy (`cargo xtask venv`)"
            );
            None
        }
    }
}

struct Csv {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Csv {
    fn column(&self, name: &str) -> usize {
        self.header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", self.header))
    }
}

fn read_csv(path: &Path) -> Csv {
    let (header, rows) = crate::common::read_csv(path);
    Csv { header, rows }
}

/// A zip holding `entries` (name, bytes).
fn write_zip(path: &Path, entries: &[(&str, &[u8])]) {
    let mut zip = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
    for (name, bytes) in entries {
        zip.start_file(*name, zip::write::SimpleFileOptions::default())
            .unwrap();
        zip.write_all(bytes).unwrap();
    }
    zip.finish().unwrap();
}

/// A third-party-style SSD: the SSD namespace as the default namespace, a foreign
/// annotation and diagram geometry (both ignored), two FMUs (our Dahlquist, the C
/// "Wide" FMU written the way other tools write them), a linear transformation, units,
/// and a system-level parameter binding with a prefix. `{...}` marks the parts the
/// bad-input cases replace.
const THIRD_PARTY_SSD: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<SystemStructureDescription xmlns="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:c="http://ssp-standard.org/SSP1/SystemStructureCommon" version="{VERSION}" name="decay-echo">
  <System name="root">
    <ParameterBindings>
      <ParameterBinding source="resources/decay.ssv" prefix="Decay."/>
    </ParameterBindings>
    <Elements>
      <Component name="Decay" source="resources/dahlquist.fmu">
        <Connectors>
          <Connector name="x" kind="output"><c:Real/></Connector>
        </Connectors>
        <ElementGeometry x1="0" y1="0" x2="10" y2="10"/>
        <ParameterBindings>
          <ParameterBinding>
            <ParameterValues>
              <ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="solver">
                <ssv:Parameters>
                  <ssv:Parameter name="integrator"><ssv:Integer value="1"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ParameterValues>
          </ParameterBinding>
        </ParameterBindings>
      </Component>
      <Component name="Echo" source="resources/wide.fmu">
        <Connectors>
          <Connector name="u" kind="input"><c:Real/></Connector>
          <Connector name="y" kind="output"><c:Real/></Connector>
        </Connectors>
      </Component>{EXTRA_ELEMENT}
    </Elements>
    <Connections>
      <Connection startElement="Decay" startConnector="{CONNECTOR}" endElement="Echo" endConnector="u">
        <c:LinearTransformation factor="3" offset="1"/>
      </Connection>
    </Connections>
    <Annotations>
      <c:Annotation type="com.example.othertool"><layout xmlns="urn:example" zoom="2"/></c:Annotation>
    </Annotations>
  </System>
  <Units>
    <c:Unit name="1/min"><c:BaseUnit s="-1" factor="0.016666666666666666"/></c:Unit>
  </Units>
  <DefaultExperiment startTime="0" stopTime="2"/>
</SystemStructureDescription>
"#;

/// The parameter set: `k` in 1/min (the FMU's unit is 1/s: converted through the units'
/// SI factors), `x0` plain.
const DECAY_SSV: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="decay">
  <ssv:Parameters>
    <ssv:Parameter name="{PARAMETER}"><ssv:Real value="30" unit="1/min"/></ssv:Parameter>
    <ssv:Parameter name="x0"><ssv:Real value="2"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"#;

struct ThirdParty<'a> {
    version: &'a str,
    connector: &'a str,
    parameter: &'a str,
    extra_element: &'a str,
    with_fmus: bool,
    with_ssd: bool,
}

const GOOD: ThirdParty<'static> = ThirdParty {
    version: "1.0",
    connector: "x",
    parameter: "k",
    extra_element: "",
    with_fmus: true,
    with_ssd: true,
};

fn third_party(fmus: &Path, dir: &Path, name: &str, v: &ThirdParty) -> PathBuf {
    let ssd = THIRD_PARTY_SSD
        .replace("{VERSION}", v.version)
        .replace("{CONNECTOR}", v.connector)
        .replace("{EXTRA_ELEMENT}", v.extra_element);
    let ssv = DECAY_SSV.replace("{PARAMETER}", v.parameter);
    let wide = dir.join("wide.fmu");
    test_fmus::write_wide(&wide).unwrap();
    let (dahlquist, wide) = (
        std::fs::read(fmus.join("Dahlquist.fmu")).unwrap(),
        std::fs::read(&wide).unwrap(),
    );
    let mut entries: Vec<(&str, &[u8])> = vec![("resources/decay.ssv", ssv.as_bytes())];
    if v.with_ssd {
        entries.push(("SystemStructure.ssd", ssd.as_bytes()));
    }
    if v.with_fmus {
        entries.push(("resources/dahlquist.fmu", &dahlquist));
        entries.push(("resources/wide.fmu", &wide));
    }
    let path = dir.join(name);
    write_zip(&path, &entries);
    path
}

/// A hand-written package of the kind other tools write imports and runs to its known
/// answer: x(t) = x0 exp(-k t) with x0 = 2 and k = 30/min = 0.5/s from the parameter set
/// file (bound at the system level with prefix "Decay."; the unit converted by SSP 1.0
/// section 5.5's factors), and Echo.y = 3 x + 1 through the linear transformation
/// (Gauss–Seidel: Decay steps first, Echo echoes its input after the step).
#[test]
fn a_third_party_ssp_with_a_parameter_set_and_a_linear_transformation_runs() {
    let f = need_fmus!();
    let d = tempfile::tempdir().unwrap();
    let package = third_party(&f, d.path(), "decay-echo.ssp", &GOOD);
    let o = proper(&["run", s(&package), "--out", "out"], d.path());
    ok(&o, "proper run decay-echo.ssp");
    let r = read_csv(&d.path().join("out/results.csv"));
    assert_eq!(r.rows.len(), 2001, "2 s at the default step of 1 ms");
    let mut worst = 0.0f64;
    for row in r.rows.iter().skip(1) {
        let x = 2.0 * (-0.5 * row[0]).exp();
        worst = worst
            .max((row[r.column("Decay.x")] - x).abs())
            .max((row[r.column("Echo.y")] - (3.0 * x + 1.0)).abs());
    }
    assert!(
        worst < 1e-9,
        "max error {worst:e} against the known solution"
    );
    // The same package unpacked into a folder imports the same way.
    let folder = d.path().join("unpacked");
    let mut zip = zip::ZipArchive::new(std::fs::File::open(&package).unwrap()).unwrap();
    zip.extract(&folder).unwrap();
    let o = proper(&["run", s(&folder), "--out", "out-folder"], d.path());
    ok(&o, "proper run <folder>");
    assert_eq!(
        std::fs::read(d.path().join("out/results.csv")).unwrap(),
        std::fs::read(d.path().join("out-folder/results.csv")).unwrap()
    );
    assert_eq!(
        std::fs::read_dir(&folder).unwrap().count(),
        2,
        "the user's folder is not written to"
    );
}

/// Bad packages: each a clear error naming the element (with file, line and column where
/// there is one), exit code 2, and nothing written (the output folder is not created).
#[test]
fn bad_ssp_input_is_refused_naming_the_element_with_exit_2_and_nothing_written() {
    let f = need_fmus!();
    let d = tempfile::tempdir().unwrap();
    let not_zip = d.path().join("not-a-zip.ssp");
    std::fs::write(&not_zip, "SystemStructure.ssd? no, plain text").unwrap();
    let cases: Vec<(PathBuf, &str)> = vec![
        (
            not_zip,
            "not-a-zip.ssp is not an SSP: expected a zip archive",
        ),
        (
            third_party(
                &f,
                d.path(),
                "no-ssd.ssp",
                &ThirdParty {
                    with_ssd: false,
                    ..GOOD
                },
            ),
            "no-ssd.ssp: no SystemStructure.ssd at the root of the archive (found: resources)",
        ),
        (
            third_party(
                &f,
                d.path(),
                "no-fmu.ssp",
                &ThirdParty {
                    with_fmus: false,
                    ..GOOD
                },
            ),
            "no-fmu.ssp: SystemStructure.ssd:9:7: component 'Decay': its FMU resources/dahlquist.fmu is not in the SSP",
        ),
        (
            third_party(
                &f,
                d.path(),
                "connector.ssp",
                &ThirdParty {
                    connector: "xx",
                    ..GOOD
                },
            ),
            "connection Decay.xx -> Echo.u: component 'Decay' declares no connector 'xx' (did you mean 'x'?)",
        ),
        (
            third_party(
                &f,
                d.path(),
                "variable.ssp",
                &ThirdParty {
                    parameter: "kk",
                    ..GOOD
                },
            ),
            "variable.ssp: resources/decay.ssv:4:5: parameter 'Decay.kk' of component 'Decay': its FMU has no variable 'kk' (did you mean 'k'?)",
        ),
        (
            third_party(
                &f,
                d.path(),
                "version.ssp",
                &ThirdParty {
                    version: "2.0",
                    ..GOOD
                },
            ),
            "version.ssp: SystemStructure.ssd:2:1: SystemStructureDescription version \"2.0\" is not supported: proper reads SSP 1.0",
        ),
        (
            third_party(
                &f,
                d.path(),
                "nested.ssp",
                &ThirdParty {
                    extra_element: "\n      <System name=\"inner\"/>",
                    ..GOOD
                },
            ),
            "<System name=\"inner\"> is not supported: a system nested in system 'root'",
        ),
        (
            third_party(
                &f,
                d.path(),
                "dictionary.ssp",
                &ThirdParty {
                    extra_element: "\n      <SignalDictionaryReference name=\"bus\" dictionary=\"d\"/>",
                    ..GOOD
                },
            ),
            "<SignalDictionaryReference name=\"bus\"> is not supported: signal dictionaries",
        ),
    ];
    for (package, expected) in &cases {
        for verb in [&["run"][..], &["activity"], &["reduce"]] {
            let out = d.path().join("out");
            let mut args = verb.to_vec();
            args.extend([s(package), "--out", s(&out)]);
            let o = proper(&args, d.path());
            let e = stderr(&o);
            assert_eq!(
                o.status.code(),
                Some(2),
                "{verb:?} {}: {e}",
                package.display()
            );
            assert!(
                e.contains(expected),
                "{verb:?} {}: expected '{expected}' in:\n{e}",
                package.display()
            );
            assert!(
                !out.exists(),
                "{verb:?} {}: wrote {}",
                package.display(),
                out.display()
            );
        }
    }
    let leftovers: Vec<_> = std::fs::read_dir(d.path())
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| !n.ends_with(".ssp") && n != "wide.fmu")
        .collect();
    assert!(leftovers.is_empty(), "left behind: {leftovers:?}");
}

/// `proper export-ssp` refuses an existing file without --force, and a system that does
/// not load (its message, exit 2), writing nothing.
#[test]
fn export_ssp_refuses_to_replace_a_file_and_to_export_a_bad_system() {
    let _ = need_fmus!();
    let d = tempfile::tempdir().unwrap();
    let system = repo().join("systems/class6-truck/system.toml");
    std::fs::write(d.path().join("mine.ssp"), "my own file").unwrap();
    let o = proper(&["export-ssp", s(&system), "--out", "mine.ssp"], d.path());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(d.path().join("mine.ssp")).unwrap(),
        b"my own file"
    );
    let text = std::fs::read_to_string(&system)
        .unwrap()
        .replace("to = \"Driver.speed\"", "to = \"Driver.sped\"")
        .replace("../../target/fmus", s(&fmus().unwrap()))
        .replace(
            "file = \"cycle.csv\"",
            &format!("file = \"{}\"", s(&system.with_file_name("cycle.csv"))),
        );
    std::fs::write(d.path().join("bad.toml"), text).unwrap();
    let o = proper(&["export-ssp", "bad.toml", "--out", "bad.ssp"], d.path());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("unit 'Driver' has no variable 'sped'"),
        "{}",
        stderr(&o)
    );
    assert!(!d.path().join("bad.ssp").exists());
}
