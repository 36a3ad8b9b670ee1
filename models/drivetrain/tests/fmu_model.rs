//! The unit through the `FmuModel` trait, as the export glue drives it.

use drivetrain::elements::{ELEMENTS, N_ELEMENTS, PAPER_REDUCED_SET, REMOVED_VARS, idx};
use drivetrain::{Fmu as Drivetrain, outputs};
use fmu_export::{Declarations, FmuModel, InstanceContext, ModelError, by_name};
use model_description::PortInput;

fn ctx() -> InstanceContext {
    InstanceContext {
        instance_name: "drivetrain".into(),
        resource_dir: None,
    }
}

#[test]
fn energy_annotation_lists_27_elements_and_two_flow_input_ports() {
    let a = Drivetrain::energy().unwrap();
    assert_eq!(a.elements.len(), N_ELEMENTS);
    assert_eq!(a.states_variable.as_deref(), Some("n_states"));
    assert_eq!(a.power_residual_variable.as_deref(), Some("power_residual"));
    for (e, spec) in a.elements.iter().zip(ELEMENTS.iter()) {
        assert_eq!(e.name, spec.name);
        assert_eq!(
            e.remove_parameter.as_deref(),
            Some(REMOVED_VARS[ELEMENTS.iter().position(|s| s == spec).unwrap()])
        );
    }
    let pump = a.ports.iter().find(|p| p.name == "pump").unwrap();
    assert_eq!(
        (
            pump.effort.as_str(),
            pump.flow.as_str(),
            pump.input,
            pump.power_into_unit
        ),
        ("pump_torque", "engine_speed", PortInput::Flow, Some(true))
    );
    let wheel = a.ports.iter().find(|p| p.name == "wheel").unwrap();
    assert_eq!(
        (
            wheel.effort.as_str(),
            wheel.flow.as_str(),
            wheel.input,
            wheel.power_into_unit
        ),
        ("drive_torque", "wheel_speed", PortInput::Flow, Some(false))
    );
    // declare() runs (no panics).
    let mut d = Declarations::<Drivetrain>::default();
    Drivetrain::declare(&mut d);
}

#[test]
fn removal_through_the_declared_boolean_setters_reformulates_at_exit_initialization() {
    let mut m = Drivetrain::instantiate(&ctx()).unwrap();
    for &i in &PAPER_REDUCED_SET {
        by_name::set(&mut m, REMOVED_VARS[i], 1.0).unwrap();
        assert_eq!(by_name::get(&m, REMOVED_VARS[i]), Some(1.0));
        assert!(m.removed.contains(i));
    }
    m.model.inputs.engine_speed = 200.0;
    m.model.inputs.wheel_speed = 5.0;
    m.model.inputs.throttle = 0.5;
    m.exit_initialization(0.0).unwrap();
    assert_eq!(by_name::get(&m, "n_states"), Some(0.0));
    for k in 0..100 {
        m.do_step(k as f64 * 1e-3, 1e-3).unwrap();
    }
    let o = outputs(&m);
    assert!(o.drive_torque > 1000.0 && o.pump_torque > 100.0, "{o:?}");
    for &i in &PAPER_REDUCED_SET {
        assert_eq!(m.sim().unwrap().meters[i].power, 0.0);
    }
    // A communication step that is not a multiple of the internal step is refused.
    let err = m.do_step(0.1, 1.5e-4).unwrap_err();
    assert!(err.message().contains("integer multiple"), "{err}");
}

#[test]
fn ill_posed_removal_is_an_error_at_exit_initialization() {
    let mut m = Drivetrain::instantiate(&ctx()).unwrap();
    by_name::set(&mut m, REMOVED_VARS[idx::C_AXLE_OUT], 1.0).unwrap();
    let Err(ModelError::Error(msg)) = m.exit_initialization(0.0) else {
        panic!("accepted")
    };
    assert!(
        msg.contains("Drivetrain\\Prop_Diff\\C_axle_out")
            && msg.contains("Drivetrain\\Prop_Diff\\I_axle"),
        "{msg}"
    );
    let mut m = Drivetrain::instantiate(&ctx()).unwrap();
    m.integrator_code = 7;
    assert!(
        m.exit_initialization(0.0)
            .unwrap_err()
            .message()
            .contains("integrator")
    );
}

