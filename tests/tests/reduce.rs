//! The reducer end to end on systems with known answers.

use std::path::{Path, PathBuf};

use reducer::ranking::Threshold;
use reducer::{Ranking, ReduceOptions, RunSettings, Scenario, Window};

fn system(name: &str) -> PathBuf {
    crate::common::fmu("TwoMass"); // the system files point at target/fmus
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("systems")
        .join(name)
        .join("system.toml")
}

fn scenario(name: &str) -> Scenario {
    Scenario::load(&system(name)).unwrap()
}

fn options(keep: f64) -> ReduceOptions {
    ReduceOptions {
        threshold: Some(Threshold::new(keep).unwrap()),
        remove: Vec::new(),
        targets: Vec::new(),
        window: None,
        settings: RunSettings::default(),
        step_search: false,
        step_tolerance: 0.01,
        timing_rounds: 1,
        expected_kept: vec!["TwoMass\\K".into()],
        tune: None,
        preserve_dissipation: false,
        keep_loaded: false,
    }
}

/// Rigid response to the force table: F(t)/(m1 + m2), integrated exactly (piecewise constant).
fn rigid_position(t: f64) -> f64 {
    let m = 4.0;
    let pieces = [(0.1, 10.0), (1.0, -10.0), (1.5, 0.0)];
    let (mut x, mut v, mut t_prev, mut f) = (0.0, 0.0, 0.0, 0.0);
    for (t_next, f_next) in pieces.iter().copied().chain([(f64::INFINITY, 0.0)]) {
        let dt = (t.min(t_next) - t_prev).max(0.0);
        x += v * dt + 0.5 * f / m * dt * dt;
        v += f / m * dt;
        if t <= t_next {
            break;
        }
        t_prev = t_next;
        f = f_next;
    }
    x
}

#[test]
fn stiff_spring_and_damper_are_removed_and_the_rigid_answer_is_reproduced() {
    let out = tempfile::tempdir().unwrap();
    let report = reducer::reduce(&scenario("two-mass"), &options(99.0), out.path()).unwrap();
    // The masses carry the activity; the stiff spring and its damper almost none.
    let top: Vec<&str> = report
        .ranking
        .elements
        .iter()
        .take(2)
        .map(|e| e.element.as_str())
        .collect();
    assert_eq!(top, ["TwoMass\\M2", "TwoMass\\M1"]);
    let mut removed = report.removed.clone();
    removed.sort();
    assert_eq!(removed, ["TwoMass\\C", "TwoMass\\K"]);
    assert_eq!(report.elements, (4, 2));
    assert_eq!(report.evaluation.states_full["TwoMass"], 4);
    assert_eq!(report.evaluation.states_reduced["TwoMass"], 2);
    // The difference from the expected kept list is reported, not hidden.
    assert_eq!(report.differences_from_expected.len(), 1);
    assert_eq!(report.differences_from_expected[0].0, "TwoMass\\K");

    // The reduced system, run from its own file, is the rigid body.
    let scenario = reducer::Scenario::load(&report.reduced_system).unwrap();
    let result = reducer::run::run(&scenario, &RunSettings::default(), &[], "check").unwrap();
    let x = result.series("TwoMass.x1").unwrap();
    let worst = result
        .time
        .iter()
        .zip(x)
        .map(|(t, x)| (x - rigid_position(*t)).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "max |x1 - rigid| = {worst:e}");
    // And the full model is close to it (the spring is very stiff).
    let full_error = report.evaluation.comparison.get("TwoMass.x1").unwrap();
    assert!(full_error.nrms < 1e-4, "{full_error:?}");

    for file in [
        "report.md",
        "report.json",
        "ranking.csv",
        "activity.png",
        "full-vs-reduced.png",
        "system.toml",
        "fmus/TwoMass.fmu",
    ] {
        assert!(out.path().join(file).is_file(), "{file} missing");
    }
    let md = std::fs::read_to_string(out.path().join("report.md")).unwrap();
    assert!(
        md.contains("Elements: **4 -> 2**") && md.contains("TwoMass\\K"),
        "{md}"
    );
}

#[test]
fn the_crossing_element_is_kept() {
    let out = tempfile::tempdir().unwrap();
    let sc = scenario("two-mass");
    let full = reducer::run::run_for_ranking(&sc, &RunSettings::default(), None).unwrap();
    let ranking = Ranking::of_run(&sc, &full, None).unwrap();
    // A threshold just above the top element's index keeps exactly the top two.
    let first = ranking.elements[0].activity_index;
    let report = reducer::reduce(&sc, &options(first + 1e-6), out.path()).unwrap();
    assert_eq!(report.elements.1, 2);
    assert!(!report.removed.contains(&ranking.elements[1].element));
}

