//! What every subcommand shares: the error-with-exit-code type, the log levels, the
//! progress bar, value assignments, FMU log forwarding and the run-time options.

use std::io::IsTerminal;

use clap::Args;
use orchestrator::spec::SystemSpec;
use orchestrator::{Isolation, System, Value};

use crate::output;

/// An error with its exit code: what every subcommand returns.
pub struct Failure {
    pub code: u8,
    pub message: String,
}

/// Bad input or usage (exit code 2).
pub fn bad(message: impl Into<String>) -> Failure {
    Failure {
        code: 2,
        message: message.into(),
    }
}

/// A system that could not be built: bad input (exit 2), or a full file system while
/// its FMUs were extracted (exit 3, like any other write that failed).
pub fn load_failure(e: orchestrator::LoadError) -> Failure {
    Failure {
        code: if matches!(e, orchestrator::LoadError::NoSpace { .. }) {
            3
        } else {
            2
        },
        message: e.to_string(),
    }
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl From<output::OutputError> for Failure {
    fn from(e: output::OutputError) -> Self {
        match e {
            output::OutputError::Refused(m) => Failure {
                code: 2,
                message: m,
            },
            output::OutputError::Io(m) => Failure {
                code: 3,
                message: m,
            },
        }
    }
}

/// How much to print.
pub struct Log {
    pub verbose: bool,
    pub quiet: bool,
}

impl Log {
    pub fn warn(&self, m: &str) {
        if !self.quiet {
            eprintln!("warning: {m}");
        }
    }
    pub fn info(&self, m: &str) {
        if !self.quiet {
            eprintln!("{m}");
        }
    }
    /// Load and run warnings: all of them with `-v`; without, all but the unconnected
    /// inputs (which keep their start values by design, and are many in some FMUs).
    pub fn warnings(&self, warnings: &[String]) {
        for w in warnings {
            if self.verbose || !w.contains("is not connected; it keeps its start value") {
                self.warn(w);
            }
        }
    }
}

/// Options of the simulated time shared by `simulate` and `run`.
#[derive(Args)]
pub struct Common {
    /// Start time (s).
    #[arg(long, allow_hyphen_values = true)]
    pub start_time: Option<f64>,
    /// Stop time (s).
    #[arg(long, allow_hyphen_values = true)]
    pub stop_time: Option<f64>,
    /// Communication step (s).
    #[arg(long, allow_hyphen_values = true)]
    pub step: Option<f64>,
    /// Interval between recorded rows (s), a whole multiple of the step.
    #[arg(long, allow_hyphen_values = true)]
    pub output_interval: Option<f64>,
    /// Time every doStep of every unit (summary.json: exact do_step_seconds); by default
    /// every 64th step is timed and scaled.
    #[arg(long)]
    pub profile: bool,
}

/// `NAME=VALUE`.
pub fn parse_assignment(text: &str, what: &str) -> Result<(String, Value), Failure> {
    match text.split_once('=') {
        Some((k, v)) if !k.trim().is_empty() => Ok((k.trim().to_string(), Value::parse(v))),
        _ => Err(bad(format!("{what} '{text}': expected NAME=VALUE"))),
    }
}

/// A progress bar on a terminal (none when quiet or not a terminal).
pub fn progress_bar(log: &Log) -> Option<Box<dyn FnMut(f64, f64) + Send>> {
    if log.quiet || !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = indicatif::ProgressBar::new(1000);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {percent:>3}% t = {msg} s  eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    Some(Box::new(move |t: f64, stop: f64| {
        bar.set_position(((t / stop).clamp(0.0, 1.0) * 1000.0) as u64);
        bar.set_message(format!("{t:.3}"));
        if t >= stop {
            bar.finish_and_clear();
        }
    }))
}

/// With `-v`, the FMUs' log lines.
pub fn forward_logs(system: &System, log: &Log) {
    if log.verbose {
        for (unit, lines) in system.unit_logs() {
            for l in lines {
                eprintln!("[{unit}] {l}");
            }
        }
    }
}

/// Applies `--isolate` (`Some(&[])`: every unit) and `--step-timeout` to the units of `spec`.
pub fn apply_isolation(
    spec: &mut SystemSpec,
    isolate: Option<&[String]>,
    step_timeout: Option<f64>,
) -> Result<(), Failure> {
    match isolate {
        None => {}
        Some([]) => {
            for u in &mut spec.units {
                u.isolation = Isolation::Process;
            }
        }
        Some(names) => {
            for name in names {
                let known: Vec<String> = spec.units.iter().map(|u| u.name.clone()).collect();
                let Some(u) = spec.unit_mut(name) else {
                    return Err(bad(format!(
                        "--isolate={name}: unknown unit{}",
                        orchestrator::names::did_you_mean(&orchestrator::names::nearest(
                            name,
                            known.iter().map(String::as_str)
                        ))
                    )));
                };
                u.isolation = Isolation::Process;
            }
        }
    }
    if let Some(t) = step_timeout {
        if !(t > 0.0 && t.is_finite()) {
            return Err(bad(format!(
                "--step-timeout {t}: expected a positive number of seconds"
            )));
        }
        let mut any = false;
        for u in spec
            .units
            .iter_mut()
            .filter(|u| u.isolation == Isolation::Process)
        {
            u.step_timeout = Some(t);
            any = true;
        }
        if !any {
            return Err(bad(
                "--step-timeout applies to isolated units, and no unit is isolated (add --isolate, or isolation = \"process\" in the system file)",
            ));
        }
    }
    Ok(())
}
