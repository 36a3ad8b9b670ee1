//! `cargo xtask bench-reduce`: where each reduced model stands against its full model.
//! For the truck (`--keep 99.22`, `99.9`, `95`), the semi-trailer's reductions (the case
//! study's own definitions, [`crate::semitrailer::reductions`]) and seeded random valid
//! removal sets of every energy-layer unit, the reduced FMUs are built once with `proper
//! reduce` into `target/bench-reduce/` (reused while the binary, FMUs, system file and
//! arguments are unchanged) and timed against the full model with `proper compare`: one
//! process, every system once per round in turn, fastest of the rounds
//! (`reducer::evaluation::timing::alternating_rounds`), at (i) the system file's scheme
//! and step and (ii) each system's cheapest faithful settings (`proper tune`). With
//! valgrind, each unit's instructions per step come from callgrind (inclusive cost of its
//! `fmi2DoStep`, which the master calls once per step: deterministic, unlike wall time).
//! The table goes to stdout, `table.md` and `table.json`.
//!
//! The `proper` binary does the work (release build): the xtask itself is a debug build,
//! so running the reducer library in-process here would time a debug master.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};
use serde_json::{Value, json};

use crate::{TRUCK_KEEP, TRUCK_SYSTEM, semitrailer};

/// Seed of the random sets unless `--seed` is given.
const DEFAULT_SEED: u64 = 24;
/// Random valid removal sets per energy-layer unit.
const RANDOM_SETS: usize = 20;
/// Largest random set (elements).
const RANDOM_MAX: usize = 8;
/// Draws per unit before giving up (refused sets are redrawn).
const MAX_DRAWS: usize = 400;
/// Simulated seconds callgrind runs (the first part of each run; `--quick`: 2 s).
const CALLGRIND_STOP: f64 = 10.0;

const USAGE: &str = "cargo xtask bench-reduce [--quick] [--only truck|semitrailer|random] [--set LABEL]... [--seed N] [--rounds N] [--no-tune] [--no-callgrind] [--proper PATH] [--out DIR]";

/// What to run.
#[derive(Debug, Clone)]
pub(crate) struct Options {
    quick: bool,
    tune: bool,
    only: Option<String>,
    sets: Vec<String>,
    seed: u64,
    rounds: usize,
    callgrind: bool,
    proper: Option<PathBuf>,
    out: Option<PathBuf>,
}

impl Options {
    pub(crate) fn parse(args: &[String]) -> Result<Options> {
        let mut o = Options {
            quick: false,
            tune: true,
            only: None,
            sets: Vec::new(),
            seed: DEFAULT_SEED,
            rounds: 0,
            callgrind: true,
            proper: None,
            out: None,
        };
        let mut it = args.iter();
        while let Some(a) = it.next() {
            let mut value = |what: &str| {
                it.next()
                    .cloned()
                    .with_context(|| format!("{a} needs {what}; usage: {USAGE}"))
            };
            match a.as_str() {
                "--quick" => o.quick = true,
                "--no-callgrind" => o.callgrind = false,
                "--no-tune" => o.tune = false,
                "--only" => {
                    let v = value("truck, semitrailer or random")?;
                    if !["truck", "semitrailer", "random"].contains(&v.as_str()) {
                        bail!("--only {v}: expected truck, semitrailer or random");
                    }
                    o.only = Some(v);
                }
                "--set" => o.sets.push(value("a set's label (99.22, a, mora, ...)")?),
                "--seed" => {
                    let v = value("a number")?;
                    o.seed = v
                        .parse()
                        .with_context(|| format!("--seed {v}: expected a whole number"))?;
                }
                "--rounds" => {
                    let v = value("a number")?;
                    o.rounds = match v.parse() {
                        Ok(n) if n >= 1 => n,
                        _ => bail!("--rounds {v}: expected a whole number of at least 1"),
                    };
                }
                "--proper" => o.proper = Some(PathBuf::from(value("a path")?)),
                "--out" => o.out = Some(PathBuf::from(value("a folder")?)),
                _ => bail!("unknown argument {a}; usage: {USAGE}"),
            }
        }
        if o.quick {
            o.tune = false;
        }
        if o.rounds == 0 {
            o.rounds = if o.quick { 2 } else { 5 };
        }
        Ok(o)
    }