#[test]
fn damper_removal_alone_matches_the_undamped_answer() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("TwoMass.fmu");
    reducer::regenerate_fmu(
        &crate::common::fmu("TwoMass"),
        &["TwoMass\\C".into()],
        None,
        &out,
    )
    .unwrap();
    let fmu = fmu_import::Fmu::open(&out).unwrap();
    let (m1, m2, k, f) = (1.0, 3.0, 1.0e3, 10.0);
    let rows = crate::common::simulate(
        &fmu,
        &[("k", k), ("m1", m1), ("m2", m2), ("force", f)],
        &["x1", "x2"],
        0.5,
        1e-3,
    );
    let w = (k * (m1 + m2) / (m1 * m2)).sqrt();
    let worst = rows
        .iter()
        .map(|r| ((r[1] - r[2]) - f * m2 / (k * (m1 + m2)) * (1.0 - (w * r[0]).cos())).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-9,
        "relative motion differs from the undamped answer by {worst:e}"
    );
}

#[test]
fn bad_requests_fail_clearly() {
    assert!(Threshold::new(0.0).is_err() && Threshold::new(101.0).is_err());
    let sc = scenario("two-mass");
    let err = sc
        .check_element_names(&["TwoMass\\k".into()])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("unknown energy element 'TwoMass\\k'") && err.contains("TwoMass\\K"),
        "{err}"
    );
    let mut opts = options(99.0);
    opts.targets = vec![reducer::Target::parse("TwoMass.v2:rms<0.1").unwrap()];
    let err = reducer::reduce(&sc, &opts, tempfile::tempdir().unwrap().path())
        .unwrap_err()
        .to_string();
    assert!(err.contains("not among the outputs of interest"), "{err}");
}

#[test]
fn automatic_search_stops_before_a_target_breaks() {
    let out = tempfile::tempdir().unwrap();
    let mut opts = options(99.0);
    // Removing the spring and damper keeps x1 within 1 mm; removing M2 would not.
    opts.targets = vec![reducer::Target::parse("TwoMass.x1:max<1e-3").unwrap()];
    let report = reducer::reduce(&scenario("two-mass"), &opts, out.path()).unwrap();
    let mut removed = report.removed.clone();
    removed.sort();
    assert_eq!(
        removed,
        ["TwoMass\\C", "TwoMass\\K"],
        "{:#?}",
        report.auto_steps
    );
    assert!(report.auto_steps.iter().any(|s| !s.meets_targets));
}

#[test]
fn several_scenarios_combine_and_report_where_they_disagree() {
    let report = reducer::activity(
        &[scenario("two-mass"), scenario("two-mass-shake")],
        &RunSettings::default(),
        None,
        Threshold::new(99.22).unwrap(),
    )
    .unwrap();
    assert_eq!(report.scenarios.len(), 2);
    let k_index: Vec<f64> = report
        .scenarios
        .iter()
        .map(|s| s.ranking.get("TwoMass\\K").unwrap().activity_index)
        .collect();
    assert!(
        k_index[0] < 0.01 && k_index[1] > 1.0,
        "the spring matters only when shaken: {k_index:?}"
    );
    let k = report
        .combined
        .iter()
        .find(|e| e.element == "TwoMass\\K")
        .unwrap();
    assert_eq!(k.kept, [false, true]);
    assert!(k.kept_combined, "kept if any scenario needs it");
    assert!(
        report.disagreements.contains(&"TwoMass\\K".to_string()),
        "{:?}",
        report.disagreements
    );
    let m1 = report
        .combined
        .iter()
        .find(|e| e.element == "TwoMass\\M1")
        .unwrap();
    assert_eq!(m1.kept, [true, true]);
}

#[test]
fn elements_declared_in_the_system_file_are_integrated_from_samples() {
    let sc = scenario("rotor-sampled");
    let result = reducer::run::run_for_ranking(&sc, &RunSettings::default(), None).unwrap();
    let ranking = Ranking::of_run(&sc, &result, None).unwrap();
    let shaft = ranking
        .get("Rotor\\Shaft")
        .expect("the declared element is ranked");
    assert!(shaft.sampled && !shaft.removable);
    // Constant positive torque: integral |torque * speed| = the energy through the port.
    let port = result.final_value("Rotor.port_energy").unwrap();
    assert!(
        (shaft.activity_j - port).abs() < 1e-3 * port,
        "sampled {} vs port {port}",
        shaft.activity_j
    );
    // A declared element naming a variable the unit lacks is refused with file and name.
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(system("rotor-sampled"))
        .unwrap()
        .replace("flow = \"speed\"", "flow = \"omega\"");
    let bad = dir.path().join("system.toml");
    std::fs::write(
        &bad,
        text.replace(
            "../../../target",
            &format!("{}/../target", env!("CARGO_MANIFEST_DIR")),
        ),
    )
    .unwrap();
    std::fs::copy(
        system("rotor-sampled").with_file_name("torque.csv"),
        dir.path().join("torque.csv"),
    )
    .unwrap();
    let err = reducer::Scenario::load(&bad).unwrap_err().to_string();
    assert!(
        err.contains("[[elements]] 'Rotor\\Shaft'") && err.contains("no variable 'omega'"),
        "{err}"
    );
}

