//! Issue 13's standing guard: a C host (tests/c/hostile_host.c, compiled here with the C
//! compiler the `cc` crate finds) drives every packaged FMU through illegal call
//! sequences, integers outside the enums, null pointers, NaN, corrupt serialized states
//! and stop-time violations; for each call the status must be the one the FMI 2.0 text
//! asks for, and a refused call must have logged why through the host's variadic logger.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use model_description::{Causality, VariableKind};

const OK: i32 = 0;
const DISCARD: i32 = 2;
const ERROR: i32 = 3;

/// The compiled host (built once per test binary).
fn host() -> &'static Path {
    static HOST: OnceLock<PathBuf> = OnceLock::new();
    HOST.get_or_init(|| {
        let source = Path::new(env!("CARGO_MANIFEST_DIR")).join("c/hostile_host.c");
        let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("hostile_host");
        let target = env!("PROPER_TEST_TARGET");
        let compiler = cc::Build::new()
            .target(target)
            .host(target)
            .opt_level(1)
            .cargo_metadata(false)
            .warnings(true)
            .extra_warnings(true)
            .warnings_into_errors(true)
            .get_compiler();
        let output = compiler
            .to_command()
            .arg(&source)
            .arg("-o")
            .arg(&out)
            .args(["-ldl", "-lm"])
            .output()
            .expect("running the C compiler");
        assert!(
            output.status.success(),
            "compiling {}: {}",
            source.display(),
            String::from_utf8_lossy(&output.stderr)
        );
        out
    })
}

/// One call's outcome: status, messages logged during it, the last message.
#[derive(Debug)]
struct Outcome {
    status: i32,
    logged: usize,
    message: String,
}

struct Report {
    checks: HashMap<String, Outcome>,
    lines: Vec<String>,
}

impl Report {
    fn get(&self, name: &str) -> &Outcome {
        self.checks.get(name).unwrap_or_else(|| {
            panic!(
                "no CHECK {name} in the host's output:\n{}",
                self.lines.join("\n")
            )
        })
    }
    fn value(&self, key: &str) -> &str {
        self.lines
            .iter()
            .find_map(|l| l.strip_prefix(key)?.strip_prefix(' '))
            .unwrap_or_else(|| panic!("no {key} line:\n{}", self.lines.join("\n")))
    }
}

