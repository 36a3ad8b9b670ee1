//! Building a system (resolving every name once, checking it) and the master that runs it:
//! initialization with fixed-point propagation, Gauss–Seidel or Jacobi stepping, fixed or
//! ECCO-style variable step, bond energy bookkeeping and recording.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::time::Instant;

use model_description::PortInput;

use crate::error::{LoadError, RunError, UnitFailure};
use crate::names::{did_you_mean, glob_match, nearest};
use crate::results::{BondSummary, RunResult, UnitStats};
use crate::spec::{Algorithm, BondSideSpec, PortInputSpec, SystemSpec, UnitSpec};
use crate::table::TableUnit;
use crate::unit::{Causality, Unit, UnitError, UnitInterface, Value, VarType};

/// Creates the unit for a `[[units]]` entry.
pub trait UnitLoader {
    /// Loads `spec`, whose FMU path resolved against the system file's folder is `fmu_path`.
    fn load(&mut self, spec: &UnitSpec, fmu_path: &Path) -> Result<Box<dyn Unit>, UnitError>;
}

impl<F: FnMut(&UnitSpec, &Path) -> Result<Box<dyn Unit>, UnitError>> UnitLoader for F {
    fn load(&mut self, spec: &UnitSpec, fmu_path: &Path) -> Result<Box<dyn Unit>, UnitError> {
        self(spec, fmu_path)
    }
}

/// Loads FMUs with `fmu-import`.
#[derive(Debug, Clone, Copy, Default)]
pub struct FmuLoader {
    /// Turn the FMUs' logging on.
    pub logging_on: bool,
}

impl UnitLoader for FmuLoader {
    fn load(&mut self, spec: &UnitSpec, fmu_path: &Path) -> Result<Box<dyn Unit>, UnitError> {
        Ok(Box::new(crate::FmuUnit::open(
            fmu_path,
            &spec.name,
            self.logging_on,
        )?))
    }
}

/// Options of one run; `None` fields take the system file's values.
#[derive(Default)]
pub struct RunOptions {
    /// Stop time (s).
    pub stop_time: Option<f64>,
    /// Base communication step (s).
    pub step: Option<f64>,
    /// Master algorithm.
    pub algorithm: Option<Algorithm>,
    /// Output interval (s).
    pub output_interval: Option<f64>,
    /// Values set before initialization (`Unit.variable`, value); override the file's.
    pub set: Vec<(String, Value)>,
    /// Called now and then with (time, stop time); must not block.
    pub progress: Option<Box<dyn FnMut(f64, f64) + Send>>,
    /// Do not time each unit's `do_step` (saves two clock reads per unit and step, about
    /// 150 ns on a virtual machine); [`UnitStats::do_step_seconds`](crate::UnitStats) is then `None`.
    pub no_unit_timing: bool,
}

/// Where a value lives in a unit's exchange buffers.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Slot {
    RealIn(usize),
    RealOut(usize),
    IntIn(usize),
    IntOut(usize),
    BoolIn(usize),
    BoolOut(usize),
    RealRec(usize),
    IntRec(usize),
    BoolRec(usize),
}

#[derive(Debug, Clone)]
struct Conn {
    src: usize,
    src_idx: usize,
    dst: usize,
    dst_idx: usize,
    scale: f64,
    label: String,
}

/// One side of a resolved bond.
#[derive(Debug, Clone)]
struct Side {
    unit: usize,
    effort: Slot,
    flow: Slot,
    sign: f64,
    label: String,
    /// Power into the unit when it started its current step.
    p_start: f64,
    /// Energy into the unit during the current base step.
    e_step: f64,
    /// Energy into the unit since the start.
    e_total: f64,
}

#[derive(Debug, Clone)]
struct Bond {
    name: String,
    sides: [Side; 2],
    max_abs_residual_power: f64,
    activity: f64,
    /// Mean power into b over the last step (for recording).
    last_power_b: f64,
}

#[derive(Debug, Clone, Default)]
struct Buffers {
    real_in: Vec<f64>,
    real_out: Vec<f64>,
    int_in: Vec<i32>,
    int_out: Vec<i32>,
    bool_in: Vec<bool>,
    bool_out: Vec<bool>,
}

struct UnitRt {
    unit: Box<dyn Unit>,
    name: String,
    iface: UnitInterface,
    is_table: bool,
    step_multiple: u32,
    real_in_vrs: Vec<u32>,
    real_out_vrs: Vec<u32>,
    int_in_vrs: Vec<u32>,
    int_out_vrs: Vec<u32>,
    bool_in_vrs: Vec<u32>,
    bool_out_vrs: Vec<u32>,
    buf: Buffers,
    backup: Buffers,
    rec_real_vrs: Vec<u32>,
    rec_real: Vec<f64>,
    rec_int_vrs: Vec<u32>,
    rec_int: Vec<i32>,
    rec_bool_vrs: Vec<u32>,
    rec_bool: Vec<bool>,
    /// Indices into the connection lists of connections that drive this unit.
    in_real: Vec<usize>,
    in_int: Vec<usize>,
    in_bool: Vec<usize>,
    /// Bond sides (bond index, side index) on this unit.
    sides: Vec<(usize, usize)>,
    /// Steps in the current base step (multi-rate).
    active: bool,
    h_now: f64,
    pending: Option<UnitError>,
    do_step_ns: u128,
    steps: u64,
    /// Time each `do_step`.
    timing: bool,
}

#[derive(Debug, Clone)]
struct Column {
    name: String,
    unit: String,
    unit_idx: usize,
    slot: Option<Slot>,
    bond: Option<usize>,
}

/// A loaded system: units instantiated, names resolved, checks passed. Run it with
/// [`System::run`].
pub struct System {
    spec: SystemSpec,
    origin: String,
    units: Vec<UnitRt>,
    real_conns: Vec<Conn>,
    int_conns: Vec<Conn>,
    bool_conns: Vec<Conn>,
    bonds: Vec<Bond>,
    order: Vec<usize>,
    init_values: Vec<(usize, usize, Value)>,
    record: Vec<Column>,
    warnings: Vec<String>,
    has_run: bool,
}

/// Splits `Unit.variable` at the first dot.
fn split_name(name: &str) -> Option<(&str, &str)> {
    let (u, v) = name.split_once('.')?;
    (!u.is_empty() && !v.is_empty()).then_some((u, v))
}

struct Resolver<'a> {
    names: Vec<&'a str>,
    ifaces: Vec<Option<&'a UnitInterface>>,
}

impl Resolver<'_> {
    fn unit(&self, name: &str, what: &str) -> Result<usize, String> {
        match self.names.iter().position(|n| *n == name) {
            Some(i) => Ok(i),
            None => Err(format!(
                "{what}: unknown unit '{name}'{}",
                did_you_mean(&nearest(name, self.names.iter().copied()))
            )),
        }
    }

    /// Resolves `Unit.variable`; Ok(None) when the unit failed to load (already reported).
    fn var(&self, full: &str, what: &str) -> Result<Option<(usize, usize)>, String> {
        let Some((u, v)) = split_name(full) else {
            return Err(format!("{what}: '{full}' is not of the form Unit.variable"));
        };
        let ui = self.unit(u, what)?;
        let Some(iface) = self.ifaces[ui] else {
            return Ok(None);
        };
        match iface.variables.iter().position(|x| x.name == v) {
            Some(vi) => Ok(Some((ui, vi))),
            None => Err(format!(
                "{what}: unit '{u}' has no variable '{v}'{}",
                did_you_mean(&nearest(v, iface.variables.iter().map(|x| x.name.as_str())))
            )),
        }
    }
}

fn value_fits(ty: VarType, v: &Value) -> bool {
    matches!(
        (ty, v),
        (VarType::Real, Value::Real(_) | Value::Integer(_))
            | (VarType::Integer, Value::Integer(_))
            | (VarType::Boolean, Value::Boolean(_))
            | (VarType::String, Value::String(_))
    )
}

impl System {
    /// Reads a system file and loads its FMUs with `fmu-import`.
    pub fn load(path: &Path) -> Result<System, LoadError> {
        Self::load_with(path, &mut FmuLoader::default())
    }

    /// Reads a system file and loads its units with `loader`.
    pub fn load_with(path: &Path, loader: &mut dyn UnitLoader) -> Result<System, LoadError> {
        let spec = SystemSpec::read(path)?;
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Self::build(spec, &base, &path.display().to_string(), loader)
    }

