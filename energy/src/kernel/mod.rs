//! Ahead-of-time kernels: the index-heavy parts of an evaluation — velocities and flows,
//! the layer's linear laws, generalized forces, accelerations, constraint forces,
//! derivatives and powers — for one structural pattern, as straight-line Rust that
//! [`generate`] writes and a model crate compiles in (`cargo xtask kernels`).
//!
//! Why: interpreting the plan costs 8–25 instructions per row term (indices loaded and
//! checked); the generated code has the indices as constants and costs 2–3. A model
//! lists its kernels in [`crate::EnergyModel::kernels`]; a unit whose layout has exactly
//! a kernel's pattern (typically: nothing removed) runs it, every other removal set is
//! interpreted. Both do the same floating-point operations in the same order, so the
//! results are identical bit for bit (the models' tests compare them).
//!
//! Supported: layouts without triads or modulated inertia rows ([`pattern`] says why it
//! refuses). A layout without massless coordinates runs whole compiled evaluations
//! (`prepare`, the model's laws, `respond`, `finish`); massless coordinates keep their
//! interpreted Newton solve, which calls the compiled pieces. Modulated rows and
//! constraints are fine: values (coefficients, projections, masses) are read from the
//! layout at run time; compiled in are the pattern (which index goes where) and the
//! exact ±1 values of what cannot change after setup — the coefficients of rows not
//! declared modulated (`Kinematics` refuses to change those) and the projections of
//! unmodulated constraints. Those values are part of the pattern, so a layout whose ±1
//! differ (another parameter value) is interpreted.
//!
//! Renewing them: after a model's structure changed, `cargo xtask kernels` (a stale
//! kernel is only not chosen: the unit runs interpreted, and the crate's `tests/kernel.rs`
//! fails until it is renewed). After a change of [`Kernel`] itself the generated files
//! do not compile, and neither does `xtask`, which links the models: then
//! `PROPER_WRITE_KERNELS=1 cargo test -p <crate> --features interpreted --test integration -- kernel::`
//! writes them.

mod generate;

pub use generate::generate;

use crate::dense::Csr;
use crate::layout::Layout;
use crate::solve::Evaluator;

/// One pattern's generated functions. Each returns false (or `None`) when a buffer does
/// not have the pattern's length, and then the interpreter runs instead.
pub struct Kernel {
    /// What it was generated for (for messages and `Debug`).
    pub name: &'static str,
    /// The layout's [`pattern`] it was generated from.
    pub pattern: &'static [u32],
    /// State into the independent velocities and compliance displacements.
    pub scatter: fn(&Layout, &mut Evaluator, &[f64]) -> bool,
    /// Velocities, flows and the efforts of the layer's linear springs and dampers.
    pub flows: fn(&Layout, &mut Evaluator) -> bool,
    /// Generalized forces from the source forces and the efforts.
    pub gather: fn(&Layout, &mut Evaluator) -> bool,
    /// Reduced accelerations (`rhs`) and `v̇`.
    pub accelerations: fn(&Layout, &mut Evaluator) -> bool,
    /// Constraint forces; the largest change.
    pub constraint_forces: fn(&Layout, &mut Evaluator) -> Option<f64>,
    /// Massive rates and compliance flows into the derivative.
    pub derivatives: fn(&Layout, &mut Evaluator) -> bool,
    /// Dissipator, port and source powers.
    pub powers: fn(&Layout, &mut Evaluator) -> bool,
    /// Every kept inertia's power `m a f`.
    pub inertia_powers: fn(&Layout, &mut Evaluator) -> bool,
    /// A stage's weighted dissipator and port powers added to the step's sums (element
    /// sums, port sums, weight).
    pub stage_sums: fn(&Layout, &Evaluator, &mut [f64], &mut [f64], f64) -> bool,
    /// A whole evaluation's first call, before the model's laws: the state scattered,
    /// the imposed flows, velocities, flows and linear laws, the model's rows and the
    /// source forces cleared.
    pub prepare: fn(&Layout, &mut Evaluator, &[f64]) -> bool,
    /// After the model's laws: generalized forces (with the effort ports'),
    /// accelerations and, if asked, the constraint forces; the largest change of those.
    pub respond: fn(&Layout, &mut Evaluator, bool) -> Option<f64>,
    /// The derivatives and, if asked (`powers`, `storage`), the dissipator, port,
    /// source and inertia powers.
    pub finish: fn(&Layout, &mut Evaluator, bool, bool) -> bool,
    /// New effort inputs on the last evaluation's laws: the laws' forces restored with
    /// the effort ports' added, accelerations, constraint forces (if asked), the massive
    /// rates and, if asked (`powers`, `storage`), the port and inertia powers.
    pub new_effort_inputs: fn(&Layout, &mut Evaluator, bool, bool, bool) -> bool,
}

