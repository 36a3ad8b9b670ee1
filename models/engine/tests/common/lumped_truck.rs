//! Lumped stand-in truck for plausibility checks of the driving cycle
//! (`systems/class6-truck/cycle.csv`) with the real Engine and Driver units and a stand-in
//! vehicle: torque converter from the parameters.md §4 table (no turbine inertia),
//! rigid 4-speed gearbox with an output-speed/throttle shift schedule and instant shifts,
//! axle 4.44, driveline efficiency 0.93, 7.5 t point mass with rolling resistance, aero
//! drag and brakes. Used to tune the cycle; the real Drivetrain and VehiclePitch units
//! differ in detail.
//! Shared by `tests/cycle.rs` and `examples/cycle_estimate.rs`.

use driver::physics::DriverSim;
use energy::interp1;
use engine::params::RAD_S_PER_RPM;
use engine::physics::{EngineSim, FUEL_MASS, OMEGA};

const SR: [f64; 11] = [0.0, 0.2, 0.4, 0.6, 0.7, 0.8, 0.85, 0.9, 0.95, 0.98, 0.999];
const TR: [f64; 11] = [
    1.72, 1.58, 1.44, 1.29, 1.21, 1.10, 1.00, 1.00, 0.99, 0.99, 0.99,
];
const FK: [f64; 11] = [
    1.00, 1.01, 1.03, 1.06, 1.10, 1.20, 1.33, 1.55, 2.2, 3.5, 60.0,
];
const RATIOS: [f64; 4] = [3.45, 2.25, 1.41, 1.00];
/// WOT upshift output speeds (rpm) 1->2, 2->3, 3->4 (parameters.md §5).
const UPSHIFT: [f64; 3] = [690.0, 1060.0, 1680.0];

/// Pump and turbine torque (N·m) of the converter at pump/turbine speeds (rad/s).
fn converter(pump: f64, turbine: f64) -> (f64, f64) {
    let n_p = pump / RAD_S_PER_RPM;
    if pump <= 1.0 {
        return (0.0, 0.0);
    }
    let sr = turbine / pump;
    if sr < 1.0 {
        let k = 75.0 * interp1(&SR, &FK, sr.max(0.0));
        let t_p = (n_p / k).powi(2);
        (t_p, interp1(&SR, &TR, sr.max(0.0)) * t_p)
    } else {
        // Overrun: VECTO generic, -40 N·m at SR 1.1 and 1000 rpm, ∝ n².
        let t = -40.0 * ((sr - 1.0) / 0.1) * (n_p / 1000.0).powi(2);
        (t, t)
    }
}

/// What one run of the cycle gives.
#[derive(Debug, Clone)]
pub struct CycleRun {
    /// Peak vehicle speed (m/s) and when (s).
    pub peak: f64,
    /// Time of the peak (s).
    pub t_peak: f64,
    /// Lowest engine speed (rpm) and when (s).
    pub min_rpm: f64,
    /// Time of the lowest engine speed (s).
    pub t_min: f64,
    /// Lowest engine speed after the first second (rpm).
    pub min_rpm_after_1s: f64,
    /// Highest engine speed (rpm).
    pub max_rpm: f64,
    /// Fuel used (kg).
    pub fuel: f64,
    /// Vehicle speed at 100 s (m/s).
    pub final_speed: f64,
    /// (time, new gear) of every shift.
    pub shifts: Vec<(f64, usize)>,
    /// Samples with throttle and brake both > 0.
    pub both_pedals: usize,
}

/// Runs `systems/class6-truck/cycle.csv` for 100 s at 1 ms; prints every 5 s if `verbose`.
pub fn run_cycle(verbose: bool) -> CycleRun {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../systems/class6-truck/cycle.csv"
    );
    let text = std::fs::read_to_string(path).expect("cycle.csv");
    let (mut ts, mut vs) = (Vec::new(), Vec::new());
    for line in text.lines().skip(1) {
        let mut it = line.split(',');
        ts.push(it.next().unwrap().parse::<f64>().unwrap());
        vs.push(it.next().unwrap().parse::<f64>().unwrap());
    }

    // Start in steady idle against the stalled converter, as the orchestrator's
    // initial-value propagation of `load_torque` gives.
    let mut engine = EngineSim::default();
    engine.inputs.load_torque = converter(engine.params.omega_start, 0.0).0;
    engine.initialize().unwrap();
    let mut driver = DriverSim::default();
    driver.initialize().unwrap();

    let (mass, r, axle, eta) = (7500.0 + 4.0 * 13.0 / (0.515 * 0.515), 0.515, 4.44, 0.93);
    let mut v: f64 = 0.0;
    let mut gear = 1usize;
    let dt = 1e-3;
    let (mut peak, mut t_peak, mut max_rpm, mut min_rpm, mut t_min) =
        (0.0f64, 0.0, 0.0f64, f64::INFINITY, 0.0);
    let mut min_rpm_after_1s = f64::INFINITY;
    let mut both_pedals = 0usize;
    let mut shifts = Vec::new();
    for k in 0..100_000 {
        let t = k as f64 * dt;
        driver.inputs.speed_ref = interp1(&ts, &vs, t);
        driver.inputs.speed = v;
        let pedals = driver.pedals();
        if pedals.throttle > 0.0 && pedals.brake > 0.0 {
            both_pedals += 1;
        }
        driver.advance(dt).unwrap();

        let output = v / r * axle; // transmission output speed (rad/s)
        let out_rpm = output / RAD_S_PER_RPM;
        let scale = 0.55 + 0.45 * pedals.throttle;
        if gear < 4 && out_rpm > UPSHIFT[gear - 1] * scale {
            gear += 1;
            shifts.push((t, gear));
        } else if gear > 1 && out_rpm < 0.7 * UPSHIFT[gear - 2] * scale {
            gear -= 1;
            shifts.push((t, gear));
        }
        let turbine = output * RATIOS[gear - 1];
        let omega = engine.state()[OMEGA];
        let (t_pump, t_turb) = converter(omega, turbine);
        engine.inputs.throttle = pedals.throttle;
        engine.inputs.load_torque = t_pump;
        engine.advance(dt).unwrap();

        let drive =
            t_turb * RATIOS[gear - 1] * axle * if t_turb > 0.0 { eta } else { 1.0 / eta } / r;
        let resist = 0.0075 * 7500.0 * 9.81 * (v / 0.1).tanh() + 0.5 * 1.2 * 5.5 * v * v;
        let brake = 97e3 * pedals.brake * (v / 0.05).tanh();
        v = (v + dt * (drive - resist - brake) / mass).max(0.0);

        let rpm = engine.state()[OMEGA] / RAD_S_PER_RPM;
        max_rpm = max_rpm.max(rpm);
        if t > 1.0 {
            min_rpm_after_1s = min_rpm_after_1s.min(rpm);
        }
        if rpm < min_rpm {
            min_rpm = rpm;
            t_min = t;
        }
        if v > peak {
            peak = v;
            t_peak = t;
        }
        if verbose && k % 5000 == 0 {
            println!(
                "t {t:5.1} ref {:5.2} v {v:5.2} m/s gear {gear} rpm {rpm:6.0} thr {:.2} brk {:.2} fuel {:.3} kg",
                driver.inputs.speed_ref,
                pedals.throttle,
                pedals.brake,
                engine.state()[FUEL_MASS]
            );
        }
    }
    CycleRun {
        peak,
        t_peak,
        min_rpm,
        t_min,
        min_rpm_after_1s,
        max_rpm,
        fuel: engine.state()[FUEL_MASS],
        final_speed: v,
        shifts,
        both_pedals,
    }
}