    /// Builds a system from a parsed spec; relative paths are taken from `base_dir`;
    /// `origin` names the spec in messages.
    pub fn build(
        spec: SystemSpec,
        base_dir: &Path,
        origin: &str,
        loader: &mut dyn UnitLoader,
    ) -> Result<System, LoadError> {
        let mut problems = Vec::new();
        let mut warnings = Vec::new();
        let ex = &spec.experiment;
        check_experiment(
            ex.start_time,
            ex.stop_time,
            ex.step,
            ex.output_interval,
            &mut problems,
        );
        if ex.threads == 0 {
            problems.push("experiment.threads must be at least 1".into());
        }
        if let Some(vs) = &ex.variable_step {
            if !(vs.min_step > 0.0
                && vs.min_step.is_finite()
                && vs.max_step.is_finite()
                && vs.min_step <= vs.max_step)
            {
                problems.push(format!(
                    "experiment.variable_step: need 0 < min_step <= max_step (got min_step = {}, max_step = {})",
                    vs.min_step, vs.max_step
                ));
            }
            if vs.quantum.is_some_and(|q| !(q > 0.0 && q.is_finite())) {
                problems.push("experiment.variable_step: quantum must be positive".into());
            }
            if !(vs.rtol >= 0.0 && vs.atol >= 0.0 && vs.rtol + vs.atol > 0.0) {
                problems.push(
                    "experiment.variable_step: rtol and atol must be >= 0 and not both 0".into(),
                );
            }
        }

        // Names: units then tables; unique, no dots.
        let mut seen: HashMap<&str, &str> = HashMap::new();
        for (n, kind) in spec
            .units
            .iter()
            .map(|u| (u.name.as_str(), "unit"))
            .chain(spec.tables.iter().map(|t| (t.name.as_str(), "table")))
        {
            if n.is_empty() || n.contains('.') {
                problems.push(format!(
                    "{kind} name '{n}' must be non-empty and contain no '.'"
                ));
            }
            if let Some(prev) = seen.insert(n, kind) {
                problems.push(format!("name '{n}' is used twice (as {prev} and {kind})"));
            }
        }
        for b in &spec.bonds {
            if let Some(prev) = seen.insert(b.name.as_str(), "bond") {
                problems.push(format!(
                    "bond name '{}' is already used by a {prev}",
                    b.name
                ));
            }
        }

        // Load units and tables.
        let mut units: Vec<Option<UnitRt>> = Vec::new();
        for u in &spec.units {
            if u.step_multiple == 0 {
                problems.push(format!(
                    "unit '{}': step_multiple must be at least 1",
                    u.name
                ));
            }
            if u.step_multiple > 1 && ex.variable_step.is_some() {
                problems.push(format!(
                    "unit '{}': step_multiple > 1 cannot be combined with a variable step",
                    u.name
                ));
            }
            let path = base_dir.join(&u.fmu);
            match loader.load(u, &path) {
                Ok(unit) => units.push(Some(UnitRt::new(
                    unit,
                    &u.name,
                    false,
                    u.step_multiple.max(1),
                ))),
                Err(e) => {
                    problems.push(format!(
                        "unit '{}': cannot load {}: {}",
                        u.name,
                        path.display(),
                        e.message
                    ));
                    units.push(None);
                }
            }
        }
        for t in &spec.tables {
            let path = base_dir.join(&t.file);
            match TableUnit::read(&t.name, &path, t.interpolation) {
                Ok(table) => {
                    if table.end_time() < ex.stop_time {
                        warnings.push(format!(
                            "table '{}' ends at t = {} s before the stop time {} s; its last row is held",
                            t.name,
                            table.end_time(),
                            ex.stop_time
                        ));
                    }
                    units.push(Some(UnitRt::new(Box::new(table), &t.name, true, 1)));
                }
                Err(e) => {
                    problems.push(e.to_string());
                    units.push(None);
                }
            }
        }
        let names: Vec<&str> = spec
            .units
            .iter()
            .map(|u| u.name.as_str())
            .chain(spec.tables.iter().map(|t| t.name.as_str()))
            .collect();
        let ifaces: Vec<Option<UnitInterface>> = units
            .iter()
            .map(|u| u.as_ref().map(|u| u.iface.clone()))
            .collect();
        let res = Resolver {
            names: names.clone(),
            ifaces: ifaces.iter().map(Option::as_ref).collect(),
        };

        // Connections (signal ones, then those implied by bonds).
        struct Wire {
            src: (usize, usize),
            dst: (usize, usize),
            scale: Option<f64>,
            label: String,
        }
        let mut wires: Vec<Wire> = Vec::new();
        for c in &spec.connections {
            for to in c.to.items() {
                let label = format!("connection {} -> {}", c.from, to);
                let src = res.var(&c.from, &label);
                let dst = res.var(to, &label);
                match (src, dst) {
                    (Ok(Some(s)), Ok(Some(d))) => wires.push(Wire {
                        src: s,
                        dst: d,
                        scale: c.scale,
                        label,
                    }),
                    (Ok(_), Ok(_)) => {}
                    (s, d) => {
                        if let Err(e) = s {
                            problems.push(e);
                        }
                        if let Err(e) = d {
                            problems.push(e);
                        }
                    }
                }
            }
        }
        let var = |u: usize, v: usize| &ifaces[u].as_ref().expect("resolved").variables[v];
        let mut bond_sides: Vec<Option<[ResolvedSide; 2]>> = Vec::new();
        for b in &spec.bonds {
            let what = format!("bond '{}'", b.name);
            let mut sides = Vec::new();
            for side in [&b.a, &b.b] {
                match resolve_side(&res, side, &what) {
                    Ok(s) => sides.push(s),
                    Err(e) => problems.push(e),
                }
            }
            if sides.len() != 2 || sides.iter().any(Option::is_none) {
                bond_sides.push(None);
                continue;
            }
            let sa = sides[0].clone().expect("checked");
            let sb = sides[1].clone().expect("checked");
            if let (Some(da), Some(db)) = (sa.domain, sb.domain)
                && da != db
            {
                problems.push(format!(
                    "{what}: port {} is {:?} but port {} is {:?}",
                    sa.label, da, sb.label, db
                ));
            }
            let suppliers = [&sa, &sb]
                .iter()
                .filter(|s| s.input == PortInput::Effort)
                .count();
            if suppliers != 1 {
                let both = if suppliers == 0 {
                    "flow (both take the flow as input)"
                } else {
                    "effort (both take the effort as input)"
                };
                problems.push(format!(
                    "{what}: exactly one side must supply the flow, but both sides take the {both}; {} and {} cannot be joined",
                    sa.label, sb.label
                ));
                bond_sides.push(None);
                continue;
            }
            let (sup, rec) = if sa.input == PortInput::Effort {
                (&sa, &sb)
            } else {
                (&sb, &sa)
            };
            let mut ok = true;
            for (s, name, want) in [
                (sup, sup.flow, Causality::Output),
                (sup, sup.effort, Causality::Input),
                (rec, rec.flow, Causality::Input),
                (rec, rec.effort, Causality::Output),
            ] {
                let v = var(s.unit, name);
                if v.causality != want || v.ty != VarType::Real {
                    problems.push(format!(
                        "{what}: {}.{} must be a Real {want} for this causality (it is a {} {})",
                        names[s.unit], v.name, v.ty, v.causality
                    ));
                    ok = false;
                }
            }
            if !ok {
                bond_sides.push(None);
                continue;
            }
            wires.push(Wire {
                src: (sup.unit, sup.flow),
                dst: (rec.unit, rec.flow),
                scale: None,
                label: format!("{what} (flow)"),
            });
            wires.push(Wire {
                src: (rec.unit, rec.effort),
                dst: (sup.unit, sup.effort),
                scale: None,
                label: format!("{what} (effort)"),
            });
            bond_sides.push(Some([sa.clone(), sb.clone()]));
        }

        // Check every wire.
        let mut driven: HashMap<(usize, usize), String> = HashMap::new();
        let mut good_wires = Vec::new();
        for w in wires {
            let (s, d) = (var(w.src.0, w.src.1), var(w.dst.0, w.dst.1));
            let (sn, dn) = (
                format!("{}.{}", names[w.src.0], s.name),
                format!("{}.{}", names[w.dst.0], d.name),
            );
            let mut ok = true;
            if s.causality != Causality::Output {
                problems.push(format!(
                    "{}: {sn} is {}, not an output; only outputs can drive inputs",
                    w.label,
                    with_article(s.causality)
                ));
                ok = false;
            }
            if d.causality != Causality::Input {
                problems.push(format!(
                    "{}: {dn} is {}, not an input (output-to-output or into a non-input)",
                    w.label,
                    with_article(d.causality)
                ));
                ok = false;
            }
            if s.ty != d.ty || s.ty == VarType::String {
                problems.push(format!(
                    "{}: type mismatch, {sn} is {} but {dn} is {}",
                    w.label, s.ty, d.ty
                ));
                ok = false;
            }
            if w.scale.is_some() && s.ty != VarType::Real {
                problems.push(format!(
                    "{}: scale applies to Real variables only ({sn} is {})",
                    w.label, s.ty
                ));
                ok = false;
            }
            if w.scale.is_some_and(|x| !x.is_finite()) {
                problems.push(format!("{}: scale must be finite", w.label));
                ok = false;
            }
            if let (Some(us), Some(ud)) = (&s.unit, &d.unit)
                && us != ud
                && w.scale.is_none()
            {
                problems.push(format!("{}: unit mismatch, {sn} is in '{us}' but {dn} is in '{ud}'; add `scale = <factor>` to convert", w.label));
                ok = false;
            }
            if let Some(prev) = driven.get(&w.dst) {
                problems.push(format!(
                    "input {dn} is driven twice: by {prev} and by {}",
                    w.label
                ));
                ok = false;
            } else {
                driven.insert(w.dst, w.label.clone());
            }
            if ok {
                good_wires.push(w);
            }
        }

        // Parameter and start values.
        let mut init_values = Vec::new();
        for u in &spec.units {
            for (kind, map) in [("parameters", &u.parameters), ("start", &u.start)] {
                for (k, v) in map {
                    let full = format!("{}.{k}", u.name);
                    match resolve_value(
                        &res,
                        &full,
                        &Value::from(v),
                        &format!("unit '{}' {kind}", u.name),
                    ) {
                        Ok(Some((ui, vi, val))) => init_values.push((ui, vi, val)),
                        Ok(None) => {}
                        Err(e) => problems.push(e),
                    }
                }
            }
        }

        // Outputs of interest must resolve.
        for name in &spec.outputs_of_interest.variables {
            if let Err(e) = resolve_recordable(&res, name, &spec, "outputs_of_interest") {
                problems.push(e);
            }
        }
        if let Some(order) = &spec.experiment.order {
            for n in order {
                if let Err(e) = res.unit(n, "experiment.order") {
                    problems.push(e);
                }
            }
            for (i, n) in names.iter().enumerate() {
                if i < spec.units.len() && !order.iter().any(|o| o == n) {
                    problems.push(format!("experiment.order does not list unit '{n}'"));
                }
            }
        }

        if ex.variable_step.is_some() {
            for u in units.iter().flatten() {
                if !u.iface.can_vary_step {
                    problems.push(format!(
                        "unit '{}' cannot change its communication step (canHandleVariableCommunicationStepSize is not true); remove [experiment.variable_step]",
                        u.name
                    ));
                }
            }
        }
        if !problems.is_empty() {
            return Err(LoadError::Invalid {
                origin: origin.to_string(),
                problems,
            });
        }
        let mut units: Vec<UnitRt> = units.into_iter().map(|u| u.expect("no problems")).collect();

        // Unconnected inputs.
        for (ui, u) in units.iter().enumerate() {
            for (vi, v) in u.iface.variables.iter().enumerate() {
                if v.causality == Causality::Input && !driven.contains_key(&(ui, vi)) && !u.is_table
                {
                    let start = v
                        .start
                        .as_ref()
                        .map(|s| s.to_string())
                        .unwrap_or_else(|| "(none declared)".into());
                    warnings.push(format!(
                        "input {}.{} is not connected; it keeps its start value {start}",
                        u.name, v.name
                    ));
                }
            }
        }

        // Exchange buffers: every output, connected inputs.
        let mut slot_of: HashMap<(usize, usize), Slot> = HashMap::new();
        for (ui, u) in units.iter_mut().enumerate() {
            for (vi, v) in u.iface.variables.iter().enumerate() {
                if v.causality == Causality::Output {
                    let slot = match v.ty {
                        VarType::Real => {
                            u.real_out_vrs.push(v.vr);
                            Slot::RealOut(u.real_out_vrs.len() - 1)
                        }
                        VarType::Integer => {
                            u.int_out_vrs.push(v.vr);
                            Slot::IntOut(u.int_out_vrs.len() - 1)
                        }
                        VarType::Boolean => {
                            u.bool_out_vrs.push(v.vr);
                            Slot::BoolOut(u.bool_out_vrs.len() - 1)
                        }
                        VarType::String => continue,
                    };
                    slot_of.insert((ui, vi), slot);
                }
            }
        }
        let mut real_conns = Vec::new();
        let mut int_conns = Vec::new();
        let mut bool_conns = Vec::new();
        for w in &good_wires {
            let d = units[w.dst.0].iface.variables[w.dst.1].clone();
            let src_slot = slot_of[&w.src];
            let du = &mut units[w.dst.0];
            let (list, idx) = match d.ty {
                VarType::Real => {
                    du.real_in_vrs.push(d.vr);
                    slot_of.insert(w.dst, Slot::RealIn(du.real_in_vrs.len() - 1));
                    (&mut real_conns, du.real_in_vrs.len() - 1)
                }
                VarType::Integer => {
                    du.int_in_vrs.push(d.vr);
                    slot_of.insert(w.dst, Slot::IntIn(du.int_in_vrs.len() - 1));
                    (&mut int_conns, du.int_in_vrs.len() - 1)
                }
                VarType::Boolean => {
                    du.bool_in_vrs.push(d.vr);
                    slot_of.insert(w.dst, Slot::BoolIn(du.bool_in_vrs.len() - 1));
                    (&mut bool_conns, du.bool_in_vrs.len() - 1)
                }
                VarType::String => unreachable!("rejected above"),
            };
            let src_idx = match src_slot {
                Slot::RealOut(i) | Slot::IntOut(i) | Slot::BoolOut(i) => i,
                _ => unreachable!("sources are outputs"),
            };
            let conn = Conn {
                src: w.src.0,
                src_idx,
                dst: w.dst.0,
                dst_idx: idx,
                scale: w.scale.unwrap_or(1.0),
                label: w.label.clone(),
            };
            match d.ty {
                VarType::Real => units[w.dst.0].in_real.push(real_conns_len(list)),
                VarType::Integer => units[w.dst.0].in_int.push(real_conns_len(list)),
                _ => units[w.dst.0].in_bool.push(real_conns_len(list)),
            }
            list.push(conn);
        }

        // Bonds.
        let mut bonds = Vec::new();
        for (b, sides) in spec.bonds.iter().zip(&bond_sides) {
            let sides = sides.as_ref().expect("no problems");
            let bi = bonds.len();
            let mk = |k: usize| {
                let ResolvedSide {
                    unit,
                    effort: e,
                    flow: f,
                    sign,
                    label,
                    ..
                } = sides[k].clone();
                Side {
                    unit,
                    effort: slot_of[&(unit, e)],
                    flow: slot_of[&(unit, f)],
                    sign,
                    label,
                    p_start: 0.0,
                    e_step: 0.0,
                    e_total: 0.0,
                }
            };
            let pair = [mk(0), mk(1)];
            units[pair[0].unit].sides.push((bi, 0));
            units[pair[1].unit].sides.push((bi, 1));
            bonds.push(Bond {
                name: b.name.clone(),
                sides: pair,
                max_abs_residual_power: 0.0,
                activity: 0.0,
                last_power_b: 0.0,
            });
        }

        // Gauss–Seidel order.
        let n = units.len();
        // Tables go last: a consumer stepping from t then reads the table at t (inputs held
        // over the step, as fmpy and the FMI standard's examples do), not at t + h.
        let n_units = spec.units.len();
        let mut order = match &spec.experiment.order {
            Some(o) => o
                .iter()
                .map(|name| names.iter().position(|x| x == name).expect("checked"))
                .collect(),
            None => graph_order(
                n_units,
                real_conns
                    .iter()
                    .chain(&int_conns)
                    .chain(&bool_conns)
                    .filter(|c| c.src < n_units && c.dst < n_units)
                    .map(|c| (c.src, c.dst)),
            ),
        };
        order.extend(n_units..n);

        let mut system = System {
            origin: origin.to_string(),
            units,
            real_conns,
            int_conns,
            bool_conns,
            bonds,
            order,
            init_values,
            record: Vec::new(),
            warnings,
            has_run: false,
            spec,
        };
        system
            .setup_recording(&mut slot_of)
            .map_err(|problems| LoadError::Invalid {
                origin: origin.to_string(),
                problems,
            })?;
        for u in &mut system.units {
            u.allocate();
        }
        Ok(system)
    }

