//! The reduced structure of one removal set, derived once at initialization: the
//! constraint rows (removed compliances, zero-flow removals, imposed port flows), a
//! partition of the coordinates into independent and dependent ones (`v = N w + P u`),
//! the reduced mass matrix and which independent coordinates lost all their mass, and the
//! static well-posedness check that refuses an ill-posed set with the elements named —
//! without building or loading an FMU (`shared/spec/energy-layer.md`).

// Index loops address several arrays (matrices, rows, vectors) at once.
#![allow(clippy::needless_range_loop)]

use serde::{Deserialize, Serialize};

use crate::RemovalSet;
use crate::dense::{self, Csr, Mat};
use crate::structure::{ElementKind, Law, PortCausality, Realization, Row, Structure};

/// Why a removal set cannot be realised.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RemovalError {
    /// The removed elements involved.
    pub elements: Vec<String>,
    /// What goes wrong.
    pub reason: String,
    /// Keeping any one of these would make the set well posed (may be empty).
    pub keep_one_of: Vec<String>,
}

impl std::fmt::Display for RemovalError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "ill-posed removal set")?;
        // A long set is summarised: its first names say which kind of removal it is.
        const SHOWN: usize = 8;
        match self.elements.len() {
            0 => {}
            n if n <= SHOWN => write!(f, " ({} removed)", self.elements.join(", "))?,
            n => write!(
                f,
                " ({} and {} more removed)",
                self.elements[..SHOWN].join(", "),
                n - SHOWN
            )?,
        }
        write!(f, ": {}", self.reason)?;
        if !self.keep_one_of.is_empty() {
            write!(f, "; keep one of {}", self.keep_one_of.join(", "))?;
        }
        Ok(())
    }
}

impl std::error::Error for RemovalError {}

/// A triad of the layout: element indices and the rows of its frame's angular velocity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct TriadRows {
    /// x, y, z inertia elements.
    pub elements: [usize; 3],
    /// Rows of ωx, ωy, ωz.
    pub omega: [usize; 3],
    /// Rotational triad.
    pub rotational: bool,
}

/// Where a constraint row comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ConstraintSource {
    /// A removed compliance: its row is rigid.
    Rigid(usize),
    /// A zero-flow removal: realization row `k` of the element.
    ZeroFlow(usize, usize),
    /// An imposed port flow.
    FlowInput(usize),
}

/// One constraint `row · v = b`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Constraint {
    /// Index into the layout's rows.
    pub row: usize,
    /// What it realises.
    pub source: ConstraintSource,
}

/// The derived structure of one removal set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Layout {
    /// Number of coordinates of the full model.
    pub n: usize,
    /// Element names (for messages).
    pub names: Vec<String>,
    /// Coordinate names.
    pub coordinate_names: Vec<String>,
    /// The removal set.
    pub removed: RemovalSet,
    /// Element kinds and laws.
    pub kinds: Vec<ElementKind>,
    /// Laws.
    pub laws: Vec<Law>,
    /// Elements whose law may stop acting.
    pub conditional: Vec<bool>,
    /// Rows (CSR): element rows, then zero-flow realization rows, then port rows.
    pub row_start: Vec<usize>,
    /// Coordinate of each stored coefficient.
    pub cols: Vec<usize>,
    /// Current coefficients (modulated rows are rewritten each evaluation; their time
    /// derivatives live in the evaluator).
    pub coefs: Vec<f64>,
    /// Per row: modulated.
    pub row_modulated: Vec<bool>,
    /// First row of each element.
    pub elem_row0: Vec<usize>,
    /// Number of rows of each element.
    pub elem_rows: Vec<usize>,
    /// First realization row of each element (its count in `realization_rows`).
    pub realization_row0: Vec<usize>,
    /// Number of realization rows of each element.
    pub realization_rows: Vec<usize>,
    /// Row of each port.
    pub port_row: Vec<usize>,
    /// Causality of each port.
    pub port_causality: Vec<PortCausality>,
    /// Name of each port.
    pub port_names: Vec<String>,
    /// Inertia triads in rotating frames (their ω rows are in `rows`).
    pub triads: Vec<TriadRows>,
    /// Constraints.
    pub constraints: Vec<Constraint>,
    /// Constraint index whose force an element carries (rigid compliance, zero-flow
    /// resistance with one realization row).
    pub elem_constraint: Vec<Option<usize>>,
    /// Port -> its constraint (FlowIn ports).
    pub port_constraint: Vec<Option<usize>>,
    /// Independent coordinates (the reduced coordinates `w`).
    pub independent: Vec<usize>,
    /// Dependent coordinates (one per constraint).
    pub dependent: Vec<usize>,
    /// Positions in `independent` of the coordinates with mass (their velocities are
    /// states).
    pub massive: Vec<usize>,
    /// Positions in `independent` of the massless ones (algebraic).
    pub massless: Vec<usize>,
    /// Kept compliances, in state order.
    pub compliance_states: Vec<usize>,
    /// Number of own states.
    pub n_own: usize,
    /// `N` (n × independent): `v = N w + P u`.
    pub nmat: Mat,
    /// `P` (n × constraints).
    pub pmat: Mat,
    /// Mass matrix of the kept inertias (n × n).
    pub mass: Mat,
    /// The part of `mass` from constant rows (sized at the first `update_mass`).
    pub mass_fixed: Mat,
    /// Cholesky factor of the massive block of `Nᵀ M N`.
    pub mdd: Mat,
    /// Where the factor in `mdd` can be non-zero (its solve visits only that).
    pub mdd_envelope: dense::Envelope,
    /// `(A Aᵀ)⁻¹ A` (constraints × n): constraint forces from `M v̇ − Q`.
    pub lambda_map: Mat,
    /// Some constraint row is modulated (N, P and the λ map follow time).
    pub constraints_modulated: bool,
    /// Some kept inertia row is modulated (M follows time).
    pub mass_modulated: bool,
    /// Some row is modulated (the model's kinematics callbacks run).
    pub has_modulated_rows: bool,
    /// Sparse views refreshed with the dense matrices (structural patterns).
    pub sparse: SparseViews,
    /// Index lists of the evaluation (which rows and elements each phase touches).
    pub plan: Plan,
}

