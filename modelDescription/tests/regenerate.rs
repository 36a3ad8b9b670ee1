//! Removing variables and energy elements for a regenerated (reduced) FMU keeps the
//! description consistent: indices, dependencies, derivative attributes, annotation.

use std::collections::HashSet;
use std::path::Path;

use model_description::*;

fn rotor() -> ModelDescription {
    ModelDescription::from_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/proper-rotor.xml"),
    )
    .unwrap()
}

fn set(names: &[&str]) -> HashSet<String> {
    names.iter().map(|s| s.to_string()).collect()
}

fn indices(list: &Option<UnknownList>) -> Vec<u32> {
    list.iter()
        .flat_map(|l| &l.unknowns)
        .map(|u| u.index)
        .collect()
}

fn names(md: &ModelDescription) -> Vec<&str> {
    md.model_variables
        .variables
        .iter()
        .map(|v| v.name.as_str())
        .collect()
}

#[test]
fn nothing_removed_is_the_same_description() {
    let md = rotor();
    assert_eq!(md.without_variables(&set(&[])), md);
    assert_eq!(md.without_variables(&set(&["no such variable"])), md);
    assert_eq!(md.without_energy_elements(&set(&["no such element"])), md);
}

#[test]
fn removing_an_element_removes_its_variables_and_renumbers() {
    let md = rotor();
    let reduced = md.without_energy_elements(&set(&["Rotor\\B"]));
    assert_eq!(
        names(&reduced),
        [
            "tau",
            "w",
            "der(w)",
            "J",
            "Rotor.J.P",
            "Rotor.J.activity",
            "Rotor.J.removed",
            "energy.states",
            "energy.residual"
        ]
    );
    let ms = &reduced.model_structure;
    assert_eq!(indices(&ms.outputs), [2, 5, 6, 8, 9]);
    assert_eq!(indices(&ms.derivatives), [3]);
    assert_eq!(
        ms.derivatives.as_ref().unwrap().unknowns[0]
            .dependencies
            .as_deref(),
        Some("1 2")
    );
    assert_eq!(indices(&ms.initial_unknowns), [3, 5, 6, 8, 9]);
    // Every index still points at the same variable as before.
    for (list_before, list_after) in [
        (&md.model_structure.outputs, &ms.outputs),
        (&md.model_structure.initial_unknowns, &ms.initial_unknowns),
    ] {
        let before: Vec<&str> = indices(list_before)
            .iter()
            .map(|&i| md.variable_at(i).unwrap().name.as_str())
            .collect();
        let after: Vec<&str> = indices(list_after)
            .iter()
            .map(|&i| reduced.variable_at(i).unwrap().name.as_str())
            .collect();
        let expected: Vec<&str> = before
            .into_iter()
            .filter(|n| !n.starts_with("Rotor.B."))
            .collect();
        assert_eq!(after, expected);
    }
    assert_eq!(
        reduced
            .variable("der(w)")
            .unwrap()
            .as_real()
            .unwrap()
            .derivative,
        Some(2)
    );
    let energy = reduced.energy().unwrap();
    assert_eq!(
        energy
            .elements
            .iter()
            .map(|e| e.name.as_str())
            .collect::<Vec<_>>(),
        ["Rotor\\J"]
    );
    assert_eq!(energy.removed.as_deref(), Some("Rotor\\B"));
    assert_eq!(energy.ports.len(), 1);
    assert_eq!(reduced.validate(), vec![]);
    // Still reads back from its own XML.
    assert_eq!(
        ModelDescription::from_xml(&reduced.to_xml()).unwrap(),
        reduced
    );

    // Removing the second element too accumulates `removed`; the shaft variables stay for the port.
    let both = reduced.without_energy_elements(&set(&["Rotor\\J"]));
    assert_eq!(
        names(&both),
        ["tau", "w", "der(w)", "energy.states", "energy.residual"]
    );
    assert_eq!(
        both.energy().unwrap().removed.as_deref(),
        Some("Rotor\\B Rotor\\J")
    );
    assert!(both.energy().unwrap().elements.is_empty());
    assert_eq!(both.validate(), vec![]);
}