    fn setup_recording(
        &mut self,
        slot_of: &mut HashMap<(usize, usize), Slot>,
    ) -> Result<(), Vec<String>> {
        let mut problems = Vec::new();
        let mut chosen: Vec<(usize, usize)> = Vec::new();
        match &self.spec.record.variables {
            None => {
                for (ui, u) in self.units.iter().enumerate() {
                    for (vi, v) in u.iface.variables.iter().enumerate() {
                        if v.causality == Causality::Output && v.ty != VarType::String {
                            chosen.push((ui, vi));
                        }
                    }
                }
            }
            Some(patterns) => {
                for p in patterns {
                    // A pattern matching only variables an earlier pattern already chose
                    // is fine; one matching nothing at all is a mistake.
                    let mut matched = false;
                    for (ui, u) in self.units.iter().enumerate() {
                        for (vi, v) in u.iface.variables.iter().enumerate() {
                            if v.ty != VarType::String
                                && glob_match(p, &format!("{}.{}", u.name, v.name))
                            {
                                matched = true;
                                if !chosen.contains(&(ui, vi)) {
                                    chosen.push((ui, vi));
                                }
                            }
                        }
                    }
                    if !matched
                        && !self
                            .bonds
                            .iter()
                            .any(|b| glob_match(p, &format!("{}.power", b.name)))
                    {
                        let all: Vec<String> = self
                            .units
                            .iter()
                            .flat_map(|u| {
                                u.iface
                                    .variables
                                    .iter()
                                    .map(move |v| format!("{}.{}", u.name, v.name))
                            })
                            .collect();
                        problems.push(format!(
                            "record: pattern '{p}' matches no variable{}",
                            did_you_mean(&nearest(p, all.iter().map(String::as_str)))
                        ));
                    }
                }
            }
        }
        // Outputs of interest are always recorded.
        for name in self.spec.outputs_of_interest.variables.clone() {
            if let Some((u, v)) = split_name(&name)
                && let Some(ui) = self.units.iter().position(|x| x.name == u)
                && let Some(vi) = self.units[ui]
                    .iface
                    .variables
                    .iter()
                    .position(|x| x.name == v)
                && !chosen.contains(&(ui, vi))
            {
                chosen.push((ui, vi));
            }
        }
        for (ui, vi) in chosen {
            let u = &mut self.units[ui];
            let v = &u.iface.variables[vi];
            let slot = match slot_of.get(&(ui, vi)) {
                Some(s) => *s,
                None => {
                    let s = match v.ty {
                        VarType::Real => {
                            u.rec_real_vrs.push(v.vr);
                            Slot::RealRec(u.rec_real_vrs.len() - 1)
                        }
                        VarType::Integer => {
                            u.rec_int_vrs.push(v.vr);
                            Slot::IntRec(u.rec_int_vrs.len() - 1)
                        }
                        VarType::Boolean => {
                            u.rec_bool_vrs.push(v.vr);
                            Slot::BoolRec(u.rec_bool_vrs.len() - 1)
                        }
                        VarType::String => continue,
                    };
                    slot_of.insert((ui, vi), s);
                    s
                }
            };
            self.record.push(Column {
                name: format!("{}.{}", u.name, v.name),
                unit: v.unit.clone().unwrap_or_default(),
                unit_idx: ui,
                slot: Some(slot),
                bond: None,
            });
        }
        let bond_powers = self.spec.record.bond_powers
            || self.spec.record.variables.as_ref().is_some_and(|ps| {
                ps.iter().any(|p| {
                    self.bonds
                        .iter()
                        .any(|b| glob_match(p, &format!("{}.power", b.name)))
                })
            });
        if bond_powers {
            for (bi, b) in self.bonds.iter().enumerate() {
                self.record.push(Column {
                    name: format!("{}.power", b.name),
                    unit: "W".into(),
                    unit_idx: 0,
                    slot: None,
                    bond: Some(bi),
                });
            }
        }
        if problems.is_empty() {
            Ok(())
        } else {
            Err(problems)
        }
    }