/// Sparse views of `N`, `Nᵀ`, `P`, `M` and the λ map, with the structural pattern found
/// at construction (the union over the actual coefficients and a perturbation of every
/// modulated one, so a coefficient that is zero at the start — a steering angle — keeps
/// its place).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SparseViews {
    /// `N` (n × independent).
    pub n: Csr,
    /// `Nᵀ` (independent × n).
    pub nt: Csr,
    /// `P` (n × constraints).
    pub p: Csr,
    /// `M` (n × n).
    pub mass: Csr,
    /// `(AAᵀ)⁻¹A` (constraints × n).
    pub lambda: Csr,
    /// The massive block of `NᵀMN` is diagonal (by pattern): `mdd` holds the diagonal.
    pub mdd_diagonal: bool,
}

/// Which rows and elements each phase of an evaluation touches, fixed per removal set.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Plan {
    /// Rows whose flow an evaluation needs (element, port and triad rows).
    pub flow_rows: Vec<usize>,
    /// Kept linear springs: (element, row, k, preload).
    pub springs: Vec<(usize, usize, f64, f64)>,
    /// Kept linear dampers: (row, c).
    pub dampers: Vec<(usize, f64)>,
    /// Rows of the elements with model laws (cleared before the model writes them).
    pub model_rows: Vec<usize>,
    /// Rows of kept non-inertia elements (their efforts enter Q).
    pub force_rows: Vec<usize>,
    /// Kept dissipators (resistance, transformer, gyrator).
    pub dissipators: Vec<usize>,
    /// Kept compliances with a preload: (element, row, preload).
    pub preloads: Vec<(usize, usize, f64)>,
    /// Kept inertias: (element, row, mass).
    pub inertias: Vec<(usize, usize, f64)>,
    /// Effort ports: (port, row).
    pub effort_ports: Vec<(usize, usize)>,
    /// Flow ports: (port, constraint).
    pub flow_ports: Vec<(usize, usize)>,
    /// Some element carries a constraint force a law may read.
    pub reads_constraints: bool,
    /// Elements that carry a constraint force: (element, constraint).
    pub carriers: Vec<(usize, usize)>,
    /// Coordinates the λ map reads (the constraint forces need `M v̇ − Q` only there).
    pub lambda_columns: Vec<usize>,
    /// Coordinates with an imposed-flow part (`P u ≠ 0` possible).
    pub imposed_rows: Vec<usize>,
    /// Flow rows of one term: (row, coordinate, coefficient index).
    pub flow_single: Vec<[u32; 3]>,
    /// Flow rows of two terms (a relative flow, a ratio): (row, first coordinate,
    /// second coordinate, first coefficient index; the second's follows it).
    pub flow_pairs: Vec<[u32; 4]>,
    /// Every term of the other flow rows, flat and sorted by row: (row, coordinate,
    /// coefficient index).
    pub flow_terms: Vec<(u32, u32, u32)>,
    /// Every term of the kept elements' force rows, sorted by coordinate (and by row
    /// within one, so a coordinate's sum is what a scatter over the rows gives):
    /// (coordinate, row, coefficient index); the generalized force gets
    /// `−coef · effort(row)`.
    pub force_terms: Vec<(u32, u32, u32)>,
    /// Kept dissipators' rows: (element, first row, end row).
    pub dissipator_rows: Vec<(usize, usize, usize)>,
    /// The row of each compliance state (its flow is the state's rate).
    pub compliance_rows: Vec<usize>,
    /// Constraints imposed by a flow input: (constraint, port). The other constraints'
    /// imposed values are 0 for good.
    pub flow_inputs: Vec<(usize, usize)>,
}

const RANK_TOL: f64 = 1e-10;

