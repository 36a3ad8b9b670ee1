//! `proper simulate`: one FMU, fmpy-style. Defaults from its DefaultExperiment; inputs
//! from a CSV whose columns are the FMU's inputs, each read as its declared type and
//! interpolated as its variability says (FMI 2.0 2.2.7: a discrete, Integer or Boolean
//! input holds its value between rows; a continuous Real one is linear unless
//! `--interpolation step`). Results stream to `--out` with a units sidecar.

use std::path::{Path, PathBuf};

use clap::Args;
use model_description::{Causality, ModelDescription, Variability, VariableKind};
use orchestrator::spec::{ConnectionSpec, OneOrMany, SystemSpec, TableSpec, UnitSpec};
use orchestrator::{
    FmuLoader, Interpolation, RunError, RunOptions, RunStatus, System, UnitLoader, VarType,
};

use crate::common::{
    Common, Failure, Log, bad, forward_logs, load_failure, parse_assignment, progress_bar,
};
use crate::interrupt::EXIT_INTERRUPTED;
use crate::output;
use crate::run_files::RunFiles;

/// `proper simulate`.
#[derive(Args)]
pub struct SimulateArgs {
    /// The FMU.
    pub fmu: PathBuf,
    #[command(flatten)]
    pub common: Common,
    /// Start or parameter value `name=value` (repeatable).
    #[arg(long = "start", value_name = "NAME=VALUE", allow_hyphen_values = true)]
    pub start: Vec<String>,
    /// CSV with a `time` column and one column per FMU input (Real, Integer, Enumeration or
    /// Boolean).
    #[arg(long)]
    pub input: Option<PathBuf>,
    /// Interpolation of continuous Real inputs between rows: linear (default) or step.
    /// Discrete, Integer and Boolean inputs always hold their value (step).
    #[arg(long)]
    pub interpolation: Option<Interpolation>,
    /// Glob patterns of variables to record (default: all outputs).
    #[arg(long = "record", value_name = "PATTERN")]
    pub record: Vec<String>,
    /// Output CSV file.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing output file.
    #[arg(long)]
    pub force: bool,
    /// Run the FMU in a process of its own: a crash, exit() or hang in it then fails the
    /// simulation (exit 1, results up to the last step written) instead of ending proper.
    #[arg(long)]
    pub isolate: bool,
    /// With --isolate: seconds any one call into the FMU may take; one that takes longer
    /// is killed and the simulation fails (default: no limit).
    #[arg(long, value_name = "SECONDS")]
    pub step_timeout: Option<f64>,
}

/// The output interval when none is given, as fmpy 0.3.32 chooses it for a co-simulation
/// FMU: the step (`--step`, else the DefaultExperiment's stepSize), doubled until the run
/// has at most 1000 intervals; without a step, a round interval giving 500 to 1000 rows
/// (fmpy's `auto_interval`), which is then also the step.
pub(crate) fn default_interval(span: f64, step: Option<f64>) -> f64 {
    if !(span > 0.0 && span.is_finite()) {
        return span / 500.0; // refused by the experiment check
    }
    match step {
        Some(h) if h > 0.0 && h.is_finite() => {
            let mut d = h;
            while span / d > 1000.0 {
                d *= 2.0;
            }
            d
        }
        Some(h) => h,
        None => {
            let mut d = 10f64.powf(span.log10().round() - 3.0);
            let n = span / d;
            if n >= 2500.0 {
                d *= 5.0;
            } else if n >= 2000.0 {
                d *= 4.0;
            } else if n >= 1000.0 {
                d *= 2.0;
            } else if n <= 200.0 {
                d /= 5.0;
            } else if n <= 250.0 {
                d /= 4.0;
            } else if n <= 500.0 {
                d /= 2.0;
            }
            d
        }
    }
}

