//! The master's side of an isolated unit allocates nothing per step: a counting global
//! allocator (this test binary only) sees zero allocations over 1000 steps of set 2
//! inputs, fmi2DoStep and get 3 outputs, after a first step.

use orchestrator::Unit;

#[path = "../../tests/support/count_alloc.rs"]
mod count_alloc;

#[global_allocator]
static GLOBAL: count_alloc::Counting = count_alloc::Counting;

#[test]
fn stepping_an_isolated_unit_allocates_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = dir.path().join("Wide.fmu");
    test_fmus::write_wide(&fmu).unwrap();
    let mut unit = isolation::IsolatedUnit::spawn(
        &isolation::HostCommand::new(env!("CARGO_BIN_EXE_proper-unit-host")),
        &fmu,
        "Wide",
        &isolation::Options::default(),
    )
    .unwrap();
    unit.setup_experiment(0.0, None, None).unwrap();
    unit.enter_initialization().unwrap();
    unit.exit_initialization().unwrap();
    let (vrs_in, vrs_out, mut inputs, mut out, mut n) =
        ([0, 1], [2, 3, 4], [0.0; 2], [0.0; 3], [0]);
    let mut step = |k: u32| {
        let t = f64::from(k) * 1e-3;
        inputs = [t, -t];
        unit.set_real(&vrs_in, &inputs).unwrap();
        unit.do_step(t, 1e-3).unwrap();
        unit.get_real(&vrs_out, &mut out).unwrap();
        unit.get_integer(&[2], &mut n).unwrap();
    };
    step(0);
    step(1);
    let before = count_alloc::allocations();
    for k in 2..1002 {
        step(k);
    }
    let allocations = count_alloc::allocations() - before;
    assert_eq!(allocations, 0, "allocations in 1000 isolated steps");
    assert_eq!(n[0], 1002, "steps taken");
    assert_eq!(out[0], 1001.0 * 1e-3, "y = u");
}