impl Layout {
    /// Derives the layout of `removed` for `structure` (with the modulated rows already
    /// at their values for time `t0`), or explains why the set is ill-posed.
    pub fn new(
        structure: &Structure,
        names: &[String],
        removed: RemovalSet,
    ) -> Result<Layout, RemovalError> {
        structure.check(names).map_err(|reason| RemovalError {
            elements: Vec::new(),
            reason,
            keep_one_of: Vec::new(),
        })?;
        let n = structure.coordinates.len();
        let ne = structure.elements.len();
        let mut row_start = vec![0];
        let mut cols = Vec::new();
        let mut coefs = Vec::new();
        let mut row_modulated = Vec::new();
        let mut push = |r: &Row| {
            for &(c, k) in &r.terms {
                cols.push(c);
                coefs.push(k);
            }
            row_start.push(cols.len());
            row_modulated.push(r.modulated);
            row_modulated.len() - 1
        };
        let mut elem_row0 = Vec::with_capacity(ne);
        let mut elem_rows = Vec::with_capacity(ne);
        for e in &structure.elements {
            elem_row0.push(row_modulated_len(&push_rows(&mut push, &e.rows)));
            elem_rows.push(e.rows.len());
        }
        let mut realization_row0 = Vec::with_capacity(ne);
        let mut realization_rows = Vec::with_capacity(ne);
        for e in &structure.elements {
            let rows: &[Row] = match &e.realization {
                Realization::ZeroFlow(r) => r,
                _ => &[],
            };
            let first = push_rows(&mut push, rows);
            realization_row0.push(row_modulated_len(&first));
            realization_rows.push(rows.len());
        }
        let mut port_row = Vec::new();
        for p in &structure.ports {
            port_row.push(push(&p.row));
        }
        let mut triads = Vec::new();
        for t in &structure.triads {
            let omega = [push(&t.omega[0]), push(&t.omega[1]), push(&t.omega[2])];
            triads.push(TriadRows {
                elements: t.elements,
                omega,
                rotational: t.rotational,
            });
        }

        let kinds: Vec<ElementKind> = structure.elements.iter().map(|e| e.kind).collect();
        let laws: Vec<Law> = structure.elements.iter().map(|e| e.law.clone()).collect();
        let removed_names = |pred: &dyn Fn(usize) -> bool| -> Vec<String> {
            (0..ne)
                .filter(|&i| removed.contains(i) && pred(i))
                .map(|i| names[i].clone())
                .collect()
        };

        // Constraints.
        let mut constraints = Vec::new();
        let mut elem_constraint = vec![None; ne];
        let mut port_constraint = vec![None; structure.ports.len()];
        for (p, port) in structure.ports.iter().enumerate() {
            if port.causality == PortCausality::FlowIn {
                port_constraint[p] = Some(constraints.len());
                constraints.push(Constraint {
                    row: port_row[p],
                    source: ConstraintSource::FlowInput(p),
                });
            }
        }
        for (i, e) in structure.elements.iter().enumerate() {
            if !removed.contains(i) {
                continue;
            }
            match (&e.realization, e.kind) {
                (Realization::Never, _) => {
                    return Err(RemovalError {
                        elements: vec![names[i].clone()],
                        reason: format!("{} cannot be removed", names[i]),
                        keep_one_of: vec![names[i].clone()],
                    });
                }
                (Realization::ZeroFlow(rows), _) => {
                    if rows.len() == 1 {
                        elem_constraint[i] = Some(constraints.len());
                    }
                    for k in 0..rows.len() {
                        constraints.push(Constraint {
                            row: realization_row0[i] + k,
                            source: ConstraintSource::ZeroFlow(i, k),
                        });
                    }
                }
                (Realization::Default, ElementKind::Compliance) => {
                    elem_constraint[i] = Some(constraints.len());
                    constraints.push(Constraint {
                        row: elem_row0[i],
                        source: ConstraintSource::Rigid(i),
                    });
                }
                _ => {}
            }
        }

        let mut layout = Layout {
            n,
            names: names.to_vec(),
            coordinate_names: structure
                .coordinates
                .iter()
                .map(|c| c.name.clone())
                .collect(),
            removed,
            kinds,
            laws,
            conditional: structure.elements.iter().map(|e| e.conditional).collect(),
            row_start,
            cols,
            coefs,
            row_modulated,
            elem_row0,
            elem_rows,
            realization_row0,
            realization_rows,
            port_row,
            port_causality: structure.ports.iter().map(|p| p.causality).collect(),
            port_names: structure.ports.iter().map(|p| p.name.clone()).collect(),
            triads,
            constraints,
            elem_constraint,
            port_constraint,
            independent: Vec::new(),
            dependent: Vec::new(),
            massive: Vec::new(),
            massless: Vec::new(),
            compliance_states: (0..ne)
                .filter(|&i| {
                    structure.elements[i].kind == ElementKind::Compliance && !removed.contains(i)
                })
                .collect(),
            n_own: structure.own_states.len(),
            nmat: Mat::default(),
            pmat: Mat::default(),
            mass: Mat::zeros(n, n),
            mass_fixed: Mat::default(),
            mdd: Mat::default(),
            mdd_envelope: dense::Envelope::default(),
            lambda_map: Mat::default(),
            constraints_modulated: false,
            mass_modulated: false,
            has_modulated_rows: false,
            sparse: SparseViews::default(),
            plan: Plan::default(),
        };
        layout.has_modulated_rows = layout.row_modulated.iter().any(|&m| m);
        layout.constraints_modulated = layout
            .constraints
            .iter()
            .any(|c| layout.row_modulated[c.row]);
        layout.mass_modulated = (0..ne).any(|i| {
            layout.kinds[i] == ElementKind::Inertia
                && !removed.contains(i)
                && layout.row_modulated[layout.elem_row0[i]]
        });

        // Partition: eliminate the constraint rows with column pivoting.
        let m = layout.constraints.len();
        let mut a = Mat::zeros(m, n);
        layout.fill_constraints(&mut a);
        let mut work = a.clone();
        let mut dependent = Vec::with_capacity(m);
        let scale = work
            .data
            .iter()
            .fold(0.0f64, |s, x| s.max(x.abs()))
            .max(1.0);
        for r in 0..m {
            let (mut best, mut best_val) = (usize::MAX, 0.0f64);
            for c in 0..n {
                if dependent.contains(&c) {
                    continue;
                }
                let v = work.at(r, c).abs();
                if v > best_val {
                    best = c;
                    best_val = v;
                }
            }
            if best_val <= RANK_TOL * scale {
                return Err(layout.conflict(r, &a));
            }
            for r2 in r + 1..m {
                let f = work.at(r2, best) / work.at(r, best);
                if f != 0.0 {
                    for c in 0..n {
                        let x = work.at(r, c);
                        *work.at_mut(r2, c) -= f * x;
                    }
                }
            }
            dependent.push(best);
        }
        layout.independent = (0..n).filter(|c| !dependent.contains(c)).collect();
        layout.dependent = dependent;
        let ni = layout.independent.len();
        layout.nmat = Mat::zeros(n, ni);
        layout.pmat = Mat::zeros(n, m);
        layout.lambda_map = Mat::zeros(m, n);
        let mut scratch = Scratch::new(n, m);
        if !layout.update_projection(&mut scratch) {
            return Err(RemovalError {
                elements: removed_names(&|i| layout.elem_constraint[i].is_some()),
                reason: "the constraints of the removed elements are singular".into(),
                keep_one_of: Vec::new(),
            });
        }

        // Mass: which independent coordinates carry any.
        layout.update_mass();
        let mr = layout.reduced_mass();
        let max_diag = (0..ni).fold(0.0f64, |s, k| s.max(mr.at(k, k)));
        for k in 0..ni {
            if mr.at(k, k) > 1e-12 * max_diag.max(f64::MIN_POSITIVE) {
                layout.massive.push(k);
            } else {
                layout.massless.push(k);
            }
        }
        layout.mdd = Mat::zeros(layout.massive.len(), layout.massive.len());
        layout.mdd_envelope = dense::Envelope::new(layout.massive.len());
        if !layout.factor_mass(&mr) {
            return Err(RemovalError {
                elements: removed_names(&|i| layout.kinds[i] == ElementKind::Inertia),
                reason:
                    "the remaining inertias do not determine every motion (singular mass matrix)"
                        .into(),
                keep_one_of: Vec::new(),
            });
        }
        layout.check_inertias_on_imposed_flows()?;
        layout.check_massless_are_held()?;
        layout.build_plan(structure);
        layout.build_sparse(&mut scratch);
        Ok(layout)
    }

