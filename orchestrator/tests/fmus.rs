//! The master on real FMUs (our Rotor test bed through `fmu-import`): the library API the
//! reducer uses — load, set values, run, final values of local variables, run again
//! after `fmi2Reset` — and threaded Jacobi. Skipped (with a message) without the FMUs
//! (`PROPER_FMUS` or `target/fmus`, made by `cargo xtask fmus`).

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
use std::path::{Path, PathBuf};

use orchestrator::spec::SystemSpec;
use orchestrator::{FmuLoader, RunOptions, System, Value};

fn fmus() -> Option<PathBuf> {
    let dir = std::env::var_os("PROPER_FMUS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/fmus"));
    if dir.join("Rotor.fmu").exists() {
        Some(std::fs::canonicalize(dir).unwrap())
    } else {
        skip_or_fail!(
            "skipping: no Rotor.fmu in {} (run `cargo xtask fmus` or set PROPER_FMUS)",
            dir.display()
        );
        None
    }
}

fn system(fmus: &Path, algorithm: &str, threads: usize) -> System {
    // The table is read while the system is built, so the folder can go right after.
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path().to_path_buf();
    std::fs::write(dir.join("tq.csv"), "time,torque\n0,1\n10,1\n").unwrap();
    let text = format!(
        r#"
[experiment]
stop_time = 3.0
step = 0.01
algorithm = "{algorithm}"
threads = {threads}
[[units]]
name = "R1"
fmu = "{f}/Rotor.fmu"
parameters = {{ J = 0.5, b = 0.5 }}
[[units]]
name = "R2"
fmu = "{f}/Rotor.fmu"
parameters = {{ J = 1.0, b = 0.5 }}
[[tables]]
name = "drive"
file = "tq.csv"
[[connections]]
from = "drive.torque"
to = ["R1.torque", "R2.torque"]
[outputs_of_interest]
variables = ["R1.speed", "R2.speed"]
"#,
        f = fmus.display()
    );
    let spec = SystemSpec::from_toml_str(&text, Path::new("fmus.toml")).unwrap();
    System::build(spec, &dir, "fmus.toml", &mut FmuLoader::default()).unwrap()
}

#[test]
fn rotor_fmus_match_the_analytic_solution_and_book_their_activity() {
    let Some(f) = fmus() else { return };
    let mut sys = system(&f, "gauss-seidel", 1);
    let r = sys.run(RunOptions::default()).unwrap();
    assert_eq!(r.steps, 300);
    let t = r.series("time").unwrap();
    let w1 = r.series("R1.speed").unwrap();
    let w2 = r.series("R2.speed").unwrap();
    for i in 0..t.len() {
        assert!(
            (w1[i] - 2.0 * (1.0 - (-t[i]).exp())).abs() < 1e-6,
            "R1 at {}",
            t[i]
        );
        assert!(
            (w2[i] - 2.0 * (1.0 - (-t[i] / 2.0).exp())).abs() < 1e-6,
            "R2 at {}",
            t[i]
        );
    }
    // Final values of locals (what the reducer reads): kinetic-energy activity = J w^2 / 2
    // (monotonic spin-up), and port energy = inertia activity + friction activity.
    let w = *w1.last().unwrap();
    let ja = r.final_value("R1.J.activity").unwrap();
    let ba = r.final_value("R1.B.activity").unwrap();
    let port = r.final_value("R1.port_energy").unwrap();
    assert!(
        (ja - 0.25 * w * w).abs() < 1e-6,
        "J.activity {ja} vs {}",
        0.25 * w * w
    );
    assert!(
        (port - ja - ba).abs() < 1e-6 * port,
        "port {port} vs {ja} + {ba}"
    );
    assert!(r.unit_stats.iter().all(|u| u.steps == 300));

    // Remove the friction of R1, run again (fmi2Reset): w = t / J = 2 t.
    sys.set_value("R1.B.removed", Value::Boolean(true)).unwrap();
    let r2 = sys
        .run(RunOptions {
            stop_time: Some(1.0),
            ..Default::default()
        })
        .unwrap();
    assert!((r2.series("R1.speed").unwrap().last().unwrap() - 2.0).abs() < 1e-9);
    assert_eq!(r2.final_value("R1.B.activity"), Some(0.0));
}

#[test]
fn threaded_jacobi_on_fmus_matches_serial() {
    let Some(f) = fmus() else { return };
    let serial = system(&f, "jacobi", 1).run(RunOptions::default()).unwrap();
    let threaded = system(&f, "jacobi", 2).run(RunOptions::default()).unwrap();
    assert_eq!(serial.names, threaded.names);
    assert_eq!(serial.columns, threaded.columns);
}

