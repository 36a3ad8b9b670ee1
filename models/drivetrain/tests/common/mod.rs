//! Shared helpers of the drivetrain integration tests.
//! Test harness: constant engine speed on the pump side, a 1-DOF vehicle on the wheel side.
#![allow(dead_code)]

use drivetrain::elements::ELEMENTS;
use drivetrain::params::RPM;
use drivetrain::physics::Sim;
use energy::{Integrator, RemovalSet};

/// Vehicle mass (kg), rolling radius (m), spin inertia of all wheels (kg·m²).
pub const MASS: f64 = 7500.0;
pub const RADIUS: f64 = 0.515;
pub const J_WHEELS: f64 = 52.0;
pub const COMM_STEP: f64 = 1e-3;

/// Inertia of the vehicle reflected to the wheel (kg·m²).
pub fn vehicle_inertia() -> f64 {
    MASS * RADIUS * RADIUS + J_WHEELS
}

/// Road load at the wheel (N·m): rolling resistance (smooth at standstill) + aero drag.
pub fn road_torque(wheel_speed: f64) -> f64 {
    let v = wheel_speed * RADIUS;
    RADIUS * (MASS * 9.81 * 0.0075 * (v / 0.05).tanh() + 0.5 * 1.2 * 5.5 * v * v.abs())
}

/// A simulation ready to initialize.
pub fn sim(removed: &[usize], integrator: Integrator, internal_step: f64) -> Sim {
    let mut s = Sim::new();
    let mut r = RemovalSet::NONE;
    for &i in removed {
        r.set(i, true);
    }
    s.removed = r;
    s.integrator = integrator;
    s.internal_step = internal_step;
    s
}

/// Records of a WOT run.
#[derive(Debug, Default, Clone)]
pub struct Run {
    pub t: Vec<f64>,
    pub wheel_speed: Vec<f64>,
    pub gear: Vec<i32>,
    pub drive_torque: Vec<f64>,
    pub pump_torque: Vec<f64>,
    /// Energy drawn from the vehicle side integrated by the test: ∫ drive·ω_w dt.
    pub final_sim: Option<Sim>,
}

/// Runs a WOT launch from standstill with the engine held at `engine_rpm` for `duration` s.
/// The vehicle is stepped explicitly with the drive torque of the previous step.
pub fn wot_run(mut s: Sim, engine_rpm: f64, duration: f64) -> Result<Run, String> {
    s.inputs.engine_speed = engine_rpm * RPM;
    s.inputs.wheel_speed = 0.0;
    s.inputs.throttle = 1.0;
    s.initialize(0.0)?;
    let mut run = Run::default();
    let mut w = 0.0;
    let n = (duration / COMM_STEP).round() as usize;
    for k in 0..n {
        s.inputs.wheel_speed = w;
        s.step(COMM_STEP)?;
        let t = (k + 1) as f64 * COMM_STEP;
        let acc = (s.out.drive_torque - road_torque(w)) / vehicle_inertia();
        w += COMM_STEP * acc;
        run.t.push(t);
        run.wheel_speed.push(w);
        run.gear.push(s.shift.gear);
        run.drive_torque.push(s.out.drive_torque);
        run.pump_torque.push(s.out.pump_torque);
    }
    run.final_sim = Some(s);
    Ok(run)
}

/// Holds both inputs constant and runs until `duration`.
pub fn hold(
    mut s: Sim,
    engine_speed: f64,
    wheel_speed: f64,
    throttle: f64,
    duration: f64,
) -> Result<Sim, String> {
    s.inputs.engine_speed = engine_speed;
    s.inputs.wheel_speed = wheel_speed;
    s.inputs.throttle = throttle;
    s.initialize(0.0)?;
    let n = (duration / COMM_STEP).round() as usize;
    for _ in 0..n {
        s.step(COMM_STEP)?;
    }
    Ok(s)
}

/// Names of the elements in a list.
pub fn names(list: &[usize]) -> Vec<&'static str> {
    list.iter().map(|&i| ELEMENTS[i].name).collect()
}