    /// The coefficients of row `r` as (coordinate, coefficient).
    #[inline(always)]
    pub fn row(&self, r: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let (a, b) = (self.row_start[r], self.row_start[r + 1]);
        (a..b).map(move |k| (self.cols[k], self.coefs[k]))
    }

    /// `row · x`.
    #[inline(always)]
    pub fn row_dot(&self, r: usize, x: &[f64]) -> f64 {
        let (a, b) = (self.row_start[r], self.row_start[r + 1]);
        let mut s = 0.0;
        for k in a..b {
            s += self.coefs[k] * x[self.cols[k]];
        }
        s
    }

    /// `J̇_r · x`, with the coefficient rates `rates` (one per stored coefficient).
    #[inline(always)]
    pub fn row_rate_dot(&self, r: usize, rates: &[f64], x: &[f64]) -> f64 {
        let (a, b) = (self.row_start[r], self.row_start[r + 1]);
        let mut s = 0.0;
        for k in a..b {
            s += rates[k] * x[self.cols[k]];
        }
        s
    }

    fn fill_constraints(&self, a: &mut Mat) {
        a.clear();
        for (i, c) in self.constraints.iter().enumerate() {
            for (col, k) in self.row(c.row) {
                *a.at_mut(i, col) += k;
            }
        }
    }

    /// Recomputes `N`, `P` and the λ map from the current constraint coefficients.
    /// Returns false if the dependent block became singular.
    pub fn update_projection(&mut self, s: &mut Scratch) -> bool {
        let (n, m) = (self.n, self.constraints.len());
        let ni = self.independent.len();
        self.nmat.clear();
        for (k, &c) in self.independent.iter().enumerate() {
            *self.nmat.at_mut(c, k) = 1.0;
        }
        self.pmat.clear();
        if m == 0 {
            return true;
        }
        let mut a = std::mem::take(&mut s.a);
        self.fill_constraints(&mut a);
        // A_D (m × m) and the right-hand sides [A_I | I].
        for i in 0..m {
            for (j, &c) in self.dependent.iter().enumerate() {
                s.ad[i * m + j] = a.at(i, c);
            }
        }
        if !dense::lu(&mut s.ad, m, &mut s.piv, 1e-13) {
            s.a = a;
            return false;
        }
        // Columns of N for the dependent coordinates: −A_D⁻¹ A_I e_k.
        for k in 0..ni {
            for i in 0..m {
                s.rhs[i] = -a.at(i, self.independent[k]);
            }
            dense::lu_solve(&s.ad, m, &s.piv, &mut s.rhs, &mut s.tmp);
            for (j, &c) in self.dependent.iter().enumerate() {
                *self.nmat.at_mut(c, k) = s.rhs[j];
            }
        }
        for q in 0..m {
            for i in 0..m {
                s.rhs[i] = if i == q { 1.0 } else { 0.0 };
            }
            dense::lu_solve(&s.ad, m, &s.piv, &mut s.rhs, &mut s.tmp);
            for (j, &c) in self.dependent.iter().enumerate() {
                *self.pmat.at_mut(c, q) = s.rhs[j];
            }
        }
        // λ map (A Aᵀ)⁻¹ A.
        for i in 0..m {
            for j in 0..m {
                let mut acc = 0.0;
                for c in 0..n {
                    acc += a.at(i, c) * a.at(j, c);
                }
                s.aat[i * m + j] = acc;
            }
        }
        let ok = dense::lu(&mut s.aat, m, &mut s.piv, 1e-14);
        if ok {
            for c in 0..n {
                for i in 0..m {
                    s.rhs[i] = a.at(i, c);
                }
                dense::lu_solve(&s.aat, m, &s.piv, &mut s.rhs, &mut s.tmp);
                for i in 0..m {
                    *self.lambda_map.at_mut(i, c) = s.rhs[i];
                }
            }
        }
        s.a = a;
        ok
    }

