//! Packages the VehiclePitch FMU from an already built cdylib:
//! `cargo build --release -p vehicle-pitch --features export` then
//! `cargo run -p vehicle-pitch --example package_fmu -- <path/to/libvehicle_pitch.so> <out.fmu>`.
//! (`cargo xtask fmus` does the same for every model once this crate is listed there.)

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let [_, library, out] = args.as_slice() else {
        eprintln!("usage: package_fmu <libvehicle_pitch.so> <out.fmu>");
        std::process::exit(2);
    };
    if let Err(e) =
        fmu_export::package::package::<vehicle_pitch::VehiclePitch>(library.as_ref(), out.as_ref())
    {
        eprintln!("packaging failed: {e}");
        std::process::exit(1);
    }
    println!("wrote {out}");
}
