//! Regenerated (reduced) FMUs: what they declare, that they run the reformulated
//! equations, that fmpy accepts them, and how bad removal requests fail.

use fmu_import::Fmu;
use reducer::RegenerateError;

#[test]
fn rotor_without_friction_is_slimmer_valid_and_frictionless() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("Rotor.fmu");
    let regen = reducer::regenerate_fmu(
        &crate::common::fmu("Rotor"),
        &["Rotor\\B".into()],
        Some(0.05),
        &out,
    )
    .unwrap();
    assert_eq!(regen.removed, ["Rotor\\B"]);
    let fmu = Fmu::open(&out).unwrap();
    let md = fmu.description();
    for gone in ["B.P", "B.activity", "B.removed", "b"] {
        assert!(md.variable(gone).is_none(), "{gone} should be gone");
    }
    for kept in ["J.P", "J.activity", "J.removed", "J", "torque", "speed"] {
        assert!(md.variable(kept).is_some(), "{kept} should stay");
    }
    assert!(md.validate().is_empty(), "{:?}", md.validate());
    assert_ne!(
        md.guid,
        Fmu::open(&crate::common::fmu("Rotor"))
            .unwrap()
            .description()
            .guid
    );
    assert!(
        md.model_name.contains("reduced")
            && md.description.as_deref().unwrap().contains("Rotor\\B")
    );
    assert_eq!(
        md.default_experiment.as_ref().unwrap().step_size,
        Some(0.05)
    );
    let energy = md.energy().unwrap();
    assert_eq!(energy.elements.len(), 1);
    assert_eq!(energy.removed.as_deref(), Some("Rotor\\B"));
    assert_eq!(energy.ports.len(), 1, "the port the system needs stays");
    // Frictionless: w = tau t / J exactly.
    let rows = crate::common::simulate(&fmu, &[("torque", 1.0)], &["speed"], 2.0, 0.05);
    let last = rows.last().unwrap();
    assert!((last[1] - 1.0 * 2.0 / 0.5).abs() < 1e-12, "{last:?}");

    // fmpy agrees it is a valid FMU.
    let report = crate::common::run_python("fmpy_validate.py", &[&out.display().to_string()]);
    assert!(report.lines().next().unwrap().ends_with(": 0"), "{report}");
}

#[test]
fn reducing_a_reduced_fmu_accumulates_the_removals() {
    let dir = tempfile::tempdir().unwrap();
    let once = dir.path().join("once.fmu");
    let twice = dir.path().join("twice.fmu");
    reducer::regenerate_fmu(
        &crate::common::fmu("Rotor"),
        &["Rotor\\J".into()],
        None,
        &once,
    )
    .unwrap();
    let regen = reducer::regenerate_fmu(&once, &[], None, &twice).unwrap();
    assert_eq!(regen.removed, ["Rotor\\J"]);
    let fmu = Fmu::open(&twice).unwrap();
    let rows = crate::common::simulate(&fmu, &[("torque", 2.0)], &["speed"], 0.1, 0.01);
    assert_eq!(rows[1][1], 20.0, "massless rotor: w = tau / b");
}

#[test]
fn ill_posed_removal_is_refused_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("Rotor.fmu");
    let err = reducer::regenerate_fmu(
        &crate::common::fmu("Rotor"),
        &["Rotor\\J".into(), "Rotor\\B".into()],
        None,
        &out,
    )
    .unwrap_err();
    assert!(matches!(err, RegenerateError::IllPosed { .. }), "{err:?}");
    let text = err.to_string();
    assert!(
        text.contains("leaves the speed undetermined") && text.contains("keep Rotor\\B"),
        "{text}"
    );
    assert!(!out.exists(), "nothing written for a refused set");
}

#[test]
fn unknown_element_names_suggest_the_nearest() {
    let dir = tempfile::tempdir().unwrap();
    let err = reducer::regenerate_fmu(
        &crate::common::fmu("Rotor"),
        &["Rotor\\b".into()],
        None,
        &dir.path().join("x.fmu"),
    )
    .unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("unknown energy element 'Rotor\\b'")
            && text.contains("did you mean Rotor\\B"),
        "{text}"
    );
}

#[test]
fn a_unit_without_annotation_cannot_be_regenerated() {
    let dir = tempfile::tempdir().unwrap();
    let err = reducer::regenerate_fmu(
        &crate::common::fmu("Dahlquist"),
        &[],
        None,
        &dir.path().join("x.fmu"),
    )
    .unwrap_err();
    assert!(matches!(err, RegenerateError::NotReducible { .. }), "{err}");
}

/// Issue 27: the regenerated Drivetrain's serialized state (another GUID, 1 state) loaded
/// into the full Drivetrain and turned it into the reduced one. FMI 2.0 section 2.1.8: an
/// FMU state belongs to its FMU. A regenerated FMU shares the binary and the model
/// identifier, not the GUID: each refuses the other's state, naming both GUIDs, and
/// still restores its own.
#[test]
fn a_state_of_the_regenerated_fmu_is_refused_by_the_full_one_and_back() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("Rotor.fmu");
    reducer::regenerate_fmu(
        &crate::common::fmu("Rotor"),
        &["Rotor\\B".into()],
        None,
        &out,
    )
    .unwrap();
    let full = Fmu::open(&crate::common::fmu("Rotor")).unwrap();
    let reduced = Fmu::open(&out).unwrap();
    let serialized = |fmu: &Fmu, name: &str| {
        let mut i = crate::common::start(fmu, name, &[("torque", 1.0)]);
        for k in 0..10 {
            i.do_step(k as f64 * 0.01, 0.01, false).unwrap();
        }
        let s = i.get_state().unwrap();
        i.serialize_state(&s).unwrap()
    };
    let (from_full, from_reduced) = (serialized(&full, "a"), serialized(&reduced, "b"));
    for (fmu, foreign, own) in [
        (&full, &from_reduced, &from_full),
        (&reduced, &from_full, &from_reduced),
    ] {
        let mut i = crate::common::start(fmu, "c", &[]);
        let err = i.deserialize_state(foreign).unwrap_err().to_string();
        assert!(
            err.contains("another build of Rotor")
                && err.contains(&fmu.description().guid)
                && err.contains("2.1.8"),
            "{err}"
        );
        let s = i.deserialize_state(own).expect("its own state");
        i.set_state(&s).unwrap();
        i.do_step(0.1, 0.01, false).unwrap();
    }
}