#[test]
fn the_truck_system_file_parses_and_with_its_fmus_runs() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../systems/class6-truck/system.toml");
    let mut spec = SystemSpec::read(&path).unwrap();
    let names: Vec<&str> = spec.units.iter().map(|u| u.name.as_str()).collect();
    assert_eq!(names, ["Engine", "Drivetrain", "VehiclePitch", "Driver"]);
    assert_eq!(spec.bonds.len(), 2);
    assert_eq!(spec.experiment.step, 1e-3);
    assert_eq!(spec.experiment.stop_time, 100.0);
    assert_eq!(
        spec.outputs_of_interest.variables,
        [
            "VehiclePitch.speed",
            "VehiclePitch.acceleration",
            "Engine.speed",
            "Engine.torque",
            "Engine.fuel_mass"
        ]
    );
    let Some(f) = fmus() else { return };
    if !names.iter().all(|n| f.join(format!("{n}.fmu")).exists()) {
        skip_or_fail!(
            "skipping the truck run: not all of {names:?} are in {}",
            f.display()
        );
        return;
    }
    for u in &mut spec.units {
        u.fmu = f.join(format!("{}.fmu", u.name));
    }
    let base = path.parent().unwrap();
    let mut sys = System::build(spec, base, "system.toml", &mut FmuLoader::default()).unwrap();
    let r = sys
        .run(RunOptions {
            stop_time: Some(10.0),
            ..Default::default()
        })
        .unwrap();
    eprintln!(
        "truck 10 s: {:.2} s wall, speed {:.2} m/s, fuel {:.4} kg, bonds {:?}",
        r.wall_time,
        r.series("VehiclePitch.speed").unwrap().last().unwrap(),
        r.final_value("Engine.fuel_mass").unwrap(),
        r.bonds
            .iter()
            .map(|b| (b.name.clone(), b.energy_transferred, b.residual_energy))
            .collect::<Vec<_>>()
    );
    for b in &r.bonds {
        assert!(
            b.residual_energy.abs() < 0.01 * b.activity.max(1.0),
            "{}: residual {} of activity {}",
            b.name,
            b.residual_energy,
            b.activity
        );
    }
    assert!(
        r.series("VehiclePitch.speed")
            .unwrap()
            .iter()
            .all(|v| v.is_finite())
    );
}

/// The Rotor FMU (frictionless, spinning at 1 rad/s) bonded to an in-memory spring and
/// inertia: energy is conserved up to what the bond books as residual, with fixed step
/// and with the variable step rolling back real FMU states.
#[test]
fn rotor_fmu_bonded_to_an_in_memory_spring_conserves_energy() {
    let Some(f) = fmus() else { return };
    let text = |vs: &str| {
        format!(
            r#"
[experiment]
stop_time = 1.0
step = 1e-3
{vs}
[[units]]
name = "Rotor"
fmu = "{f}/Rotor.fmu"
parameters = {{ J = 1.0, b = 0.0, speed0 = 1.0, internal_step = 1e-4 }}
[[units]]
name = "S"
fmu = "spring"
[[bonds]]
name = "shaft"
a = "Rotor.shaft"
b = "S.drive"
[record]
variables = ["Rotor.speed", "S.energy", "S.speed"]
"#,
            f = f.display()
        )
    };
    let mut loader = |spec: &orchestrator::spec::UnitSpec,
                      path: &Path|
     -> Result<Box<dyn orchestrator::Unit>, orchestrator::UnitError> {
        if spec.fmu.to_str() == Some("spring") {
            Ok(Box::new(orchestrator::test_units::SpringInertia::new(
                &spec.name, 100.0, 1.0, 20,
            )))
        } else {
            FmuLoader::default().load(spec, path)
        }
    };
    use orchestrator::UnitLoader;
    let vs = "[experiment.variable_step]\nmin_step = 1e-4\nmax_step = 1e-2\nrtol = 1e-2\natol = 1e-7\nquantum = 1e-4\nrollback = true";
    for variant in ["", vs] {
        let spec = SystemSpec::from_toml_str(&text(variant), Path::new("bond.toml")).unwrap();
        let mut sys = System::build(spec, Path::new("."), "bond.toml", &mut loader).unwrap();
        let r = sys.run(RunOptions::default()).unwrap();
        let w = *r.series("Rotor.speed").unwrap().last().unwrap();
        let e1 = 0.5 * w * w + r.series("S.energy").unwrap().last().unwrap();
        let bond = r.bond("shaft").unwrap();
        eprintln!(
            "variable: {}: {} steps, {} rejected, E {e1:.6} J (from 0.5), residual {:.3e} J",
            !variant.is_empty(),
            r.steps,
            r.rejected_steps,
            bond.residual_energy
        );
        assert!((e1 - 0.5).abs() < 0.01, "energy drift {}", e1 - 0.5);
        assert!(
            (bond.residual_energy - (e1 - 0.5)).abs() < 0.05 * (e1 - 0.5).abs() + 1e-5,
            "residual {} vs drift {}",
            bond.residual_energy,
            e1 - 0.5
        );
        if !variant.is_empty() {
            assert!(
                r.rejected_steps > 0,
                "expected rejected steps with rollback"
            );
        }
    }
}
