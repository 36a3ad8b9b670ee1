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
    vec![model!("dahlquist", dahlquist), model!("rotor", rotor)]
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

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("fmus") => fmus().map(|_| ()),
        _ => {
            eprintln!("usage: cargo xtask fmus    build and package every model into target/fmus/");
            std::process::exit(2);
        }
    }
}
