//! Cross-validation with an independent FMI tool: fmpy (pinned in
//! tests/python/requirements.txt) validates every FMU we package and simulates each to
//! the same numbers as our importer.

use fmu_import::Fmu;

#[test]
fn fmpy_validate_finds_no_problems_in_any_packaged_fmu() {
    let paths: Vec<String> = crate::common::all_fmus()
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    let args: Vec<&str> = paths.iter().map(String::as_str).collect();
    let report = crate::common::run_python("fmpy_validate.py", &args);
    for path in &paths {
        let line = report
            .lines()
            .find(|l| l.starts_with(path.as_str()))
            .expect("fmpy reports every FMU");
        assert!(line.ends_with(": 0"), "fmpy found problems:\n{report}");
    }
}

/// Runs the same FMU under fmpy and our importer; returns the max abs difference.
fn fmpy_vs_ours(name: &str, starts: &[(&str, f64)], vars: &[&str], stop: f64, step: f64) -> f64 {
    let path = crate::common::fmu(name);
    let starts_arg: Vec<String> = starts.iter().map(|(k, v)| format!("{k}={v:e}")).collect();
    let csv = crate::common::run_python(
        "fmpy_simulate.py",
        &[
            &path.display().to_string(),
            &stop.to_string(),
            &step.to_string(),
            &starts_arg.join(","),
            &vars.join(","),
        ],
    );
    let theirs: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let ours = crate::common::simulate(&Fmu::open(&path).unwrap(), starts, vars, stop, step);
    assert_eq!(
        theirs.len(),
        ours.len(),
        "{name}: fmpy gave {} rows, we {}",
        theirs.len(),
        ours.len()
    );
    let mut worst = 0.0f64;
    for (a, b) in theirs.iter().zip(&ours) {
        for (x, y) in a.iter().zip(b) {
            worst = worst.max((x - y).abs());
        }
    }
    worst
}

#[test]
fn fmpy_and_our_importer_agree_on_dahlquist() {
    let diff = fmpy_vs_ours("Dahlquist", &[("k", 1.3), ("x0", 0.8)], &["x"], 3.0, 0.05);
    assert!(diff <= 1e-12, "max |fmpy - ours| = {diff:e}");
}

#[test]
fn fmpy_and_our_importer_agree_on_rotor() {
    let diff = fmpy_vs_ours(
        "Rotor",
        &[("torque", 2.5), ("b", 0.3)],
        &["speed", "angle", "B.activity", "J.activity"],
        5.0,
        0.01,
    );
    assert!(diff <= 1e-12, "max |fmpy - ours| = {diff:e}");
}

#[test]
fn every_packaged_fmu_runs_standalone_in_fmpy() {
    let paths: Vec<String> = crate::common::all_fmus()
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    let mut args = vec!["1.0"];
    args.extend(paths.iter().map(String::as_str));
    let report = crate::common::run_python("fmpy_run_all.py", &args);
    for path in &paths {
        let line = report
            .lines()
            .find(|l| l.starts_with(path.as_str()))
            .unwrap_or_else(|| panic!("no report for {path}:\n{report}"));
        let fields: Vec<&str> = line.rsplit(' ').collect();
        assert_eq!(fields[0], "True", "non-finite values from fmpy for {path}");
        assert!(fields[1].parse::<usize>().unwrap() > 10, "{line}");
    }
}

#[test]
fn fmpy_and_our_importer_agree_on_every_packaged_fmu() {
    use model_description::{Causality, VariableKind};
    for path in crate::common::all_fmus() {
        let fmu = Fmu::open(&path).unwrap();
        let md = fmu.description();
        let name = md.model_name.clone();
        let step = md
            .default_experiment
            .as_ref()
            .and_then(|d| d.step_size)
            .unwrap_or(1e-3);
        let outputs: Vec<String> = md
            .model_variables
            .variables
            .iter()
            .filter(|v| {
                v.causality == Some(Causality::Output) && matches!(v.kind, VariableKind::Real(_))
            })
            .map(|v| v.name.clone())
            .collect();
        let vars: Vec<&str> = outputs.iter().map(String::as_str).collect();
        let stem = path.file_stem().unwrap().to_str().unwrap().to_string();
        let diff = fmpy_vs_ours(&stem, &[], &vars, 200.0 * step, step);
        assert!(
            diff <= 1e-12,
            "{name}: max |fmpy - ours| = {diff:e} over {} outputs",
            vars.len()
        );
    }
}
