//! `cargo xtask bench-layer`: what the SDK's energy layer costs per step against the
//! hand-written units it replaced. Builds the hand-written Drivetrain and VehiclePitch
//! FMUs from the last commit before the port (a detached worktree under
//! `target/bench-hand-written`, built once), then runs the truck alternately with those
//! and with today's FMUs (`--fmu` overrides, `--profile` for exact per-unit times) and
//! prints each unit's time in doStep per step side by side: the fastest of seven rounds
//! and the median of the rounds' ratios (each round runs both, one after the other).

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};

/// The last commit whose Drivetrain and VehiclePitch are the hand-written ones.
const HAND_WRITTEN: &str = "8834381";

fn git(root: &Path) -> Command {
    let mut c = Command::new("git");
    c.current_dir(root);
    c
}

/// The hand-written FMUs, built once into `target/bench-hand-written/target/fmus`.
fn hand_written_fmus(root: &Path, target: &Path) -> Result<PathBuf> {
    let tree = target.join("bench-hand-written");
    let fmus = tree.join("target").join("fmus");
    if fmus.join("Drivetrain.fmu").is_file() && fmus.join("VehiclePitch.fmu").is_file() {
        return Ok(fmus);
    }
    if !tree.join("Cargo.toml").is_file() {
        let status = git(root)
            .args(["worktree", "add", "--detach", "--force"])
            .arg(&tree)
            .arg(HAND_WRITTEN)
            .status()
            .context("git worktree add (the bench needs the repository's history)")?;
        if !status.success() {
            bail!("cannot check out {HAND_WRITTEN} into {}", tree.display());
        }
    }
    let status = Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()))
        .current_dir(&tree)
        .args(["xtask", "fmus"])
        .env_remove("CARGO_TARGET_DIR")
        .status()
        .context("building the hand-written FMUs")?;
    if !status.success() {
        bail!(
            "building the hand-written FMUs in {} failed",
            tree.display()
        );
    }
    Ok(fmus)
}

/// Per-unit seconds in doStep of one `proper run --profile` (from summary.json).
fn unit_times(
    proper: &Path,
    system: &Path,
    extra: &[String],
    out: &Path,
) -> Result<Vec<(String, f64)>> {
    let status = Command::new(proper)
        .arg("run")
        .arg(system)
        .args(["--quiet", "--profile", "--force", "--out"])
        .arg(out)
        .args(extra)
        .status()?;
    if !status.success() {
        bail!("proper run failed ({status})");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json"))?)?;
    let units = summary["units"]
        .as_array()
        .context("summary.json has no units")?;
    Ok(units
        .iter()
        .filter_map(|u| {
            Some((
                u["name"].as_str()?.to_string(),
                u["do_step_seconds"].as_f64()?,
            ))
        })
        .collect())
}

/// Runs the comparison and prints the table.
pub fn bench_layer(root: &Path, target: &Path, proper: &Path) -> Result<()> {
    let old = hand_written_fmus(root, target)?;
    let system = root.join("systems/class6-truck/system.toml");
    let overrides: Vec<String> = ["Drivetrain", "VehiclePitch"]
        .iter()
        .flat_map(|u| {
            [
                "--fmu".to_string(),
                format!("{u}={}", old.join(format!("{u}.fmu")).display()),
            ]
        })
        .collect();
    let scratch = target.join("bench-layer-runs");
    let steps = 100_000.0; // the 100 s cycle at 1 ms
    let units = ["Drivetrain", "VehiclePitch"];
    let rounds = 7;
    // times[unit][round] = (hand-written, layer) seconds in doStep, run one after the
    // other so that a round's ratio compares runs a few seconds apart.
    let mut times = vec![Vec::with_capacity(rounds); units.len()];
    for _ in 0..rounds {
        let mut pair = [[0.0; 2]; 2];
        for (k, extra) in [&overrides[..], &[][..]].into_iter().enumerate() {
            let measured = unit_times(proper, &system, extra, &scratch.join(k.to_string()))?;
            for (j, unit) in units.iter().enumerate() {
                pair[j][k] = measured
                    .iter()
                    .find(|(n, _)| n == unit)
                    .map(|(_, t)| *t)
                    .context("unit missing from summary.json")?;
            }
        }
        for (j, p) in pair.iter().enumerate() {
            times[j].push((p[0], p[1]));
        }
    }
    println!(
        "per-step cost of the unit's doStep on the truck's 100 s cycle (1 ms steps), {rounds} rounds of hand-written then layer:"
    );
    println!(
        "| unit | hand-written (fastest) | on the energy layer (fastest) | ratio of the fastest | median ratio of a round (range) |"
    );
    println!("|---|---|---|---|---|");
    for (j, unit) in units.iter().enumerate() {
        let fastest = |f: fn(&(f64, f64)) -> f64| {
            times[j].iter().map(f).fold(f64::INFINITY, f64::min) / steps * 1e6
        };
        let (h, l) = (fastest(|p| p.0), fastest(|p| p.1));
        let mut ratios: Vec<f64> = times[j].iter().map(|p| p.1 / p.0).collect();
        ratios.sort_by(f64::total_cmp);
        println!(
            "| {unit} | {h:.2} us | {l:.2} us | {:.2} | {:.2} ({:.2}-{:.2}) |",
            l / h,
            ratios[rounds / 2],
            ratios[0],
            ratios[rounds - 1]
        );
    }
    Ok(())
}
