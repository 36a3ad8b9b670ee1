//! Isolated units inside systems run by the orchestrator: a crash fails the run like any
//! unit failure with the results up to the last completed step; a non-reentrant FMU runs
//! twice when isolated and is refused twice in one process; the ECCO variable step rolls
//! isolated units back (their states saved and restored in their own processes) with the
//! in-process results bit for bit. The truck test needs the FMUs (`cargo xtask fmus`).

use std::path::{Path, PathBuf};
use std::sync::Once;

use orchestrator::spec::SystemSpec;
use orchestrator::{FmuLoader, Isolation, LoadError, RunError, RunOptions, RunResult, System};

/// Under `cargo xtask test` (PROPER_STRICT set) a missing prerequisite fails the test
/// instead of skipping it, so CI cannot pass by running nothing.
macro_rules! skip_or_fail {
    ($($arg:tt)*) => {{
        if std::env::var_os("PROPER_STRICT").is_some() {
            panic!($($arg)*);
        }
        eprintln!($($arg)*);
    }};
}

fn install() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        assert!(isolation::install(isolation::HostCommand::new(env!(
            "CARGO_BIN_EXE_proper-unit-host"
        ))));
    });
}

fn build(text: &str, dir: &Path) -> Result<System, LoadError> {
    install();
    let spec = SystemSpec::from_toml_str(text, Path::new("system.toml")).unwrap();
    System::build(spec, dir, "system.toml", &mut FmuLoader::default())
}

fn fixture() -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    test_fmus::write_fault_chain(d.path()).unwrap();
    d
}

/// Faulty isolated, segfaulting at t = 0.5 s.
fn chain() -> String {
    test_fmus::fault_chain_system("segfault", "isolation = \"process\"")
}

#[test]
fn a_segfault_in_an_isolated_unit_fails_the_run_and_keeps_the_results_up_to_it() {
    let d = fixture();
    let mut system = build(&chain(), d.path()).unwrap();
    let Err(RunError::Failed { failure, partial }) = system.run(RunOptions::default()) else {
        panic!("the run should fail");
    };
    assert_eq!(failure.unit, "Faulty");
    assert_eq!(failure.time, 0.5);
    assert_eq!(failure.call, "doStep");
    let text = failure.to_string();
    assert!(
        text.starts_with("unit 'Faulty' failed at t = 0.5 s in doStep: the unit's process (pid ")
            && text.contains("was killed by signal 11 (SIGSEGV")
            && text.ends_with(
                "the unit's log:\n    logEvents: doStep at t = 0.5: dereferencing a null pointer"
            ),
        "{text}"
    );
    // Rows up to the last completed step (t = 0.5), computed as without the fault:
    // x = 2 t, and Wide (after Faulty in Gauss-Seidel order) echoes it.
    let time = partial.series("time").unwrap();
    assert_eq!(time.len(), 6);
    assert!((time[5] - 0.5).abs() < 1e-12, "{time:?}");
    assert_eq!(partial.final_time, time[5]);
    let x = partial.series("Faulty.x").unwrap();
    let y = partial.series("Wide.y").unwrap();
    for k in 0..6 {
        assert!((x[k] - 2.0 * time[k]).abs() < 1e-12, "{x:?}");
        assert_eq!(y[k], x[k]);
    }
    assert!(
        !partial.final_values.contains_key("Faulty.x"),
        "no final values from a dead unit"
    );
    assert!(partial.final_values.contains_key("Wide.y"));
}

