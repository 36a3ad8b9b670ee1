//! `proper compare` from the command line: a system against itself (zero errors, the
//! same counts, a wall-time ratio near 1), against a reduced truck (the errors, element
//! and state counts of `proper reduce`'s report.json), the figures and results written,
//! and bad input refused with its exit code before anything runs. Needs target/fmus.

use std::path::{Path, PathBuf};

use crate::common::{proper_here as proper, root, text};

/// A system file of the repo, after checking its FMUs are built.
fn system(path: &str, fmus: &[&str]) -> Option<String> {
    let dir = std::env::var_os("PROPER_FMUS")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("target/fmus"));
    if let Some(missing) = fmus
        .iter()
        .find(|f| !dir.join(format!("{f}.fmu")).is_file())
    {
        skip_or_fail!(
            "skipping: no {missing}.fmu in {} (run `cargo xtask fmus`)",
            dir.display()
        );
        return None;
    }
    Some(root().join(path).display().to_string())
}

fn truck() -> Option<String> {
    system(
        "systems/class6-truck/system.toml",
        &["Engine", "Drivetrain", "VehiclePitch", "Driver"],
    )
}

fn two_mass() -> Option<String> {
    system("tests/systems/two-mass/system.toml", &["TwoMass"])
}

/// The two-mass system copied into `dir` as `name.toml` with absolute paths, `edit`ed.
fn two_mass_variant(dir: &Path, name: &str, edit: impl Fn(String) -> String) -> String {
    let original = root().join("tests/systems/two-mass");
    let fmu = root().join("target/fmus/TwoMass.fmu");
    let text = std::fs::read_to_string(original.join("system.toml"))
        .unwrap()
        .replace(
            "\"../../../target/fmus/TwoMass.fmu\"",
            &format!("{:?}", fmu.display().to_string()),
        )
        .replace(
            "\"force.csv\"",
            &format!("{:?}", original.join("force.csv").display().to_string()),
        );
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, edit(text)).unwrap();
    path.display().to_string()
}

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// Width and height of a PNG file (its IHDR chunk).
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&bytes[1..4], b"PNG", "{} is not a PNG", path.display());
    let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
    (be(16), be(20))
}