    /// The `proper` binary given with `--proper` (then nothing is built).
    pub(crate) fn proper(&self) -> Option<&Path> {
        self.proper.as_deref()
    }

    fn runs(&self, part: &str) -> bool {
        self.only.as_deref().is_none_or(|p| p == part) && !(part == "random" && self.quick)
    }

    fn wants(&self, label: &str) -> bool {
        self.sets.is_empty() || self.sets.iter().any(|s| s == label)
    }
}

/// One removal set of one system: its label and the `proper reduce` arguments choosing it.
struct Set {
    label: String,
    args: Vec<String>,
}

/// A system with the sets benched against it.
struct Bench {
    name: String,
    system: PathBuf,
    sets: Vec<Set>,
}

/// The tools and folders of a bench run.
struct Ctx {
    proper: PathBuf,
    out: PathBuf,
    /// What makes a built set stale: the binary and every FMU (modification times).
    inputs: String,
    opts: Options,
}

fn modified(path: &Path) -> String {
    std::fs::metadata(path)
        .and_then(|m| m.modified())
        .map(|t| format!("{} {t:?}", path.display()))
        .unwrap_or_else(|_| format!("{} missing", path.display()))
}

impl Ctx {
    fn proper(&self) -> Command {
        Command::new(&self.proper)
    }

    /// Runs `cmd` once into `dir` unless `dir/bench-stamp.txt` says the same `what` with
    /// today's inputs made it; true when it ran.
    fn cached(&self, dir: &Path, what: &str, cmd: &mut Command) -> Result<bool> {
        let stamp = dir.join("bench-stamp.txt");
        let text = format!("{what}\n{}\n", self.inputs);
        if std::fs::read_to_string(&stamp).ok().as_deref() == Some(text.as_str()) {
            return Ok(false);
        }
        let _ = std::fs::remove_file(&stamp);
        let out = cmd
            .output()
            .with_context(|| format!("cannot start {cmd:?}"))?;
        if !out.status.success() {
            bail!(
                "{cmd:?} failed ({}): {}",
                out.status,
                String::from_utf8_lossy(&out.stderr).trim()
            );
        }
        std::fs::write(&stamp, text).with_context(|| format!("writing {}", stamp.display()))?;
        Ok(true)
    }

    /// Builds (or reuses) the reduced system of `set`; its report.json.
    fn reduce(&self, system: &Path, dir: &Path, set: &Set) -> Result<Value> {
        let mut cmd = self.proper();
        cmd.arg("reduce")
            .arg(system)
            .args(&set.args)
            .args(["--no-step-search", "--timing-rounds", "1", "--quiet"])
            .args(["--force", "--out"])
            .arg(dir);
        let what = format!(
            "reduce {} {:?}\n{}",
            system.display(),
            set.args,
            file(system)?
        );
        if self.cached(dir, &what, &mut cmd)? {
            println!("built {} ({})", dir.display(), set.args.join(" "));
        }
        read_json(&dir.join("report.json"))
    }

    /// Tunes (or reuses the tuning of) `system` into `dir`; the tuned system file.
    fn tune(&self, system: &Path, dir: &Path) -> Result<PathBuf> {
        let mut cmd = self.proper();
        cmd.arg("tune")
            .arg(system)
            .args(["--timing-rounds", "1", "--quiet", "--force", "--out"])
            .arg(dir);
        let what = format!("tune {}\n{}", system.display(), file(system)?);
        if self.cached(dir, &what, &mut cmd)? {
            println!("tuned {}", system.display());
        }
        Ok(dir.join("full-tuned.toml"))
    }

    /// `proper compare` of `base` with every `(label, system)`, alternating rounds: per
    /// system (base first) its wall time (s), real-time factor and step.
    fn compare(&self, base: &Path, others: &[(String, PathBuf)], dir: &Path) -> Result<Vec<Timed>> {
        let mut cmd = self.proper();
        cmd.arg("compare").arg(base);
        for (label, system) in others {
            cmd.arg("--with")
                .arg(format!("{label}={}", system.display()));
        }
        cmd.args(["--timing-rounds", &self.opts.rounds.to_string()])
            .args(["--quiet", "--force", "--out"])
            .arg(dir);
        crate::run(&mut cmd)?;
        let report = read_json(&dir.join("comparison.json"))?;
        let models = report["models"]
            .as_array()
            .context("comparison.json has no models")?;
        models
            .iter()
            .map(|m| {
                let num = |k: &str| {
                    m[k].as_f64()
                        .with_context(|| format!("comparison.json: model without {k}"))
                };
                Ok(Timed {
                    wall_s: num("wall_s")?,
                    rtf: num("real_time_factor")?,
                    step: num("step")?,
                })
            })
            .collect()
    }

