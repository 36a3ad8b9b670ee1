//! Regression tests of issue 27's reducer items: elements that carry load at little
//! power removed silently (the truck's held brakes), the accuracy-vs-threshold curve,
//! absolute paths in the reduced `system.toml`, `tune` without outputs of interest.

use std::path::Path;
use std::process::{Command, Output};

use crate::common::{proper_here as proper, root, text};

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
    assert!(
        file.contains("Driver.fmu") && file.contains("force.csv"),
        "{file}"
    );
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
        .replace(
            "force.csv",
            root()
                .join("tests/systems/two-mass/force.csv")
                .to_str()
                .unwrap(),
        );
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

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The truck reduced at the paper's 99.22 % over its first 8 s (brake held 0-5 s, then
/// full throttle): the ranking drops both brakes (they hold the truck at rest, at almost
/// no power) and the reduced truck creeps.
fn reduce_truck(out: &Path, extra: &[&str]) -> Output {
    let sys = system(
        "systems/class6-truck/system.toml",
        &[
            "Engine.fmu",
            "Drivetrain.fmu",
            "VehiclePitch.fmu",
            "Driver.fmu",
        ],
    );
    let mut args = vec![
        "reduce",
        &sys,
        "--keep",
        "99.22",
        "--stop-time",
        "8",
        "--no-step-search",
        "--timing-rounds",
        "1",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    proper(&args)
}

const BRAKES: [&str; 2] = [
    "VehiclePitch\\tire_front\\B_brake",
    "VehiclePitch\\tire_rear\\B_brake",
];

fn output_nrms(report: &serde_json::Value, name: &str) -> f64 {
    report["evaluation"]["comparison"]["outputs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|o| o["name"] == name)
        .unwrap()["nrms"]
        .as_f64()
        .unwrap()
}

/// Issue 27 item 1: inactive but load-bearing elements were removed silently. The
/// warning names both brakes in the terminal, report.md, report.json and summary.json;
/// `--keep-loaded` keeps them and the reduced truck no longer creeps.
#[test]
fn removed_brakes_that_hold_the_truck_are_named_and_keep_loaded_keeps_them() {
    let d = tempfile::tempdir().unwrap();
    let plain = d.path().join("plain");
    let o = reduce_truck(&plain, &[]);
    assert!(o.status.success(), "{}", text(&o));
    let stderr = String::from_utf8_lossy(&o.stderr);
    let report = json(&plain.join("report.json"));
    let removed: Vec<&str> = report["removed"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    let md = std::fs::read_to_string(plain.join("report.md")).unwrap();
    let summary = json(&plain.join("summary.json"));
    for brake in BRAKES {
        assert!(removed.contains(&brake), "the scenario: {brake} is removed");
        assert!(
            stderr.contains(&format!(
                "warning: removed {brake}: low activity, but it carries load"
            )),
            "{stderr}"
        );
        let section = md
            .split("## Warning: low activity, but load-bearing")
            .nth(1)
            .expect("warning section in report.md");
        assert!(section.contains(brake), "{md}");
        let entry = report["loaded"]
            .as_array()
            .unwrap()
            .iter()
            .find(|l| l["element"] == brake)
            .unwrap_or_else(|| panic!("{brake} in report.json loaded: {}", report["loaded"]));
        assert_eq!(entry["reason"], "loaded");
        assert_eq!(entry["kept"], false);
        // The rule: its peak force is at least 10 % of the largest kept one there.
        assert!(entry["ratio"].as_f64().unwrap() >= 0.1, "{entry}");
        assert!(
            summary["warnings"]
                .as_array()
                .unwrap()
                .iter()
                .any(|w| w.as_str().unwrap().contains(brake)),
            "{summary}"
        );
    }
    assert_eq!(summary["status"], "ok");
    // Without the brakes the truck creeps while they are held: Engine.speed is off.
    let creeping = output_nrms(&report, "Engine.speed");
    assert!(creeping > 0.05, "Engine.speed NRMS {creeping}");

    let kept = d.path().join("kept");
    let o = reduce_truck(&kept, &["--keep-loaded"]);
    assert!(o.status.success(), "{}", text(&o));
    let stderr = String::from_utf8_lossy(&o.stderr);
    let report = json(&kept.join("report.json"));
    let removed = report["removed"].as_array().unwrap();
    for brake in BRAKES {
        assert!(!removed.iter().any(|r| r == brake), "{brake} kept");
        assert!(
            stderr.contains(&format!("kept (--keep-loaded) {brake}")),
            "{stderr}"
        );
    }
    assert!(!stderr.contains("warning: removed"), "{stderr}");
    let held = output_nrms(&report, "Engine.speed");
    assert!(
        held < 0.1 * creeping,
        "Engine.speed NRMS {held} vs {creeping}"
    );
    // The accuracy-vs-threshold curve: the full model and this reduction.
    assert!(kept.join("accuracy-vs-threshold.png").is_file());
    let curve = report["accuracy_curve"].as_array().unwrap();
    assert_eq!(curve[0]["model"], "full");
    assert_eq!(curve[0]["elements_kept"], report["elements"][0]);
    let last = curve.last().unwrap();
    assert_eq!(last["model"], "reduced");
    assert_eq!(last["elements_kept"], report["elements"][1]);
    let t = last["threshold_percent"].as_f64().unwrap();
    assert!((99.22..100.0).contains(&t), "{last}");
}

/// Issue 27 item 1 (the curve): report.md and accuracy-vs-threshold.png hold, for every
/// model the automatic search tried, its threshold, elements kept, worst NRMS and
/// speed-up.
#[test]
fn the_accuracy_curve_holds_every_threshold_the_search_tried() {
    let sys = system("tests/systems/two-mass/system.toml", &["TwoMass.fmu"]);
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("auto");
    let o = proper(&[
        "reduce",
        &sys,
        "--auto",
        "--target",
        "TwoMass.x1:max<1mm",
        "--no-step-search",
        "--timing-rounds",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(out.join("accuracy-vs-threshold.png").is_file());
    let report = json(&out.join("report.json"));
    let tried: Vec<&serde_json::Value> = report["auto_steps"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|s| !s["worst_nrms"].is_null())
        .collect();
    assert!(tried.len() >= 2, "{}", report["auto_steps"]);
    let curve: Vec<&serde_json::Value> = report["accuracy_curve"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| p["model"] == "search")
        .collect();
    assert_eq!(curve.len(), tried.len(), "{}", report["accuracy_curve"]);
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    let table = md
        .split("## Accuracy against threshold")
        .nth(1)
        .expect("curve section");
    for (p, s) in curve.iter().zip(&tried) {
        assert_eq!(p["threshold_percent"], s["kept_percent"]);
        assert_eq!(p["elements_kept"], s["elements_kept"]);
        assert_eq!(p["worst_nrms"], s["worst_nrms"]);
        let t = p["threshold_percent"].as_f64().unwrap();
        assert!(t > 0.0 && t < 100.0, "{p}");
        assert!(p["speedup"].as_f64().unwrap() > 0.0, "{p}");
        assert!(
            table.contains(&format!("| search | {t:.4} | {} |", p["elements_kept"])),
            "{table}"
        );
    }
}
