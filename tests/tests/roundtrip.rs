//! Export -> pack -> import -> simulate, checked against analytic answers, plus the C
//! boundary seen from a real host (dlopen, variadic logger): error messages, state
//! serialization, several instances, deterministic packaging.

use fmu_import::{Fmu, ImportError};
use model_description::ModelDescription;

#[test]
fn dahlquist_through_the_importer_matches_the_exact_solution() {
    let fmu = Fmu::open(&crate::common::fmu("Dahlquist")).unwrap();
    let rows = crate::common::simulate(&fmu, &[("k", 0.7), ("x0", 2.0)], &["x"], 5.0, 0.1);
    let worst = rows
        .iter()
        .map(|r| (r[1] - 2.0 * (-0.7 * r[0]).exp()).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-12, "max |x - x0 exp(-k t)| = {worst:e}");
}

#[test]
fn rotor_energy_balance_through_the_importer() {
    let fmu = Fmu::open(&crate::common::fmu("Rotor")).unwrap();
    let rows = crate::common::simulate(
        &fmu,
        &[("torque", 3.0)],
        &[
            "speed",
            "port_energy",
            "B.activity",
            "J.activity",
            "power_residual",
        ],
        4.0,
        0.01,
    );
    let last = rows.last().unwrap();
    let (w, port, dissipated) = (last[1], last[2], last[3]);
    let kinetic = 0.5 * 0.5 * w * w; // default J = 0.5
    assert!(
        (port - kinetic - dissipated).abs() < 1e-6 * port,
        "port {port} kinetic {kinetic} dissipated {dissipated}"
    );
    assert!(last[5].abs() < 1e-9, "power residual {}", last[5]);
    // w(t) = tau/b (1 - exp(-b t / J))
    let exact = 3.0 / 0.1 * (1.0 - (-0.1f64 * 4.0 / 0.5).exp());
    assert!((w - exact).abs() < 1e-9, "{w} vs {exact}");
}

#[test]
fn our_packed_descriptions_parse_back_and_have_no_problems() {
    for path in crate::common::all_fmus() {
        let fmu = Fmu::open(&path).unwrap();
        let problems = fmu.description().validate();
        assert!(problems.is_empty(), "{}: {problems:?}", path.display());
        let xml = std::fs::read_to_string(fmu.dir().join("modelDescription.xml")).unwrap();
        let reparsed = ModelDescription::from_xml(&xml).unwrap();
        assert_eq!(&reparsed, fmu.description());
        assert_eq!(
            reparsed.to_xml(),
            xml,
            "{}: writing the parsed description changes it",
            path.display()
        );
    }
}

#[test]
fn illegal_calls_are_reported_with_the_fmus_message() {
    let fmu = Fmu::open(&crate::common::fmu("Rotor")).unwrap();
    let mut inst = fmu.instantiate("early", false).unwrap();
    let err = inst.do_step(0.0, 0.01, true).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("fmi2DoStep is not allowed in state Instantiated"),
        "{text}"
    );
    assert!(text.contains("expected state StepComplete"), "{text}");
}

#[test]
fn unknown_value_reference_and_wrong_time_are_errors_with_numbers() {
    let fmu = Fmu::open(&crate::common::fmu("Rotor")).unwrap();
    let mut inst = crate::common::start(&fmu, "vr", &[]);
    let mut out = [0.0];
    let err = inst.get_real(&[999], &mut out).unwrap_err().to_string();
    assert!(err.contains("unknown value reference 999"), "{err}");
    let mut inst = crate::common::start(&fmu, "time", &[]);
    let err = inst.do_step(0.5, 0.01, true).unwrap_err().to_string();
    assert!(err.contains("expected currentCommunicationPoint = 0.00000000000000000e0 but was 5.00000000000000000e-1"), "{err}");
}