    /// Instructions per step of each unit's library over the first seconds of a run of
    /// `system` under callgrind: library name -> (instructions, doStep calls).
    fn callgrind(&self, system: &Path, dir: &Path) -> Result<BTreeMap<String, (u64, u64)>> {
        std::fs::create_dir_all(dir)?;
        let out_file = dir.join("callgrind.out");
        let stop = if self.opts.quick { 2.0 } else { CALLGRIND_STOP };
        let mut cmd = Command::new("valgrind");
        cmd.args([
            "--tool=callgrind",
            "--compress-strings=no",
            "--compress-pos=no",
        ])
        .arg(format!("--callgrind-out-file={}", out_file.display()))
        .arg(&self.proper)
        .arg("run")
        .arg(system)
        .args(["--stop-time", &stop.to_string()])
        .args(["--quiet", "--no-unit-timing", "--force", "--out"])
        .arg(dir.join("run"));
        let what = format!("callgrind {} {stop}\n{}", system.display(), file(system)?);
        self.cached(dir, &what, &mut cmd)?;
        do_step_costs(&std::fs::read_to_string(&out_file)?)
    }
}

fn file(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))
}

fn read_json(path: &Path) -> Result<Value> {
    serde_json::from_str(&file(path)?).with_context(|| format!("{} is not JSON", path.display()))
}

/// Per library (file name without `.so`), the inclusive instructions of its `fmi2DoStep`
/// and the number of calls, from a callgrind output written with `--compress-strings=no`
/// and `--compress-pos=no` (a `calls=` line is followed by the calls' inclusive cost; the
/// callee's object is the last `cob=` since the caller's `fn=`, else the caller's `ob=`).
pub(crate) fn do_step_costs(text: &str) -> Result<BTreeMap<String, (u64, u64)>> {
    let mut out: BTreeMap<String, (u64, u64)> = BTreeMap::new();
    let (mut ob, mut cob, mut cfn) = (String::new(), None::<String>, String::new());
    let mut lines = text.lines();
    while let Some(line) = lines.next() {
        if let Some(v) = line.strip_prefix("ob=") {
            ob = v.to_string();
        } else if let Some(v) = line.strip_prefix("cob=") {
            cob = Some(v.to_string());
        } else if let Some(v) = line.strip_prefix("cfn=") {
            cfn = v.to_string();
        } else if let Some(v) = line.strip_prefix("calls=") {
            let callee = cob.take().unwrap_or_else(|| ob.clone());
            let cost_line = lines.next().context("callgrind output ends after calls=")?;
            if cfn != "fmi2DoStep" {
                continue;
            }
            let calls: u64 = v
                .split_whitespace()
                .next()
                .and_then(|n| n.parse().ok())
                .with_context(|| format!("callgrind: bad line calls={v}"))?;
            let cost: u64 = cost_line
                .split_whitespace()
                .nth(1)
                .and_then(|n| n.parse().ok())
                .with_context(|| format!("callgrind: bad cost line {cost_line:?}"))?;
            let name = Path::new(&callee)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or(callee);
            let e = out.entry(name).or_default();
            e.0 += cost;
            e.1 += calls;
        } else if line.starts_with("fn=") {
            cob = None;
        }
    }
    if out.is_empty() {
        bail!("callgrind recorded no call of fmi2DoStep");
    }
    Ok(out)
}

/// One system's timing in a comparison.
#[derive(Debug, Clone, Copy)]
struct Timed {
    wall_s: f64,
    rtf: f64,
    step: f64,
}

/// One row of the table.
struct Row {
    system: String,
    set: String,
    removed: usize,
    settings: &'static str,
    full: Timed,
    reduced: Timed,
    /// Unit -> (full, reduced) instructions per step.
    instructions: BTreeMap<String, (f64, f64)>,
    tuned: Option<(String, String)>,
}