    /// Warnings found while loading (unconnected inputs, short tables).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// The spec the system was built from.
    pub fn spec(&self) -> &SystemSpec {
        &self.spec
    }

    /// The `[outputs_of_interest]` variables.
    pub fn outputs_of_interest(&self) -> &[String] {
        &self.spec.outputs_of_interest.variables
    }

    /// Unit names in Gauss–Seidel order (tables last).
    pub fn stepping_order(&self) -> Vec<&str> {
        self.order
            .iter()
            .map(|&i| self.units[i].name.as_str())
            .collect()
    }

    /// Recorded column names.
    pub fn recorded(&self) -> Vec<&str> {
        self.record.iter().map(|c| c.name.as_str()).collect()
    }

    /// Sets a parameter or start value (`Unit.variable`) for all later runs, replacing any
    /// value from the system file.
    pub fn set_value(&mut self, name: &str, value: Value) -> Result<(), LoadError> {
        let names: Vec<&str> = self.units.iter().map(|u| u.name.as_str()).collect();
        let res = Resolver {
            names,
            ifaces: self.units.iter().map(|u| Some(&u.iface)).collect(),
        };
        match resolve_value(&res, name, &value, "set") {
            Ok(Some((ui, vi, v))) => {
                self.init_values.retain(|(u, x, _)| !(*u == ui && *x == vi));
                self.init_values.push((ui, vi, v));
                Ok(())
            }
            Ok(None) => Ok(()),
            Err(e) => Err(LoadError::Invalid {
                origin: self.origin.clone(),
                problems: vec![e],
            }),
        }
    }
}

fn with_article(c: Causality) -> String {
    match c {
        Causality::Input | Causality::Output | Causality::Independent => format!("an {c}"),
        _ => format!("a {c}"),
    }
}

fn real_conns_len(list: &[Conn]) -> usize {
    list.len()
}

fn check_experiment(
    start: f64,
    stop: f64,
    step: f64,
    interval: Option<f64>,
    problems: &mut Vec<String>,
) {
    if !(start.is_finite() && stop.is_finite() && stop > start) {
        problems.push(format!(
            "experiment: stop_time ({stop}) must be greater than start_time ({start})"
        ));
    }
    if !(step > 0.0 && step.is_finite()) {
        problems.push(format!(
            "experiment: step must be positive and finite (got {step})"
        ));
    } else if stop > start && step > stop - start {
        problems.push(format!(
            "experiment: step ({step} s) is longer than the simulated time ({} s)",
            stop - start
        ));
    }
    if let Some(d) = interval
        && !(d > 0.0 && d.is_finite())
    {
        problems.push(format!(
            "experiment: output_interval must be positive (got {d})"
        ));
    }
}

#[derive(Clone)]
struct ResolvedSide {
    unit: usize,
    effort: usize,
    flow: usize,
    sign: f64,
    input: PortInput,
    domain: Option<model_description::EnergyDomain>,
    label: String,
}

fn resolve_side(
    res: &Resolver,
    side: &BondSideSpec,
    what: &str,
) -> Result<Option<ResolvedSide>, String> {
    match side {
        BondSideSpec::Port(full) => {
            let Some((u, p)) = split_name(full) else {
                return Err(format!("{what}: '{full}' is not of the form Unit.port"));
            };
            let ui = res.unit(u, what)?;
            let Some(iface) = res.ifaces[ui] else {
                return Ok(None);
            };
            let Some(port) = iface.ports.iter().find(|x| x.name == p) else {
                let hint = if iface.ports.is_empty() {
                    " (the unit declares no power ports; spell the port out as { unit, effort, flow, input })".to_string()
                } else {
                    did_you_mean(&nearest(p, iface.ports.iter().map(|x| x.name.as_str())))
                };
                return Err(format!("{what}: unit '{u}' has no power port '{p}'{hint}"));
            };
            let find = |v: &str| {
                iface
                    .variables
                    .iter()
                    .position(|x| x.name == v)
                    .ok_or_else(|| format!("{what}: port {full} names variable '{v}', which unit '{u}' does not have"))
            };
            Ok(Some(ResolvedSide {
                unit: ui,
                effort: find(&port.effort)?,
                flow: find(&port.flow)?,
                sign: if port.power_into_unit.unwrap_or(true) {
                    1.0
                } else {
                    -1.0
                },
                input: port.input,
                domain: Some(port.domain),
                label: full.clone(),
            }))
        }
        BondSideSpec::Explicit(x) => {
            let e = res.var(&format!("{}.{}", x.unit, x.effort), what)?;
            let f = res.var(&format!("{}.{}", x.unit, x.flow), what)?;
            let (Some((ui, ei)), Some((_, fi))) = (e, f) else {
                return Ok(None);
            };
            Ok(Some(ResolvedSide {
                unit: ui,
                effort: ei,
                flow: fi,
                sign: if x.power_into_unit { 1.0 } else { -1.0 },
                input: match x.input {
                    PortInputSpec::Effort => PortInput::Effort,
                    PortInputSpec::Flow => PortInput::Flow,
                },
                domain: None,
                label: format!("{}.({},{})", x.unit, x.effort, x.flow),
            }))
        }
    }
}

fn resolve_value(
    res: &Resolver,
    full: &str,
    v: &Value,
    what: &str,
) -> Result<Option<(usize, usize, Value)>, String> {
    let Some((ui, vi)) = res.var(full, what)? else {
        return Ok(None);
    };
    let var = &res.ifaces[ui].expect("resolved").variables[vi];
    if !value_fits(var.ty, v) {
        return Err(format!(
            "{what}: {full} is {} but the value {v} is not",
            var.ty
        ));
    }
    if matches!(
        var.causality,
        Causality::CalculatedParameter | Causality::Independent
    ) || (var.causality == Causality::Output && var.start.is_none())
    {
        return Err(format!(
            "{what}: {full} is {} and cannot be set",
            with_article(var.causality)
        ));
    }
    Ok(Some((ui, vi, v.clone())))
}

