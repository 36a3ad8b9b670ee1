//! Opens an FMU, runs it over its DefaultExperiment with fixed steps and prints every
//! output at the end: `cargo run -p fmu-import --example run -- target/fmus/Dahlquist.fmu`
//! (add `--log` to instantiate with logging on and print what the FMU logged).

use std::path::PathBuf;

use model_description::{Causality, VariableKind};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path: PathBuf = std::env::args_os()
        .nth(1)
        .ok_or("usage: run <file.fmu>")?
        .into();
    let fmu = fmu_import::Fmu::open(&path)?;
    let description = fmu.description();
    let experiment = description.default_experiment.clone().unwrap_or_default();
    let start = experiment.start_time.unwrap_or(0.0);
    let stop = experiment.stop_time.unwrap_or(1.0);
    let step = experiment.step_size.unwrap_or((stop - start) / 100.0);
    let outputs: Vec<(String, u32)> = description
        .model_variables
        .variables
        .iter()
        .filter(|v| {
            v.causality == Some(Causality::Output) && matches!(v.kind, VariableKind::Real(_))
        })
        .map(|v| (v.name.clone(), v.value_reference))
        .collect();
    let vrs: Vec<u32> = outputs.iter().map(|(_, vr)| *vr).collect();

    let logging = std::env::args().nth(2).as_deref() == Some("--log");
    let mut slave = fmu.instantiate("run", logging)?;
    slave.setup_experiment(experiment.tolerance, start, Some(stop))?;
    slave.enter_initialization_mode()?;
    slave.exit_initialization_mode()?;
    let steps = ((stop - start) / step).round() as u64;
    for n in 0..steps {
        slave.do_step(start + n as f64 * step, step, true)?;
    }
    let mut values = vec![0.0; vrs.len()];
    slave.get_real(&vrs, &mut values)?;
    slave.terminate()?;
    println!(
        "{} ({} steps of {step} s to t = {stop} s)",
        description.model_name, steps
    );
    for ((name, _), value) in outputs.iter().zip(&values) {
        println!("  {name} = {value:.17e}");
    }
    for line in slave.log_messages() {
        println!("  log: {line}");
    }
    Ok(())
}