impl std::fmt::Debug for Kernel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Kernel({})", self.name)
    }
}

/// The kernel a layout runs, chosen once per layout (a cache, not state: two layouts
/// compare equal whatever their slots hold, and a deserialized layout chooses again).
#[derive(Debug, Clone, Copy, Default)]
pub struct KernelSlot {
    kernel: Option<&'static Kernel>,
    chosen: bool,
}

impl PartialEq for KernelSlot {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl KernelSlot {
    /// The chosen kernel, if any.
    #[inline(always)]
    pub fn get(&self) -> Option<&'static Kernel> {
        self.kernel
    }

    /// Whether a choice was made.
    pub fn chosen(&self) -> bool {
        self.chosen
    }

    /// Chooses among `kernels` the one with `layout`'s pattern (none if no pattern fits).
    pub fn choose(layout: &Layout, kernels: &'static [&'static Kernel]) -> KernelSlot {
        let kernel = kernels
            .iter()
            .copied()
            .find(|k| has_pattern(layout, k.pattern));
        KernelSlot {
            kernel,
            chosen: true,
        }
    }

    /// No kernel, chosen (the interpreter runs; for comparisons).
    pub fn none() -> KernelSlot {
        KernelSlot {
            kernel: None,
            chosen: true,
        }
    }
}

/// Why a layout has no kernel pattern, if it has none.
fn unsupported(layout: &Layout) -> Option<&'static str> {
    if !layout.triads.is_empty() {
        Some("it has triads")
    } else if layout.mass_modulated {
        Some("its inertia rows are modulated")
    } else {
        None
    }
}

/// Everything a kernel compiles in: buffer lengths, flags and every index list the
/// evaluation's index-heavy parts read, each section followed by its length (so two
/// layouts give the same sequence only if every list is the same).
pub fn pattern(layout: &Layout) -> Result<Vec<u32>, String> {
    if let Some(why) = unsupported(layout) {
        return Err(format!("no kernel for this layout: {why}"));
    }
    let mut p = Vec::new();
    write_pattern(layout, &mut p);
    Ok(p)
}

/// Whether `layout`'s pattern is `want`, without building it (what choosing a kernel
/// does; it allocates nothing, also when a restored state chooses again in a step).
fn has_pattern(layout: &Layout, want: &[u32]) -> bool {
    if unsupported(layout).is_some() {
        return false;
    }
    let mut c = Compare {
        want,
        at: 0,
        same: true,
    };
    write_pattern(layout, &mut c);
    c.same && c.at == want.len()
}

trait Sink {
    fn push(&mut self, x: u32);

    fn section(&mut self, items: impl Iterator<Item = usize>) {
        let mut n = 0usize;
        for i in items {
            // Indices of units are far below u32::MAX; a larger one cannot be compiled in.
            self.push(u32::try_from(i).unwrap_or(u32::MAX));
            n += 1;
        }
        self.push(u32::try_from(n).unwrap_or(u32::MAX));
    }
}

impl Sink for Vec<u32> {
    fn push(&mut self, x: u32) {
        Vec::push(self, x);
    }
}

struct Compare<'a> {
    want: &'a [u32],
    at: usize,
    same: bool,
}

impl Sink for Compare<'_> {
    fn push(&mut self, x: u32) {
        self.same &= self.want.get(self.at) == Some(&x);
        self.at += 1;
    }
}

