//! `cargo xtask semitrailer`: the tractor semi-trailer case study end to end — the lane
//! change co-simulated and plotted, the 169 elements ranked, the paper's three reductions
//! (by removal pattern), MORA at 99.22 % and the `--auto` search regenerated, and all of
//! them compared with the full model side by side (errors, elements, states, wall time).

use std::path::Path;
use std::process::Command;

use anyhow::Result;

/// The paper's three successive reductions, each adding removal patterns over element
/// names to the one before.
const REDUCTIONS: [(&str, &[&str]); 3] = [
    // (a) the axles' rotational inertias (roll, pitch, yaw; pitch is zero already).
    (
        "a",
        &[
            "Vehicle\\axle*\\Jxx",
            "Vehicle\\axle*\\Jyy",
            "Vehicle\\axle*\\Jzz",
        ],
    ),
    // (b) also the axles' vertical (jounce) masses.
    ("b", &["Vehicle\\axle*\\Mz"]),
    // (c) also every tyre's aligning moment.
    ("c", &["Vehicle\\axle*\\tire*\\Mz"]),
];

/// The targets of the `--auto` search: the tractor's lateral response within 2 % NRMS.
const AUTO_TARGETS: [&str; 2] = [
    "Vehicle.lateral_acceleration:nrms<2%",
    "Vehicle.yaw_rate:nrms<2%",
];

/// The case study's system file, relative to the repository's root.
pub const SYSTEM: &str = "systems/tractor-semitrailer/system.toml";

/// The case study's reductions, in order: each label (`a`, `b`, `c`, `mora`, `auto`) with
/// the `proper reduce` arguments that select its removal set (shared with `cargo xtask
/// bench-reduce`).
pub fn reductions() -> Vec<(String, Vec<String>)> {
    let mut out = Vec::new();
    let mut patterns: Vec<String> = Vec::new();
    for (label, added) in REDUCTIONS {
        patterns.extend(added.iter().map(|p| p.to_string()));
        let args = patterns
            .iter()
            .flat_map(|p| ["--remove".to_string(), p.clone()])
            .collect();
        out.push((label.to_string(), args));
    }
    out.push(("mora".into(), vec!["--keep".into(), "99.22".into()]));
    let mut auto = vec!["--auto".to_string()];
    for t in AUTO_TARGETS {
        auto.extend(["--target".to_string(), t.to_string()]);
    }
    out.push(("auto".into(), auto));
    out
}

/// Runs the case study into `out` with the `proper` binary `proper`.
pub fn semitrailer(root: &Path, proper: &Path, out: &Path) -> Result<()> {
    let system = root.join(SYSTEM);
    let full = out.join("full");
    let proper_cmd = || {
        let mut c = Command::new(proper);
        c.current_dir(root);
        c
    };
    super::run(proper_cmd().arg("run").arg(&system).arg("--out").arg(&full))?;
    for (file, vars) in [
        (
            "lateral.png",
            &["Vehicle.lateral_acceleration", "Vehicle.yaw_rate"][..],
        ),
        (
            "trailer.png",
            &[
                "Vehicle.trailer_lateral_acceleration",
                "Vehicle.trailer_yaw_rate",
            ][..],
        ),
        ("path.png", &["Vehicle.y", "Vehicle.articulation"][..]),
    ] {
        let mut plot = proper_cmd();
        plot.arg("plot").arg(full.join("results.csv"));
        for v in vars {
            plot.args(["-y", v]);
        }
        super::run(plot.args(["--force", "--out"]).arg(full.join(file)))?;
    }
    super::run(
        proper_cmd()
            .arg("activity")
            .arg(&system)
            .arg("--out")
            .arg(out.join("activity")),
    )?;
    let mut compared = Vec::new();
    for (label, args) in reductions() {
        let dir = out.join(format!("reduced-{label}"));
        super::run(
            proper_cmd()
                .arg("reduce")
                .arg(&system)
                .args(&args)
                .args(["--no-step-search", "--quiet", "--out"])
                .arg(&dir),
        )?;
        compared.push((label, dir));
    }
    let mut compare = proper_cmd();
    compare.arg("compare").arg(&system);
    for (label, dir) in &compared {
        compare
            .arg("--with")
            .arg(format!("{label}={}", dir.join("system.toml").display()));
    }
    let report = out.join("compare");
    super::run(
        compare
            .args([
                "--base-label",
                "full",
                "--timing-rounds",
                "3",
                "--figure",
                "lateral-a-b-c.png=Vehicle.lateral_acceleration,Vehicle.yaw_rate@a,b,c",
                "--figure",
                "front-suspension-a-b.png=Vehicle.front_suspension_left,Vehicle.front_suspension_right@a,b",
                "--figure",
                "trailer.png=Vehicle.trailer_lateral_acceleration,Vehicle.trailer_yaw_rate,Vehicle.articulation",
                "--out",
            ])
            .arg(&report),
    )?;
    println!("full run and figures: {}", full.display());
    println!("ranking: {}", out.join("activity").display());
    println!("comparison: {}", report.join("comparison.md").display());
    Ok(())
}