/// How a CSV column drives the FMU input of the same name.
fn input_kind(
    md: &ModelDescription,
    fmu: &Path,
    column: &str,
    continuous: Interpolation,
) -> Result<(VarType, Interpolation), String> {
    let inputs: Vec<&str> = md
        .model_variables
        .variables
        .iter()
        .filter(|v| v.causality == Some(Causality::Input))
        .map(|v| v.name.as_str())
        .collect();
    let Some(v) = md
        .model_variables
        .variables
        .iter()
        .find(|v| v.name == column && v.causality == Some(Causality::Input))
    else {
        return Err(format!(
            "column '{column}' is not an input of {}{} (its inputs: {})",
            fmu.display(),
            orchestrator::names::did_you_mean(&orchestrator::names::nearest(
                column,
                inputs.iter().copied()
            )),
            if inputs.is_empty() {
                "none".to_string()
            } else {
                inputs.join(", ")
            }
        ));
    };
    let continuous_var =
        v.variability.unwrap_or(Variability::Continuous) == Variability::Continuous;
    Ok(match &v.kind {
        VariableKind::Real(_) if continuous_var => (VarType::Real, continuous),
        VariableKind::Real(_) => (VarType::Real, Interpolation::Step),
        VariableKind::Integer(_) | VariableKind::Enumeration(_) => {
            (VarType::Integer, Interpolation::Step)
        }
        VariableKind::Boolean(_) => (VarType::Boolean, Interpolation::Step),
        VariableKind::String(_) => {
            return Err(format!(
                "column '{column}' would drive input '{column}', a String; a CSV can drive Real, Integer and Boolean inputs only"
            ));
        }
    })
}

/// FMUs through `fmu-import`; the input table as read with its columns' types.
struct Loader {
    fmus: FmuLoader,
    table: Option<orchestrator::TableUnit>,
}

impl UnitLoader for Loader {
    fn load(
        &mut self,
        spec: &UnitSpec,
        path: &Path,
    ) -> Result<Box<dyn orchestrator::Unit>, orchestrator::UnitError> {
        self.fmus.load(spec, path)
    }
    fn load_table(
        &mut self,
        spec: &TableSpec,
        path: &Path,
        kind: &orchestrator::ColumnKind<'_>,
    ) -> Result<orchestrator::TableUnit, orchestrator::TableError> {
        match self.table.take() {
            Some(t) => Ok(t),
            None => orchestrator::TableUnit::read_typed(&spec.name, path, kind),
        }
    }
    fn finish(&mut self) {
        self.fmus.finish();
    }
}

