//! Scratch exploration of the engine's steady states and transients (prints numbers).
use engine::params::RAD_S_PER_RPM;
use engine::physics::*;

fn run(sim: &mut EngineSim, t_end: f64, dt: f64, mut f: impl FnMut(f64, &mut EngineSim)) {
    let n = (t_end / dt).round() as usize;
    for k in 0..n {
        f(k as f64 * dt, sim);
        sim.advance(dt).unwrap();
    }
}

fn main() {
    // idle
    let mut s = EngineSim::default();
    s.initialize().unwrap();
    s.params.omega_start = 1500.0 * RAD_S_PER_RPM;
    s.initialize().unwrap();
    let mut min = 1e9f64;
    run(&mut s, 10.0, 1e-2, |_, s| min = min.min(s.state()[OMEGA]));
    println!(
        "idle from 1500: rpm {} min {} fuel {} g/s",
        s.state()[OMEGA] / RAD_S_PER_RPM,
        min / RAD_S_PER_RPM,
        s.current().fuel_rate * 1e3
    );
    // no-load full throttle
    let mut s = EngineSim::default();
    s.initialize().unwrap();
    s.inputs.throttle = 1.0;
    let mut max = 0f64;
    run(&mut s, 10.0, 1e-2, |t, s| {
        max = max.max(s.state()[OMEGA]);
        if (t * 100.0).round() as i64 % 50 == 0 {
            println!(
                "  t {t:.1} rpm {:.0} boost {:.0} q {:.2e}",
                s.state()[OMEGA] / RAD_S_PER_RPM,
                s.state()[BOOST],
                s.state()[FUEL]
            );
        }
    });
    println!(
        "WOT no load: rpm {} max {}",
        s.state()[OMEGA] / RAD_S_PER_RPM,
        max / RAD_S_PER_RPM
    );
    // dyno 1500
    let mut s = EngineSim::default();
    s.params.omega_start = 1300.0 * RAD_S_PER_RPM;
    s.inputs.throttle = 1.0;
    s.initialize().unwrap();
    let w0 = 1500.0 * RAD_S_PER_RPM;
    run(&mut s, 20.0, 1e-2, |_, s| {
        s.inputs.load_torque = 732.0 + 20.0 * (s.state()[OMEGA] - w0)
    });
    let ev = s.current();
    let w = s.state()[OMEGA];
    println!(
        "dyno: rpm {} torque {} bsfc {} g/kWh boost {}",
        w / RAD_S_PER_RPM,
        ev.brake_torque,
        ev.fuel_rate / (ev.brake_torque * w) * 3.6e9,
        s.state()[BOOST]
    );
    // idle with TC-like load, then throttle blips
    let mut s = EngineSim::default();
    s.initialize().unwrap();
    let k = 75.0;
    run(&mut s, 30.0, 1e-3, |t, s| {
        let rpm = s.state()[OMEGA] / RAD_S_PER_RPM;
        s.inputs.load_torque = (rpm / k).powi(2);
        s.inputs.throttle = if (5.0..10.0).contains(&t) { 1.0 } else { 0.0 };
        if (t * 1000.0).round() as i64 % 500 == 0 {
            println!(
                "  t {t:.1} rpm {rpm:.0} boost {:.0} q {:.2e} idle {:.1} load {:.1}",
                s.state()[BOOST],
                s.state()[FUEL],
                s.state()[IDLE],
                s.inputs.load_torque
            );
        }
    });
}
