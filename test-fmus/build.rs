//! Compiles the C fixture FMUs (`c/wide.c`, `c/faulty.c`, `c/feedthrough.c`, all on `c/fmi2.h`; Wide and Feedthrough take their unsupported calls from `c/unsupported.h`) into shared libraries (with the C compiler the `cc` crate
//! finds) into OUT_DIR; `src/lib.rs` embeds them.

use std::path::PathBuf;

fn main() {
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    println!("cargo:rerun-if-changed=c/fmi2.h");
    println!("cargo:rerun-if-changed=c/unsupported.h");
    for name in ["wide", "faulty", "feedthrough"] {
        let source = format!("c/{name}.c");
        println!("cargo:rerun-if-changed={source}");
        let compiler = cc::Build::new()
            .opt_level(2)
            .cargo_metadata(false)
            .get_compiler();
        let status = compiler
            .to_command()
            .args([
                "-shared",
                "-fPIC",
                "-fvisibility=hidden",
                "-Wall",
                "-Wextra",
                "-Werror",
                "-o",
            ])
            .arg(out.join(format!("{name}.so")))
            .arg(&source)
            .status()
            .unwrap_or_else(|e| panic!("cannot run the C compiler: {e}"));
        assert!(status.success(), "compiling {source} failed");
    }
}