fn resolve_recordable(
    res: &Resolver,
    full: &str,
    _spec: &SystemSpec,
    what: &str,
) -> Result<(), String> {
    res.var(full, what).map(|_| ())
}

/// Kahn's order with declaration order as tie-break; a cycle is broken at the remaining
/// unit with the fewest inputs from units not yet placed.
fn graph_order(n: usize, edges: impl Iterator<Item = (usize, usize)>) -> Vec<usize> {
    let edges: Vec<(usize, usize)> = edges.filter(|(s, d)| s != d).collect();
    let mut placed = vec![false; n];
    let mut order = Vec::with_capacity(n);
    while order.len() < n {
        let pending = |u: usize, placed: &[bool]| {
            edges.iter().filter(|(s, d)| *d == u && !placed[*s]).count()
        };
        let next = (0..n)
            .filter(|&u| !placed[u])
            .min_by_key(|&u| (pending(u, &placed), u))
            .expect("some unit left");
        placed[next] = true;
        order.push(next);
    }
    order
}

impl UnitRt {
    fn new(unit: Box<dyn Unit>, name: &str, is_table: bool, step_multiple: u32) -> Self {
        let iface = unit.interface();
        UnitRt {
            unit,
            name: name.to_string(),
            iface,
            is_table,
            step_multiple,
            real_in_vrs: Vec::new(),
            real_out_vrs: Vec::new(),
            int_in_vrs: Vec::new(),
            int_out_vrs: Vec::new(),
            bool_in_vrs: Vec::new(),
            bool_out_vrs: Vec::new(),
            buf: Buffers::default(),
            backup: Buffers::default(),
            rec_real_vrs: Vec::new(),
            rec_real: Vec::new(),
            rec_int_vrs: Vec::new(),
            rec_int: Vec::new(),
            rec_bool_vrs: Vec::new(),
            rec_bool: Vec::new(),
            in_real: Vec::new(),
            in_int: Vec::new(),
            in_bool: Vec::new(),
            sides: Vec::new(),
            active: true,
            h_now: 0.0,
            pending: None,
            do_step_ns: 0,
            steps: 0,
            timing: true,
        }
    }

    fn allocate(&mut self) {
        self.buf = Buffers {
            real_in: vec![0.0; self.real_in_vrs.len()],
            real_out: vec![0.0; self.real_out_vrs.len()],
            int_in: vec![0; self.int_in_vrs.len()],
            int_out: vec![0; self.int_out_vrs.len()],
            bool_in: vec![false; self.bool_in_vrs.len()],
            bool_out: vec![false; self.bool_out_vrs.len()],
        };
        self.backup = self.buf.clone();
        self.rec_real = vec![0.0; self.rec_real_vrs.len()];
        self.rec_int = vec![0; self.rec_int_vrs.len()];
        self.rec_bool = vec![false; self.rec_bool_vrs.len()];
    }

    fn real(&self, slot: Slot) -> f64 {
        match slot {
            Slot::RealIn(i) => self.buf.real_in[i],
            Slot::RealOut(i) => self.buf.real_out[i],
            Slot::IntIn(i) => self.buf.int_in[i] as f64,
            Slot::IntOut(i) => self.buf.int_out[i] as f64,
            Slot::BoolIn(i) => f64::from(u8::from(self.buf.bool_in[i])),
            Slot::BoolOut(i) => f64::from(u8::from(self.buf.bool_out[i])),
            Slot::RealRec(i) => self.rec_real[i],
            Slot::IntRec(i) => self.rec_int[i] as f64,
            Slot::BoolRec(i) => f64::from(u8::from(self.rec_bool[i])),
        }
    }

    fn set_inputs(&mut self) -> Result<(), UnitError> {
        self.unit.set_real(&self.real_in_vrs, &self.buf.real_in)?;
        self.unit.set_integer(&self.int_in_vrs, &self.buf.int_in)?;
        self.unit.set_boolean(&self.bool_in_vrs, &self.buf.bool_in)
    }

    fn get_outputs(&mut self) -> Result<(), UnitError> {
        self.unit
            .get_real(&self.real_out_vrs, &mut self.buf.real_out)?;
        self.unit
            .get_integer(&self.int_out_vrs, &mut self.buf.int_out)?;
        self.unit
            .get_boolean(&self.bool_out_vrs, &mut self.buf.bool_out)
    }

    fn get_recorded(&mut self) -> Result<(), UnitError> {
        self.unit.get_real(&self.rec_real_vrs, &mut self.rec_real)?;
        self.unit
            .get_integer(&self.rec_int_vrs, &mut self.rec_int)?;
        self.unit
            .get_boolean(&self.rec_bool_vrs, &mut self.rec_bool)
    }

    fn timed_step(&mut self, t: f64) {
        if self.timing {
            let t0 = Instant::now();
            self.pending = self.unit.do_step(t, self.h_now).err();
            self.do_step_ns += t0.elapsed().as_nanos();
        } else {
            self.pending = self.unit.do_step(t, self.h_now).err();
        }
        self.steps += 1;
    }

    fn failure(&self, time: f64, call: &str, mut error: UnitError) -> UnitFailure {
        if error.log.is_empty() {
            error.log = self.unit.log_messages();
        }
        UnitFailure {
            unit: self.name.clone(),
            time,
            call: call.to_string(),
            error,
        }
    }
}

/// State of one run.
struct Run {
    start: f64,
    stop: f64,
    h: f64,
    algorithm: Algorithm,
    threads: usize,
    interval: f64,
    next_record: f64,
    rec_time: Vec<f64>,
    rec: Vec<Vec<f64>>,
    bond_time: Vec<f64>,
    bond_rec: Vec<Vec<f64>>,
    steps: u64,
    rejected: u64,
    h_min_used: f64,
    h_max_used: f64,
    t: f64,
    /// Worker threads for threaded Jacobi.
    pool: Option<Pool>,
}

/// A unit handed to a worker thread for one `do_step`.
struct Job {
    index: usize,
    unit: Box<dyn Unit>,
    t: f64,
    h: f64,
    timed: bool,
}

/// A worker's answer.
struct Done {
    index: usize,
    unit: Box<dyn Unit>,
    result: Result<(), UnitError>,
    ns: u128,
}

/// Persistent workers for threaded Jacobi: bounded channels (preallocated), units move
/// to a worker and back by pointer.
struct Pool {
    jobs: Vec<std::sync::mpsc::SyncSender<Job>>,
    done: std::sync::mpsc::Receiver<Done>,
}

/// Stands in for a unit while a worker steps it (a zero-sized box: no allocation).
struct Parked;

impl Unit for Parked {
    fn name(&self) -> &str {
        "(unit being stepped by a worker)"
    }
    fn interface(&self) -> UnitInterface {
        UnitInterface::default()
    }
    fn setup_experiment(
        &mut self,
        _: f64,
        _: Option<f64>,
        _: Option<f64>,
    ) -> Result<(), UnitError> {
        Err(UnitError::unsupported("a parked unit"))
    }
    fn enter_initialization(&mut self) -> Result<(), UnitError> {
        Err(UnitError::unsupported("a parked unit"))
    }
    fn exit_initialization(&mut self) -> Result<(), UnitError> {
        Err(UnitError::unsupported("a parked unit"))
    }
    fn set_real(&mut self, _: &[u32], _: &[f64]) -> Result<(), UnitError> {
        Err(UnitError::unsupported("a parked unit"))
    }
    fn get_real(&mut self, _: &[u32], _: &mut [f64]) -> Result<(), UnitError> {
        Err(UnitError::unsupported("a parked unit"))
    }
    fn do_step(&mut self, _: f64, _: f64) -> Result<(), UnitError> {
        Err(UnitError::unsupported("a parked unit"))
    }
}

fn worker(jobs: std::sync::mpsc::Receiver<Job>, done: std::sync::mpsc::SyncSender<Done>) {
    while let Ok(mut job) = jobs.recv() {
        let (result, ns) = if job.timed {
            let t0 = Instant::now();
            let r = job.unit.do_step(job.t, job.h);
            (r, t0.elapsed().as_nanos())
        } else {
            (job.unit.do_step(job.t, job.h), 0)
        };
        if done
            .send(Done {
                index: job.index,
                unit: job.unit,
                result,
                ns,
            })
            .is_err()
        {
            break;
        }
    }
}

impl System {
    fn propagate_into(&mut self, u: usize) {
        for k in 0..self.units[u].in_real.len() {
            let c = &self.real_conns[self.units[u].in_real[k]];
            let v = self.units[c.src].buf.real_out[c.src_idx] * c.scale;
            let idx = c.dst_idx;
            self.units[u].buf.real_in[idx] = v;
        }
        for k in 0..self.units[u].in_int.len() {
            let c = &self.int_conns[self.units[u].in_int[k]];
            let v = self.units[c.src].buf.int_out[c.src_idx];
            let idx = c.dst_idx;
            self.units[u].buf.int_in[idx] = v;
        }
        for k in 0..self.units[u].in_bool.len() {
            let c = &self.bool_conns[self.units[u].in_bool[k]];
            let v = self.units[c.src].buf.bool_out[c.src_idx];
            let idx = c.dst_idx;
            self.units[u].buf.bool_in[idx] = v;
        }
    }