impl Row {
    fn speedup(&self) -> f64 {
        self.full.wall_s / self.reduced.wall_s
    }

    fn markdown(&self) -> String {
        let side = |t: &Timed| format!("{:.3} s ({:.0}x RT, step {:e} s)", t.wall_s, t.rtf, t.step);
        let units: Vec<String> = self
            .instructions
            .iter()
            .map(|(u, (f, r))| format!("{u} {:.1}k → {:.1}k ({:.2}x)", f / 1e3, r / 1e3, f / r))
            .collect();
        let settings = match &self.tuned {
            Some((f, r)) => format!("tuned: full {f}; reduced {r}"),
            None => self.settings.to_string(),
        };
        format!(
            "| {} | {} | {} | {settings} | {} | {} | {:.2}x | {} |",
            self.system,
            self.set,
            self.removed,
            side(&self.full),
            side(&self.reduced),
            self.speedup(),
            if units.is_empty() {
                "—".to_string()
            } else {
                units.join("; ")
            }
        )
    }

    fn json(&self) -> Value {
        let side =
            |t: &Timed| json!({"wall_s": t.wall_s, "real_time_factor": t.rtf, "step": t.step});
        json!({
            "system": self.system,
            "set": self.set,
            "removed": self.removed,
            "settings": self.settings,
            "tuned": self.tuned.as_ref().map(|(f, r)| json!({"full": f, "reduced": r})),
            "full": side(&self.full),
            "reduced": side(&self.reduced),
            "speedup": self.speedup(),
            "instructions_per_step": self.instructions.iter().map(|(u, (f, r))| {
                (u.clone(), json!({"full": f, "reduced": r, "ratio": f / r}))
            }).collect::<serde_json::Map<_, _>>(),
        })
    }
}

/// Per unit, instructions per step (inclusive of its doStep).
fn per_step(costs: &BTreeMap<String, (u64, u64)>) -> BTreeMap<String, f64> {
    costs
        .iter()
        .map(|(u, (ir, calls))| (u.clone(), *ir as f64 / (*calls).max(1) as f64))
        .collect()
}

/// The tuned scheme and step of a `proper tune` folder, for the table.
fn tuned_summary(dir: &Path) -> Result<String> {
    let t = read_json(&dir.join("tune.json"))?;
    Ok(format!(
        "{} at {:e} s",
        t["tuned"]["scheme"].as_str().unwrap_or("?"),
        t["tuned"]["step"].as_f64().unwrap_or(f64::NAN)
    ))
}

