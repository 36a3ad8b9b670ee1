//! What an evaluation touches, fixed per removal set: the index lists of each phase
//! ([`Plan`]) and the sparse views of the projection, mass and λ map with their
//! structural patterns ([`SparseViews`]).

use serde::{Deserialize, Serialize};

use super::{ConstraintSource, Layout, Scratch};
use crate::dense::{Csr, Mat};
use crate::structure::{ElementKind, Law, PortCausality, Structure};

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

impl Layout {
    pub(super) fn build_plan(&mut self, structure: &Structure) {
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
    pub(super) fn build_sparse(&mut self, scratch: &mut Scratch) {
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
    pub(super) fn row_of_coef(&self, k: usize) -> usize {
        self.row_start.partition_point(|&s| s <= k) - 1
    }

    /// Copies N, Nᵀ, P and the λ map into their sparse views.
    pub fn refresh_sparse_projection(&mut self) {
        self.sparse.n.refresh(&self.nmat, false);
        self.sparse.nt.refresh(&self.nmat, true);
        self.sparse.p.refresh(&self.pmat, false);
        self.sparse.lambda.refresh(&self.lambda_map, false);
    }
}
