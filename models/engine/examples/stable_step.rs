//! Measures the largest stable internal step (README "Internal solver"): idle -> full
//! throttle -> part throttle -> idle, with and without a torque-converter-like load (n/75)^2,
//! Euler and RK4, communication step = internal step. Run: `cargo run -p engine --example stable_step`.
use energy::Integrator;
use engine::params::RAD_S_PER_RPM;
use engine::physics::*;

fn scenario(method: Integrator, h: f64, tc: bool) -> (f64, f64, f64) {
    let mut s = EngineSim::default();
    s.integrator = method;
    s.internal_step = h;
    s.initialize().unwrap();
    let n = (25.0 / h).round() as usize;
    let mut max_dev: f64 = 0.0;
    let mut idle_dev: f64 = 0.0;
    for k in 0..n {
        let t = k as f64 * h;
        let rpm = s.state()[OMEGA] / RAD_S_PER_RPM;
        s.inputs.load_torque = if tc {
            (rpm.max(0.0) / 75.0).powi(2)
        } else {
            0.0
        };
        s.inputs.throttle = if (2.0..8.0).contains(&t) {
            1.0
        } else if (12.0..14.0).contains(&t) {
            0.4
        } else {
            0.0
        };
        if s.advance(h).is_err() {
            return (f64::NAN, f64::NAN, f64::NAN);
        }
        if t > 22.0 {
            idle_dev = idle_dev.max((s.state()[OMEGA] / RAD_S_PER_RPM - 700.0).abs());
        }
        if t > 7.0 && t < 8.0 {
            max_dev = max_dev
                .max((s.state()[OMEGA] / RAD_S_PER_RPM - if tc { 1986.0 } else { 2850.0 }).abs());
        }
    }
    (idle_dev, s.state()[FUEL_MASS], max_dev)
}

fn main() {
    for method in [Integrator::Euler, Integrator::Rk4] {
        for tc in [true, false] {
            for h in [1e-3, 1e-2, 2e-2, 3e-2, 4e-2, 5e-2, 1e-1, 2e-1] {
                let (rpm, fuel, dev) = scenario(method, h, tc);
                println!(
                    "{method:?} tc {tc} h {h:e}: |rpm-700| in 22..25 s {rpm:.3}, fuel {fuel:.6} kg, |rpm-target| in 7..8 s {dev:.2}"
                );
            }
        }
    }
}