#[test]
fn ill_posed_removal_is_rejected_at_initialization_with_element_names() {
    let fmu = Fmu::open(&crate::common::fmu("Rotor")).unwrap();
    let mut inst = fmu.instantiate("bad", false).unwrap();
    let vrs = fmu.resolve(&["J.removed", "B.removed"]).unwrap();
    inst.set_boolean(&vrs, &[true, true]).unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    let err = inst.exit_initialization_mode().unwrap_err();
    assert!(matches!(err, ImportError::Call { .. }), "{err:?}");
    let text = err.to_string();
    assert!(
        text.contains("Rotor\\J") && text.contains("Rotor\\B"),
        "{text}"
    );
}

#[test]
fn serialize_deserialize_continue_is_bit_identical() {
    let fmu = Fmu::open(&crate::common::fmu("Rotor")).unwrap();
    let torque = fmu.value_reference("torque").unwrap();
    let speed = fmu.value_reference("speed").unwrap();
    let mut a = crate::common::start(&fmu, "a", &[("torque", 1.0)]);
    let h = 0.01;
    for k in 0..50 {
        a.do_step(k as f64 * h, h, false).unwrap();
    }
    let state = a.get_state().unwrap();
    let bytes = a.serialize_state(&state).unwrap();
    // A second instance, restored from the bytes, continues exactly like the first.
    let mut b = crate::common::start(&fmu, "b", &[]);
    let restored = b.deserialize_state(&bytes).unwrap();
    b.set_state(&restored).unwrap();
    for k in 50..200 {
        let t = k as f64 * h;
        let u = (t * 3.0).sin();
        a.set_real(&[torque], &[u]).unwrap();
        b.set_real(&[torque], &[u]).unwrap();
        a.do_step(t, h, false).unwrap();
        b.do_step(t, h, false).unwrap();
    }
    let (mut wa, mut wb) = ([0.0], [0.0]);
    a.get_real(&[speed], &mut wa).unwrap();
    b.get_real(&[speed], &mut wb).unwrap();
    assert_eq!(wa[0].to_bits(), wb[0].to_bits());
    // Rewinding the first instance to the saved state reproduces the same future.
    a.set_state(&state).unwrap();
    let mut replay = crate::common::start(&fmu, "replay", &[]);
    let s2 = replay.deserialize_state(&bytes).unwrap();
    replay.set_state(&s2).unwrap();
    for k in 50..60 {
        a.do_step(k as f64 * h, h, false).unwrap();
        replay.do_step(k as f64 * h, h, false).unwrap();
    }
    a.get_real(&[speed], &mut wa).unwrap();
    replay.get_real(&[speed], &mut wb).unwrap();
    assert_eq!(wa[0].to_bits(), wb[0].to_bits());
}

#[test]
fn several_instances_in_one_process_are_independent() {
    let fmu = Fmu::open(&crate::common::fmu("Dahlquist")).unwrap();
    let x = fmu.value_reference("x").unwrap();
    let mut fast = crate::common::start(&fmu, "fast", &[("k", 3.0)]);
    let mut slow = crate::common::start(&fmu, "slow", &[("k", 0.5)]);
    for n in 0..10 {
        fast.do_step(n as f64 * 0.1, 0.1, true).unwrap();
        slow.do_step(n as f64 * 0.1, 0.1, true).unwrap();
    }
    let (mut a, mut b) = ([0.0], [0.0]);
    fast.get_real(&[x], &mut a).unwrap();
    slow.get_real(&[x], &mut b).unwrap();
    assert!((a[0] - (-3.0f64).exp()).abs() < 1e-12);
    assert!((b[0] - (-0.5f64).exp()).abs() < 1e-12);
}

