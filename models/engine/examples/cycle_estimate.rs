//! Rough plausibility estimate of the truck cycle with the real Engine and Driver units
//! and the lumped stand-in of `tests/common/lumped_truck.rs`.
//! Run: `cargo run -p engine --example cycle_estimate`.

#[path = "../tests/common/lumped_truck.rs"]
mod lumped_truck;

fn main() {
    let run = lumped_truck::run_cycle(true);
    println!(
        "peak {:.2} m/s = {:.1} mph at t = {:.1} s; final {:.3} m/s",
        run.peak,
        run.peak / 0.44704,
        run.t_peak,
        run.final_speed
    );
    println!(
        "engine speed {:.0} (t = {:.2} s)..{:.0} rpm; fuel {:.3} kg",
        run.min_rpm, run.t_min, run.max_rpm, run.fuel
    );
    println!(
        "after 1 s: engine speed >= {:.0} rpm; samples with both pedals: {}",
        run.min_rpm_after_1s, run.both_pedals
    );
    println!("shifts (t, new gear): {:.1?}", run.shifts);
}