#[test]
fn a_system_compared_with_itself_has_zero_errors_the_same_counts_and_a_ratio_near_one() {
    let Some(sys) = truck() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cmp");
    let o = proper(&[
        "compare",
        &sys,
        "--with",
        &format!("same={sys}"),
        "--stop-time",
        "5",
        "--timing-rounds",
        "5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let r = json(&out.join("comparison.json"));
    let (base, same) = (&r["models"][0], &r["models"][1]);
    assert_eq!(base["label"], "full");
    assert_eq!(same["label"], "same");
    assert_eq!(r["stop_time"], 5.0);
    assert_eq!(base["final_time"], 5.0);
    // The truck: 55 energy elements, 36 states (README).
    assert_eq!(base["elements"], 55);
    assert_eq!(same["elements"], 55);
    assert_eq!(same["elements_percent"], 100.0);
    assert_eq!(base["states"], 36);
    assert_eq!(same["states"], 36);
    assert_eq!(same["removed"].as_array().unwrap().len(), 0);
    let outputs = same["accuracy"]["outputs"].as_array().unwrap();
    assert_eq!(outputs.len(), 5, "every output of interest of the truck");
    for o in outputs {
        for key in ["rms", "max_abs", "nrms", "final_error"] {
            assert_eq!(o[key], 0.0, "{} {key}: {o}", o["name"]);
        }
    }
    // Timed side by side: the same system takes about as long as itself (within what a
    // machine busy with the other tests allows: 2.8x apart was seen with 3 rounds).
    let ratio = same["vs_base"]["speedup"].as_f64().unwrap();
    assert!((1.0 / 3.0..3.0).contains(&ratio), "wall-time ratio {ratio}");
    let wall = |m: &serde_json::Value| m["wall_s"].as_f64().unwrap();
    let expected = wall(base) / wall(same);
    assert!(
        (ratio - expected).abs() <= 1e-12 * expected,
        "{ratio} vs {expected}"
    );
    assert_eq!(same["vs_base"]["full_s"], base["wall_s"]);
    for m in [base, same] {
        let rtf = m["real_time_factor"].as_f64().unwrap();
        assert!(
            (rtf - 5.0 / wall(m)).abs() < 1e-9 * rtf,
            "{rtf} vs 5 s / {} s",
            wall(m)
        );
    }
    assert_eq!(r["timing_rounds"], 5);
    // Files: the report, the outputs figure, every run's results, the marker.
    let md = std::fs::read_to_string(out.join("comparison.md")).unwrap();
    assert!(md.contains("| same | "), "{md}");
    assert!(md.contains("100.0 %"), "{md}");
    assert!(out.join("outputs.png").is_file());
    for label in ["full", "same"] {
        let csv =
            std::fs::read_to_string(out.join("runs").join(label).join("results.csv")).unwrap();
        let header = csv.lines().next().unwrap();
        assert!(
            header.starts_with("time,") && header.contains("VehiclePitch.speed"),
            "{header}"
        );
        assert_eq!(csv.lines().count(), 1 + 501, "rows every 10 ms to 5 s");
        assert!(out.join("runs").join(label).join("units.csv").is_file());
    }
    let marker = json(&out.join("summary.json"));
    assert_eq!(marker["command"], "compare");
    assert_eq!(marker["status"], "ok");
    // Running again into the same folder is allowed (it is ours).
    let again = proper(&[
        "compare",
        &sys,
        "--with",
        &format!("same={sys}"),
        "--stop-time",
        "1",
        "--timing-rounds",
        "1",
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(again.status.success(), "{}", text(&again));
    assert!(again.stdout.is_empty(), "-q prints nothing");
}

#[test]
fn a_reduced_truck_compares_with_the_errors_and_counts_of_its_reduce_report() {
    let Some(sys) = truck() else { return };
    let dir = tempfile::tempdir().unwrap();
    let reduced = dir.path().join("reduced");
    let o = proper(&[
        "reduce",
        &sys,
        "--keep",
        "99.22",
        "--stop-time",
        "10",
        "--no-step-search",
        "--timing-rounds",
        "1",
        "--out",
        reduced.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let out = dir.path().join("cmp");
    let o = proper(&[
        "compare",
        &sys,
        "--with",
        &format!("a={}", reduced.join("system.toml").display()),
        "--stop-time",
        "10",
        "--timing-rounds",
        "1",
        "--figure",
        "speeds.png=VehiclePitch.speed,Engine.speed,Engine.torque",
        "--figure",
        "gear.png=Drivetrain.gear@a",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let report = json(&reduced.join("report.json"));
    let cmp = json(&out.join("comparison.json"));
    let a = &cmp["models"][1];
    // The same errors, output by output: the same runs, compared the same way.
    let expected = report["evaluation"]["comparison"]["outputs"]
        .as_array()
        .unwrap();
    let got = a["accuracy"]["outputs"].as_array().unwrap();
    assert_eq!(got.len(), expected.len());
    assert!(!expected.is_empty());
    for (g, e) in got.iter().zip(expected) {
        assert_eq!(g["name"], e["name"]);
        for key in [
            "rms",
            "max_abs",
            "nrms",
            "final_error",
            "final_full",
            "final_reduced",
        ] {
            let (x, y) = (g[key].as_f64().unwrap(), e[key].as_f64().unwrap());
            assert!(
                (x - y).abs() <= 1e-12 * y.abs().max(1e-300),
                "{} {key}: compare {x}, reduce {y}",
                g["name"]
            );
        }
    }
    assert!(
        got.iter().any(|o| o["rms"].as_f64().unwrap() > 0.0),
        "the reduction changes something"
    );
    // Elements: the base's count is 100 %, the reduced one what reduce kept.
    let (full_n, kept_n) = (
        report["elements"][0].as_u64().unwrap(),
        report["elements"][1].as_u64().unwrap(),
    );
    assert_eq!(cmp["models"][0]["elements"].as_u64(), Some(full_n));
    assert_eq!(a["elements"].as_u64(), Some(kept_n));
    let percent = a["elements_percent"].as_f64().unwrap();
    assert!((percent - 100.0 * kept_n as f64 / full_n as f64).abs() < 1e-9);
    let mut removed: Vec<String> = report["removed"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e.as_str().unwrap().to_string())
        .collect();
    removed.sort();
    let listed: Vec<String> = a["removed"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e.as_str().unwrap().to_string())
        .collect();
    assert_eq!(listed, removed);
    // States, unit by unit.
    let sum = |v: &serde_json::Value| {
        v.as_object()
            .unwrap()
            .values()
            .map(|n| n.as_i64().unwrap())
            .sum::<i64>()
    };
    assert_eq!(
        a["states"].as_i64(),
        Some(sum(&report["evaluation"]["states_reduced"]))
    );
    assert_eq!(a["states_by_unit"], report["evaluation"]["states_reduced"]);
    assert_eq!(
        cmp["models"][0]["states_by_unit"],
        report["evaluation"]["states_full"]
    );
    // Figures: one panel per variable, two per row of 380 px (the outputs figure has the
    // five outputs of interest).
    assert_eq!(png_size(&out.join("speeds.png")), (1400, 2 * 380));
    assert_eq!(png_size(&out.join("gear.png")), (1400, 380));
    assert_eq!(png_size(&out.join("outputs.png")), (1400, 3 * 380));
    // The figure variable that is not an output of interest is recorded in every run.
    let header = |label: &str| {
        std::fs::read_to_string(out.join("runs").join(label).join("results.csv"))
            .unwrap()
            .lines()
            .next()
            .unwrap()
            .to_string()
    };
    assert!(
        header("full").contains("Drivetrain.gear"),
        "{}",
        header("full")
    );
    assert!(header("a").contains("Drivetrain.gear"), "{}", header("a"));
    let md = std::fs::read_to_string(out.join("comparison.md")).unwrap();
    for needle in [
        "![VehiclePitch.speed, Engine.speed, Engine.torque](speeds.png)",
        "| VehiclePitch.speed | mph | a |",
        "## Elements against full",
    ] {
        assert!(md.contains(needle), "no '{needle}' in\n{md}");
    }
}

#[test]
fn bad_requests_exit_2_before_anything_is_written() {
    let Some(sys) = truck() else { return };
    let Some(small) = two_mass() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = out.to_str().unwrap();
    let with = format!("a={sys}");
    let other_outputs = two_mass_variant(dir.path(), "x1-only", |t| {
        t.replace(
            "variables = [\"TwoMass.x1\", \"TwoMass.v1\"]",
            "variables = [\"TwoMass.x1\", \"TwoMass.x2\"]",
        )
    });
    let with_other = format!("b={other_outputs}");
    let as_base = format!("full={sys}");
    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (
            vec!["--with", &with, "--figure", "s.png=VehiclePitch.sped"],
            vec![
                "--figure s.png: unknown variable 'VehiclePitch.sped'",
                "(did you mean 'VehiclePitch.speed'",
            ],
        ),
        (
            vec!["--with", &with, "--figure", "s.png=VehiclePitch.speed@b"],
            vec!["unknown label 'b' after @ (the labels are full, a)"],
        ),
        (
            vec!["--with", &with, "--with", &with],
            vec!["label 'a' is given twice"],
        ),
        (vec!["--with", &as_base], vec!["label 'full' is the base's"]),
        (
            vec!["--with", "a b=x.toml"],
            vec!["--with 'a b=x.toml': label 'a b'"],
        ),
        (vec!["--with", "a"], vec!["expected LABEL=SYSTEM"]),
        (
            vec!["--with", "a=no/such/system.toml"],
            vec!["--with a=no/such/system.toml", "no/such/system.toml"],
        ),
        (
            vec!["--with", &with, "--figure", "s.svg=VehiclePitch.speed"],
            vec!["expected a .png file name"],
        ),
        (
            vec![
                "--with",
                &with,
                "--figure",
                "s.png=Engine.speed",
                "--figure",
                "s.png=Engine.torque",
            ],
            vec!["--figure s.png: the file is given twice"],
        ),
        (
            vec!["--with", &with, "--timing-rounds", "0"],
            vec!["--timing-rounds 0"],
        ),
    ];
    for (args, expected) in cases {
        let mut all = vec!["compare", sys.as_str()];
        all.extend(&args);
        all.extend(["--out", o]);
        let run = proper(&all);
        assert_eq!(run.status.code(), Some(2), "{args:?}: {}", text(&run));
        for e in expected {
            assert!(
                text(&run).contains(e),
                "{args:?}: expected '{e}' in: {}",
                text(&run)
            );
        }
        assert!(!out.exists(), "{args:?}: the output folder is not created");
    }
    // Outputs of interest that differ from the base's.
    let run = proper(&["compare", &small, "--with", &with_other, "--out", o]);
    assert_eq!(run.status.code(), Some(2), "{}", text(&run));
    assert!(
        text(&run).contains(&format!(
            "system 'b' ({other_outputs}) has other outputs of interest than the base"
        )) && text(&run).contains("it lacks TwoMass.v1 and has TwoMass.x2 besides"),
        "{}",
        text(&run)
    );
    assert!(!out.exists());
}

#[test]
fn a_system_that_fails_is_named_and_exits_1() {
    let Some(small) = two_mass() else { return };
    let dir = tempfile::tempdir().unwrap();
    // RK4 at 1 ms is unstable for the stiff spring (omega = 3.7e3 rad/s): the state
    // diverges and the unit fails its doStep.
    let unstable = two_mass_variant(dir.path(), "unstable", |t| {
        t.replace("internal_step = 1e-4", "internal_step = 1e-3")
    });
    let out = dir.path().join("o");
    let o = proper(&[
        "compare",
        &small,
        "--with",
        &format!("unstable={unstable}"),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains(&format!("system 'unstable' ({unstable})")),
        "{}",
        text(&o)
    );
    // The folder says the verb failed, so the next try is accepted.
    let marker = json(&out.join("summary.json"));
    assert_eq!(marker["status"], "failed");
    assert!(!out.join("comparison.json").exists(), "no half report");
}
