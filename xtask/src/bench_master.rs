//! `cargo xtask bench-master`: what the master costs per FMU-step, side by side with the
//! least a host can do and with fmpy. A chain of N = 1, 4, 16 instances of one of
//! test-fmus' C FMUs, written like third-party FMUs: Wide (75 variables, outputs of every
//! base type, Strings included) and Feedthrough (like the Reference FMUs' Feedthrough:
//! 206 variables, 25 inputs and outputs of each base type, Enumeration and String
//! included), one Real connected per link (`W{i-1}.y -> W{i}.u`), run by
//! - `proper run` (Gauss–Seidel, the chain's end recorded at 1 s, step 1 ms);
//! - a bare C host loop (`xtask/bench/host_loop.c`, compiled here with `$CC` or `cc`):
//!   dlopen of the same binary, per step and unit set + doStep + get of the connected
//!   values, every status checked;
//! - fmpy's SSP runner (`xtask/bench/fmpy_chain.py` in the pinned venv, the chain written
//!   as an SSP).
//!
//! Each contender is timed by the CPU time (user + system) of its process, as bash's
//! `time` reports it (1 ms resolution): on a machine shared with other jobs that is
//! steadier than the wall time. Every run is made at two lengths, n and 2n steps, and the
//! fastest of [`ROUNDS`] of each length is kept, so the per-FMU-step figure
//! `(t(2n) - t(n)) / (n N)` leaves out what does not grow with the steps (starting the
//! process, loading and unpacking the FMUs, initialization, writing results).

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};

use crate::{proper_binary, run, target_dir, venv, workspace_root};

/// Runs of each length per contender; the fastest counts.
const ROUNDS: usize = 5;
/// Chain lengths.
const CHAINS: [usize; 3] = [1, 4, 16];
/// FMU-steps of the shorter run of `proper` and the C loop (the longer one has twice as many).
const NATIVE_FMU_STEPS: usize = 10_000_000;
/// FMU-steps of the shorter fmpy run (Python is about 300x slower).
const FMPY_FMU_STEPS: usize = 50_000;
/// Communication step (s).
const STEP: f64 = 1e-3;