fn write_pattern(layout: &Layout, p: &mut impl Sink) {
    let sp = &layout.sparse;
    let plan = &layout.plan;
    p.section(
        [
            layout.n,
            layout.independent.len(),
            layout.row_start.len().saturating_sub(1),
            layout.coefs.len(),
            layout.kinds.len(),
            layout.port_row.len(),
            layout.massive.len(),
            layout.compliance_states.len(),
            layout.constraints.len(),
            layout.n_states(),
            layout.mdd.data.len(),
            usize::from(sp.mdd_diagonal),
            usize::from(layout.constraints_modulated),
            layout.pmat.rows,
            layout.pmat.cols,
        ]
        .into_iter(),
    );
    p.section(layout.row_start.iter().copied());
    p.section(layout.cols.iter().copied());
    for csr in [&sp.n, &sp.p, &sp.nt, &sp.mass, &sp.lambda] {
        p.section(csr.start.iter().copied());
        p.section(csr.col.iter().copied());
    }
    p.section(plan.imposed_rows.iter().copied());
    p.section(plan.flow_single.iter().flatten().map(|&i| i as usize));
    p.section(plan.flow_pairs.iter().flatten().map(|&i| i as usize));
    p.section(triples(&plan.flow_terms));
    p.section(plan.springs.iter().flat_map(|&(e, r, _, _)| [e, r]));
    p.section(plan.dampers.iter().map(|&(r, _)| r));
    p.section(triples(&plan.force_terms));
    p.section(layout.massive.iter().copied());
    p.section(layout.compliance_states.iter().copied());
    p.section(plan.compliance_rows.iter().copied());
    p.section(layout.mdd_envelope.first.iter().copied());
    p.section(plan.lambda_columns.iter().copied());
    p.section(plan.dissipator_rows.iter().flat_map(|&(i, a, b)| [i, a, b]));
    p.section(plan.preloads.iter().map(|&(_, r, _)| r));
    p.section(plan.effort_ports.iter().flat_map(|&(q, r)| [q, r]));
    p.section(plan.flow_ports.iter().flat_map(|&(q, c)| [q, c]));
    p.section(plan.dissipators.iter().copied());
    p.section(layout.massless.iter().copied());
    p.section(layout.constraints.iter().map(|c| c.row));
    p.section(plan.inertias.iter().flat_map(|&(i, r, _)| [i, r]));
    p.section(coef_classes(layout).map(usize::from));
    for csr in [&sp.n, &sp.nt, &sp.p] {
        p.section(projection_classes(layout, csr).map(usize::from));
    }
    p.section(plan.model_rows.iter().copied());
    p.section(plan.flow_inputs.iter().flat_map(|&(q, i)| [q, i]));
}

/// A value a kernel may build in: [`UNIT`] for exactly 1, [`MINUS_UNIT`] for exactly −1,
/// [`READ`] for every other (read at run time).
fn unit_class(x: f64) -> u8 {
    if x.to_bits() == 1.0f64.to_bits() {
        UNIT
    } else if x.to_bits() == (-1.0f64).to_bits() {
        MINUS_UNIT
    } else {
        READ
    }
}

/// Classes of [`unit_class`].
pub(crate) const READ: u8 = 0;
pub(crate) const UNIT: u8 = 1;
pub(crate) const MINUS_UNIT: u8 = 2;

/// The class of every kinematics coefficient: a row not declared modulated never changes
/// after setup (`Kinematics` refuses to change it), so its ±1 coefficients are built in;
/// a modulated row's are all read.
pub(crate) fn coef_classes(layout: &Layout) -> impl Iterator<Item = u8> + '_ {
    (0..layout.row_start.len().saturating_sub(1)).flat_map(move |r| {
        let modulated = layout.row_modulated.get(r).copied().unwrap_or(true);
        (layout.row_start[r]..layout.row_start[r + 1]).map(move |k| {
            if modulated {
                READ
            } else {
                unit_class(layout.coefs[k])
            }
        })
    })
}

/// The class of every value of a projection (`N`, `Nᵀ`, `P`): fixed after setup unless
/// the constraints are modulated (then all read).
pub(crate) fn projection_classes<'a>(
    layout: &Layout,
    csr: &'a Csr,
) -> impl Iterator<Item = u8> + 'a {
    let modulated = layout.constraints_modulated;
    csr.val
        .iter()
        .map(move |&x| if modulated { READ } else { unit_class(x) })
}

fn triples(t: &[(u32, u32, u32)]) -> impl Iterator<Item = usize> + '_ {
    t.iter()
        .flat_map(|&(a, b, c)| [a as usize, b as usize, c as usize])
}

/// Environment variable that makes [`check_current`] write the kernel file instead of
/// comparing (what `cargo xtask kernels` sets).
pub const WRITE_KERNELS: &str = "PROPER_WRITE_KERNELS";

/// Whether the kernel source at `path` is what [`generate`] writes for `layout` today
/// (a model crate's test calls it, so a changed structure cannot run a stale kernel
/// unnoticed: it would merely not be chosen). With [`WRITE_KERNELS`] set it writes the
/// file instead and returns true. The message names the file and the command that
/// renews it.
pub fn check_current(
    layout: &Layout,
    name: &str,
    origin: &str,
    path: &str,
) -> Result<bool, String> {
    let source = generate(layout, name, origin)?;
    if std::env::var_os(WRITE_KERNELS).is_some() {
        std::fs::write(path, &source).map_err(|e| format!("{path}: {e}"))?;
        return Ok(true);
    }
    let have = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    if have != source {
        return Err(format!(
            "{path} is not the kernel of today's layout: run `cargo xtask kernels`"
        ));
    }
    Ok(false)
}