    fn side_power(&self, b: usize, s: usize) -> f64 {
        let side = &self.bonds[b].sides[s];
        let u = &self.units[side.unit];
        side.sign * u.real(side.effort) * u.real(side.flow)
    }

    /// Records the power into each bond side of unit `u` as it starts a step.
    fn mark_step_start(&mut self, u: usize) {
        for k in 0..self.units[u].sides.len() {
            let (b, s) = self.units[u].sides[k];
            let p = self.side_power(b, s);
            self.bonds[b].sides[s].p_start = p;
        }
    }

    /// Adds the trapezoidal energy into each bond side of unit `u` over its step.
    fn mark_step_end(&mut self, u: usize) {
        let h = self.units[u].h_now;
        for k in 0..self.units[u].sides.len() {
            let (b, s) = self.units[u].sides[k];
            let p = self.side_power(b, s);
            let side = &mut self.bonds[b].sides[s];
            side.e_step += 0.5 * (side.p_start + p) * h;
        }
    }

    fn initialize(&mut self, start: f64, stop: f64) -> Result<(), RunError> {
        let tolerance = self.spec.experiment.tolerance;
        // Parameters and start values, before initialization mode.
        for k in 0..self.init_values.len() {
            let (ui, vi, ref v) = self.init_values[k];
            let u = &mut self.units[ui];
            let var = &u.iface.variables[vi];
            let vr = [var.vr];
            let r = match (var.ty, v) {
                (VarType::Real, v) => u.unit.set_real(&vr, &[v.as_f64().unwrap_or(f64::NAN)]),
                (VarType::Integer, Value::Integer(i)) => match i32::try_from(*i) {
                    Ok(i) => u.unit.set_integer(&vr, &[i]),
                    Err(_) => Err(UnitError::error(format!(
                        "{} = {i} does not fit in a 32-bit integer",
                        var.name
                    ))),
                },
                (VarType::Boolean, Value::Boolean(b)) => u.unit.set_boolean(&vr, &[*b]),
                (VarType::String, Value::String(s)) => u.unit.set_string(&vr, &[s.as_str()]),
                _ => Err(UnitError::error(format!("{} has the wrong type", var.name))),
            };
            if let Err(e) = r {
                let call = format!("setting {} = {v}", var.name);
                return Err(RunError::Init(u.failure(start, &call, e)));
            }
        }
        for u in &mut self.units {
            u.unit
                .setup_experiment(start, Some(stop), tolerance)
                .map_err(|e| RunError::Init(u.failure(start, "setupExperiment", e)))?;
        }
        for u in &mut self.units {
            u.unit
                .enter_initialization()
                .map_err(|e| RunError::Init(u.failure(start, "enterInitializationMode", e)))?;
        }
        // Fixed point: propagate connected values until nothing changes.
        let max_passes = self.units.len() + 50;
        let mut changed: Vec<usize> = Vec::new();
        for pass in 0..=max_passes {
            changed.clear();
            for k in 0..self.order.len() {
                let u = self.order[k];
                self.propagate_into(u);
                let rt = &mut self.units[u];
                rt.set_inputs().map_err(|e| {
                    RunError::Init(rt.failure(start, "setting inputs at initialization", e))
                })?;
                let before = rt.buf.clone();
                rt.get_outputs().map_err(|e| {
                    RunError::Init(rt.failure(start, "getting outputs at initialization", e))
                })?;
                let same_real = before
                    .real_out
                    .iter()
                    .zip(&rt.buf.real_out)
                    .all(|(a, b)| a == b || (a - b).abs() <= 1e-12 * a.abs().max(b.abs()));
                if pass > 0
                    && !(same_real
                        && before.int_out == rt.buf.int_out
                        && before.bool_out == rt.buf.bool_out)
                {
                    changed.push(u);
                }
                if rt.buf.real_out.iter().any(|x| !x.is_finite()) {
                    let bad: Vec<String> = rt
                        .real_out_vrs
                        .iter()
                        .zip(&rt.buf.real_out)
                        .filter(|(_, x)| !x.is_finite())
                        .filter_map(|(vr, _)| {
                            rt.iface
                                .variables
                                .iter()
                                .find(|v| v.vr == *vr && v.ty == VarType::Real)
                                .map(|v| v.name.clone())
                        })
                        .collect();
                    return Err(RunError::InitLoop(format!(
                        "initialization: unit '{}' returned non-finite outputs ({}) in pass {}",
                        rt.name,
                        bad.join(", "),
                        pass + 1
                    )));
                }
            }
            if pass > 0 && changed.is_empty() {
                break;
            }
            if pass == max_passes {
                let in_loop: Vec<&str> = changed
                    .iter()
                    .map(|&u| self.units[u].name.as_str())
                    .collect();
                let wires: Vec<&str> = self
                    .real_conns
                    .iter()
                    .chain(&self.int_conns)
                    .chain(&self.bool_conns)
                    .filter(|c| changed.contains(&c.src) && changed.contains(&c.dst))
                    .map(|c| c.label.as_str())
                    .collect();
                return Err(RunError::InitLoop(format!(
                    "initialization: connected values did not settle after {} passes: an algebraic loop through units {} via {}",
                    max_passes,
                    in_loop.join(", "),
                    if wires.is_empty() {
                        "their connections".to_string()
                    } else {
                        wires.join(", ")
                    }
                )));
            }
        }
        for u in &mut self.units {
            u.unit
                .exit_initialization()
                .map_err(|e| RunError::Init(u.failure(start, "exitInitializationMode", e)))?;
        }
        for k in 0..self.units.len() {
            let rt = &mut self.units[k];
            rt.get_outputs().map_err(|e| {
                RunError::Init(rt.failure(start, "getting outputs after initialization", e))
            })?;
        }
        for k in 0..self.order.len() {
            let u = self.order[k];
            self.propagate_into(u);
        }
        Ok(())
    }

    fn record_row(&mut self, run: &mut Run, t: f64) -> Result<(), UnitFailure> {
        for k in 0..self.units.len() {
            let rt = &mut self.units[k];
            if !(rt.rec_real_vrs.is_empty()
                && rt.rec_int_vrs.is_empty()
                && rt.rec_bool_vrs.is_empty())
            {
                rt.get_recorded()
                    .map_err(|e| rt.failure(t, "getting recorded variables", e))?;
            }
        }
        run.rec_time.push(t);
        for (c, col) in self.record.iter().zip(run.rec.iter_mut()) {
            let v = match (c.slot, c.bond) {
                (Some(s), _) => self.units[c.unit_idx].real(s),
                (None, Some(b)) => self.bonds[b].last_power_b,
                _ => f64::NAN,
            };
            col.push(v);
        }
        Ok(())
    }

    fn record_bonds(&mut self, run: &mut Run, t: f64, h: f64) {
        if self.bonds.is_empty() {
            return;
        }
        run.bond_time.push(t);
        for (b, bond) in self.bonds.iter().enumerate() {
            let [a, bb] = &bond.sides;
            let (pa, pb) = if h > 0.0 {
                (a.e_step / h, bb.e_step / h)
            } else {
                (0.0, 0.0)
            };
            let cols = &mut run.bond_rec[5 * b..5 * b + 5];
            cols[0].push(pa);
            cols[1].push(pb);
            cols[2].push(pa + pb);
            cols[3].push(bb.e_total);
            cols[4].push(a.e_total + bb.e_total);
        }
    }

