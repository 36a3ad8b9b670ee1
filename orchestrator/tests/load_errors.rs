//! Every load-time check, with the message it gives.

use crate::common::*;

const BASE: &str = r#"
[experiment]
stop_time = 1.0
step = 0.1
[[units]]
name = "A"
fmu = "inertia"
[[units]]
name = "B"
fmu = "spring"
[[units]]
name = "G"
fmu = "gain"
"#;

fn with(extra: &str) -> String {
    format!("{BASE}{extra}")
}

#[test]
fn unknown_unit_and_variable_suggest_nearest_names() {
    let m = problems(&with(
        "[[connections]]\nfrom = \"Bb.torque\"\nto = \"A.torque\"\n",
    ));
    assert!(
        m.contains("connection Bb.torque -> A.torque: unknown unit 'Bb' (did you mean 'B'?)"),
        "{m}"
    );
    let m = problems(&with(
        "[[connections]]\nfrom = \"B.torqe\"\nto = \"A.torque\"\n",
    ));
    assert!(
        m.contains("unit 'B' has no variable 'torqe' (did you mean 'torque'?)"),
        "{m}"
    );
    let m = problems(&with(
        "[[connections]]\nfrom = \"Btorque\"\nto = \"A.torque\"\n",
    ));
    assert!(
        m.contains("'Btorque' is not of the form Unit.variable"),
        "{m}"
    );
}

#[test]
fn output_to_output_and_input_as_source_are_rejected() {
    let m = problems(&with(
        "[[connections]]\nfrom = \"B.torque\"\nto = \"A.speed\"\n",
    ));
    assert!(m.contains("A.speed is an output, not an input"), "{m}");
    let m = problems(&with(
        "[[connections]]\nfrom = \"A.torque\"\nto = \"G.u\"\n",
    ));
    assert!(m.contains("A.torque is an input, not an output"), "{m}");
}

#[test]
fn an_input_driven_twice_is_rejected() {
    let m = problems(&with(
        "[[connections]]\nfrom = \"B.torque\"\nto = \"A.torque\"\n[[connections]]\nfrom = \"G.y\"\nto = \"A.torque\"\nscale = 1.0\n",
    ));
    assert!(m.contains("input A.torque is driven twice: by connection B.torque -> A.torque and by connection G.y -> A.torque"), "{m}");
    // A bond drives its inputs too.
    let m = problems(&with(
        "[[bonds]]\nname = \"s\"\na = \"A.shaft\"\nb = \"B.shaft\"\n[[connections]]\nfrom = \"G.y\"\nto = \"B.speed_in\"\nscale = 1.0\n",
    ));
    assert!(m.contains("input B.speed_in is driven twice: by connection G.y -> B.speed_in and by bond 's' (flow)"), "{m}");
}

#[test]
fn unit_mismatch_needs_a_scale() {
    let m = problems(&with(
        "[[connections]]\nfrom = \"A.speed\"\nto = \"A.torque\"\n",
    ));
    assert!(m.contains("unit mismatch, A.speed is in 'rad/s' but A.torque is in 'N.m'; add `scale = <factor>` to convert"), "{m}");
    assert!(
        build(&with(
            "[[connections]]\nfrom = \"A.speed\"\nto = \"A.torque\"\nscale = 2.0\n"
        ))
        .is_ok()
    );
    // Undeclared units (the gain's) are not checked.
    assert!(build(&with("[[connections]]\nfrom = \"A.speed\"\nto = \"G.u\"\n")).is_ok());
}

#[test]
fn bond_causality_must_have_exactly_one_flow_supplier() {
    let two_inertias = BASE.replace("fmu = \"spring\"", "fmu = \"inertia\"");
    let m = problems(&format!(
        "{two_inertias}[[bonds]]\nname = \"s\"\na = \"A.shaft\"\nb = \"B.shaft\"\n"
    ));
    assert!(
        m.contains(
            "bond 's': exactly one side must supply the flow, but both sides take the effort"
        ),
        "{m}"
    );
    let m = problems(&with(
        "[[bonds]]\nname = \"s\"\na = \"A.shaf\"\nb = \"B.shaft\"\n",
    ));
    assert!(
        m.contains("unit 'A' has no power port 'shaf' (did you mean 'shaft'?)"),
        "{m}"
    );
    let m = problems(&with(
        "[[bonds]]\nname = \"s\"\na = \"A.shaft\"\nb = \"G.shaft\"\n",
    ));
    assert!(m.contains("unit 'G' has no power port 'shaft' (the unit declares no power ports; spell the port out"), "{m}");
    // Spelled out with the wrong causality: G.u is an input, so it cannot be the effort output.
    let m = problems(&with(
        "[[bonds]]\nname = \"s\"\na = \"A.shaft\"\nb = { unit = \"G\", effort = \"u\", flow = \"y\", input = \"flow\" }\n",
    ));
    assert!(
        m.contains("bond 's': G.y must be a Real input for this causality (it is a Real output)"),
        "{m}"
    );
    assert!(m.contains("G.u must be a Real output"), "{m}");
    // Spelled out correctly it loads.
    let ok = with(
        "[[bonds]]\nname = \"s\"\na = \"A.shaft\"\nb = { unit = \"B\", effort = \"torque\", flow = \"speed_in\", input = \"flow\" }\n",
    );
    assert!(build(&ok).is_ok());
}

#[test]
fn unconnected_inputs_warn_with_their_start_value() {
    let sys = build(BASE).unwrap();
    let w = sys.warnings().join("\n");
    assert!(
        w.contains("input A.torque is not connected; it keeps its start value 0"),
        "{w}"
    );
    assert!(w.contains("input G.u is not connected"), "{w}");
}