// ---- Regression tests of issue 15 (the reducer's reports say what they measure) ----

#[test]
fn state_counts_include_units_without_an_energy_annotation() {
    // The truck's Driver (a PI state, no energy elements) was left out: 33 -> 9 instead
    // of 34 -> 10. Every unit that declares its states is counted; one that declares
    // them nowhere is named as not counted.
    let out = tempfile::tempdir().unwrap();
    let mut opts = options(99.0);
    opts.expected_kept.clear();
    let report = reducer::reduce(&scenario("two-mass-driver"), &opts, out.path()).unwrap();
    let ev = &report.evaluation;
    assert_eq!(ev.states_full["TwoMass"], 4);
    assert_eq!(ev.states_full["Driver"], 1, "{:?}", ev.states_full);
    assert_eq!(ev.states_reduced["Driver"], 1);
    assert_eq!(ev.states_reduced["TwoMass"], 2);
    assert_eq!(ev.states_full.values().sum::<i64>(), 5);
    assert_eq!(ev.state_sources["Driver"], "output `n_states`");
    assert_eq!(
        ev.state_sources["TwoMass"],
        "energy annotation statesVariable `n_states`"
    );
    assert_eq!(ev.states_unknown, ["Dahlquist"]);
    let md = std::fs::read_to_string(out.path().join("report.md")).unwrap();
    assert!(md.contains("Continuous states: **5 -> 3**"), "{md}");
    assert!(
        md.contains("| Driver | 1 | 1 | output `n_states` |"),
        "{md}"
    );
    assert!(md.contains("States not counted for Dahlquist"), "{md}");
}

#[test]
fn states_declared_in_model_structure_derivatives_are_counted() {
    use model_description::{Unknown, UnknownList};
    use reducer::evaluation::StateSource;
    // FMI 2.0 §2.2.8: ModelStructure/Derivatives lists the continuous-state derivatives
    // (optional for Co-Simulation). Dahlquist declares neither that nor `n_states`.
    let fmu = fmu_import::Fmu::open(&crate::common::fmu("Dahlquist")).unwrap();
    let mut md = fmu.description().clone();
    assert_eq!(StateSource::of(&md), None);
    let der = md.variable_index("der(x)").unwrap();
    md.model_structure.derivatives = Some(UnknownList {
        unknowns: vec![Unknown {
            index: der,
            ..Default::default()
        }],
    });
    let source = StateSource::of(&md).unwrap();
    assert_eq!(source, StateSource::Derivatives(1));
    assert_eq!(
        source.count("Dahlquist", &orchestrator::RunResult::default()),
        Some(1)
    );
}

#[test]
fn a_negative_activity_beyond_rounding_is_an_error() {
    // A negative activity was clamped to zero silently.
    let sc = scenario("two-mass");
    let k = sc
        .elements()
        .into_iter()
        .find(|(_, e)| e.name == "TwoMass\\K")
        .map(|(u, e)| format!("{}.{}", u.name, e.activity.as_ref().unwrap()))
        .unwrap();
    let full = reducer::run::run_for_ranking(&sc, &RunSettings::default(), None).unwrap();
    let mut bad = full.clone();
    bad.final_values.insert(k.clone(), -1e-12);
    let err = reducer::ranking::activities(&sc, &bad, None)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("activity of TwoMass\\K is -1e-12 J")
            && err.contains("negative beyond rounding (0e0 J)"),
        "{err}"
    );
    let mut zero = full.clone();
    zero.final_values.insert(k.clone(), -0.0);
    let acts = reducer::ranking::activities(&sc, &zero, None).unwrap();
    assert_eq!(
        acts.iter()
            .find(|a| a.element == "TwoMass\\K")
            .unwrap()
            .activity_j,
        0.0
    );

    // Over a window: a cumulative activity that decreases is wrong; one ulp below its
    // start (rounding of the interpolation) is zero.
    let window = Window::parse("0.5:1.5").unwrap();
    let full = reducer::run::run_for_ranking(&sc, &RunSettings::default(), Some(window)).unwrap();
    let col = full.names.iter().position(|n| *n == k).unwrap();
    let with_series = |f: &dyn Fn(f64, f64) -> f64| {
        let mut r = full.clone();
        let c = 2.0;
        r.columns[col] = r.time.iter().map(|t| f(*t, c)).collect();
        r
    };
    let decreasing = with_series(&|t, c| c - 1e-3 * t);
    let err = reducer::ranking::activities(&sc, &decreasing, Some(window))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("over 0.5..1.5 s") && err.contains("cannot decrease"),
        "{err}"
    );
    let one_ulp = with_series(&|t, c| if t >= 1.5 { c - f64::EPSILON * c } else { c });
    let acts = reducer::ranking::activities(&sc, &one_ulp, Some(window)).unwrap();
    assert_eq!(
        acts.iter()
            .find(|a| a.element == "TwoMass\\K")
            .unwrap()
            .activity_j,
        0.0
    );
}

