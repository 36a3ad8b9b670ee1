//! Runs at large times and steps that must not hang (issue 27, items 12 and 14): the
//! truck across t = 2^13 .. 2^17 s, `simulate` of the Rotor at a large start time, and
//! one fmi2DoStep far longer than a unit's internal steps allow.
//!
//! FMI 2.0 section 4.2.2 (fmi2DoStep): the master hands `currentCommunicationPoint` and
//! `communicationStepSize`; both are computed (start + k h, and h itself), never
//! accumulated, so that a unit with a fixed internal step gets a whole multiple of it
//! however large t is. Needs the FMUs (`$PROPER_FMUS` or `target/fmus/`).

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::common::{proper, read_csv, stderr};

fn fmus() -> Option<PathBuf> {
    let dir = std::env::var_os("PROPER_FMUS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/fmus"));
    if dir.join("Engine.fmu").exists() && dir.join("Vehicle.fmu").exists() {
        Some(std::fs::canonicalize(dir).unwrap())
    } else {
        skip_or_fail!(
            "skipping: no Engine.fmu/Vehicle.fmu in {} (run `cargo xtask fmus` or set PROPER_FMUS)",
            dir.display()
        );
        None
    }
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `--stop-time 16500` on the truck exited 1 at 8192.005 s: the step handed to each FMU
/// was the difference of two accumulated times (9.999999983847374e-4 s), which the
/// units' whole-multiple check refused; `--start-time 16384` failed at once. Short runs
/// across 2^13, from 2^14 and across 2^17 s now end at their stop time.
#[test]
fn the_truck_runs_across_large_powers_of_two_of_time() {
    let Some(fmus) = fmus() else { return };
    let d = tempfile::tempdir().unwrap();
    for (k, (start, stop)) in [
        ("8191.9", "8192.1"),
        ("16384", "16384.05"),
        ("131071.95", "131072.05"),
    ]
    .into_iter()
    .enumerate()
    {
        let out = d.path().join(format!("run{k}"));
        let mut args = vec![
            "run".to_string(),
            "systems/class6-truck/system.toml".into(),
            "--start-time".into(),
            start.into(),
            "--stop-time".into(),
            stop.into(),
        ];
        for unit in ["Engine", "Drivetrain", "VehiclePitch", "Driver"] {
            args.push("--fmu".into());
            args.push(format!("{unit}={}/{unit}.fmu", fmus.display()));
        }
        args.push("--out".into());
        args.push(out.display().to_string());
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = proper(&args, &root());
        assert!(o.status.success(), "from {start} to {stop}: {}", stderr(&o));
        let (header, rows) = read_csv(&out.join("results.csv"));
        let stop: f64 = stop.parse().unwrap();
        let last = rows.last().unwrap();
        assert!((last[0] - stop).abs() < 1e-9, "last row at {}", last[0]);
        let speed = header.iter().position(|c| c == "Engine.speed").unwrap();
        assert!(
            rows.iter().all(|r| r[speed].is_finite()),
            "Engine.speed finite"
        );
        // Rows every 10 ms, none lost or added on the way.
        let expected = ((stop - start.parse::<f64>().unwrap()) / 0.01).round() as usize + 1;
        assert_eq!(rows.len(), expected, "from {start}");
    }
}

/// The variable step (ECCO, whole quanta of 1 ms) across 2^17 s: every step handed on is
/// whole quanta, not the difference of two times, and the last ends at the stop time.
#[test]
fn the_variable_step_truck_runs_across_two_to_the_seventeen_seconds() {
    let Some(fmus) = fmus() else { return };
    let d = tempfile::tempdir().unwrap();
    let mut args = vec![
        "run".to_string(),
        "systems/examples/truck-variable-step/system.toml".into(),
        "--start-time".into(),
        "131071.9".into(),
        "--stop-time".into(),
        "131072.1".into(),
    ];
    for unit in ["Engine", "Drivetrain", "VehiclePitch", "Driver"] {
        args.push("--fmu".into());
        args.push(format!("{unit}={}/{unit}.fmu", fmus.display()));
    }
    args.push("--out".into());
    args.push(d.path().join("vs").display().to_string());
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = proper(&args, &root());
    assert!(o.status.success(), "{}", stderr(&o));
    let (_, rows) = read_csv(&d.path().join("vs/results.csv"));
    assert_eq!(rows.last().unwrap()[0], 131072.1);
    assert!(rows.iter().flatten().all(|x| x.is_finite()));
}