#[test]
fn removing_a_state_clears_its_derivative_and_the_structure_that_used_it() {
    let md = rotor();
    let reduced = md.without_variables(&set(&["w"]));
    // der(w) is now index 2 and no longer a derivative of anything.
    assert_eq!(reduced.variable_index("der(w)"), Some(2));
    assert_eq!(
        reduced
            .variable("der(w)")
            .unwrap()
            .as_real()
            .unwrap()
            .derivative,
        None
    );
    let ms = &reduced.model_structure;
    assert_eq!(ms.derivatives, None, "an empty Derivatives list is omitted");
    assert_eq!(indices(&ms.outputs), [5, 6, 8, 9, 11, 12]);
    // der(w), now an ordinary calculated local, leaves InitialUnknowns.
    assert_eq!(indices(&ms.initial_unknowns), [5, 6, 8, 9, 11, 12]);
    // The port used w: it goes, and the inertia no longer sits on it.
    let energy = reduced.energy().unwrap();
    assert!(energy.ports.is_empty());
    assert_eq!(energy.elements[0].boundary_port, None);
    assert_eq!(
        energy.elements.len(),
        2,
        "elements whose own variables stay are kept"
    );
    assert_eq!(reduced.validate(), vec![]);
}

#[test]
fn dependencies_are_filtered_with_their_kinds_and_renumbered() {
    let mut md = rotor();
    md.model_structure.derivatives.as_mut().unwrap().unknowns[0].dependencies_kind =
        Some("fixed dependent".into());
    let reduced = md.without_variables(&set(&["tau"]));
    let u = &reduced
        .model_structure
        .derivatives
        .as_ref()
        .unwrap()
        .unknowns[0];
    assert_eq!(u.index, 2);
    assert_eq!(u.dependencies.as_deref(), Some("1"), "w is now index 1");
    assert_eq!(
        u.dependencies_kind.as_deref(),
        Some("dependent"),
        "the kind of the removed dependency went with it"
    );
    // With every dependency removed the list stays present and empty: "depends on none".
    let none = md.without_variables(&set(&["tau", "w"]));
    let ms = &none.model_structure;
    assert_eq!(ms.derivatives, None);
    let mut md = rotor();
    md.model_structure
        .initial_unknowns
        .as_mut()
        .unwrap()
        .unknowns[1]
        .dependencies = Some("1 4".into());
    md.model_structure
        .initial_unknowns
        .as_mut()
        .unwrap()
        .unknowns[1]
        .dependencies_kind = Some("dependent dependent".into());
    let reduced = md.without_variables(&set(&["tau", "J"]));
    let u = reduced
        .model_structure
        .initial_unknowns
        .as_ref()
        .unwrap()
        .unknowns
        .iter()
        .find(|u| reduced.variable_at(u.index).unwrap().name == "Rotor.J.P")
        .unwrap();
    assert_eq!(u.dependencies.as_deref(), Some(""));
    assert_eq!(u.dependencies_kind.as_deref(), Some(""));
}

#[test]
fn removing_energy_variables_directly_drops_the_element_and_records_it() {
    let md = rotor();
    let reduced = md.without_variables(&set(&["Rotor.B.P", "b"]));
    let energy = reduced.energy().unwrap();
    assert_eq!(energy.elements.len(), 1);
    assert_eq!(energy.removed.as_deref(), Some("Rotor\\B"));
    // The parameter list of a kept element loses removed names.
    let reduced = md.without_variables(&set(&["J"]));
    assert_eq!(reduced.energy().unwrap().elements[0].parameters, None);
    assert_eq!(reduced.energy().unwrap().elements.len(), 2);
    // Removing the states counter clears the reference to it.
    let reduced = md.without_variables(&set(&["energy.states"]));
    assert_eq!(reduced.energy().unwrap().states_variable, None);
    assert_eq!(reduced.validate(), vec![]);
}

#[test]
fn other_tools_annotations_survive_set_energy() {
    let mut md = rotor();
    md.vendor_annotations.as_mut().unwrap().tools.insert(
        0,
        Tool {
            name: "Other".into(),
            energy: None,
        },
    );
    let energy = md.energy().unwrap().clone();
    md.set_energy(None);
    assert_eq!(md.vendor_annotations.as_ref().unwrap().tools.len(), 1);
    assert!(md.energy().is_none());
    md.set_energy(Some(energy.clone()));
    assert_eq!(md.energy(), Some(&energy));
    md.set_energy(Some(EnergyAnnotation {
        version: "1".into(),
        ..Default::default()
    }));
    assert_eq!(
        md.vendor_annotations.as_ref().unwrap().tools.len(),
        2,
        "replaced in place, not added"
    );
    let mut bare = rotor();
    bare.set_energy(None);
    assert_eq!(
        bare.vendor_annotations, None,
        "an empty VendorAnnotations is not kept"
    );
}