#[test]
fn the_step_search_is_named_for_the_accuracy_it_checks() {
    // "Largest stable step" was an accuracy criterion (a run refused on NRMS, not on a
    // blow-up); report and code name it for what it is.
    let out = tempfile::tempdir().unwrap();
    let mut opts = options(99.0);
    opts.step_search = true;
    opts.step_tolerance = 0.05;
    let report = reducer::reduce(&scenario("two-mass"), &opts, out.path()).unwrap();
    let (full, reduced) = report.accurate_steps.as_ref().unwrap();
    assert!(full.step > 0.0 && reduced.step > 0.0);
    let md = std::fs::read_to_string(out.path().join("report.md")).unwrap();
    assert!(md.contains("each at its own largest accurate step"), "{md}");
    assert!(
        md.contains("Accurate-step search") && md.contains("not a stability test"),
        "{md}"
    );
    assert!(!md.to_lowercase().contains("stable step"), "{md}");
}

#[test]
fn differences_from_the_expected_list_are_reported_both_ways() {
    // Only expected-kept elements we remove were listed, never elements we keep that
    // the reference drops (the truck's Engine\B, rank 2, 12.5 %).
    let out = tempfile::tempdir().unwrap();
    let mut opts = options(99.0);
    opts.expected_kept = vec!["TwoMass\\K".into(), "TwoMass\\M1".into()];
    let report = reducer::reduce(&scenario("two-mass"), &opts, out.path()).unwrap();
    let removed: Vec<&str> = report
        .differences_from_expected
        .iter()
        .map(|(e, _)| e.as_str())
        .collect();
    assert_eq!(removed, ["TwoMass\\K"]);
    let kept: Vec<&str> = report
        .kept_not_expected
        .iter()
        .map(|(e, _)| e.as_str())
        .collect();
    assert_eq!(kept, ["TwoMass\\M2"], "kept here, not in the list");
    let m2 = report.ranking.get("TwoMass\\M2").unwrap();
    assert_eq!(report.kept_not_expected[0].1, m2.activity_index);
    let md = std::fs::read_to_string(out.path().join("report.md")).unwrap();
    assert!(
        md.contains("Kept in the reference (paper) reduction, removed here, 1:")
            && md.contains("Kept here, removed in the reference (not in its kept list), 1:"),
        "{md}"
    );
    assert!(
        md.contains(&format!(
            "| TwoMass\\M2 | {} | {:.4e} |",
            m2.rank, m2.activity_index
        )),
        "{md}"
    );
}

/// A reduction that misses the step tolerance at the system file's own step has no
/// accurate step: the search stops there (it used to descend the whole ladder, to 1e-5 s,
/// which took the semi-trailer's MORA reduction over 5 minutes, and then failed the
/// verb) and the report says why; everything else is reported as usual.
#[test]
fn a_reduction_outside_the_step_tolerance_is_reported_without_searching_below_the_file_step() {
    let out = tempfile::tempdir().unwrap();
    let mut o = options(99.0);
    o.step_search = true;
    o.step_tolerance = 1e-12;
    let scenario = scenario("two-mass");
    let base = scenario.spec.experiment.step;
    let report = reducer::reduce(&scenario, &o, out.path()).unwrap();
    assert!(report.accurate_steps.is_none());
    let note = report.step_search_note.as_deref().unwrap();
    assert!(
        note.contains("no step of the ladder down to the system file's"),
        "{note}"
    );
    // Tried from the top of the ladder down to the file's step, not below.
    let smallest = reducer::evaluation::step_search::STEP_LADDER
        .iter()
        .copied()
        .filter(|h| *h >= base * (1.0 - 1e-9))
        .fold(f64::INFINITY, f64::min);
    assert!(
        note.contains(&format!("{smallest:e} s: normalised RMS error")),
        "{note}"
    );
    let below = reducer::evaluation::step_search::STEP_LADDER
        .iter()
        .copied()
        .filter(|h| *h < base * (1.0 - 1e-9))
        .fold(0.0, f64::max);
    if below > 0.0 {
        assert!(!note.contains(&format!("{below:e} s:")), "{note}");
    }
    assert_eq!(report.timing.len(), 1, "only the same-step timing");
    let md = std::fs::read_to_string(out.path().join("report.md")).unwrap();
    assert!(md.contains("Accurate-step search: no timing"), "{md}");
}