#[test]
fn bad_experiment_names_and_values() {
    let m = problems(&BASE.replace("stop_time = 1.0", "stop_time = -1.0"));
    assert!(
        m.contains("stop_time (-1) must be greater than start_time (0)"),
        "{m}"
    );
    let m = problems(&BASE.replace("step = 0.1", "step = 0.0"));
    assert!(
        m.contains("step must be positive and finite (got 0)"),
        "{m}"
    );
    let m = problems(&BASE.replace("stop_time = 1.0", "stop_tme = 1.0"));
    assert!(m.contains("unknown field `stop_tme`"), "{m}");
    let m = problems(&with("[[units]]\nname = \"A\"\nfmu = \"gain\"\n"));
    assert!(m.contains("name 'A' is used twice"), "{m}");
    let m = problems(&with("[[units]]\nname = \"X.Y\"\nfmu = \"gain\"\n"));
    assert!(
        m.contains("unit name 'X.Y' must be non-empty and contain no '.'"),
        "{m}"
    );
    let m = problems(&with("[[units]]\nname = \"Z\"\nfmu = \"nothing\"\n"));
    assert!(
        m.contains("unit 'Z': cannot load") && m.contains("no such test unit 'nothing'"),
        "{m}"
    );
    let m = problems(&with(
        "[[tables]]\nname = \"T\"\nfile = \"/nonexistent/x.csv\"\n",
    ));
    assert!(m.contains("table 'T' (/nonexistent/x.csv)"), "{m}");
    let m = problems(&BASE.replace(
        "name = \"G\"\nfmu = \"gain\"",
        "name = \"G\"\nfmu = \"gain\"\nparameters = { kk = 1.0 }",
    ));
    assert!(
        m.contains("unit 'G' parameters: unit 'G' has no variable 'kk' (did you mean 'k'?)"),
        "{m}"
    );
    let m = problems(&with("[outputs_of_interest]\nvariables = [\"A.sped\"]\n"));
    assert!(
        m.contains("outputs_of_interest: unit 'A' has no variable 'sped' (did you mean 'speed'?)"),
        "{m}"
    );
    let m = problems(&with("[record]\nvariables = [\"Q.*\"]\n"));
    assert!(
        m.contains("record: pattern 'Q.*' matches no variable"),
        "{m}"
    );
    let vs = "[experiment.variable_step]\nmin_step = 1e-4\nmax_step = 1e-2\n";
    let m = problems(&format!(
        "{}[[units]]\nname = \"F\"\nfmu = \"fixedstep\"\n",
        BASE.replace("step = 0.1\n", &format!("step = 0.1\n{vs}"))
    ));
    assert!(
        m.contains("unit 'F' cannot change its communication step"),
        "{m}"
    );
    let m = problems(&BASE.replace(
        "step = 0.1\n",
        "step = 0.1\n[experiment.variable_step]\nmin_step = 1e-2\nmax_step = 1e-3\n",
    ));
    assert!(
        m.contains("need 0 < min_step <= max_step (got min_step = 0.01, max_step = 0.001)"),
        "{m}"
    );
    // Several problems are listed together.
    let m = problems(&with(
        "[[connections]]\nfrom = \"Bb.torque\"\nto = \"Aa.torque\"\n",
    ));
    assert!(m.contains("2 problems:"), "{m}");
}

/// Regression: the unit-mismatch advice for a bond said to add `scale`, which bonds reject.
#[test]
fn a_bond_with_mismatched_units_is_not_told_to_scale() {
    // B's effort is its energy (J) where A takes a torque (N.m).
    let text = two_inertias("gauss-seidel", 1e-3, 1.0).replace(
        "b = \"B.shaft\"",
        "b = { unit = \"B\", effort = \"energy\", flow = \"speed_in\", input = \"flow\" }",
    );
    let e = problems(&text);
    assert!(
        e.contains("unit mismatch, B.energy is in 'J' but A.torque is in 'N.m'"),
        "{e}"
    );
    assert!(e.contains("a bond cannot scale"), "{e}");
    assert!(!e.contains("add `scale"), "{e}");
}

/// Issue 11: a misspelt key in an inline bond side gave serde's "data did not match any
/// variant of untagged enum BondSideSpec", naming neither the key nor the expected ones.
#[test]
fn a_misspelt_key_in_an_inline_bond_side_is_named_with_the_expected_keys() {
    let side_a = "{ unit = \"A\", effort = \"torque\", flow = \"speed\", input = \"effort\" }";
    let m = problems(&with(&format!(
        "[[bonds]]\nname = \"shaft\"\na = {side_a}\nb = {{ unit = \"B\", efort = \"torque\", flow = \"speed\", input = \"flow\" }}\n"
    )));
    assert!(!m.contains("untagged enum"), "{m}");
    assert!(
        m.contains("unknown field `efort`")
            && m.contains("`unit`, `effort`, `flow`, `input`, `power_into_unit`"),
        "{m}"
    );
    assert!(
        m.contains("line 17"),
        "the message points at the bond side: {m}"
    );
    let m = problems(&with(&format!(
        "[[bonds]]\nname = \"shaft\"\na = {side_a}\nb = {{ unit = \"B\", effort = \"torque\", input = \"flow\" }}\n"
    )));
    assert!(m.contains("missing field `flow`"), "{m}");
    let m = problems(&with(&format!(
        "[[bonds]]\nname = \"shaft\"\na = {side_a}\nb = 3\n"
    )));
    assert!(
        m.contains(
            "invalid type: integer `3`, expected \"Unit.port\" or an inline table { unit, effort, flow, input }"
        ),
        "{m}"
    );
}