    /// Steps every active unit once from `t` (one base step of length `h`).
    fn macro_step(
        &mut self,
        run: &Run,
        t: f64,
        base_index: u64,
        h: f64,
    ) -> Result<(), UnitFailure> {
        for rt in &mut self.units {
            let k = u64::from(rt.step_multiple);
            rt.active = base_index.is_multiple_of(k);
            rt.h_now = if k == 1 {
                h
            } else {
                (h * k as f64).min(run.stop - t)
            };
        }
        for b in &mut self.bonds {
            b.sides[0].e_step = 0.0;
            b.sides[1].e_step = 0.0;
        }
        match run.algorithm {
            Algorithm::GaussSeidel => {
                for k in 0..self.order.len() {
                    let u = self.order[k];
                    if !self.units[u].active {
                        continue;
                    }
                    self.propagate_into(u);
                    self.step_unit(u, t)?;
                }
            }
            Algorithm::Jacobi => {
                for k in 0..self.order.len() {
                    let u = self.order[k];
                    if self.units[u].active {
                        self.propagate_into(u);
                    }
                }
                for u in 0..self.units.len() {
                    if self.units[u].active {
                        let rt = &mut self.units[u];
                        rt.set_inputs()
                            .map_err(|e| rt.failure(t, "setting inputs", e))?;
                        self.mark_step_start(u);
                    }
                }
                if let Some(pool) = run.pool.as_ref() {
                    // Hand active units (a pointer move) to the workers round robin; every
                    // `slots`-th one the master steps itself meanwhile.
                    let slots = pool.jobs.len() + 1;
                    let mut sent = 0;
                    let mut k = 0;
                    for u in 0..self.units.len() {
                        if !self.units[u].active {
                            continue;
                        }
                        k += 1;
                        if k % slots == 0 {
                            continue;
                        }
                        let unit = std::mem::replace(&mut self.units[u].unit, Box::new(Parked));
                        let job = Job {
                            index: u,
                            unit,
                            t,
                            h: self.units[u].h_now,
                            timed: self.units[u].timing,
                        };
                        pool.jobs[(k % slots) - 1]
                            .send(job)
                            .expect("worker threads live for the whole run");
                        sent += 1;
                    }
                    let mut k = 0;
                    for rt in self.units.iter_mut().filter(|r| r.active) {
                        k += 1;
                        if k % slots == 0 {
                            rt.timed_step(t);
                        }
                    }
                    for _ in 0..sent {
                        let done = pool
                            .done
                            .recv()
                            .expect("worker threads live for the whole run");
                        let rt = &mut self.units[done.index];
                        rt.unit = done.unit;
                        rt.pending = done.result.err();
                        rt.do_step_ns += done.ns;
                        rt.steps += 1;
                    }
                } else {
                    for rt in self.units.iter_mut().filter(|r| r.active) {
                        rt.timed_step(t);
                    }
                }
                for u in 0..self.units.len() {
                    if !self.units[u].active {
                        continue;
                    }
                    let rt = &mut self.units[u];
                    if let Some(e) = rt.pending.take() {
                        return Err(rt.failure(t, "doStep", e));
                    }
                    rt.get_outputs()
                        .map_err(|e| rt.failure(t + rt.h_now, "getting outputs", e))?;
                    self.mark_step_end(u);
                }
            }
        }
        for b in &mut self.bonds {
            let (ea, eb) = (b.sides[0].e_step, b.sides[1].e_step);
            b.sides[0].e_total += ea;
            b.sides[1].e_total += eb;
            b.activity += eb.abs();
            b.last_power_b = eb / h;
            b.max_abs_residual_power = b.max_abs_residual_power.max(((ea + eb) / h).abs());
        }
        Ok(())
    }

    fn step_unit(&mut self, u: usize, t: f64) -> Result<(), UnitFailure> {
        {
            let rt = &mut self.units[u];
            rt.set_inputs()
                .map_err(|e| rt.failure(t, "setting inputs", e))?;
        }
        self.mark_step_start(u);
        let rt = &mut self.units[u];
        rt.timed_step(t);
        if let Some(e) = rt.pending.take() {
            return Err(rt.failure(t, "doStep", e));
        }
        rt.get_outputs()
            .map_err(|e| rt.failure(t + rt.h_now, "getting outputs", e))?;
        self.mark_step_end(u);
        Ok(())
    }

    /// Energy residual error of the last step relative to the tolerances (<= 1 accepts).
    fn energy_error(&self, rtol: f64, atol: f64) -> f64 {
        let mut worst: f64 = 0.0;
        for b in &self.bonds {
            let (ea, eb) = (b.sides[0].e_step, b.sides[1].e_step);
            let moved = 0.5 * (ea.abs() + eb.abs());
            worst = worst.max((ea + eb).abs() / (atol + rtol * moved));
        }
        worst
    }

    fn save_all(&mut self, t: f64) -> Result<(), UnitFailure> {
        for rt in &mut self.units {
            rt.unit
                .save_state()
                .map_err(|e| rt.failure(t, "saving the state", e))?;
            rt.backup.clone_from(&rt.buf);
        }
        Ok(())
    }

    fn restore_all(&mut self, t: f64) -> Result<(), UnitFailure> {
        for rt in &mut self.units {
            rt.unit
                .restore_state()
                .map_err(|e| rt.failure(t, "restoring the state", e))?;
            rt.buf.clone_from(&rt.backup);
        }
        Ok(())
    }

    /// Runs the system from the start time to the stop time.
    pub fn run(&mut self, mut options: RunOptions) -> Result<RunResult, RunError> {
        let wall = Instant::now();
        if self.has_run {
            for rt in &mut self.units {
                rt.unit.reset().map_err(|e| {
                    RunError::NotResettable(format!("unit '{}': {}", rt.name, e.message))
                })?;
                rt.do_step_ns = 0;
                rt.steps = 0;
            }
            for b in &mut self.bonds {
                for s in &mut b.sides {
                    s.e_total = 0.0;
                }
                b.activity = 0.0;
                b.max_abs_residual_power = 0.0;
                b.last_power_b = 0.0;
            }
        }
        self.has_run = true;
        for rt in &mut self.units {
            rt.timing = !options.no_unit_timing;
        }
        // Values from the options hold for this run only.
        let file_values = self.init_values.clone();
        let outcome = self.run_with(&mut options, wall);
        self.init_values = file_values;
        outcome
    }

    fn run_with(&mut self, options: &mut RunOptions, wall: Instant) -> Result<RunResult, RunError> {
        for (name, value) in std::mem::take(&mut options.set) {
            self.set_value(&name, value)?;
        }
        let ex = self.spec.experiment.clone();
        let start = ex.start_time;
        let stop = options.stop_time.unwrap_or(ex.stop_time);
        let h = options.step.unwrap_or(ex.step);
        let interval = options.output_interval.or(ex.output_interval).unwrap_or(h);
        let mut problems = Vec::new();
        check_experiment(start, stop, h, Some(interval), &mut problems);
        if !problems.is_empty() {
            return Err(RunError::Setup(LoadError::Invalid {
                origin: self.origin.clone(),
                problems,
            }));
        }
        let algorithm = options.algorithm.unwrap_or(ex.algorithm);
        let variable = ex.variable_step.clone();
        let n_fixed = ((stop - start) / h - 1e-9).ceil().max(1.0) as u64;
        let (rows, bond_rows) = match &variable {
            None => (
                (n_fixed as f64 * h / interval).ceil() as usize + 2,
                n_fixed as usize + 2,
            ),
            Some(vs) => {
                let est = ((stop - start) / vs.max_step).ceil() as usize * 4 + 16;
                (
                    ((stop - start) / interval).ceil() as usize + 2 + est.min(1 << 20),
                    est.min(1 << 20),
                )
            }
        };
        let mut run = Run {
            start,
            stop,
            h,
            algorithm,
            threads: ex.threads.max(1),
            interval,
            next_record: start + interval,
            rec_time: Vec::with_capacity(rows),
            rec: (0..self.record.len())
                .map(|_| Vec::with_capacity(rows))
                .collect(),
            bond_time: Vec::with_capacity(bond_rows),
            bond_rec: (0..5 * self.bonds.len())
                .map(|_| Vec::with_capacity(bond_rows))
                .collect(),
            steps: 0,
            rejected: 0,
            h_min_used: f64::INFINITY,
            h_max_used: 0.0,
            t: start,
            pool: None,
        };
        self.initialize(start, stop)?;
        for b in 0..self.bonds.len() {
            let pb = self.side_power(b, 1);
            self.bonds[b].last_power_b = pb;
        }
        let threaded = run.threads > 1 && algorithm == Algorithm::Jacobi && self.units.len() > 1;
        let mut body = |system: &mut System, run: &mut Run| {
            system.record_row(run, start).and_then(|()| {
                system.record_bonds(run, start, 0.0);
                match &variable {
                    None => system.run_fixed(run, n_fixed, &mut options.progress),
                    Some(vs) => system.run_variable(run, vs, &mut options.progress),
                }
            })
        };
        let outcome = if threaded {
            let n = self.units.len();
            std::thread::scope(|s| {
                let (done_tx, done_rx) = std::sync::mpsc::sync_channel(n);
                let mut jobs = Vec::new();
                // The master thread is one of the `threads`.
                for _ in 1..run.threads.min(n) {
                    let (tx, rx) = std::sync::mpsc::sync_channel(n);
                    let done = done_tx.clone();
                    s.spawn(move || worker(rx, done));
                    jobs.push(tx);
                }
                drop(done_tx);
                run.pool = Some(Pool {
                    jobs,
                    done: done_rx,
                });
                let outcome = body(self, &mut run);
                // Dropping the senders ends the workers before the scope joins them.
                run.pool = None;
                outcome
            })
        } else {
            body(self, &mut run)
        };
        if outcome.is_ok() {
            for rt in &mut self.units {
                if let Err(e) = rt.unit.terminate() {
                    self.warnings.push(format!(
                        "unit '{}': terminate failed: {}",
                        rt.name, e.message
                    ));
                }
            }
        }
        let result = self.collect(run, wall);
        match outcome {
            Ok(()) => Ok(result),
            Err(failure) => {
                for rt in &mut self.units {
                    let _ = rt.unit.terminate();
                }
                Err(RunError::Failed {
                    failure,
                    partial: Box::new(result),
                })
            }
        }
    }

