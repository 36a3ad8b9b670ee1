//! The driver against a simple longitudinal truck (known plant), plus analytic checks of
//! the anti-windup dynamics and the pedal rules.

use driver::params::DriverParams;
use driver::physics::{DriverSim, Pedals};
use energy::Integrator;

/// A 7.5 t truck on a flat road: 20 kN at full throttle, 90 kN at full brake, rolling
/// resistance and aero drag; the brake cannot push the truck backwards.
struct Truck {
    speed: f64,
}

impl Truck {
    fn step(&mut self, pedals: Pedals, dt: f64) {
        let mass = 7500.0;
        let resist = 550.0 + 3.3 * self.speed * self.speed;
        let brake = 90e3 * pedals.brake;
        let accel = (20e3 * pedals.throttle - resist - brake) / mass;
        self.speed = (self.speed + accel * dt).max(0.0);
    }
}

fn driver(params: DriverParams) -> DriverSim {
    let mut d = DriverSim::new(params);
    d.initialize().unwrap();
    d
}

/// Closed loop for `duration` at 10 ms; returns (time, reference, speed, pedals) samples.
fn closed_loop(
    d: &mut DriverSim,
    duration: f64,
    reference: impl Fn(f64) -> f64,
) -> Vec<(f64, f64, f64, Pedals)> {
    let dt = 1e-2;
    let mut truck = Truck { speed: 0.0 };
    let mut log = Vec::new();
    for k in 0..(duration / dt).round() as usize {
        let t = k as f64 * dt;
        d.inputs.speed_ref = reference(t);
        d.inputs.speed = truck.speed;
        let pedals = d.pedals();
        log.push((t, d.inputs.speed_ref, truck.speed, pedals));
        d.advance(dt).unwrap();
        truck.step(pedals, dt);
    }
    log
}

fn ramp_profile(t: f64) -> f64 {
    // 0 until 1 s, +1 m/s² to 20 m/s, hold to 35 s, −1 m/s² to a stop, hold.
    match t {
        t if t < 1.0 => 0.0,
        t if t < 21.0 => t - 1.0,
        t if t < 35.0 => 20.0,
        t if t < 55.0 => 20.0 - (t - 35.0),
        _ => 0.0,
    }
}

#[test]
fn tracks_a_ramp_up_a_hold_and_a_ramp_down_to_a_stop() {
    let mut d = driver(DriverParams::default());
    let log = closed_loop(&mut d, 65.0, ramp_profile);
    let worst = |from: f64, to: f64| {
        log.iter()
            .filter(|s| s.0 >= from && s.0 < to)
            .map(|s| (s.1 - s.2).abs())
            .fold(0.0, f64::max)
    };
    let up = worst(4.0, 21.0);
    let hold = worst(30.0, 35.0);
    let down = worst(38.0, 55.0);
    println!("ramp tracking error: up {up:.3} m/s, hold {hold:.4} m/s, down {down:.3} m/s");
    assert!(up < 0.3, "ramp-up error {up} m/s");
    assert!(hold < 0.05, "hold error {hold} m/s");
    assert!(down < 0.3, "ramp-down error {down} m/s");
    let last = log.last().unwrap();
    assert_eq!(last.2, 0.0, "truck did not stop");
    assert!(
        last.3.holding && last.3.brake == 0.3 && last.3.throttle == 0.0,
        "{:?}",
        last.3
    );
}

fn step_overshoot(tracking_time: f64) -> f64 {
    let mut d = driver(DriverParams {
        tracking_time,
        ..DriverParams::default()
    });
    let log = closed_loop(&mut d, 40.0, |t| if t < 1.0 { 0.0 } else { 20.0 });
    log.iter()
        .map(|s| s.2 - 20.0)
        .fold(f64::NEG_INFINITY, f64::max)
}

#[test]
fn anti_windup_limits_the_overshoot_after_a_long_saturation() {
    // A 20 m/s step keeps the throttle saturated for ~10 s.
    let with = step_overshoot(0.5);
    let without = step_overshoot(1e9);
    println!(
        "overshoot after a 20 m/s step: {with:.3} m/s with anti-windup, {without:.3} m/s without"
    );
    assert!(with < 0.3, "overshoot with anti-windup {with} m/s");
    assert!(
        without > 3.0 * with.max(0.1),
        "without anti-windup only {without} m/s"
    );
}

#[test]
fn throttle_and_brake_are_never_both_pressed() {
    // Randomized inputs and tunings (LCG, fixed seed for reproducibility).
    let mut seed: u64 = 0x5eed_1234_abcd_0001;
    let mut uniform = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut d = driver(DriverParams::default());
    let mut both_zero = 0;
    for k in 0..20_000 {
        if k % 500 == 0 {
            d.params = DriverParams {
                proportional_band: 0.1 + 3.0 * uniform(),
                integral_time: 0.2 + 10.0 * uniform(),
                tracking_time: 0.05 + 2.0 * uniform(),
                dead_band: 0.3 * uniform(),
                brake_gain: 0.1 + 2.0 * uniform(),
                hold_brake: uniform(),
                hold_speed: 0.2 * uniform(),
            };
        }
        d.inputs.speed_ref = if uniform() < 0.2 {
            0.0
        } else {
            30.0 * uniform()
        };
        d.inputs.speed = if uniform() < 0.2 {
            0.2 * uniform()
        } else {
            30.0 * uniform()
        };
        d.advance(1e-2).unwrap();
        let p = d.pedals();
        assert!(
            (0.0..=1.0).contains(&p.throttle) && (0.0..=1.0).contains(&p.brake),
            "{p:?} at sample {k}"
        );
        assert!(
            p.throttle == 0.0 || p.brake == 0.0,
            "both pedals at sample {k}: {p:?}"
        );
        if p.throttle == 0.0 && p.brake == 0.0 {
            both_zero += 1;
        }
    }
    // The dead band is really there (some samples land in it), but not everywhere.
    assert!(
        both_zero > 0 && both_zero < 10_000,
        "{both_zero} samples with neither pedal"
    );
}