    /// Recomputes the mass matrix from the kept inertias' current rows: the part of the
    /// constant rows is kept from the first call (`mass_fixed`), only the modulated rows
    /// are added again.
    pub fn update_mass(&mut self) {
        let n = self.n;
        if self.mass_fixed.rows != n {
            self.mass_fixed = Mat::zeros(n, n);
            for i in 0..self.kinds.len() {
                if let Some((r, m)) = self.kept_inertia(i)
                    && !self.row_modulated[r]
                {
                    Self::add_outer(
                        &mut self.mass_fixed,
                        &self.cols,
                        &self.coefs,
                        &self.row_start,
                        r,
                        m,
                    );
                }
            }
        }
        self.mass.data.copy_from_slice(&self.mass_fixed.data);
        for i in 0..self.kinds.len() {
            if let Some((r, m)) = self.kept_inertia(i)
                && self.row_modulated[r]
            {
                Self::add_outer(
                    &mut self.mass,
                    &self.cols,
                    &self.coefs,
                    &self.row_start,
                    r,
                    m,
                );
            }
        }
    }

    /// Row and mass of element `i` if it is a kept inertia.
    fn kept_inertia(&self, i: usize) -> Option<(usize, f64)> {
        if self.kinds[i] != ElementKind::Inertia || self.removed.contains(i) {
            return None;
        }
        let Law::Inertia(m) = self.laws[i] else {
            return None;
        };
        Some((self.elem_row0[i], m))
    }

    /// `mass += m jᵀ j` for row `r`.
    fn add_outer(
        mass: &mut Mat,
        cols: &[usize],
        coefs: &[f64],
        row_start: &[usize],
        r: usize,
        m: f64,
    ) {
        let (a, b) = (row_start[r], row_start[r + 1]);
        for p in a..b {
            for q in a..b {
                *mass.at_mut(cols[p], cols[q]) += m * coefs[p] * coefs[q];
            }
        }
    }

    /// `Nᵀ M N` (independent × independent).
    pub fn reduced_mass(&self) -> Mat {
        let ni = self.independent.len();
        let mut mn = Mat::zeros(self.n, ni);
        let mut out = Mat::zeros(ni, ni);
        self.reduced_mass_into(&mut mn, &mut out);
        out
    }

    /// `Nᵀ M N` into `out` with `mn` as scratch (both resized only if their shape is
    /// wrong). `N` is the identity on the independent coordinates, so only the dependent
    /// rows cost: `O(n · ni · (1 + m))` for m constraints instead of `O(n² · ni)`.
    fn reduced_mass_into(&self, mn: &mut Mat, out: &mut Mat) {
        let (n, ni) = (self.n, self.independent.len());
        if mn.rows != n || mn.cols != ni {
            *mn = Mat::zeros(n, ni);
        }
        if out.rows != ni || out.cols != ni {
            *out = Mat::zeros(ni, ni);
        }
        if self.dependent.is_empty() {
            // No constraint: N is the identity and N M Nᵀ is M.
            out.data.copy_from_slice(&self.mass.data);
            return;
        }
        // M N: column k is M e_{ind k} + Σ_d N[d, k] M e_d.
        for i in 0..n {
            for (k, &c) in self.independent.iter().enumerate() {
                let mut acc = self.mass.at(i, c);
                for &d in &self.dependent {
                    let nd = self.nmat.at(d, k);
                    if nd != 0.0 {
                        acc += self.mass.at(i, d) * nd;
                    }
                }
                *mn.at_mut(i, k) = acc;
            }
        }
        // Nᵀ (M N): row a is (M N)[ind a] + Σ_d N[d, a] (M N)[d].
        for (a, &ca) in self.independent.iter().enumerate() {
            for b in 0..ni {
                let mut acc = mn.at(ca, b);
                for &d in &self.dependent {
                    let nd = self.nmat.at(d, a);
                    if nd != 0.0 {
                        acc += nd * mn.at(d, b);
                    }
                }
                *out.at_mut(a, b) = acc;
            }
        }
    }

    /// After the kinematics changed: the mass matrix, its sparse view, `Nᵀ M N` and the
    /// factor of its massive block, without allocating (`M N` and `Nᵀ M N` in `s`,
    /// sized at the first call).
    /// False if that block is not positive definite.
    pub fn refactor_mass(&mut self, s: &mut Scratch) -> bool {
        self.update_mass();
        self.sparse.mass.refresh(&self.mass, false);
        self.reduced_mass_into(&mut s.mn, &mut s.mr);
        self.factor_mass(&s.mr)
    }

    /// Factors the massive block of `mr` into `mdd` (its inverse diagonal when the block
    /// is diagonal by pattern); false if not positive definite.
    pub fn factor_mass(&mut self, mr: &Mat) -> bool {
        let nd = self.massive.len();
        if nd == mr.rows {
            // Every independent coordinate has mass (in order): the block is all of it.
            self.mdd.data.copy_from_slice(&mr.data);
        } else {
            for (a, &ka) in self.massive.iter().enumerate() {
                for (b, &kb) in self.massive.iter().enumerate() {
                    *self.mdd.at_mut(a, b) = mr.at(ka, kb);
                }
            }
        }
        if self.sparse.mdd_diagonal {
            let max = (0..nd).fold(0.0f64, |s, a| s.max(self.mdd.at(a, a)));
            for a in 0..nd {
                let d = self.mdd.at(a, a);
                if !(d > 1e-12 * max) {
                    return false;
                }
                *self.mdd.at_mut(a, a) = 1.0 / d;
            }
            return true;
        }
        if !self.mdd_envelope.fits_pattern(nd) {
            // Before the structural pattern is known (the first factorization): this
            // matrix's own.
            self.mdd_envelope.set_pattern_of(&self.mdd.data, nd, nd);
        }
        self.mdd_envelope.factor(&mut self.mdd.data, nd, nd, 1e-12)
    }