/// One setting of a bench: what it is, the full system file, each set's (label, file).
type Settings = (&'static str, PathBuf, Vec<(String, PathBuf)>);

/// Times every set of `bench` against its full system at both settings; the rows.
fn bench_system(ctx: &Ctx, bench: &Bench) -> Result<Vec<Row>> {
    let dir = ctx.out.join(&bench.name);
    let mut built = Vec::new();
    for set in &bench.sets {
        let set_dir = dir.join(format!("set-{}", set.label));
        let report = ctx.reduce(&bench.system, &set_dir, set)?;
        let removed = report["removed"].as_array().map_or(0, Vec::len);
        built.push((set.label.clone(), set_dir, removed));
    }
    let mut rows = Vec::new();
    let mut settings: Vec<Settings> = vec![(
        "file's scheme and step",
        bench.system.clone(),
        built
            .iter()
            .map(|(l, d, _)| (l.clone(), d.join("system.toml")))
            .collect(),
    )];
    let mut tuned_labels = BTreeMap::new();
    if ctx.opts.tune {
        let full = ctx.tune(&bench.system, &dir.join("tune-full"))?;
        let full_summary = tuned_summary(&dir.join("tune-full"))?;
        let mut others = Vec::new();
        for (label, set_dir, _) in &built {
            let tune_dir = set_dir.join("tune");
            others.push((
                label.clone(),
                ctx.tune(&set_dir.join("system.toml"), &tune_dir)?,
            ));
            tuned_labels.insert(
                label.clone(),
                (full_summary.clone(), tuned_summary(&tune_dir)?),
            );
        }
        settings.push(("cheapest faithful (proper tune)", full, others));
    }
    for (k, (what, base, others)) in settings.iter().enumerate() {
        let timed = ctx.compare(base, others, &dir.join(format!("compare-{k}")))?;
        let full_ir = if ctx.opts.callgrind {
            Some(per_step(
                &ctx.callgrind(base, &dir.join(format!("callgrind-{k}-full")))?,
            ))
        } else {
            None
        };
        for (j, (label, system)) in others.iter().enumerate() {
            let mut instructions = BTreeMap::new();
            if let Some(full_ir) = &full_ir {
                let cg = dir.join(format!("callgrind-{k}-{label}"));
                let reduced = per_step(&ctx.callgrind(system, &cg)?);
                for (unit, f) in full_ir {
                    if let Some(r) = reduced.get(unit) {
                        instructions.insert(unit.clone(), (*f, *r));
                    }
                }
            }
            rows.push(Row {
                system: bench.name.clone(),
                set: label.clone(),
                removed: built[j].2,
                settings: what,
                full: timed[0],
                reduced: timed[j + 1],
                instructions,
                tuned: (k == 1).then(|| tuned_labels[label].clone()),
            });
        }
    }
    Ok(rows)
}

/// A small deterministic generator (splitmix64): the sets follow from the printed seed.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// The units of `system` on the energy layer (their FMU declares the implicit scheme's
/// `rtol`, as `proper tune` tells them) with their removable elements, from a ranking.
fn layer_units(ctx: &Ctx, system: &Path) -> Result<Vec<(String, Vec<String>)>> {
    let out = ctx
        .proper()
        .arg("activity")
        .arg(system)
        .args(["--json", "--quiet"])
        .output()?;
    if !out.status.success() {
        bail!("proper activity {} failed", system.display());
    }
    let ranking: Value = serde_json::from_slice(&out.stdout).context("proper activity --json")?;
    let elements = ranking
        .as_array()
        .context("proper activity --json printed no elements")?;
    let spec = file(system)?;
    let mut units: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for e in elements {
        if e["removable"].as_bool() == Some(true) {
            units
                .entry(e["unit"].as_str().unwrap_or_default().to_string())
                .or_default()
                .push(e["element"].as_str().unwrap_or_default().to_string());
        }
    }
    let mut layer = Vec::new();
    for (unit, elements) in units {
        let fmu = unit_fmu(&spec, &unit)
            .map(|f| system.parent().unwrap_or(Path::new(".")).join(f))
            .with_context(|| format!("{}: no fmu for unit {unit}", system.display()))?;
        let inspect = ctx.proper().arg("inspect").arg(&fmu).output()?;
        if String::from_utf8_lossy(&inspect.stdout).contains("rtol") {
            layer.push((unit, elements));
        }
    }
    Ok(layer)
}

/// The `fmu = "..."` of unit `name` in a system file's text.
fn unit_fmu(spec: &str, name: &str) -> Option<String> {
    let value: toml_lite::Units = toml_lite::units(spec);
    value.into_iter().find(|(n, _)| n == name).map(|(_, f)| f)
}

/// Just enough of a system file to find its units' FMUs (`[[units]]` blocks with
/// `name = "..."` and `fmu = "..."` lines), without a TOML dependency in the xtask.
mod toml_lite {
    pub type Units = Vec<(String, String)>;

    pub fn units(text: &str) -> Units {
        let mut out = Vec::new();
        let (mut name, mut fmu) = (None, None);
        let mut in_unit = false;
        let quoted = |l: &str| l.split('"').nth(1).map(str::to_string);
        for line in text.lines().map(str::trim) {
            if line.starts_with('[') {
                if let (Some(n), Some(f)) = (name.take(), fmu.take()) {
                    out.push((n, f));
                }
                in_unit = line == "[[units]]";
            } else if in_unit && line.starts_with("name") {
                name = quoted(line);
            } else if in_unit && line.starts_with("fmu") {
                fmu = quoted(line);
            }
        }
        if let (Some(n), Some(f)) = (name, fmu) {
            out.push((n, f));
        }
        out
    }
}

/// Draws `RANDOM_SETS` valid random removal sets of every energy-layer unit of `system`
/// (a set the layer's static check refuses, which `proper reduce` reports as refused, is
/// redrawn); each set is benched as its own system row.
fn random_sets(ctx: &Ctx, name: &str, system: &Path, rng: &mut Rng) -> Result<Vec<Bench>> {
    let mut out = Vec::new();
    for (unit, elements) in layer_units(ctx, system)? {
        let dir = ctx.out.join(format!("random-{unit}"));
        let mut sets = Vec::new();
        let (mut draws, mut refused) = (0, 0);
        let mut failed: Vec<String> = Vec::new();
        while sets.len() < RANDOM_SETS {
            draws += 1;
            if draws > MAX_DRAWS {
                bail!(
                    "{unit}: only {} valid sets in {MAX_DRAWS} draws",
                    sets.len()
                );
            }
            let size = 1 + rng.below(RANDOM_MAX.min(elements.len()));
            let mut pool = elements.clone();
            let mut chosen = Vec::new();
            for _ in 0..size {
                chosen.push(pool.swap_remove(rng.below(pool.len())));
            }
            chosen.sort();
            let set = Set {
                // The draw's number: a refused draw keeps its folder (and its stamp), so a
                // second bench with the same seed finds every draw built.
                label: draws.to_string(),
                args: chosen
                    .iter()
                    .flat_map(|e| ["--remove".to_string(), e.clone()])
                    .collect(),
            };
            let set_dir = dir.join(format!("set-{}", set.label));
            // Refused by the static check (reported per unit by `proper reduce`): redrawn.
            // A set the check accepts whose reduction fails (simulation error) is redrawn
            // too, since it cannot be timed, but counted and shown apart.
            let valid = match ctx.reduce(system, &set_dir, &set) {
                Ok(report) => report["units"].as_array().is_some_and(|u| {
                    u.iter()
                        .all(|u| u["refused"].as_array().is_none_or(Vec::is_empty))
                }),
                Err(e) => {
                    failed.push(format!("{}: {e:#}", chosen.join(" ")));
                    false
                }
            };
            if valid {
                sets.push(set);
            } else {
                refused += 1;
            }
        }
        if !failed.is_empty() {
            println!(
                "{unit}: {} sets the check accepted failed to reduce (redrawn), first: {}",
                failed.len(),
                failed[0]
            );
        }
        println!(
            "{unit} in {name}: {RANDOM_SETS} valid random sets, {refused} redrawn ({} refused, {} failed)",
            refused - failed.len(),
            failed.len()
        );
        out.push(Bench {
            name: format!("random-{unit}"),
            system: system.to_path_buf(),
            sets,
        });
    }
    Ok(out)
}

/// The bench; prints the table and writes `table.md` and `table.json` into the output
/// folder (default `target/bench-reduce`).
pub(crate) fn bench_reduce(root: &Path, target: &Path, proper: &Path, opts: Options) -> Result<()> {
    let out = opts
        .out
        .clone()
        .unwrap_or_else(|| target.join("bench-reduce"));
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut inputs = vec![modified(proper)];
    if let Ok(dir) = std::fs::read_dir(target.join("fmus")) {
        let mut fmus: Vec<PathBuf> = dir.filter_map(|e| Some(e.ok()?.path())).collect();
        fmus.sort();
        inputs.extend(fmus.iter().map(|f| modified(f)));
    }
    let callgrind = opts.callgrind
        && Command::new("valgrind")
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success());
    let mut opts = opts;
    if opts.callgrind && !callgrind {
        println!("valgrind not found: no instruction counts");
    }
    opts.callgrind = callgrind;
    let ctx = Ctx {
        proper: proper.to_path_buf(),
        out: out.clone(),
        inputs: inputs.join("\n"),
        opts,
    };
    let truck = root.join(TRUCK_SYSTEM);
    let trailer = root.join(semitrailer::SYSTEM);
    let mut benches = Vec::new();
    let keep = |k: &str| Set {
        label: k.to_string(),
        args: vec!["--keep".into(), k.into()],
    };
    if ctx.opts.runs("truck") {
        benches.push(Bench {
            name: "truck".into(),
            system: truck.clone(),
            sets: [TRUCK_KEEP, "99.9", "95"].map(keep).into_iter().collect(),
        });
    }
    if ctx.opts.runs("semitrailer") {
        benches.push(Bench {
            name: "semitrailer".into(),
            system: trailer.clone(),
            sets: semitrailer::reductions()
                .into_iter()
                .map(|(label, args)| Set { label, args })
                .collect(),
        });
    }
    for b in &mut benches {
        b.sets.retain(|s| ctx.opts.wants(&s.label));
    }
    benches.retain(|b| !b.sets.is_empty());
    if ctx.opts.runs("random") {
        println!("random sets: seed {} (--seed N to change)", ctx.opts.seed);
        let mut rng = Rng(ctx.opts.seed);
        benches.extend(random_sets(&ctx, "truck", &truck, &mut rng)?);
        benches.extend(random_sets(&ctx, "semitrailer", &trailer, &mut rng)?);
    }
    if benches.is_empty() {
        bail!("nothing to bench: no set matches --only/--set");
    }
    let mut rows = Vec::new();
    for b in &benches {
        rows.extend(bench_system(&ctx, b)?);
    }
    let table = markdown(&ctx, &rows);
    println!("{table}");
    let json = json!({
        "seed": ctx.opts.seed,
        "rounds": ctx.opts.rounds,
        "quick": ctx.opts.quick,
        "tuned": ctx.opts.tune,
        "callgrind_stop_s": ctx.opts.callgrind.then_some(if ctx.opts.quick { 2.0 } else { CALLGRIND_STOP }),
        "rows": rows.iter().map(Row::json).collect::<Vec<_>>(),
    });
    for (name, text) in [
        ("table.md", table),
        ("table.json", serde_json::to_string_pretty(&json)?),
    ] {
        let path = out.join(name);
        let tmp = out.join(format!(".{name}.tmp"));
        std::fs::write(&tmp, text).with_context(|| format!("cannot write {}", tmp.display()))?;
        std::fs::rename(&tmp, &path)?;
        println!("{}", path.display());
    }
    Ok(())
}

