//! The unit through the `FmuModel` trait: instantiate, structural switches through the
//! declared `<var>.removed` setters, exit_initialization, do_step; the model
//! description it declares; serialized state.

use fmu_export::{FmuModel, InstanceContext, by_name};
use model_description::VariableKind;
use vehicle_pitch::elements::*;
use vehicle_pitch::{Fmu as VehiclePitch, outputs};

fn remove(m: &mut VehiclePitch, k: usize) {
    by_name::set(m, &ELEMENTS[k].removed_var(), 1.0).unwrap();
}

fn instance() -> VehiclePitch {
    VehiclePitch::instantiate(&InstanceContext {
        instance_name: "vp".into(),
        resource_dir: None,
    })
    .unwrap()
}

fn paper_removed() -> Vec<usize> {
    let mut ids = vec![BODY_MY, BODY_J];
    for i in 0..2 {
        ids.extend([
            axle(i, AXLE_MY),
            axle(i, AXLE_C_SUSP),
            axle(i, AXLE_B_SUSP),
            tire(i, TIRE_C_TIRE),
            tire(i, TIRE_B_TIRE),
            tire(i, TIRE_B_BEARING),
        ]);
    }
    ids
}

#[test]
fn paper_reduced_set_through_the_trait_runs_with_eight_states() {
    let mut m = instance();
    for k in paper_removed() {
        remove(&mut m, k);
    }
    m.exit_initialization(0.0).unwrap();
    // Forward speed, both wheel speeds, the distance, both transient slips, and the wheel
    // angle of each kept brake (stiction).
    assert_eq!(m.sim().unwrap().n_states(), 8);
    let mut t = 0.0;
    m.model.inputs.drive_torque = 12_000.0;
    for _ in 0..5000 {
        m.do_step(t, 1e-3).unwrap();
        t += 1e-3;
    }
    let v = outputs(&m).speed;
    assert!(v > 5.0 && v.is_finite(), "{v}");
    for k in paper_removed() {
        assert_eq!(
            m.sim().unwrap().meters[k].activity,
            0.0,
            "{}",
            ELEMENTS[k].name
        );
    }
    assert!(m.sim().unwrap().meters[BODY_MX].activity > 0.0);
    // A communication step that is not a multiple of the internal one is an error, not a panic.
    assert!(
        m.do_step(t, 1.5e-3)
            .unwrap_err()
            .message()
            .contains("integer multiple")
    );
}

#[test]
fn ill_posed_sets_are_rejected_at_exit_initialization_with_names() {
    let mut m = instance();
    for k in [BODY_MX, axle(0, AXLE_MX), axle(1, AXLE_MX)] {
        remove(&mut m, k);
    }
    let err = m.exit_initialization(0.0).unwrap_err();
    let msg = err.message();
    assert!(
        msg.contains("VehiclePitch\\body\\Mx")
            && msg.contains("VehiclePitch\\axle_rear\\Mx")
            && msg.contains("longitudinal"),
        "{msg}"
    );

    let mut m = instance();
    for k in [
        BODY_J,
        axle(0, AXLE_MX),
        axle(1, AXLE_MX),
        tire(0, TIRE_JWHEEL),
        tire(1, TIRE_JWHEEL),
    ] {
        remove(&mut m, k);
    }
    // Pitch loses all its inertia while the springs stay: first-order, held by the
    // suspension dampers (the layer solves the pitch rate from their balance).
    m.exit_initialization(0.0).unwrap();
    assert!(!m.sim().unwrap().layout.massless.is_empty());
    m.do_step(0.0, 1e-3).unwrap();

    let mut m = instance();
    for k in [axle(0, AXLE_MY), axle(0, AXLE_B_SUSP), tire(0, TIRE_B_TIRE)] {
        remove(&mut m, k);
    }
    let msg = m
        .exit_initialization(0.0)
        .unwrap_err()
        .message()
        .to_string();
    assert!(
        msg.contains("VehiclePitch\\axle_front\\My")
            && msg.contains("VehiclePitch\\tire_front\\B_tire"),
        "{msg}"
    );

    let mut m = instance();
    m.model.par.m_body = -1.0;
    assert!(
        m.exit_initialization(0.0)
            .unwrap_err()
            .message()
            .contains("m_body")
    );
    let mut m = instance();
    m.internal_step = 0.05;
    let msg = m
        .exit_initialization(0.0)
        .unwrap_err()
        .message()
        .to_string();
    assert!(
        msg.contains("stability region") && msg.contains("use internal_step <="),
        "{msg}"
    );
    let mut m = instance();
    m.integrator_code = 7;
    assert!(
        m.exit_initialization(0.0)
            .unwrap_err()
            .message()
            .contains("integrator")
    );
}