#[test]
fn packaging_is_deterministic() {
    let fmu = Fmu::open(&crate::common::fmu("Rotor")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let (one, two) = (dir.path().join("one.fmu"), dir.path().join("two.fmu"));
    fmu_export::package::package::<rotor::Fmu>(fmu.library_path(), &one).unwrap();
    fmu_export::package::package::<rotor::Fmu>(fmu.library_path(), &two).unwrap();
    assert_eq!(std::fs::read(&one).unwrap(), std::fs::read(&two).unwrap());
    // And it is the same FMU as the one `cargo xtask fmus` wrote.
    assert_eq!(
        std::fs::read(&one).unwrap(),
        std::fs::read(crate::common::fmu("Rotor")).unwrap()
    );
}

#[test]
fn only_fmi2_symbols_are_exported() {
    for path in crate::common::all_fmus() {
        let fmu = Fmu::open(&path).unwrap();
        let out = std::process::Command::new("nm")
            .args(["-D", "--defined-only"])
            .arg(fmu.library_path())
            .output()
            .unwrap();
        assert!(out.status.success());
        let symbols: Vec<String> = String::from_utf8_lossy(&out.stdout)
            .lines()
            .filter_map(|l| l.split_whitespace().nth(2).map(str::to_string))
            .collect();
        let mut expected: Vec<String> = fmu_export::fmi2_sys::COSIMULATION_SYMBOLS
            .iter()
            .map(|s| s.to_string())
            .collect();
        let mut found = symbols.clone();
        expected.sort();
        found.sort();
        assert_eq!(found, expected, "{}", path.display());
    }
}

#[test]
fn resources_uri_reaches_the_model_and_baked_parameters_apply() {
    // A copy of the Rotor FMU with a baked-parameter file: J.removed = true (massless).
    let fmu = Fmu::open(&crate::common::fmu("Rotor")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("RotorMassless.fmu");
    let mut contents =
        fmu_export::package::FmuContents::for_model::<rotor::Fmu>(fmu.library_path()).unwrap();
    contents.resources.insert(
        fmu_export::glue::BAKED_PARAMETERS_FILE.into(),
        format!(
            "# test\nguid = {}\nJ.removed = true\n",
            contents.description.guid
        )
        .into_bytes(),
    );
    contents.write(&copy).unwrap();
    let massless = Fmu::open(&copy).unwrap();
    let rows = crate::common::simulate(&massless, &[("torque", 2.0)], &["speed"], 0.1, 0.01);
    assert_eq!(rows[1][1], 20.0, "w = tau / b once J is removed");

    // A malformed baked file is refused at instantiation with file and line.
    let bad = dir.path().join("Bad.fmu");
    contents.resources.insert(
        fmu_export::glue::BAKED_PARAMETERS_FILE.into(),
        b"J.removed = maybe\n".to_vec(),
    );
    contents.write(&bad).unwrap();
    let err = Fmu::open(&bad)
        .unwrap()
        .instantiate("bad", false)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("proper-baked.txt:1") && err.contains("expects true or false"),
        "{err}"
    );
}

#[test]
fn every_fmu_continues_bit_identically_from_a_serialized_state() {
    use model_description::{Causality, VariableKind};
    for path in crate::common::all_fmus() {
        let fmu = Fmu::open(&path).unwrap();
        let md = fmu.description();
        let h = md
            .default_experiment
            .as_ref()
            .and_then(|d| d.step_size)
            .unwrap_or(1e-3);
        let reals: Vec<u32> = md
            .model_variables
            .variables
            .iter()
            .filter(|v| matches!(v.kind, VariableKind::Real(_)))
            .filter(|v| matches!(v.causality, Some(Causality::Output | Causality::Local)))
            .map(|v| v.value_reference)
            .collect();
        let mut a = crate::common::start(&fmu, "a", &[]);
        for k in 0..100 {
            a.do_step(k as f64 * h, h, false).unwrap();
        }
        let bytes = {
            let s = a.get_state().unwrap();
            a.serialize_state(&s).unwrap()
        };
        let mut b = crate::common::start(&fmu, "b", &[]);
        let s = b.deserialize_state(&bytes).unwrap();
        b.set_state(&s).unwrap();
        for k in 100..300 {
            a.do_step(k as f64 * h, h, false).unwrap();
            b.do_step(k as f64 * h, h, false).unwrap();
        }
        let (mut va, mut vb) = (vec![0.0; reals.len()], vec![0.0; reals.len()]);
        a.get_real(&reals, &mut va).unwrap();
        b.get_real(&reals, &mut vb).unwrap();
        for (i, (x, y)) in va.iter().zip(&vb).enumerate() {
            assert_eq!(
                x.to_bits(),
                y.to_bits(),
                "{}: value reference {} differs: {x} vs {y}",
                path.display(),
                reals[i]
            );
        }
    }
}