/// `simulate Rotor.fmu` failed at 131072.01 s; from a start time past 2^17 s it runs.
#[test]
fn simulate_runs_the_rotor_at_a_large_start_time() {
    let Some(fmus) = fmus() else { return };
    let d = tempfile::tempdir().unwrap();
    let rotor = fmus.join("Rotor.fmu");
    let o = proper(
        &[
            "simulate",
            rotor.to_str().unwrap(),
            "--start-time",
            "131071.9",
            "--stop-time",
            "131072.1",
            "--out",
            "r.csv",
        ],
        d.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let (_, rows) = read_csv(&d.path().join("r.csv"));
    assert!((rows.last().unwrap()[0] - 131072.1).abs() < 1e-9);
    assert!(rows.iter().flatten().all(|x| x.is_finite()));
}

/// One fmi2DoStep(h = 1000) of the Vehicle at its 1 ms internal step blocked for 87 s
/// (10^6 internal steps); the implicit scheme at `max_internal_step = 1e-300` never
/// returned. Both are refused at once with fmi2Error and a message naming the numbers.
#[test]
fn a_step_too_long_for_the_internal_steps_is_refused_at_once() {
    let Some(fmus) = fmus() else { return };
    let d = tempfile::tempdir().unwrap();
    let vehicle = fmus.join("Vehicle.fmu");
    let vehicle = vehicle.to_str().unwrap();
    for (extra, expected) in [
        (
            &["--step", "1000", "--stop-time", "1000"][..],
            "needs 1.000e6 internal steps",
        ),
        (
            &[
                "--stop-time",
                "0.01",
                "--start",
                "integrator=2",
                "--start",
                "max_internal_step=1e-300",
            ][..],
            "max_internal_step = 1e-300 s",
        ),
    ] {
        let mut args = vec!["simulate", vehicle, "--out", "v.csv", "--force"];
        args.extend(extra);
        let started = Instant::now();
        let o = proper(&args, d.path());
        let took = started.elapsed().as_secs_f64();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{extra:?}: {err}");
        assert!(err.contains(expected), "{extra:?}: {err}");
        assert!(took < 20.0, "{extra:?}: refused at once, took {took:.1} s");
    }
}

/// The truck's system file with the FMUs of `fmus`, its table by absolute path, and
/// `extra` appended.
fn truck_system(fmus: &Path, extra: &str) -> String {
    let truck = root().join("systems/class6-truck");
    let text = std::fs::read_to_string(truck.join("system.toml")).unwrap();
    let text = text
        .replace("../../target/fmus", fmus.to_str().unwrap())
        .replace(
            "file = \"cycle.csv\"",
            &format!("file = \"{}\"", truck.join("cycle.csv").display()),
        );
    assert!(text.contains(fmus.to_str().unwrap()) && text.contains("cycle.csv\""));
    text + extra
}

/// Issue 27: truck + a Stair-like unit that ends the simulation (FMI 2.0 section
/// 4.2.3) at `step_multiple = 200`: the row labelled 9.0 s was a copy of the 8.8 s row,
/// exit 0. Here the Wide fixture ends at 8.9 s during its step 8.8 -> 9.0 (and at
/// 8.5 s during 8 -> 9 at step_multiple 1000): the run ends there, and every row,
/// the last included, holds the truck's values at its time, bit for bit those of the
/// truck run alone to that time.
#[test]
fn a_multi_rate_unit_ending_the_run_leaves_every_row_at_its_time() {
    let Some(fmus) = fmus() else { return };
    let d = tempfile::tempdir().unwrap();
    test_fmus::write_wide(&d.path().join("Wide.fmu")).unwrap();
    let run = |name: &str, multiple: u32, stop_at: f64, stop: f64| {
        let extra = format!(
            "\n[[units]]\nname = \"W\"\nfmu = \"{}\"\nstep_multiple = {multiple}\nparameters = {{ stop_at = {stop_at:e} }}\n",
            d.path().join("Wide.fmu").display()
        );
        let file = d.path().join(format!("{name}.toml"));
        std::fs::write(&file, truck_system(&fmus, &extra)).unwrap();
        let out = d.path().join(name);
        let o = proper(
            &[
                "run",
                file.to_str().unwrap(),
                "--stop-time",
                &stop.to_string(),
                "--record",
                "W.t",
                "--out",
                out.to_str().unwrap(),
            ],
            d.path(),
        );
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        read_csv(&out.join("results.csv"))
    };
    for (multiple, end) in [(200, 8.9), (1000, 8.5)] {
        let (header, ended) = run(&format!("ended{multiple}"), multiple, end, 20.0);
        let (_, alone) = run(&format!("alone{multiple}"), multiple, 1e300, end);
        let col = |name: &str| header.iter().position(|c| c == name).unwrap();
        let last = ended.last().unwrap();
        assert!((last[0] - end).abs() < 1e-9, "the rows end at {}", last[0]);
        assert_eq!(last[col("W.t")], end);
        assert_eq!(ended.len(), alone.len(), "step_multiple {multiple}");
        let speed = col("Engine.speed");
        for (a, b) in ended.iter().zip(&alone) {
            assert_eq!(a[0], b[0]);
            assert_eq!(
                a[speed], b[speed],
                "step_multiple {multiple}: Engine.speed in the row at {} s",
                a[0]
            );
        }
    }
}