#[test]
fn model_description_declares_every_element_variable_with_allowed_units() {
    let md = fmu_export::describe::<Drivetrain>();
    assert_eq!(
        md.co_simulation
            .as_ref()
            .map(|c| c.model_identifier.as_str()),
        Some("Drivetrain")
    );
    let vars = &md.model_variables.variables;
    let names: Vec<&str> = vars.iter().map(|v| v.name.as_str()).collect();
    for required in [
        "engine_speed",
        "wheel_speed",
        "throttle",
        "pump_torque",
        "drive_torque",
        "gear",
        "shifting",
        "turbine_speed",
        "output_speed",
        "n_states",
        "power_residual",
        "integrator",
        "internal_step",
    ] {
        assert!(names.contains(&required), "{required} missing");
    }
    for e in ELEMENTS.iter() {
        for n in [e.power_var(), e.activity_var(), e.removed_var()] {
            assert!(names.contains(&n.as_str()), "{n} missing");
        }
    }
    let mut seen = std::collections::HashSet::new();
    for n in &names {
        assert!(seen.insert(*n), "duplicate variable {n}");
    }
    let xml = format!("{md:?}");
    for v in vars {
        let dbg = format!("{v:?}");
        if let Some(i) = dbg.find("unit: Some(\"") {
            let rest = &dbg[i + 12..];
            let unit = &rest[..rest.find('"').unwrap()];
            assert!(
                fmu_export::is_known_unit(unit),
                "{}: unit {unit} not allowed",
                v.name
            );
        }
    }
    assert!(
        md.energy().is_some_and(|e| e.elements.len() == N_ELEMENTS),
        "{}",
        xml.len()
    );
}

/// Packages the cdylib built with `--features export` next to this test binary into
/// `<target>/fmus/Drivetrain.fmu` (for `fmpy validate`/`simulate`).
#[test]
#[ignore]
fn package_fmu_from_the_built_library() {
    let exe = std::env::current_exe().unwrap();
    let profile_dir = exe.parent().unwrap().parent().unwrap();
    let library = profile_dir.join("libdrivetrain.so");
    assert!(
        library.exists(),
        "build first: cargo build -p drivetrain --features export ({})",
        library.display()
    );
    let out = profile_dir
        .parent()
        .unwrap()
        .join("fmus")
        .join("Drivetrain.fmu");
    std::fs::create_dir_all(out.parent().unwrap()).unwrap();
    fmu_export::package::package::<Drivetrain>(&library, &out).unwrap();
    println!("{}", out.display());
}

/// Each output variable's getter computes only its own value (the glue reads every
/// output after each step); each must read what `outputs` gives, through a launch with
/// shifts (so the blend and the blended ratio are not constant).
#[test]
fn every_output_variable_reads_what_outputs_gives() {
    let mut m = Drivetrain::instantiate(&ctx()).unwrap();
    m.model.inputs.engine_speed = 200.0;
    m.model.inputs.throttle = 1.0;
    m.exit_initialization(0.0).unwrap();
    let mut blends = 0;
    for k in 0..6000 {
        let t = k as f64 * 1e-3;
        m.model.inputs.wheel_speed = 2.0 + 8.0 * t;
        m.do_step(t, 1e-3).unwrap();
        let o = outputs(&m);
        let expected = [
            ("pump_torque", o.pump_torque),
            ("drive_torque", o.drive_torque),
            ("shifting", o.shifting),
            ("turbine_speed", o.turbine_speed),
            ("output_speed", o.output_speed),
            ("turbine_torque", o.turbine_torque),
            ("gear_ratio", o.gear_ratio),
            ("stored_energy", o.stored_energy),
        ];
        for (name, value) in expected {
            assert_eq!(by_name::get(&m, name), Some(value), "{name} at t = {t}");
        }
        blends += usize::from(o.shifting > 0.0);
    }
    assert!(blends > 0, "no shift blended in the launch");
}