#[test]
fn holds_the_brake_at_standstill_with_zero_reference() {
    let mut d = driver(DriverParams::default());
    for speed in [0.0, 0.05, 0.099] {
        d.inputs.speed_ref = 0.0;
        d.inputs.speed = speed;
        d.advance(1e-2).unwrap();
        let p = d.pedals();
        assert!(
            p.holding && p.brake == 0.3 && p.throttle == 0.0,
            "speed {speed}: {p:?}"
        );
    }
    // Rolling at zero reference: the PI brakes (harder than the hold for 0.5 m/s).
    d.inputs.speed = 0.5;
    let p = d.pedals();
    assert!(!p.holding && p.brake > 0.0 && p.throttle == 0.0, "{p:?}");
    // Reference released: throttle, brake off.
    d.inputs.speed_ref = 0.5;
    d.inputs.speed = 0.0;
    let p = d.pedals();
    assert!(!p.holding && p.throttle > 0.0 && p.brake == 0.0, "{p:?}");
}

#[test]
fn hold_bleeds_the_integral_so_the_launch_starts_clean() {
    let mut d = driver(DriverParams::default());
    d.inputs.speed_ref = 0.0;
    d.inputs.speed = 0.5; // rolling at zero reference winds the integral negative (unsaturated)
    for _ in 0..300 {
        d.advance(1e-2).unwrap();
    }
    assert!(d.integral() < -1.0);
    d.inputs.speed = 0.0;
    for _ in 0..500 {
        d.advance(1e-2).unwrap();
    }
    assert!(
        d.integral().abs() < 1e-4,
        "integral {} after 5 s of hold",
        d.integral()
    );
    // Launch: pure P action on the fresh error.
    d.inputs.speed_ref = 0.5;
    let expected = (0.5 - 0.02) / 0.98;
    assert!(
        (d.pedals().throttle - expected).abs() < 1e-4,
        "{:?}",
        d.pedals()
    );
}

/// Saturated case with constant inputs: e = 5 m/s gives u_raw = 5 + s/4 > 1 throughout,
/// so ds/dt = e + (T_i·band/T_t)(1 − u_raw) = −27 − 2s, s(t) = −13.5(1 − e^(−2t)).
fn saturated_error(method: Integrator, h: f64) -> f64 {
    let mut d = DriverSim::new(DriverParams::default());
    d.integrator = method;
    d.internal_step = h;
    d.initialize().unwrap();
    d.inputs.speed_ref = 5.0;
    d.inputs.speed = 0.0;
    d.advance(1.0).unwrap();
    (d.integral() - (-13.5 * (1.0 - (-2.0f64).exp()))).abs()
}

#[test]
fn euler_and_rk4_converge_to_the_analytic_anti_windup_solution() {
    let e1 = saturated_error(Integrator::Euler, 0.05);
    let e2 = saturated_error(Integrator::Euler, 0.025);
    let r1 = saturated_error(Integrator::Rk4, 0.05);
    let r2 = saturated_error(Integrator::Rk4, 0.025);
    println!("Euler {e1:.3e} -> {e2:.3e}, RK4 {r1:.3e} -> {r2:.3e}");
    assert!(
        (e1 / e2 - 2.0).abs() < 0.2,
        "Euler order: ratio {}",
        e1 / e2
    );
    assert!((r1 / r2 - 16.0).abs() < 2.0, "RK4 order: ratio {}", r1 / r2);
    assert!(r2 < 1e-6);
    // Unsaturated with constant error the integral is exactly linear: both exact.
    for method in [Integrator::Euler, Integrator::Rk4] {
        let mut d = DriverSim::new(DriverParams::default());
        d.integrator = method;
        d.initialize().unwrap();
        d.inputs.speed_ref = 0.5;
        d.inputs.speed = 0.2;
        d.advance(2.0).unwrap();
        assert!(
            (d.integral() - 0.6).abs() < 1e-12,
            "{method:?}: {}",
            d.integral()
        );
    }
}

#[test]
fn clone_and_serialized_state_continue_bit_identically() {
    let mut d = driver(DriverParams::default());
    let _ = closed_loop(&mut d, 10.0, ramp_profile);
    let mut copy = d.clone();
    let mut restored: DriverSim = postcard::from_bytes(&postcard::to_stdvec(&d).unwrap()).unwrap();
    for one in [&mut d, &mut copy, &mut restored] {
        one.inputs.speed_ref = 12.0;
        one.inputs.speed = 9.0;
        for _ in 0..100 {
            one.advance(1e-2).unwrap();
        }
    }
    assert_eq!(d.integral().to_bits(), copy.integral().to_bits());
    assert_eq!(d.integral().to_bits(), restored.integral().to_bits());
}

#[test]
fn bad_parameters_and_inputs_are_rejected_with_names() {
    let mut d = DriverSim::new(DriverParams {
        proportional_band: 0.0,
        ..DriverParams::default()
    });
    assert!(d.initialize().unwrap_err().contains("proportional_band"));
    let mut d = driver(DriverParams::default());
    d.params.dead_band = 0.7; // tunable: checked at the next step
    assert!(d.advance(1e-2).unwrap_err().contains("dead_band"));
    let mut d = driver(DriverParams::default());
    d.inputs.speed = f64::NAN;
    assert!(d.advance(1e-2).unwrap_err().contains("speed"));
    let p = d.pedals();
    assert!(
        p.throttle == 0.0 && p.brake == 0.0,
        "NaN speed must not press a pedal: {p:?}"
    );
}