/// FMI 2.0 section 4.3.1 (canBeInstantiatedOnlyOncePerProcess).
#[test]
fn a_non_reentrant_fmu_twice_in_one_system_is_refused_in_process_and_runs_isolated() {
    let d = fixture();
    let twice = |isolation: &str| {
        format!(
            r#"
[experiment]
stop_time = 1.0
step = 0.1
[[units]]
name = "A"
fmu = "Faulty.fmu"
[[units]]
name = "B"
fmu = "Faulty.fmu"
{isolation}
[[tables]]
name = "drive"
file = "u.csv"
[[connections]]
from = "drive.u"
to = ["A.u", "B.u"]
"#
        )
    };
    let refused = build(&twice(""), d.path()).err().unwrap().to_string();
    assert!(
        refused.contains("unit 'B': cannot load")
            && refused.contains("canBeInstantiatedOnlyOncePerProcess (FMI 2.0 section 4.3.1")
            && refused.contains(
                "unit 'A' already runs it in this process; set isolation = \"process\" on this unit"
            ),
        "{refused}"
    );
    let mut system = build(&twice("isolation = \"process\""), d.path()).unwrap();
    let r = system.run(RunOptions::default()).unwrap();
    let a = r.series("A.x").unwrap();
    let b = r.series("B.x").unwrap();
    assert_eq!(a, b, "each instance integrates its own input");
    assert!((a.last().unwrap() - 2.0).abs() < 1e-12);
    // And again: isolated units are reset like the others.
    let again = system.run(RunOptions::default()).unwrap();
    assert_eq!(again.series("B.x").unwrap(), b);
}

#[test]
fn a_step_timeout_needs_an_isolated_unit_and_a_positive_number() {
    let d = fixture();
    let text = chain().replace(
        "isolation = \"process\"",
        "step_timeout = 2.0\n[[units]]\nname = \"C\"\nfmu = \"Wide.fmu\"\nisolation = \"process\"\nstep_timeout = -1.0",
    );
    let e = build(&text, d.path()).err().unwrap().to_string();
    assert!(
        e.contains("unit 'Faulty': step_timeout = 2 needs isolation = \"process\"")
            && e.contains("unit 'C': step_timeout must be a positive number of seconds (got -1)"),
        "{e}"
    );
}

fn fmus() -> Option<PathBuf> {
    let dir = std::env::var_os("PROPER_FMUS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/fmus"));
    if dir.join("Engine.fmu").exists() {
        Some(std::fs::canonicalize(dir).unwrap())
    } else {
        skip_or_fail!(
            "skipping: no Engine.fmu in {} (run `cargo xtask fmus` or set PROPER_FMUS)",
            dir.display()
        );
        None
    }
}

/// The truck with the ECCO variable step and rollback (systems/examples/truck-variable-step).
fn variable_step_truck(isolated: bool) -> RunResult {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let file = root.join("systems/examples/truck-variable-step/system.toml");
    let mut spec = SystemSpec::read(&file).unwrap();
    let fmus = fmus().unwrap();
    for u in &mut spec.units {
        u.fmu = fmus.join(u.fmu.file_name().unwrap());
        if isolated {
            u.isolation = Isolation::Process;
        }
    }
    install();
    let base = file.parent().unwrap();
    let mut system = System::build(spec, base, "truck", &mut FmuLoader::default()).unwrap();
    system
        .run(RunOptions {
            stop_time: Some(10.0),
            ..Default::default()
        })
        .unwrap()
}

#[test]
fn the_ecco_rollback_restores_isolated_units_with_the_in_process_results_bit_for_bit() {
    if fmus().is_none() {
        return;
    }
    let inproc = variable_step_truck(false);
    let isolated = variable_step_truck(true);
    assert!(inproc.rejected_steps > 0, "the test must roll back");
    assert_eq!(isolated.rejected_steps, inproc.rejected_steps);
    assert_eq!(isolated.steps, inproc.steps);
    assert_eq!(isolated.names, inproc.names);
    assert_eq!(isolated.time, inproc.time);
    for name in &inproc.names {
        let (a, b) = (inproc.series(name).unwrap(), isolated.series(name).unwrap());
        assert!(
            a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()),
            "{name} differs"
        );
    }
    assert_eq!(isolated.final_values, inproc.final_values);
}
