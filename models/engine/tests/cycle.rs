//! The driving cycle with the real Engine and Driver and a lumped stand-in for the
//! drivetrain and vehicle (`tests/common/lumped_truck.rs`): guards the Engine/Driver
//! behaviour on the cycle against the plausibility bounds of issue 4. The full check with
//! the real Drivetrain and VehiclePitch units is the system run (`proper run`).

#[test]
fn cycle_with_a_lumped_truck_meets_the_plausibility_bounds() {
    let run = crate::common::lumped_truck::run_cycle(false);
    println!("{run:.2?}");
    let mph = run.peak / 0.44704;
    assert!((55.0..70.0).contains(&mph), "peak {mph} mph");
    assert!(
        (40.0..60.0).contains(&run.t_peak),
        "peak at {} s",
        run.t_peak
    );
    assert!((0.3..0.9).contains(&run.fuel), "fuel {} kg", run.fuel);
    assert!(
        run.final_speed < 0.1,
        "not stopped: {} m/s",
        run.final_speed
    );
    // Started in steady idle against the stalled converter: no dip at all.
    assert!(
        run.min_rpm > 650.0,
        "engine at {} rpm at t = {} s",
        run.min_rpm,
        run.t_min
    );
    assert!(
        run.min_rpm_after_1s > 650.0,
        "engine sagged to {} rpm",
        run.min_rpm_after_1s
    );
    assert!(
        run.max_rpm < 2850.0,
        "engine beyond high idle: {} rpm",
        run.max_rpm
    );
    assert_eq!(run.both_pedals, 0);
    // Upshifts 1->2->3->4 during the first acceleration, 4 again after the 30 mph phase,
    // down to 1 at the end.
    let first: Vec<usize> = run
        .shifts
        .iter()
        .filter(|s| s.0 < 50.0)
        .map(|s| s.1)
        .collect();
    assert_eq!(first, [2, 3, 4], "shifts {:?}", run.shifts);
    assert!(
        run.shifts
            .iter()
            .any(|s| (50.0..70.0).contains(&s.0) && s.1 == 3),
        "no 4->3: {:?}",
        run.shifts
    );
    assert!(
        run.shifts
            .iter()
            .any(|s| (60.0..81.0).contains(&s.0) && s.1 == 4),
        "no 3->4: {:?}",
        run.shifts
    );
    assert_eq!(
        run.shifts.last().map(|s| s.1),
        Some(1),
        "shifts {:?}",
        run.shifts
    );
}