fn markdown(ctx: &Ctx, rows: &[Row]) -> String {
    let mut s = format!(
        "Full and reduced side by side (`proper compare`: one process, alternating, fastest of {} rounds); speed-up = full wall time / reduced.\n",
        ctx.opts.rounds
    );
    if ctx.opts.callgrind {
        s.push_str(&format!(
            "Instructions per step of each unit's doStep (callgrind, first {} s of the run), full → reduced (full / reduced).\n",
            if ctx.opts.quick { 2.0 } else { CALLGRIND_STOP }
        ));
    }
    if ctx.opts.runs("random") {
        s.push_str(&format!(
            "Random sets: seed {}, {RANDOM_SETS} valid sets of 1-{RANDOM_MAX} elements per energy-layer unit (set = the draw's number; refused draws are left out).\n",
            ctx.opts.seed
        ));
    }
    s.push_str("\n| system | set | removed | settings | full | reduced | speed-up | instructions per step |\n|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        s.push_str(&r.markdown());
        s.push('\n');
    }
    // The random sets in one line per unit and setting: the spread of the speed-ups.
    let mut spread: BTreeMap<(String, &str), Vec<f64>> = BTreeMap::new();
    for r in rows.iter().filter(|r| r.system.starts_with("random-")) {
        spread
            .entry((r.system.clone(), r.settings))
            .or_default()
            .push(r.speedup());
    }
    for ((system, settings), mut v) in spread {
        v.sort_by(f64::total_cmp);
        s.push_str(&format!(
            "\n{system} at {settings}: speed-up {:.2}x (slowest set) / {:.2}x (median) / {:.2}x (fastest) over {} sets.",
            v[0],
            v[v.len() / 2],
            v[v.len() - 1],
            v.len()
        ));
    }
    s.push('\n');
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A callgrind fragment as `--compress-strings=no --compress-pos=no` writes it.
    #[test]
    fn do_step_costs_sums_each_librarys_inclusive_cost_and_calls() {
        let text = "ob=/x/proper\nfn=fmu_import::instance::Instance::do_step\n0 208000\n\
            cob=/tmp/a/binaries/linux64/VehiclePitch.so\ncfi=???\ncfn=fmi2DoStep\ncalls=2000 0 \n0 11441869\n\
            cob=/tmp/b/binaries/linux64/Drivetrain.so\ncfi=???\ncfn=fmi2DoStep\ncalls=2000 0 \n0 37812895\n\
            cfn=helper\ncalls=5 0\n0 99\n\
            fn=other\ncob=/tmp/a/binaries/linux64/VehiclePitch.so\ncfn=fmi2DoStep\ncalls=10 0\n0 1000\n";
        let costs = do_step_costs(text).unwrap();
        assert_eq!(costs["VehiclePitch"], (11_442_869, 2010));
        assert_eq!(costs["Drivetrain"], (37_812_895, 2000));
        assert_eq!(costs.len(), 2, "{costs:?}");
        assert!(do_step_costs("ob=x\nfn=f\n0 1\n").is_err());
    }

    #[test]
    fn options_default_to_five_rounds_and_refuse_bad_values() {
        let o = Options::parse(&[]).unwrap();
        assert_eq!((o.rounds, o.seed, o.callgrind), (5, DEFAULT_SEED, true));
        let args = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let q = Options::parse(&args(&["--quick", "--seed", "7"])).unwrap();
        assert_eq!((q.rounds, q.seed), (2, 7));
        assert!(!q.runs("random") && q.runs("truck"));
        let e = Options::parse(&args(&["--rounds", "0"])).unwrap_err();
        assert!(e.to_string().contains("at least 1"), "{e}");
        let e = Options::parse(&args(&["--only", "bus"])).unwrap_err();
        assert!(
            e.to_string().contains("truck, semitrailer or random"),
            "{e}"
        );
    }

    /// The smallest meaningful bench (`cargo xtask bench-reduce --only truck --set 99.22
    /// --quick --rounds 1 --no-callgrind`): the reduced truck is built and timed against
    /// the full one, and the table and its JSON carry the row with numbers. Needs
    /// `cargo xtask fmus` and a built `proper` (release, else debug).
    #[test]
    fn quick_truck_bench_writes_the_row_with_its_times_and_speedup() {
        let root = crate::workspace_root();
        let target = crate::target_dir(&root);
        let proper = ["release", "debug"]
            .map(|p| target.join(p).join("proper"))
            .into_iter()
            .find(|p| p.is_file());
        let Some(proper) = proper.filter(|_| target.join("fmus/VehiclePitch.fmu").is_file()) else {
            let why = "bench-reduce test: needs target/fmus (cargo xtask fmus) and target/{release,debug}/proper";
            if std::env::var_os("PROPER_STRICT").is_some() {
                panic!("{why}");
            }
            eprintln!("skipped: {why}");
            return;
        };
        let out = std::env::temp_dir().join(format!("proper-bench-reduce-{}", std::process::id()));
        let args: Vec<String> = [
            "--quick",
            "--only",
            "truck",
            "--set",
            "99.22",
            "--rounds",
            "1",
            "--no-callgrind",
            "--out",
        ]
        .iter()
        .map(|s| s.to_string())
        .chain([out.display().to_string()])
        .collect();
        let opts = Options::parse(&args).unwrap();
        bench_reduce(&root, &target, &proper, opts).unwrap();
        let md = std::fs::read_to_string(out.join("table.md")).unwrap();
        let row = md
            .lines()
            .find(|l| l.starts_with("| truck | 99.22 |"))
            .unwrap_or_else(|| panic!("no truck 99.22 row in\n{md}"));
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        assert_eq!(cells.len(), 10, "{row}");
        let removed: usize = cells[3].parse().unwrap();
        assert!(removed > 0, "{row}");
        assert_eq!(cells[4], "file's scheme and step", "{row}");
        let speedup: f64 = cells[7].trim_end_matches('x').parse().unwrap();
        assert!(speedup.is_finite() && speedup > 0.0, "{row}");
        let wall: f64 = cells[5].split(' ').next().unwrap().parse().unwrap();
        assert!(wall > 0.0, "{row}");
        let json = read_json(&out.join("table.json")).unwrap();
        let rows = json["rows"].as_array().unwrap();
        assert_eq!(rows.len(), 1, "{json}");
        let r = &rows[0];
        assert_eq!(
            (r["system"].as_str(), r["set"].as_str()),
            (Some("truck"), Some("99.22"))
        );
        let ratio = r["speedup"].as_f64().unwrap();
        let (f, red) = (
            r["full"]["wall_s"].as_f64().unwrap(),
            r["reduced"]["wall_s"].as_f64().unwrap(),
        );
        assert!((ratio - f / red).abs() < 1e-12 * ratio, "{r}");
        assert_eq!(r["full"]["step"].as_f64(), Some(1e-3), "{r}");
        let _ = std::fs::remove_dir_all(&out);
    }
}