    fn run_fixed(
        &mut self,
        run: &mut Run,
        n: u64,
        progress: &mut Option<Box<dyn FnMut(f64, f64) + Send>>,
    ) -> Result<(), UnitFailure> {
        let every = (run.interval / run.h).round().max(1.0) as u64;
        let progress_every = (n / 200).max(1);
        for k in 0..n {
            let t = run.start + k as f64 * run.h;
            let t_next = if k + 1 == n {
                run.stop
            } else {
                run.start + (k + 1) as f64 * run.h
            };
            let h = t_next - t;
            self.macro_step(run, t, k, h)?;
            run.steps += 1;
            run.h_min_used = run.h_min_used.min(h);
            run.h_max_used = run.h_max_used.max(h);
            run.t = t_next;
            self.record_bonds(run, t_next, h);
            if (k + 1) % every == 0 || k + 1 == n {
                self.record_row(run, t_next)?;
            }
            if let Some(p) = progress.as_mut()
                && (k + 1) % progress_every == 0
            {
                p(t_next, run.stop);
            }
        }
        Ok(())
    }

    fn run_variable(
        &mut self,
        run: &mut Run,
        vs: &crate::spec::VariableStepSpec,
        progress: &mut Option<Box<dyn FnMut(f64, f64) + Send>>,
    ) -> Result<(), UnitFailure> {
        let rollback = vs.rollback && self.units.iter().all(|u| u.iface.can_save_state);
        if vs.rollback && !rollback {
            let cannot: Vec<&str> = self
                .units
                .iter()
                .filter(|u| !u.iface.can_save_state)
                .map(|u| u.name.as_str())
                .collect();
            self.warnings.push(format!(
                "variable step without rollback: units {} cannot save their state",
                cannot.join(", ")
            ));
        }
        let mut h = run.h.clamp(vs.min_step, vs.max_step);
        let mut t = run.start;
        let mut err_prev: f64 = 1.0;
        let mut next_progress = run.start;
        let mut index = 0u64;
        let mut quanta = 0u64;
        while t < run.stop - 1e-12 * run.stop.abs().max(1.0) {
            // Never leave a remainder shorter than the minimum step before the stop time.
            let left = run.stop - t;
            let h_step = if left <= h + vs.min_step {
                if left <= vs.max_step {
                    left
                } else {
                    0.5 * left
                }
            } else {
                h
            };
            // With a quantum, time is counted in whole quanta so every step is an exact
            // multiple (no drift from adding steps up).
            let (h_step, quanta_next) = match vs.quantum {
                Some(q) => {
                    let next = quanta + ((h_step / q).round().max(1.0) as u64);
                    let t_next = run.start + next as f64 * q;
                    if t_next >= run.stop - 0.5 * q {
                        (left, next)
                    } else {
                        (t_next - t, next)
                    }
                }
                None => (h_step, 0),
            };
            if rollback {
                self.save_all(t)?;
            }
            if let Err(failure) = self.macro_step(run, t, index, h_step) {
                // A unit that discards a too large step gets it again, halved.
                if rollback
                    && failure.error.kind == crate::unit::FailureKind::Discard
                    && h_step > vs.min_step * (1.0 + 1e-12)
                {
                    self.restore_all(t)?;
                    run.rejected += 1;
                    h = (0.5 * h_step).max(vs.min_step);
                    continue;
                }
                return Err(failure);
            }
            let err = self.energy_error(vs.rtol, vs.atol);
            // PI controller on the residual energy per step (which scales as h^2).
            let factor = if err <= f64::EPSILON {
                2.0
            } else {
                0.9 * err.powf(-0.35) * (err_prev / err).powf(0.1)
            };
            let factor = factor.clamp(0.2, 2.0);
            if err > 1.0 && rollback && h_step > vs.min_step * (1.0 + 1e-12) {
                // Undo this step's bookkeeping and try again with a smaller step.
                for b in &mut self.bonds {
                    let (ea, eb) = (b.sides[0].e_step, b.sides[1].e_step);
                    b.sides[0].e_total -= ea;
                    b.sides[1].e_total -= eb;
                    b.activity -= eb.abs();
                }
                self.restore_all(t)?;
                run.rejected += 1;
                h = (h_step * factor.min(0.5)).max(vs.min_step);
                continue;
            }
            index += 1;
            t = match vs.quantum {
                Some(q) if t + h_step < run.stop => run.start + quanta_next as f64 * q,
                _ => t + h_step,
            };
            quanta = quanta_next;
            run.t = t;
            run.steps += 1;
            run.h_min_used = run.h_min_used.min(h_step);
            run.h_max_used = run.h_max_used.max(h_step);
            self.record_bonds(run, t, h_step);
            if t >= run.next_record - 1e-12 * run.interval || t >= run.stop - 1e-12 {
                self.record_row(run, t)?;
                while run.next_record <= t + 1e-12 * run.interval {
                    run.next_record += run.interval;
                }
            }
            err_prev = err.max(1e-10);
            h = (h_step * factor).clamp(vs.min_step, vs.max_step);
            if let Some(p) = progress.as_mut()
                && t >= next_progress
            {
                p(t, run.stop);
                next_progress = t + (run.stop - run.start) / 200.0;
            }
        }
        Ok(())
    }

    fn collect(&mut self, run: Run, wall: Instant) -> RunResult {
        let mut final_values = BTreeMap::new();
        for rt in &mut self.units {
            for v in &rt.iface.variables {
                let x = match v.ty {
                    VarType::Real => {
                        let mut o = [0.0];
                        rt.unit.get_real(&[v.vr], &mut o).ok().map(|()| o[0])
                    }
                    VarType::Integer => {
                        let mut o = [0];
                        rt.unit
                            .get_integer(&[v.vr], &mut o)
                            .ok()
                            .map(|()| f64::from(o[0]))
                    }
                    VarType::Boolean => {
                        let mut o = [false];
                        rt.unit
                            .get_boolean(&[v.vr], &mut o)
                            .ok()
                            .map(|()| f64::from(u8::from(o[0])))
                    }
                    VarType::String => None,
                };
                if let Some(x) = x {
                    final_values.insert(format!("{}.{}", rt.name, v.name), x);
                }
            }
        }
        let mut bond_names = Vec::new();
        for b in &self.bonds {
            for suffix in [
                "power_a",
                "power_b",
                "residual_power",
                "energy",
                "residual_energy",
            ] {
                bond_names.push(format!("{}.{suffix}", b.name));
            }
        }
        RunResult {
            names: self.record.iter().map(|c| c.name.clone()).collect(),
            units: self.record.iter().map(|c| c.unit.clone()).collect(),
            time: run.rec_time,
            columns: run.rec,
            bond_names,
            bond_time: run.bond_time,
            bond_columns: run.bond_rec,
            bonds: self
                .bonds
                .iter()
                .map(|b| BondSummary {
                    name: b.name.clone(),
                    a: b.sides[0].label.clone(),
                    b: b.sides[1].label.clone(),
                    energy_transferred: b.sides[1].e_total,
                    energy_into_a: b.sides[0].e_total,
                    residual_energy: b.sides[0].e_total + b.sides[1].e_total,
                    max_abs_residual_power: b.max_abs_residual_power,
                    activity: b.activity,
                })
                .collect(),
            unit_stats: self
                .units
                .iter()
                .map(|u| UnitStats {
                    name: u.name.clone(),
                    do_step_seconds: u.timing.then_some(u.do_step_ns as f64 * 1e-9),
                    steps: u.steps,
                })
                .collect(),
            steps: run.steps,
            rejected_steps: run.rejected,
            step_range: if run.steps == 0 {
                (0.0, 0.0)
            } else {
                (run.h_min_used, run.h_max_used)
            },
            wall_time: wall.elapsed().as_secs_f64(),
            final_time: run.t,
            final_values,
            warnings: self.warnings.clone(),
        }
    }
}

/// Units in the system, for tools (`Unit` names with their interfaces).
impl System {
    /// Log lines each unit received so far (FMU log forwarding for `--verbose`).
    pub fn unit_logs(&self) -> Vec<(String, Vec<String>)> {
        self.units
            .iter()
            .filter(|u| !u.is_table)
            .map(|u| (u.name.clone(), u.unit.log_messages()))
            .collect()
    }

    /// Name and interface of every unit and table.
    pub fn interfaces(&self) -> Vec<(&str, &UnitInterface)> {
        self.units
            .iter()
            .map(|u| (u.name.as_str(), &u.iface))
            .collect()
    }

    /// Path of a unit's FMU as given in the file, resolved against `base_dir`.
    pub fn fmu_path(&self, unit: &str, base_dir: &Path) -> Option<PathBuf> {
        self.spec
            .units
            .iter()
            .find(|u| u.name == unit)
            .map(|u| base_dir.join(&u.fmu))
    }
}