fn run_host(fmu_path: &Path) -> Report {
    let fmu = fmu_import::Fmu::open(fmu_path).expect("open");
    let description = fmu.description();
    let boolean_parameter = description
        .model_variables
        .variables
        .iter()
        .find(|v| {
            v.causality == Some(Causality::Parameter) && matches!(v.kind, VariableKind::Boolean(_))
        })
        .map_or(-1, |v| i64::from(v.value_reference));
    let output = Command::new(host())
        .arg(fmu.library_path())
        .arg(&description.guid)
        .arg(fmu.resources_uri())
        .arg(boolean_parameter.to_string())
        .output()
        .expect("running the host");
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    assert!(
        output.status.success() && stdout.contains("DONE"),
        "{}: the host did not finish ({:?}):\n{stdout}\n{}",
        fmu_path.display(),
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    let lines: Vec<String> = stdout.lines().map(str::to_owned).collect();
    let checks = lines
        .iter()
        .filter_map(|l| {
            let mut parts = l.strip_prefix("CHECK ")?.splitn(4, ' ');
            let name = parts.next()?.to_owned();
            let status = parts.next()?.parse().ok()?;
            let logged = parts.next()?.parse().ok()?;
            let message = parts.next().unwrap_or("").to_owned();
            Some((
                name,
                Outcome {
                    status,
                    logged,
                    message,
                },
            ))
        })
        .collect();
    Report { checks, lines }
}

/// (check, expected status, words the message must contain). Citations: FMI 2.0 section
/// 4.2.4 (state machine), 2.1.5 (fmi2Instantiate, fmuType), 2.1.6 (stopTime), 2.1.2
/// (fmi2Boolean), 4.2.3 (fmi2DoStep, fmi2CancelStep, status kinds).
const REFUSED: &[(&str, i32, &str)] = &[
    ("instantiate_type_7", ERROR, "fmuType 7 is not an fmi2Type"),
    ("instantiate_type_minus_1", ERROR, "fmuType -1"),
    (
        "do_step_before_init",
        ERROR,
        "not allowed in state Instantiated",
    ),
    ("exit_before_enter", ERROR, "not allowed"),
    ("get_status_instantiated", ERROR, "not allowed"),
    ("get_real_null_vr", ERROR, "null"),
    ("set_real_null_value", ERROR, "null"),
    ("get_state_null", ERROR, "null"),
    ("setup_stop_nan", ERROR, "stopTime"),
    ("do_step_nan_time", ERROR, "currentCommunicationPoint"),
    ("do_step_nan_step", ERROR, "communicationStepSize"),
    ("do_step_past_stop", ERROR, "past the stopTime"),
    ("cancel_step", ERROR, "fmi2CancelStep"),
    (
        "get_status_kind_4",
        DISCARD,
        "4, which is not an fmi2StatusKind",
    ),
    (
        "get_status_kind_99",
        DISCARD,
        "99, which is not an fmi2StatusKind",
    ),
    (
        "get_real_status_kind_99",
        DISCARD,
        "99, which is not an fmi2StatusKind",
    ),
    (
        "get_boolean_status_kind_minus_1",
        DISCARD,
        "-1, which is not an fmi2StatusKind",
    ),
    ("serialize_short_buffer", ERROR, "buffer size"),
    ("deserialize_trailing", ERROR, "checksum"),
    ("deserialize_truncated", ERROR, "corrupt"),
    (
        "set_state_foreign",
        ERROR,
        "was not created by this instance",
    ),
    ("do_step_1e6", ERROR, "internal steps"),
];

const ACCEPTED: &[&str] = &[
    "setup",
    "enter",
    "exit",
    "do_step",
    "get_real_status_last_time",
    "get_state",
    "state_size",
    "serialize",
    "deserialize",
    "set_state",
];

#[test]
fn every_fmu_refuses_a_hostile_host_with_the_right_status_and_a_message() {
    let mut failures = Vec::new();
    for path in crate::common::all_fmus() {
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        let report = run_host(&path);
        // Only a unit that substeps would spin on a huge step: one whose step is O(1)
        // (no internal step) may take it (FMI 2.0 §4.2.2 leaves the step size to the host).
        let substeps = fmu_import::Fmu::open(&path)
            .expect("open")
            .description()
            .variable("internal_step")
            .is_some();
        for &(check, status, words) in REFUSED {
            let o = report.get(check);
            if check == "do_step_1e6" && !substeps {
                if o.status != OK && (o.status != ERROR || o.logged == 0) {
                    failures.push(format!(
                        "{name} {check}: expected fmi2OK, or fmi2Error with a message, got {o:?}"
                    ));
                }
                continue;
            }
            if o.status != status || o.logged == 0 || !o.message.contains(words) {
                failures.push(format!(
                    "{name} {check}: expected status {status} with a message containing {words:?}, got {o:?}"
                ));
            }
        }
        if report.checks.contains_key("set_boolean_2") {
            let o = report.get("set_boolean_2");
            if o.status != ERROR || !o.message.contains("neither fmi2True (1) nor fmi2False (0)") {
                failures.push(format!("{name} set_boolean_2: {o:?}"));
            }
        }
        // No instance, so nothing to log through: only the status.
        if report.get("do_step_null_instance").status != ERROR {
            failures.push(format!("{name}: fmi2DoStep(NULL) is not fmi2Error"));
        }
        for check in ACCEPTED {
            let o = report.get(check);
            if o.status != OK {
                failures.push(format!("{name} {check}: expected fmi2OK, got {o:?}"));
            }
        }
        if report.value("FLIPS_ACCEPTED") != "0" {
            failures.push(format!(
                "{name}: {} single-bit flips of a serialized state were accepted",
                report.value("FLIPS_ACCEPTED")
            ));
        }
        // NaN and refused steps did not advance time: one 1 ms step was taken.
        let time: f64 = report.value("TIME").parse().unwrap();
        if (time - 1e-3).abs() > 1e-15 {
            failures.push(format!(
                "{name}: time after the steps is {time}, expected 0.001"
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Issue 27: a TableSource FMU (as `proper export-ssp` writes one: its GUID baked into
/// resources/proper-baked.txt) instantiated without a resource location (NULL, which FMI
/// 2.0 section 2.1.5 allows) said "GUID mismatch"; it must say that the resource location
/// is missing. With its resources it instantiates (the host's other checks pass).
#[test]
fn a_table_fmu_without_its_resource_location_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("drive.csv");
    std::fs::write(&csv, "time,u\n0,1\n1,2\n").unwrap();
    let binary = table_source::template_binary(&crate::common::fmu("TableSource")).unwrap();
    let bytes = table_source::fmu_bytes(
        "drive",
        &binary,
        &csv,
        orchestrator::spec::Interpolation::Linear,
    )
    .unwrap();
    let fmu = dir.path().join("drive.fmu");
    std::fs::write(&fmu, bytes).unwrap();
    let report = run_host(&fmu);
    let o = report.get("instantiate_null_resources");
    assert_eq!(o.status, ERROR, "{o:?}");
    assert!(
        o.message
            .contains("the resource location is missing (fmuResourceLocation is null)")
            && o.message.contains("proper-baked.txt")
            && !o.message.contains("GUID mismatch"),
        "{o:?}"
    );
    assert_eq!(report.get("setup").status, OK);
}
