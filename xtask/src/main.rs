//! Project tasks, run as `cargo xtask <task>`:
//! - `fmus`: builds every model crate's cdylib in release mode (with its `export`
//!   feature) and packages each into `target/fmus/<ModelIdentifier>.fmu`;
//! - `test`: the whole suite a fresh clone must pass (FMUs, Python venv with pinned fmpy,
//!   cargo tests, fmt, clippy) — exactly what CI runs.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};
use fmu_export::FmuModel;
use fmu_export::package::FmuContents;

/// One packaged model: its crate, and how to describe it.
struct ModelCrate {
    package: &'static str,
    library: &'static str,
    contents: fn(&Path) -> Result<FmuContents, fmu_export::package::PackageError>,
    identifier: &'static str,
}

macro_rules! model {
    ($package:literal, $lib:ident) => {
        ModelCrate {
            package: $package,
            library: stringify!($lib),
            contents: FmuContents::for_model::<$lib::Fmu>,
            identifier: <$lib::Fmu as FmuModel>::INFO.model_identifier,
        }
    };
}

fn models() -> Vec<ModelCrate> {
    vec![
        model!("dahlquist", dahlquist),
        model!("rotor", rotor),
        model!("two-mass", two_mass),
        model!("engine", engine),
        model!("driver", driver),
        model!("drivetrain", drivetrain),
        model!("vehicle-pitch", vehicle_pitch),
    ]
}

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives in the workspace")
        .to_path_buf()
}

fn target_dir(root: &Path) -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("target"))
}

fn cargo() -> Command {
    Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()))
}

fn run(cmd: &mut Command) -> Result<()> {
    let status = cmd
        .status()
        .with_context(|| format!("cannot start {cmd:?}"))?;
    if !status.success() {
        bail!("{cmd:?} failed with {status}");
    }
    Ok(())
}

/// Builds and packages every model; returns the written FMU paths.
fn fmus() -> Result<Vec<PathBuf>> {
    let root = workspace_root();
    let models = models();
    let mut build = cargo();
    build
        .current_dir(&root)
        .args(["build", "--release", "--quiet"]);
    let mut features = Vec::new();
    for m in &models {
        build.args(["-p", m.package]);
        features.push(format!("{}/export", m.package));
    }
    build.args(["--features", &features.join(",")]);
    run(&mut build)?;

    let out_dir = target_dir(&root).join("fmus");
    std::fs::create_dir_all(&out_dir)
        .with_context(|| format!("cannot create {}", out_dir.display()))?;
    let mut written = Vec::new();
    for m in &models {
        let library = target_dir(&root)
            .join("release")
            .join(format!("lib{}.so", m.library));
        let out = out_dir.join(format!("{}.fmu", m.identifier));
        (m.contents)(&library)
            .and_then(|c| c.write(&out))
            .with_context(|| format!("packaging {} into {}", m.package, out.display()))?;
        println!("{}", out.display());
        written.push(out);
    }
    Ok(written)
}

/// Creates (once) `target/venv` with the pinned Python test tools; returns its python.
fn venv(root: &Path) -> Result<PathBuf> {
    let dir = target_dir(root).join("venv");
    let python = dir.join("bin").join("python");
    let requirements = root.join("tests/python/requirements.txt");
    let stamp = dir.join("requirements.installed");
    let wanted = std::fs::read_to_string(&requirements)
        .with_context(|| format!("cannot read {}", requirements.display()))?;
    if std::fs::read_to_string(&stamp).ok().as_deref() == Some(wanted.as_str()) && python.exists() {
        return Ok(python);
    }
    let system_python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    run(Command::new(&system_python)
        .args(["-m", "venv", "--clear"])
        .arg(&dir))
    .with_context(|| {
        format!(
            "creating the test venv with {system_python} (set PYTHON to choose another interpreter)"
        )
    })?;
    run(Command::new(&python)
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
            "-r",
        ])
        .arg(&requirements))?;
    std::fs::write(&stamp, wanted)?;
    Ok(python)
}

/// The whole suite: FMUs, venv, cargo tests (with the FMU folder and python in the
/// environment), formatting and lints.
fn test(extra: &[String]) -> Result<()> {
    let root = workspace_root();
    let started = std::time::Instant::now();
    fmus()?;
    let python = venv(&root)?;
    let fmu_dir = target_dir(&root).join("fmus");
    run(cargo()
        .current_dir(&root)
        .args(["test", "--workspace", "--quiet"])
        .args(extra)
        .env("PROPER_FMUS", &fmu_dir)
        .env("PROPER_PYTHON", &python))?;
    run(cargo().current_dir(&root).args(["fmt", "--all", "--check"]))?;
    run(cargo().current_dir(&root).args([
        "clippy",
        "--workspace",
        "--all-targets",
        "--quiet",
        "--",
        "-D",
        "warnings",
    ]))?;
    println!(
        "cargo xtask test: all checks passed in {:.0} s",
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

const USAGE: &str = "usage:
  cargo xtask fmus     build and package every model into target/fmus/
  cargo xtask venv     create target/venv with the pinned Python test tools (fmpy, pythonfmu)
  cargo xtask test     the whole suite: FMUs, venv, cargo test --workspace, fmt --check, clippy -D warnings";

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("fmus") => fmus().map(|_| ()),
        Some("venv") => venv(&workspace_root()).map(|p| println!("{}", p.display())),
        Some("test") => test(&args[1..]),
        _ => {
            eprintln!("{USAGE}");
            std::process::exit(2);
        }
    }
}