    fn build_plan(&mut self, structure: &Structure) {
        let ne = self.kinds.len();
        let mut plan = Plan::default();
        let realization: Vec<bool> = {
            let mut r = vec![false; self.row_modulated.len()];
            for i in 0..ne {
                for k in 0..self.realization_rows[i] {
                    r[self.realization_row0[i] + k] = true;
                }
            }
            r
        };
        plan.flow_rows = (0..self.row_modulated.len())
            .filter(|&r| !realization[r])
            .collect();
        // Most rows have one or two terms: a loop of their own each, no inner loop.
        for &r in &plan.flow_rows {
            let (a, b) = (self.row_start[r], self.row_start[r + 1]);
            let col = |k: usize| self.cols[k] as u32;
            match b - a {
                1 => plan.flow_single.push([r as u32, col(a), a as u32]),
                2 => plan
                    .flow_pairs
                    .push([r as u32, col(a), col(a + 1), a as u32]),
                _ => {
                    for k in a..b {
                        plan.flow_terms.push((r as u32, col(k), k as u32));
                    }
                }
            }
        }
        for i in 0..ne {
            let kept = !self.removed.contains(i);
            let r0 = self.elem_row0[i];
            match (&self.laws[i], self.kinds[i]) {
                (Law::Spring { k, preload }, _) if kept => {
                    plan.springs.push((i, r0, *k, *preload));
                }
                (Law::Damper(c), _) if kept => plan.dampers.push((r0, *c)),
                (Law::Model { .. }, _) => {
                    plan.model_rows.extend(r0..r0 + self.elem_rows[i]);
                }
                (Law::Inertia(m), _) if kept => plan.inertias.push((i, r0, *m)),
                _ => {}
            }
            if kept && self.kinds[i] != ElementKind::Inertia {
                plan.force_rows.extend(r0..r0 + self.elem_rows[i]);
            }
            if kept
                && matches!(
                    self.kinds[i],
                    ElementKind::Resistance
                        | ElementKind::Transformer
                        | ElementKind::Gyrator
                        | ElementKind::Source
                )
            {
                plan.dissipators.push(i);
            }
            if kept && self.kinds[i] == ElementKind::Compliance {
                let preload = structure.elements[i].preload();
                if preload != 0.0 {
                    plan.preloads.push((i, r0, preload));
                }
            }
        }
        for (p, &row) in self.port_row.iter().enumerate() {
            match self.port_causality[p] {
                PortCausality::EffortIn => plan.effort_ports.push((p, row)),
                PortCausality::FlowIn => plan.flow_ports.push((
                    p,
                    self.port_constraint[p].expect("flow ports are constraints"),
                )),
            }
        }
        for &r in &plan.force_rows {
            for k in self.row_start[r]..self.row_start[r + 1] {
                plan.force_terms
                    .push((self.cols[k] as u32, r as u32, k as u32));
            }
        }
        // Stable: within a coordinate the terms stay in row order.
        plan.force_terms.sort_by_key(|t| t.0);
        plan.dissipator_rows = plan
            .dissipators
            .iter()
            .map(|&i| (i, self.elem_row0[i], self.elem_row0[i] + self.elem_rows[i]))
            .collect();
        plan.compliance_rows = self
            .compliance_states
            .iter()
            .map(|&e| self.elem_row0[e])
            .collect();
        plan.flow_inputs = self
            .constraints
            .iter()
            .enumerate()
            .filter_map(|(q, c)| match c.source {
                ConstraintSource::FlowInput(p) => Some((q, p)),
                _ => None,
            })
            .collect();
        plan.carriers = (0..ne)
            .filter_map(|e| self.elem_constraint[e].map(|q| (e, q)))
            .collect();
        plan.reads_constraints = !plan.carriers.is_empty();
        self.plan = plan;
    }