/// One FMU of the bench: its files, GUID and the Real input and output each link joins
/// (names, and value references for the C loop).
struct BenchFmu {
    name: &'static str,
    guid: &'static str,
    binary: &'static [u8],
    description: String,
    input: (&'static str, u32),
    output: (&'static str, u32),
}

fn bench_fmus() -> [BenchFmu; 2] {
    [
        BenchFmu {
            name: "Wide",
            guid: test_fmus::WIDE_GUID,
            binary: test_fmus::wide_binary(),
            description: test_fmus::wide_description(),
            input: ("u", 0),
            output: ("y", 2),
        },
        BenchFmu {
            name: "Feedthrough",
            guid: test_fmus::FEEDTHROUGH_GUID,
            binary: test_fmus::feedthrough_binary(),
            description: test_fmus::feedthrough_description(),
            input: ("Float64_continuous_input", 3),
            output: ("Float64_continuous_output", 4),
        },
    ]
}

/// The contenders (`Baseline`: another build of `proper`, with `--baseline PATH`).
#[derive(Clone, Copy)]
enum Contender {
    CLoop,
    Proper,
    Baseline,
    Fmpy,
}

struct Tools {
    dir: PathBuf,
    host_loop: PathBuf,
    proper: PathBuf,
    baseline: Option<PathBuf>,
    python: PathBuf,
    fmpy_script: PathBuf,
}

/// The bench FMU's files written into the bench folder: (FMU, its binary).
fn fmu_files(dir: &Path, fmu: &BenchFmu) -> (PathBuf, PathBuf) {
    (
        dir.join(format!("{}.fmu", fmu.name)),
        dir.join(format!("{}.so", fmu.name.to_lowercase())),
    )
}

/// CPU seconds (user + system) of one run of `steps` steps of a chain of `n` units.
fn one_run(tools: &Tools, fmu: &BenchFmu, who: Contender, n: usize, steps: usize) -> Result<f64> {
    let (fmu_file, binary) = fmu_files(&tools.dir, fmu);
    let mut cmd;
    match who {
        Contender::CLoop => {
            cmd = Command::new(&tools.host_loop);
            cmd.arg(&binary)
                .arg(fmu.guid)
                .args([n.to_string(), steps.to_string(), STEP.to_string()])
                .args([fmu.input.1.to_string(), fmu.output.1.to_string()]);
        }
        Contender::Proper | Contender::Baseline => {
            let system = write_chain(&tools.dir, fmu, n, steps)?;
            let out = tools
                .dir
                .join("runs")
                .join(format!("{}-chain-{n}", fmu.name));
            cmd = Command::new(match (who, &tools.baseline) {
                (Contender::Baseline, Some(b)) => b,
                _ => &tools.proper,
            });
            cmd.arg("run")
                .arg(system)
                .args(["--quiet", "--force", "--out"])
                .arg(out);
        }
        Contender::Fmpy => {
            cmd = Command::new(&tools.python);
            cmd.arg(&tools.fmpy_script)
                .arg("--fmu")
                .arg(&fmu_file)
                .args(["--units", &n.to_string(), "--steps", &steps.to_string()])
                .args(["--step", &STEP.to_string()])
                .args(["--input", fmu.input.0, "--output", fmu.output.0]);
        }
    }
    let out = Command::new("bash")
        .args([
            "-c",
            "TIMEFORMAT='%3U %3S'; time \"$@\" > /dev/null",
            "bash",
        ])
        .arg(cmd.get_program())
        .args(cmd.get_args())
        .output()
        .context("cannot start bash (the bench times its contenders with bash's `time`)")?;
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        bail!("{cmd:?} failed ({}): {stderr}", out.status);
    }
    let last = stderr.lines().last().unwrap_or_default();
    let cpu: Vec<f64> = last
        .split_whitespace()
        .map(str::parse)
        .collect::<Result<_, _>>()
        .with_context(|| format!("bash's time printed {last:?}"))?;
    Ok(cpu.iter().sum())
}

/// The chain as a system file (next to the FMU); returns its path.
fn write_chain(dir: &Path, fmu: &BenchFmu, n: usize, steps: usize) -> Result<PathBuf> {
    let mut text = format!(
        "# A chain of {n} {} FMUs for `cargo xtask bench-master`.\n\
         [experiment]\nstop_time = {}\nstep = {STEP:e}\nalgorithm = \"gauss-seidel\"\noutput_interval = 1.0\n",
        fmu.name,
        steps as f64 * STEP
    );
    for i in 0..n {
        text.push_str(&format!(
            "[[units]]\nname = \"W{i}\"\nfmu = \"{}.fmu\"\n",
            fmu.name
        ));
    }
    for i in 1..n {
        text.push_str(&format!(
            "[[connections]]\nfrom = \"W{}.{}\"\nto = \"W{i}.{}\"\n",
            i - 1,
            fmu.output.0,
            fmu.input.0
        ));
    }
    text.push_str(&format!(
        "[record]\nvariables = [\"W{}.{}\"]\n",
        n - 1,
        fmu.output.0
    ));
    let path = dir.join(format!("{}-chain-{n}.toml", fmu.name));
    std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(path)
}

/// Nanoseconds per FMU-step of `who` on a chain of `n`: the difference of the fastest
/// runs of 2x and 1x `fmu_steps` FMU-steps.
fn per_fmu_step(
    tools: &Tools,
    fmu: &BenchFmu,
    who: Contender,
    n: usize,
    fmu_steps: usize,
) -> Result<f64> {
    let steps = (fmu_steps / n).max(1);
    let (mut short, mut long) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..ROUNDS {
        short = short.min(one_run(tools, fmu, who, n, steps)?);
        long = long.min(one_run(tools, fmu, who, n, 2 * steps)?);
    }
    Ok((long - short) / (steps * n) as f64 * 1e9)
}

fn prepare(fmpy: bool) -> Result<Tools> {
    let root = workspace_root();
    let proper = proper_binary(&root)?;
    let python = if fmpy { venv(&root)? } else { PathBuf::new() };
    let dir = target_dir(&root).join("bench-master");
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    test_fmus::write_wide(&fmu_files(&dir, &bench_fmus()[0]).0)?;
    test_fmus::write_feedthrough(&fmu_files(&dir, &bench_fmus()[1]).0)?;
    for fmu in bench_fmus() {
        let binary = fmu_files(&dir, &fmu).1;
        std::fs::write(&binary, fmu.binary)
            .with_context(|| format!("cannot write {}", binary.display()))?;
    }
    let host_loop = dir.join("host_loop");
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    run(Command::new(&cc)
        .args(["-O2", "-Wall", "-Wextra", "-Werror", "-o"])
        .arg(&host_loop)
        .arg(root.join("xtask/bench/host_loop.c"))
        .arg("-ldl"))
    .with_context(|| format!("compiling the C host loop with {cc} (set CC to choose another)"))?;
    Ok(Tools {
        dir,
        host_loop,
        proper,
        baseline: None,
        python,
        fmpy_script: root.join("xtask/bench/fmpy_chain.py"),
    })
}

/// The benchmark: every FMU's chains under the three contenders, one table; `--without-fmpy`
/// leaves fmpy out (for profiling rounds: fmpy's runs take most of the time).
pub(crate) fn bench_master(args: &[String]) -> Result<()> {
    let mut fmpy = true;
    let mut baseline = None;
    let mut rest = args.iter();
    while let Some(a) = rest.next() {
        match (a.as_str(), rest.clone().next()) {
            ("--without-fmpy", _) => fmpy = false,
            ("--baseline", Some(path)) => {
                baseline = Some(PathBuf::from(path));
                rest.next();
            }
            _ => bail!("usage: cargo xtask bench-master [--without-fmpy] [--baseline PROPER]"),
        }
    }
    let mut tools = prepare(fmpy)?;
    tools.baseline = baseline;
    println!(
        "chains of N C FMUs, one Real per link, step {STEP} s; ns per FMU-step = (t(2n) - t(n)) / (n N),"
    );
    println!("t the process CPU time, fastest of {ROUNDS} runs of each length, side by side:");
    if let Some(b) = &tools.baseline {
        println!(
            "baseline: {} (the same runs, right after proper's)",
            b.display()
        );
    }
    println!(
        "{:>17}  {:>4}  {:>10}  {:>10}  {:>10}  {:>12}  {:>8}  {:>11}",
        "FMU", "N", "C loop", "proper run", "baseline", "fmpy SSP", "proper/C", "fmpy/proper"
    );
    let mut worst = (0.0f64, f64::INFINITY);
    for fmu in bench_fmus() {
        for n in CHAINS {
            let c = per_fmu_step(&tools, &fmu, Contender::CLoop, n, NATIVE_FMU_STEPS)?;
            let p = per_fmu_step(&tools, &fmu, Contender::Proper, n, NATIVE_FMU_STEPS)?;
            let b = if tools.baseline.is_some() {
                per_fmu_step(&tools, &fmu, Contender::Baseline, n, NATIVE_FMU_STEPS)?
            } else {
                f64::NAN
            };
            let f = if fmpy {
                per_fmu_step(&tools, &fmu, Contender::Fmpy, n, FMPY_FMU_STEPS)?
            } else {
                f64::NAN
            };
            println!(
                "{:>17}  {n:>4}  {c:>10.1}  {p:>10.1}  {b:>10.1}  {f:>12.0}  {:>8.2}  {:>11.0}",
                format!(
                    "{} ({})",
                    fmu.name,
                    fmu.description.matches("<ScalarVariable").count()
                ),
                p / c,
                f / p
            );
            worst = (worst.0.max(p / c), worst.1.min(f / p));
        }
    }
    let fmpy_goal = if fmpy {
        format!(
            "{}: worst {:.0}",
            if worst.1 >= 50.0 { "met" } else { "NOT met" },
            worst.1
        )
    } else {
        "fmpy not run".to_string()
    };
    println!(
        "goal: proper/C <= 2 ({}: worst {:.2}), fmpy/proper >= 50 ({fmpy_goal})",
        if worst.0 <= 2.0 { "met" } else { "NOT met" },
        worst.0,
    );
    Ok(())
}
