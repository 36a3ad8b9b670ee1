//! Regression tests of issue 27's reducer items: elements that carry load at little
//! power removed silently (the truck's held brakes), the accuracy-vs-threshold curve,
//! absolute paths in the reduced `system.toml`, `tune` without outputs of interest.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn proper(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_proper"))
        .args(args)
        .output()
        .expect("proper runs")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `path` (a system file under the repository), after checking its FMUs are built.
fn system(path: &str, fmus: &[&str]) -> String {
    for f in fmus {
        let fmu = root().join("target/fmus").join(f);
        assert!(
            fmu.is_file(),
            "{} missing: run `cargo xtask fmus`",
            fmu.display()
        );
    }
    root().join(path).display().to_string()
}

/// Issue 27 item 3: the reduced system.toml referred to the units it keeps as they are
/// (and to its tables) by absolute paths, so its folder could not be moved or handed on.
#[test]
fn the_reduced_system_file_has_no_absolute_path_and_runs_after_a_move() {
    let sys = system(
        "tests/systems/two-mass-driver/system.toml",
        &["TwoMass.fmu", "Driver.fmu", "Dahlquist.fmu"],
    );
    let d = tempfile::tempdir().unwrap();
    let first = d.path().join("a/reduced");
    let o = proper(&[
        "reduce",
        &sys,
        "--keep",
        "99",
        "--no-step-search",
        "--timing-rounds",
        "1",
        "--out",
        first.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let file = std::fs::read_to_string(first.join("system.toml")).unwrap();
    // The regenerated unit is in the folder, the others and the tables are not.
    assert!(file.contains("fmus/TwoMass.fmu"), "{file}");
    assert!(file.contains("Driver.fmu") && file.contains("force.csv"), "{file}");
    for line in file.lines() {
        let value = line.split_once('=').map_or("", |(_, v)| v.trim());
        assert!(
            !value.starts_with("\"/") && !line.contains(" /"),
            "absolute path in the reduced system file: {line}\n{file}"
        );
    }
    assert!(!file.contains(d.path().to_str().unwrap()), "{file}");
    // Moved to another folder at the same depth, it still runs, from any working folder.
    let moved = d.path().join("b/reduced");
    std::fs::create_dir_all(moved.parent().unwrap()).unwrap();
    std::fs::rename(&first, &moved).unwrap();
    let run = Command::new(env!("CARGO_BIN_EXE_proper"))
        .current_dir("/")
        .args([
            "run",
            moved.join("system.toml").to_str().unwrap(),
            "--out",
            d.path().join("run").to_str().unwrap(),
            "-q",
        ])
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", text(&run));
    assert!(d.path().join("run/results.csv").is_file());
}

/// Issue 27 item 11: `tune` on a system without outputs of interest said "outputs of
/// interest not comparable" once per step tried (11 times) instead of saying once that
/// none are declared and how to declare them.
#[test]
fn tune_without_outputs_of_interest_says_once_how_to_declare_them() {
    let sys = system("tests/systems/two-mass/system.toml", &["TwoMass.fmu"]);
    let d = tempfile::tempdir().unwrap();
    let text_of = std::fs::read_to_string(&sys).unwrap();
    let cut = text_of
        .split("[outputs_of_interest]")
        .next()
        .unwrap()
        .replace("../../../target", root().join("target").to_str().unwrap())
        .replace("force.csv", root().join("tests/systems/two-mass/force.csv").to_str().unwrap());
    let file = d.path().join("no-outputs.toml");
    std::fs::write(&file, cut).unwrap();
    let o = proper(&[
        "tune",
        file.to_str().unwrap(),
        "--stop-time",
        "0.2",
        "--out",
        d.path().join("tuned").to_str().unwrap(),
    ]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(t.contains("declares no outputs of interest"), "{t}");
    assert!(
        t.contains("[outputs_of_interest]") && t.contains("variables = [\"TwoMass."),
        "{t}"
    );
    assert!(!t.contains("not comparable"), "{t}");
}