pub fn simulate(args: &SimulateArgs, log: &Log) -> Result<(), Failure> {
    let (fmu, out) = (&args.fmu, &args.out);
    output::check_file(out, args.force)?;
    if args.input.as_deref().is_some_and(|i| i == out) {
        return Err(bad("--out must differ from --input"));
    }
    let md = crate::describe::read_description(fmu).map_err(bad)?;
    let de = md.default_experiment.clone().unwrap_or_default();
    let c = &args.common;
    let start_time = c.start_time.or(de.start_time).unwrap_or(0.0);
    let stop = c.stop_time.or(de.stop_time).unwrap_or(start_time + 1.0);
    let step = c.step.or(de.step_size);
    let interval = c
        .output_interval
        .unwrap_or_else(|| default_interval(stop - start_time, step));
    let step = step.unwrap_or(interval);
    let unit = "fmu".to_string();
    let abs = std::path::absolute(fmu).map_err(|e| bad(format!("{}: {e}", fmu.display())))?;
    let mut spec = SystemSpec::default();
    spec.experiment.start_time = start_time;
    spec.experiment.stop_time = stop;
    spec.experiment.step = step;
    spec.experiment.output_interval = Some(interval);
    spec.experiment.tolerance = de.tolerance;
    spec.units.push(UnitSpec {
        name: unit.clone(),
        fmu: abs,
        step_multiple: 1,
        parameters: Default::default(),
        start: Default::default(),
        isolation: Default::default(),
        step_timeout: None,
    });
    crate::common::apply_isolation(
        &mut spec,
        args.isolate.then_some(&[][..]),
        args.step_timeout,
    )?;
    let mut tables = Vec::new();
    if let Some(input) = &args.input {
        let abs_in =
            std::path::absolute(input).map_err(|e| bad(format!("{}: {e}", input.display())))?;
        let continuous = args.interpolation.unwrap_or(Interpolation::Linear);
        let table = orchestrator::TableUnit::read_typed("input", &abs_in, &|column| {
            input_kind(&md, fmu, column, continuous)
        })
        .map_err(|e| bad(format!("--input {}: {}", input.display(), e.message)))?;
        for c in table.columns() {
            spec.connections.push(ConnectionSpec {
                from: format!("input.{c}"),
                to: OneOrMany::One(format!("{unit}.{c}")),
                scale: None,
                offset: None,
            });
        }
        spec.tables.push(TableSpec {
            name: "input".into(),
            file: abs_in,
            interpolation: continuous,
        });
        tables.push(table);
    }
    spec.record.variables = if args.record.is_empty() {
        None
    } else {
        Some(args.record.iter().map(|p| format!("{unit}.{p}")).collect())
    };
    // The table already read (and checked per column type) is the one the system uses.
    let mut loader = Loader {
        fmus: FmuLoader::new(log.verbose),
        table: tables.pop(),
    };
    let mut system = System::build(
        spec,
        Path::new("."),
        &fmu.display().to_string(),
        &mut loader,
    )
    .map_err(load_failure)?;
    let mut set = Vec::new();
    for s in &args.start {
        let (k, v) = parse_assignment(s, "--start")?;
        set.push((format!("{unit}.{k}"), v));
    }
    let mut options = RunOptions {
        set,
        profile: c.profile,
        ..Default::default()
    };
    system.check_run(&options).map_err(|e| bad(e.to_string()))?;
    log.warnings(system.warnings());
    // fmpy-style: only the FMU's variables, named as in the FMU (the input table's
    // columns are left out).
    let prefix = format!("{unit}.");
    let files = RunFiles::new(
        out.clone(),
        PathBuf::from(format!("{}.units.csv", out.display())),
        None,
        Box::new(move |n| n.strip_prefix(&prefix).map(str::to_string)),
    );
    options.sink = Some(files.sink());
    options.progress = progress_bar(log);
    options.interrupt = Some(crate::interrupt::flag());
    // A second Ctrl-C while a step does not return: the handler closes the file.
    let closer = files.closer();
    crate::interrupt::on_stop_now(Box::new(move || {
        let _ = closer.commit();
    }));
    let outcome = system.run(options);
    crate::interrupt::finishing();
    forward_logs(&system, log);
    let (result, failure) = match outcome {
        Ok(r) => (r, None),
        Err(RunError::Failed { failure, partial }) => (*partial, Some(failure.to_string())),
        Err(RunError::Output { message, .. }) => {
            files.discard();
            return Err(Failure { code: 3, message });
        }
        Err(RunError::Setup(e)) => return Err(bad(e.to_string())),
        Err(e) => {
            files.discard();
            return Err(Failure {
                code: 1,
                message: e.to_string(),
            });
        }
    };
    files.commit()?;
    let done = format!(
        "{}: {} steps to t = {} s in {:.3} s; wrote {}",
        fmu.display(),
        result.steps,
        result.final_time,
        result.wall_time,
        out.display()
    );
    match (failure, &result.status) {
        (Some(m), _) => Err(Failure {
            code: 1,
            message: format!(
                "{m}\nresults up to t = {} s written to {}",
                result.final_time,
                out.display()
            ),
        }),
        (None, RunStatus::Interrupted { time }) => Err(Failure {
            code: EXIT_INTERRUPTED,
            message: format!(
                "interrupted at t = {time} s: results up to that time written to {}",
                out.display()
            ),
        }),
        (None, RunStatus::Terminated { time, .. }) => {
            log.info(&format!(
                "{done}\n  the FMU ended the simulation at t = {time} s"
            ));
            Ok(())
        }
        (None, RunStatus::Completed) => {
            log.info(&done);
            Ok(())
        }
    }
}
