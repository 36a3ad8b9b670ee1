//! Library usage example: reduce a system at a MORA threshold and print the summary.
//!
//! `cargo run --release -p reducer --example mora -- systems/class6-truck/system.toml 99.22 target/mora`

use std::path::PathBuf;

use reducer::ranking::Threshold;
use reducer::{ReduceOptions, RunSettings};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [system, keep, out] = args.as_slice() else {
        eprintln!("usage: mora SYSTEM.toml KEEP_PERCENT OUT_DIR");
        std::process::exit(2);
    };
    let options = ReduceOptions {
        threshold: Some(Threshold::new(keep.parse()?)?),
        remove: Vec::new(),
        targets: Vec::new(),
        window: None,
        settings: RunSettings::default(),
        step_search: true,
        step_tolerance: 0.05,
        timing_rounds: 2,
        expected_kept: Vec::new(),
        tune: None,
        preserve_dissipation: false,
        keep_loaded: false,
    };
    let scenario = reducer::Scenario::load(&PathBuf::from(system))?;
    let report = reducer::reduce(&scenario, &options, &PathBuf::from(out))?;
    println!("elements {} -> {}", report.elements.0, report.elements.1);
    for t in &report.timing {
        println!("{}: speed-up {:.2}x", t.setup, t.speedup);
    }
    Ok(())
}