    /// Finds the structural patterns of N, Nᵀ, P, M and the λ map (the union of the
    /// pattern at the actual coefficients and at perturbed modulated ones) and fills the
    /// sparse views.
    fn build_sparse(&mut self, scratch: &mut Scratch) {
        let (n, ni, m) = (self.n, self.independent.len(), self.constraints.len());
        let mut mask_n = vec![false; n * ni];
        let mut mask_p = vec![false; n * m];
        let mut mask_m = vec![false; n * n];
        let mut mask_l = vec![false; m * n];
        let mut mask_r = vec![false; ni * ni];
        let original = self.coefs.clone();
        for pass in 0..2 {
            if pass == 1 {
                for k in 0..self.coefs.len() {
                    if self.row_modulated[self.row_of_coef(k)] {
                        let c = self.coefs[k];
                        self.coefs[k] = if c == 0.0 { 0.731 } else { c * 1.37 };
                    }
                }
                self.update_projection(scratch);
                self.update_mass();
            }
            let or = |mask: &mut [bool], mat: &Mat| {
                for (x, v) in mask.iter_mut().zip(&mat.data) {
                    *x |= *v != 0.0;
                }
            };
            or(&mut mask_n, &self.nmat);
            or(&mut mask_p, &self.pmat);
            or(&mut mask_m, &self.mass);
            or(&mut mask_l, &self.lambda_map);
            let mr = self.reduced_mass();
            or(&mut mask_r, &mr);
        }
        self.coefs = original;
        self.update_projection(scratch);
        self.update_mass();
        let mut mask_nt = vec![false; ni * n];
        for i in 0..n {
            for k in 0..ni {
                mask_nt[k * n + i] = mask_n[i * ni + k];
            }
        }
        self.sparse.n = Csr::from_mask(&mask_n, n, ni);
        self.sparse.nt = Csr::from_mask(&mask_nt, ni, n);
        self.sparse.p = Csr::from_mask(&mask_p, n, m);
        self.sparse.mass = Csr::from_mask(&mask_m, n, n);
        self.sparse.lambda = Csr::from_mask(&mask_l, m, n);
        self.sparse.mdd_diagonal = self
            .massive
            .iter()
            .all(|&a| self.massive.iter().all(|&b| a == b || !mask_r[a * ni + b]));
        self.refresh_sparse_projection();
        // The factor's envelope from the structural pattern of the massive block: a
        // coefficient that passes through zero later keeps its place.
        let massive = &self.massive;
        self.mdd_envelope.set_pattern((0..massive.len()).map(|a| {
            (0..a)
                .find(|&b| mask_r[massive[a] * ni + massive[b]])
                .unwrap_or(a)
        }));
        let mr = self.reduced_mass();
        self.factor_mass(&mr);
        self.sparse.mass.refresh(&self.mass, false);
        self.plan.lambda_columns = (0..n)
            .filter(|&c| (0..m).any(|q| mask_l[q * n + c]))
            .collect();
        self.plan.imposed_rows = (0..n)
            .filter(|&i| (0..m).any(|q| mask_p[i * m + q]))
            .collect();
    }

    /// The row a stored coefficient belongs to.
    fn row_of_coef(&self, k: usize) -> usize {
        self.row_start.partition_point(|&s| s <= k) - 1
    }

    /// Copies N, Nᵀ, P and the λ map into their sparse views.
    pub fn refresh_sparse_projection(&mut self) {
        self.sparse.n.refresh(&self.nmat, false);
        self.sparse.nt.refresh(&self.nmat, true);
        self.sparse.p.refresh(&self.pmat, false);
        self.sparse.lambda.refresh(&self.lambda_map, false);
    }

    /// The removed inertias whose motion the massless independent coordinate `k` carries,
    /// and the resistances (kept or removed) that act on it: what a message about a
    /// massless coordinate should name.
    pub fn massless_context(&self, k: usize) -> (Vec<String>, Vec<String>) {
        let touches = |row: usize| {
            self.row(row)
                .map(|(c, a)| a * self.nmat.at(c, k))
                .sum::<f64>()
                .abs()
                > 1e-12
        };
        let inertias = self
            .removed_list(|i| self.kinds[i] == ElementKind::Inertia && touches(self.elem_row0[i]));
        let resistances = (0..self.kinds.len())
            .filter(|&i| {
                matches!(
                    self.kinds[i],
                    ElementKind::Resistance | ElementKind::Gyrator | ElementKind::Transformer
                ) && (0..self.elem_rows[i]).any(|p| touches(self.elem_row0[i] + p))
            })
            .map(|i| {
                if self.removed.contains(i) {
                    format!("{} (removed)", self.names[i])
                } else {
                    self.names[i].clone()
                }
            })
            .collect();
        (inertias, resistances)
    }

    /// Mass of inertia element `i` (0 if removed or not an inertia).
    #[inline(always)]
    pub fn mass_of(&self, i: usize) -> f64 {
        match self.laws[i] {
            Law::Inertia(m) if !self.removed.contains(i) => m,
            _ => 0.0,
        }
    }

    /// Number of continuous states: massive velocities, kept compliance displacements,
    /// own states.
    pub fn n_states(&self) -> usize {
        self.massive.len() + self.compliance_states.len() + self.n_own
    }

    fn removed_list(&self, pred: impl Fn(usize) -> bool) -> Vec<String> {
        (0..self.kinds.len())
            .filter(|&i| self.removed.contains(i) && pred(i))
            .map(|i| self.names[i].clone())
            .collect()
    }

    /// The rank-deficient constraint row `r`: which removals impose one flow twice.
    fn conflict(&self, r: usize, a: &Mat) -> RemovalError {
        // The rows up to r are dependent: name what they realise.
        let mut involved = Vec::new();
        let mut ports = Vec::new();
        let touches =
            |i: usize, j: usize| (0..self.n).any(|c| a.at(i, c) != 0.0 && a.at(j, c) != 0.0);
        let mut group = vec![r];
        // Grow the group of rows connected (sharing a coordinate) with row r.
        let mut changed = true;
        while changed {
            changed = false;
            for i in 0..=r {
                if !group.contains(&i) && group.iter().any(|&j| touches(i, j)) {
                    group.push(i);
                    changed = true;
                }
            }
        }
        group.sort();
        for &i in &group {
            match self.constraints[i].source {
                ConstraintSource::Rigid(e) | ConstraintSource::ZeroFlow(e, _) => {
                    if !involved.contains(&self.names[e]) {
                        involved.push(self.names[e].clone());
                    }
                }
                ConstraintSource::FlowInput(p) => ports.push(p),
            }
        }
        let reason = if ports.len() >= 2 {
            "with these removed, two imposed port flows act on one rigid body (each port's speed would be imposed on the other)".to_string()
        } else {
            "the removed elements impose the same motion twice (redundant constraints)".to_string()
        };
        RemovalError {
            elements: involved.clone(),
            reason,
            keep_one_of: involved,
        }
    }

