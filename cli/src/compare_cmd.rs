//! `proper compare`: a base system and others (its reductions) side by side. Flags become
//! `reducer::comparison` options here; the work is the library's.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use orchestrator::output_dir as output;
use reducer::comparison::{self, Candidate, CompareOptions, FigureRequest, parse_labelled};
use reducer::report::{display_unit, speedup_text};

use crate::common::{Failure, bad};
use crate::reduce_cmd::{RunArgs, emit, load_scenario, outln, settings};

/// `proper compare`.
#[derive(Args, Debug)]
pub struct CompareArgs {
    /// The base system file (or an SSP: `.ssp`, unpacked folder, `.ssd`): the reference
    /// every other system is compared with (its element count is 100 %).
    pub system: PathBuf,
    /// A system to compare with the base, `LABEL=SYSTEM.toml` or `LABEL=SYSTEM.ssp`
    /// (repeatable); LABEL names it in the tables and figures and its results folder
    /// runs/LABEL/.
    #[arg(long = "with", value_name = "LABEL=SYSTEM", required = true)]
    pub with: Vec<String>,
    /// The base system's label.
    #[arg(long, default_value = "full")]
    pub base_label: String,
    /// Write FILE (png, in DIR) with one panel per variable and every run overlaid, or only
    /// the base and the runs LABEL,... after `@` (repeatable).
    #[arg(long = "figure", value_name = "FILE=VAR[,VAR...][@LABEL,...]")]
    pub figures: Vec<String>,
    /// Timing rounds (the systems in turn, fastest of each kept).
    #[arg(long, default_value_t = 3)]
    pub timing_rounds: usize,
    /// Output folder: comparison.md, comparison.json, the figures, runs/LABEL/results.csv.
    #[arg(long)]
    pub out: PathBuf,
    /// Write into a non-empty folder that is not an earlier proper output.
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub run: RunArgs,
}

/// Runs `proper compare`.
pub fn compare(args: &CompareArgs, quiet: bool) -> Result<ExitCode, Failure> {
    if args.timing_rounds == 0 {
        return Err(bad("--timing-rounds 0: at least one round is needed"));
    }
    let figures: Vec<FigureRequest> = args
        .figures
        .iter()
        .map(|f| FigureRequest::parse(f))
        .collect::<Result<_, _>>()
        .map_err(bad)?;
    // An SSP is imported into a temporary folder (kept while the comparison runs) and
    // named by its own path in the report.
    let (mut base, _base_import) = load_scenario(&args.system, None)?;
    base.path = args.system.clone();
    let mut imports = Vec::new();
    let mut others = Vec::new();
    for text in &args.with {
        let (label, path) = parse_labelled(text).map_err(bad)?;
        let (mut scenario, import) = load_scenario(&path, None).map_err(|e| Failure {
            message: format!("--with {text}: {e}"),
            code: e.code,
        })?;
        scenario.path = path;
        imports.push(import);
        others.push(Candidate { label, scenario });
    }
    let options = CompareOptions {
        base_label: args.base_label.clone(),
        settings: settings(&args.run)?,
        timing_rounds: args.timing_rounds,
        figures,
    };
    // Bad input is refused before the output folder is touched.
    comparison::check(&base, &others, &options)?;
    let out = output::prepare_dir(&args.out, args.force)?;
    let _lock = output::lock_dir(&out)?;
    let report = crate::interrupt::marked(&out, "compare", || -> Result<_, Failure> {
        Ok(comparison::compare_systems(&base, &others, &options, &out)?)
    })?;
    if quiet {
        return Ok(ExitCode::SUCCESS);
    }
    let mut text = String::new();
    outln!(
        text,
        "{} systems to {} s; wrote {}",
        report.models.len(),
        report.stop_time,
        args.out.join("comparison.md").display()
    );
    for m in &report.models {
        let percent = m
            .elements_percent
            .map_or(String::new(), |p| format!(" ({p:.1} %)"));
        let speed = m.vs_base.as_ref().map_or("base".into(), speedup_text);
        outln!(
            text,
            "  {:<12} elements {}{percent}, states {}, wall {:.4} s, real-time factor {:.1}, {speed}",
            m.label,
            m.elements,
            m.states,
            m.wall_s,
            m.real_time_factor
        );
        for o in m.accuracy.iter().flat_map(|a| &a.outputs) {
            let (unit, f) = display_unit(&o.name, &o.unit, &report.display_units);
            outln!(
                text,
                "    {:<34} RMS {:.4} {unit}, max {:.4} {unit}, NRMS {:.3e}",
                o.name,
                o.rms * f,
                o.max_abs * f,
                o.nrms
            );
        }
    }
    emit(&text);
    Ok(ExitCode::SUCCESS)
}
