//! Builds the C shim that receives the FMU's C-variadic logger calls (stable Rust cannot
//! define a variadic function) and forwards the formatted text to Rust.

fn main() {
    println!("cargo:rerun-if-changed=src/logger_shim.c");
    cc::Build::new()
        .file("src/logger_shim.c")
        .warnings(true)
        .extra_warnings(true)
        .compile("proper_logger_shim");
}
