//! The static well-posedness check of a removal set: why a set cannot be realised
//! ([`RemovalError`], naming the elements and which one to keep), found from the
//! constraint rows and the massless coordinates without building or loading an FMU.

use serde::{Deserialize, Serialize};

use super::{ConstraintSource, Layout};
use crate::dense::Mat;
use crate::structure::{ElementKind, Law};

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

impl Layout {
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

    pub(super) fn removed_list(&self, pred: impl Fn(usize) -> bool) -> Vec<String> {
        (0..self.kinds.len())
            .filter(|&i| self.removed.contains(i) && pred(i))
            .map(|i| self.names[i].clone())
            .collect()
    }

    /// The rank-deficient constraint row `r`: which removals impose one flow twice.
    pub(super) fn conflict(&self, r: usize, a: &Mat) -> RemovalError {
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

    pub(super) fn check_inertias_on_imposed_flows(&self) -> Result<(), RemovalError> {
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
    pub(super) fn check_massless_are_held(&self) -> Result<(), RemovalError> {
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