    fn check_inertias_on_imposed_flows(&self) -> Result<(), RemovalError> {
        for i in 0..self.kinds.len() {
            if self.kinds[i] != ElementKind::Inertia || self.removed.contains(i) {
                continue;
            }
            let Law::Inertia(mass) = self.laws[i] else {
                continue;
            };
            if mass == 0.0 {
                continue;
            }
            let r = self.elem_row0[i];
            let free = (0..self.independent.len()).any(|k| {
                self.row(r)
                    .map(|(c, a)| a * self.nmat.at(c, k))
                    .sum::<f64>()
                    .abs()
                    > 1e-12
            });
            let imposed = (0..self.constraints.len()).any(|q| {
                matches!(self.constraints[q].source, ConstraintSource::FlowInput(_))
                    && self
                        .row(r)
                        .map(|(c, a)| a * self.pmat.at(c, q))
                        .sum::<f64>()
                        .abs()
                        > 1e-12
            });
            if !free && imposed {
                let rigid = self.removed_list(|e| self.elem_constraint[e].is_some());
                let mut keep = rigid.clone();
                keep.push(self.names[i].clone());
                return Err(RemovalError {
                    elements: rigid,
                    reason: format!(
                        "{} now moves rigidly with an imposed port flow, so its inertia torque would need the derivative of that input; remove {} too, or keep a compliance between it and the port",
                        self.names[i], self.names[i]
                    ),
                    keep_one_of: keep,
                });
            }
        }
        Ok(())
    }

    /// Each massless independent coordinate must be touched by a kept resistance (its
    /// force balance then fixes its velocity); otherwise nothing determines it.
    fn check_massless_are_held(&self) -> Result<(), RemovalError> {
        for &k in &self.massless {
            let touches = |row: usize| {
                self.row(row)
                    .map(|(c, a)| a * self.nmat.at(c, k))
                    .sum::<f64>()
                    .abs()
                    > 1e-12
            };
            let held = (0..self.kinds.len()).any(|i| {
                !self.removed.contains(i)
                    && !self.conditional[i]
                    && matches!(
                        self.kinds[i],
                        ElementKind::Resistance | ElementKind::Gyrator | ElementKind::Transformer
                    )
                    && !matches!(self.laws[i], Law::Damper(c) if c == 0.0)
                    && (0..self.elem_rows[i]).any(|p| touches(self.elem_row0[i] + p))
            });
            if held {
                continue;
            }
            let inertias = self.removed_list(|i| {
                self.kinds[i] == ElementKind::Inertia && touches(self.elem_row0[i])
            });
            let mut keep = inertias.clone();
            keep.extend(self.removed_list(|i| {
                matches!(
                    self.kinds[i],
                    ElementKind::Resistance | ElementKind::Gyrator | ElementKind::Transformer
                ) && (0..self.elem_rows[i]).any(|p| touches(self.elem_row0[i] + p))
            }));
            let springs: Vec<String> = (0..self.kinds.len())
                .filter(|&i| {
                    self.kinds[i] == ElementKind::Compliance
                        && !self.removed.contains(i)
                        && touches(self.elem_row0[i])
                })
                .map(|i| self.names[i].clone())
                .collect();
            let coordinate = &self.coordinate_names[self.independent[k]];
            let conditional: Vec<String> = (0..self.kinds.len())
                .filter(|&i| {
                    self.conditional[i]
                        && !self.removed.contains(i)
                        && (0..self.elem_rows[i]).any(|p| touches(self.elem_row0[i] + p))
                })
                .map(|i| self.names[i].clone())
                .collect();
            let also = if conditional.is_empty() {
                String::new()
            } else {
                format!(
                    " ({} acts on it but stops acting at times, e.g. when a tyre lifts off)",
                    conditional.join(", ")
                )
            };
            let reason = if springs.is_empty() {
                format!("the {coordinate} has no inertia and nothing else determines it{also}")
            } else {
                format!(
                    "the {coordinate} has no inertia and is held only by compliances ({}), with no resistance to fix its speed{also}; remove one of those compliances too (the node then becomes rigid)",
                    springs.join(", ")
                )
            };
            return Err(RemovalError {
                elements: inertias,
                reason,
                keep_one_of: keep,
            });
        }
        Ok(())
    }
}

fn push_rows(push: &mut impl FnMut(&Row) -> usize, rows: &[Row]) -> Option<usize> {
    let mut first = None;
    for r in rows {
        let i = push(r);
        first.get_or_insert(i);
    }
    first
}

/// Row index of the first pushed row; the count is kept separately, and an element
/// without rows cannot exist (checked), a realization without rows points past the end.
fn row_modulated_len(first: &Option<usize>) -> usize {
    first.unwrap_or(usize::MAX)
}

/// Preallocated buffers of [`Layout::update_projection`] and [`Layout::refactor_mass`].
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Scratch {
    a: Mat,
    mn: Mat,
    mr: Mat,
    ad: Vec<f64>,
    aat: Vec<f64>,
    piv: Vec<usize>,
    rhs: Vec<f64>,
    tmp: Vec<f64>,
}

impl Scratch {
    /// For `n` coordinates and `m` constraints.
    pub fn new(n: usize, m: usize) -> Self {
        Scratch {
            a: Mat::zeros(m, n),
            mn: Mat::default(),
            mr: Mat::default(),
            ad: vec![0.0; m * m],
            aat: vec![0.0; m * m],
            piv: vec![0; m],
            rhs: vec![0.0; m],
            tmp: vec![0.0; m],
        }
    }
}