#[test]
fn declared_variables_units_and_energy_annotation() {
    let md = fmu_export::describe::<VehiclePitch>();
    let vars = &md.model_variables.variables;
    let mut names: Vec<&str> = vars.iter().map(|v| v.name.as_str()).collect();
    for e in ELEMENTS {
        for n in [e.power_var(), e.activity_var(), e.removed_var()] {
            assert!(names.contains(&n.as_str()), "{n} not declared");
        }
        let removed = vars.iter().find(|v| v.name == e.removed_var()).unwrap();
        assert!(
            matches!(removed.kind, VariableKind::Boolean(_)),
            "{}",
            e.removed_var()
        );
    }
    for n in [
        "drive_torque",
        "brake",
        "slope",
        "wheel_speed",
        "speed",
        "acceleration",
        "pitch",
        "position",
        "normal_load_front",
        "normal_load_rear",
        "n_states",
        "power_residual",
        "integrator",
        "internal_step",
        "front_wheel_speed",
    ] {
        assert!(names.contains(&n), "{n}");
    }
    for v in vars {
        if let VariableKind::Real(r) = &v.kind
            && let Some(u) = &r.attributes.unit
        {
            assert!(fmu_export::is_known_unit(u), "{}: unit {u}", v.name);
        }
    }
    let count = names.len();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), count, "duplicate variable names");
    let energy = <VehiclePitch as FmuModel>::energy().unwrap();
    assert_eq!(energy.elements.len(), 26);
    assert_eq!(energy.ports.len(), 1);
    assert_eq!(energy.ports[0].effort, "drive_torque");
    assert_eq!(energy.ports[0].flow, "wheel_speed");
    assert_eq!(energy.states_variable.as_deref(), Some("n_states"));
}

#[test]
fn serialized_state_continues_bit_identically() {
    let mut a = instance();
    a.integrator_code = 1;
    a.exit_initialization(0.0).unwrap();
    a.model.inputs.drive_torque = 15_000.0;
    let mut t = 0.0;
    for _ in 0..3000 {
        a.do_step(t, 1e-3).unwrap();
        t += 1e-3;
    }
    let bytes = postcard::to_allocvec(&a).unwrap();
    let mut b: VehiclePitch = postcard::from_bytes(&bytes).unwrap();
    a.model.inputs.brake = 0.4;
    b.model.inputs.brake = 0.4;
    a.model.inputs.drive_torque = 0.0;
    b.model.inputs.drive_torque = 0.0;
    for _ in 0..2000 {
        a.do_step(t, 1e-3).unwrap();
        b.do_step(t, 1e-3).unwrap();
        t += 1e-3;
    }
    assert_eq!(a.sim, b.sim);
}

/// Each output variable's getter computes only its own value (the glue reads every
/// output after each step); each must read what `outputs` gives, driving and braking.
#[test]
fn every_output_variable_reads_what_outputs_gives() {
    let mut m = instance();
    m.exit_initialization(0.0).unwrap();
    let mut driving = None;
    for k in 0..4000 {
        let t = k as f64 * 1e-3;
        (m.model.inputs.drive_torque, m.model.inputs.brake) =
            if t < 2.0 { (15_000.0, 0.0) } else { (0.0, 0.6) };
        m.do_step(t, 1e-3).unwrap();
        let o = outputs(&m);
        let expected = [
            ("wheel_speed", o.wheel_speed[1]),
            ("speed", o.speed),
            ("acceleration", o.acceleration),
            ("pitch", o.pitch),
            ("position", o.position),
            ("normal_load_front", o.normal_load[0]),
            ("normal_load_rear", o.normal_load[1]),
            ("front_wheel_speed", o.wheel_speed[0]),
            ("traction_front", o.traction[0]),
            ("traction_rear", o.traction[1]),
            ("gravity.P", o.gravity_power),
        ];
        for (name, value) in expected {
            assert_eq!(by_name::get(&m, name), Some(value), "{name} at t = {t}");
        }
        if k == 1999 {
            driving = Some(o);
        }
    }
    // Not a trivial comparison of zeros: driven, the truck moves, squats and pushes.
    let o = driving.unwrap();
    assert!(
        o.speed > 1.0 && o.pitch != 0.0 && o.traction[1] > 0.0,
        "{o:?}"
    );
}
