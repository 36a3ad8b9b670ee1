//! Recording: which columns a run records (chosen at build time from `[record]` and the
//! outputs of interest), and the [`Recorder`] that observes completed steps — it decides
//! whether a step is a recording step, fetches the recorded variables and keeps the rows.
//! The stepping code records nothing itself.

use std::collections::HashMap;

use crate::names::{did_you_mean, glob_match, nearest};
use crate::results::{RowSink, Table};
use crate::spec::SystemSpec;
use crate::unit::{Causality, VarType};

use super::bonds::BondBook;
use super::build::split_name;
use super::runtime::{Halt, Network, Slot};

/// One recorded column: a unit's variable (`slot`) or a bond's power (`bond`).
#[derive(Debug, Clone)]
pub(crate) struct Column {
    pub name: String,
    pub unit: String,
    pub unit_idx: usize,
    pub slot: Option<Slot>,
    pub bond: Option<usize>,
    pub ty: VarType,
}

/// Chooses the recorded columns; variables that are not exchanged get a recording slot
/// (read on recording steps only).
pub(crate) fn plan_columns(
    spec: &SystemSpec,
    net: &mut Network,
    bonds: &BondBook,
    slot_of: &mut HashMap<(usize, usize), Slot>,
) -> Result<Vec<Column>, Vec<String>> {
    let mut problems = Vec::new();
    let mut chosen: Vec<(usize, usize)> = Vec::new();
    match &spec.record.variables {
        None => {
            for (ui, u) in net.units.iter().enumerate() {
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
                for (ui, u) in net.units.iter().enumerate() {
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
                    && !bonds
                        .bonds
                        .iter()
                        .any(|b| glob_match(p, &format!("{}.power", b.name)))
                {
                    let all: Vec<String> = net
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
    for name in &spec.outputs_of_interest.variables {
        if let Some((u, v)) = split_name(name)
            && let Some(ui) = net.units.iter().position(|x| x.name == u)
            && let Some(vi) = net.units[ui]
                .iface
                .variables
                .iter()
                .position(|x| x.name == v)
            && !chosen.contains(&(ui, vi))
        {
            chosen.push((ui, vi));
        }
    }
    let mut record = Vec::new();
    for (ui, vi) in chosen {
        let u = &mut net.units[ui];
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
        record.push(Column {
            name: format!("{}.{}", u.name, v.name),
            unit: v.unit.clone().unwrap_or_default(),
            unit_idx: ui,
            slot: Some(slot),
            bond: None,
            ty: v.ty,
        });
    }
    let bond_powers = spec.record.bond_powers
        || spec.record.variables.as_ref().is_some_and(|ps| {
            ps.iter().any(|p| {
                bonds
                    .bonds
                    .iter()
                    .any(|b| glob_match(p, &format!("{}.power", b.name)))
            })
        });
    if bond_powers {
        for (bi, b) in bonds.bonds.iter().enumerate() {
            record.push(Column {
                name: format!("{}.power", b.name),
                unit: "W".into(),
                unit_idx: 0,
                slot: None,
                bond: Some(bi),
                ty: VarType::Real,
            });
        }
    }
    if problems.is_empty() {
        Ok(record)
    } else {
        Err(problems)
    }
}

/// When rows are recorded.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Cadence {
    /// Every n-th completed step, and the last one (fixed step).
    EveryNth(u64),
    /// At the first completed step at or after each multiple of the interval, and at the
    /// stop time (variable step).
    Interval { interval: f64, next: f64, stop: f64 },
}

/// Observes completed steps; keeps the recorded rows in memory or hands them to a sink.
pub(crate) struct Recorder<'c> {
    columns: &'c [Column],
    cadence: Cadence,
    bonds_every_step: bool,
    /// Completed steps until the next row is due (fixed step; a countdown, not a
    /// division every step).
    until_due: u64,
    sink: Option<Box<dyn RowSink>>,
    /// The row being recorded (one value per column).
    row: Vec<f64>,
    bond_row: Vec<f64>,
    /// Time and energies into each side at the last bond row.
    last_bond: (f64, Vec<[f64; 2]>),
    /// Time of the last results row.
    last_row: f64,
    pub time: Vec<f64>,
    pub rows: Vec<Vec<f64>>,
    pub bond_time: Vec<f64>,
    pub bond_rows: Vec<Vec<f64>>,
}

/// Rows preallocated per column at most (8 MiB of f64 each): covers every run of the
/// tests and the truck (so their stepping allocates nothing), never sized by a hostile
/// step count.
pub(crate) const MAX_PREALLOCATED_ROWS: usize = 1 << 20;

/// The recorder's settings for one run.
pub(crate) struct Plan {
    pub cadence: Cadence,
    pub bonds_every_step: bool,
    /// Rows to preallocate (in memory only).
    pub rows: usize,
    pub bond_rows: usize,
}

impl<'c> Recorder<'c> {
    pub fn new(
        columns: &'c [Column],
        bonds: usize,
        plan: Plan,
        sink: Option<Box<dyn RowSink>>,
    ) -> Self {
        // Preallocated up to a bound only (a run of 1e12 steps once asked for 4 TB at
        // once); a longer in-memory run grows its vectors past it.
        let (rows, bond_rows) = if sink.is_some() {
            (0, 0)
        } else {
            (
                plan.rows.min(MAX_PREALLOCATED_ROWS),
                plan.bond_rows.min(MAX_PREALLOCATED_ROWS),
            )
        };
        Recorder {
            columns,
            cadence: plan.cadence,
            bonds_every_step: plan.bonds_every_step,
            until_due: match plan.cadence {
                Cadence::EveryNth(every) => every,
                Cadence::Interval { .. } => 0,
            },
            sink,
            row: vec![0.0; columns.len()],
            bond_row: vec![0.0; 5 * bonds],
            last_bond: (f64::NAN, vec![[0.0; 2]; bonds]),
            last_row: f64::NAN,
            time: Vec::with_capacity(rows),
            rows: (0..columns.len())
                .map(|_| Vec::with_capacity(rows))
                .collect(),
            bond_time: Vec::with_capacity(bond_rows),
            bond_rows: (0..5 * bonds)
                .map(|_| Vec::with_capacity(bond_rows))
                .collect(),
        }
    }

    /// Headers (to the sink) and the rows at the start time (after initialization).
    pub fn start(&mut self, net: &mut Network, bonds: &BondBook, t: f64) -> Result<(), Halt> {
        if let Some(sink) = self.sink.as_mut() {
            let names: Vec<String> = self.columns.iter().map(|c| c.name.clone()).collect();
            let units: Vec<String> = self.columns.iter().map(|c| c.unit.clone()).collect();
            let types: Vec<VarType> = self.columns.iter().map(|c| c.ty).collect();
            sink.begin(Table::Results, &names, &units, &types)
                .map_err(Halt::Sink)?;
            if !bonds.is_empty() {
                let names = bonds.column_names();
                let units: Vec<String> = names
                    .iter()
                    .map(|n| if n.ends_with("energy") { "J" } else { "W" }.to_string())
                    .collect();
                sink.begin(
                    Table::Bonds,
                    &names,
                    &units,
                    &vec![VarType::Real; names.len()],
                )
                .map_err(Halt::Sink)?;
            }
        }
        self.record_row(net, bonds, t)?;
        self.record_bonds(bonds, t)
    }

    /// A step from `t - h` to `t` was completed (and accepted); `last` when it reached
    /// the stop time. Whether anything is due is decided inline (every step); the
    /// recording itself is out of line.
    #[inline]
    pub fn step_complete(
        &mut self,
        net: &mut Network,
        bonds: &BondBook,
        t: f64,
        last: bool,
    ) -> Result<(), Halt> {
        let due = match &mut self.cadence {
            Cadence::EveryNth(every) => {
                self.until_due -= 1;
                if self.until_due == 0 {
                    self.until_due = *every;
                    true
                } else {
                    last
                }
            }
            Cadence::Interval {
                interval,
                next,
                stop,
            } => {
                let due = t >= *next - 1e-12 * *interval || t >= *stop - 1e-12;
                if due {
                    while *next <= t + 1e-12 * *interval {
                        *next += *interval;
                    }
                }
                due
            }
        };
        if due || self.bonds_every_step {
            self.record_step(net, bonds, t, due)
        } else {
            Ok(())
        }
    }

    /// The bonds' row of a completed step, and the variables' row when `due`.
    #[inline(never)]
    fn record_step(
        &mut self,
        net: &mut Network,
        bonds: &BondBook,
        t: f64,
        due: bool,
    ) -> Result<(), Halt> {
        self.record_bonds(bonds, t)?;
        if due {
            self.record_row(net, bonds, t)?;
        }
        Ok(())
    }

    /// The run stopped early at `t` (terminated, interrupted): the rows there, unless
    /// that step was recorded already.
    pub fn final_rows(&mut self, net: &mut Network, bonds: &BondBook, t: f64) -> Result<(), Halt> {
        if self.last_bond.0 != t {
            self.record_bonds(bonds, t)?;
        }
        if self.last_row != t {
            self.record_row(net, bonds, t)?;
        }
        Ok(())
    }

    fn record_row(&mut self, net: &mut Network, bonds: &BondBook, t: f64) -> Result<(), Halt> {
        for rt in &mut net.units {
            if rt.has_recorded() {
                rt.get_recorded()
                    .map_err(|e| rt.failure(t, "getting recorded variables", e))?;
            }
        }
        for (c, v) in self.columns.iter().zip(self.row.iter_mut()) {
            *v = match (c.slot, c.bond) {
                (Some(s), _) => net.units[c.unit_idx].real(s),
                (None, Some(b)) => bonds.bonds[b].last_power_b,
                _ => f64::NAN,
            };
        }
        self.last_row = t;
        match self.sink.as_mut() {
            Some(sink) => sink.row(Table::Results, t, &self.row).map_err(Halt::Sink),
            None => {
                self.time.push(t);
                for (col, v) in self.rows.iter_mut().zip(&self.row) {
                    col.push(*v);
                }
                Ok(())
            }
        }
    }

    /// A bond row: mean powers since the last bond row, cumulative energies.
    fn record_bonds(&mut self, bonds: &BondBook, t: f64) -> Result<(), Halt> {
        if bonds.is_empty() {
            return Ok(());
        }
        let (t_last, e_last) = &mut self.last_bond;
        let dt = t - *t_last;
        for (b, bond) in bonds.bonds.iter().enumerate() {
            let [a, bb] = &bond.sides;
            let (pa, pb) = if dt > 0.0 {
                (
                    (a.e_total - e_last[b][0]) / dt,
                    (bb.e_total - e_last[b][1]) / dt,
                )
            } else {
                (0.0, 0.0)
            };
            e_last[b] = [a.e_total, bb.e_total];
            let cols = &mut self.bond_row[5 * b..5 * b + 5];
            cols.copy_from_slice(&[pa, pb, pa + pb, bb.e_total, a.e_total + bb.e_total]);
        }
        *t_last = t;
        match self.sink.as_mut() {
            Some(sink) => sink
                .row(Table::Bonds, t, &self.bond_row)
                .map_err(Halt::Sink),
            None => {
                self.bond_time.push(t);
                for (col, v) in self.bond_rows.iter_mut().zip(&self.bond_row) {
                    col.push(*v);
                }
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use std::sync::{Arc, Mutex};

    use super::*;
    use crate::system::testing::{Calls, bond_between_0_and_1, chain};

    /// Columns `U0.y` (exchanged) and `U1.u` (read on recording steps only).
    fn columns() -> Vec<Column> {
        let col = |name: &str, unit_idx, slot| Column {
            name: name.into(),
            unit: String::new(),
            unit_idx,
            slot: Some(slot),
            bond: None,
            ty: VarType::Real,
        };
        vec![
            col("U0.y", 0, Slot::RealOut(0)),
            col("U1.u", 1, Slot::RealRec(0)),
        ]
    }

    fn network() -> (Network, BondBook) {
        let mut net = chain(2, &Calls::default(), |_| None);
        net.units[1].rec_real_vrs = vec![0];
        net.units[1].allocate();
        let bonds = bond_between_0_and_1(&mut net, [1.0, -1.0]);
        (net, bonds)
    }

    fn plan(cadence: Cadence, bonds_every_step: bool) -> Plan {
        Plan {
            cadence,
            bonds_every_step,
            rows: 16,
            bond_rows: 16,
        }
    }

    #[test]
    fn fixed_step_rows_every_nth_step_and_at_the_last() {
        let (mut net, bonds) = network();
        let cols = columns();
        let mut r = Recorder::new(&cols, 1, plan(Cadence::EveryNth(3), false), None);
        r.start(&mut net, &bonds, 0.0).unwrap();
        for k in 1..=7 {
            net.units[0].buf.real_out[0] = f64::from(k) * 10.0;
            r.step_complete(&mut net, &bonds, f64::from(k), k == 7)
                .unwrap();
        }
        assert_eq!(r.time, [0.0, 3.0, 6.0, 7.0]);
        assert_eq!(r.rows[0], [0.0, 30.0, 60.0, 70.0]);
        assert_eq!(r.bond_time, r.time, "bond rows at the output interval");
    }

    #[test]
    fn variable_step_rows_at_the_first_step_at_or_after_each_multiple_and_the_stop() {
        let (mut net, bonds) = network();
        let cols = columns();
        let cadence = Cadence::Interval {
            interval: 1.0,
            next: 1.0,
            stop: 3.0,
        };
        let mut r = Recorder::new(&cols, 1, plan(cadence, true), None);
        r.start(&mut net, &bonds, 0.0).unwrap();
        let steps = [0.4, 0.8, 1.2, 1.6, 2.05, 2.5, 3.0];
        for t in steps {
            r.step_complete(&mut net, &bonds, t, t == 3.0).unwrap();
        }
        assert_eq!(r.time, [0.0, 1.2, 2.05, 3.0]);
        assert_eq!(
            r.bond_time.len(),
            1 + steps.len(),
            "bonds every step when asked"
        );
    }

    #[test]
    fn recorded_only_variables_are_read_when_a_row_is_recorded() {
        let (mut net, bonds) = network();
        let cols = columns();
        let mut r = Recorder::new(&cols, 1, plan(Cadence::EveryNth(2), false), None);
        net.units[1].unit.set_real(&[0], &[5.0]).unwrap();
        r.start(&mut net, &bonds, 0.0).unwrap();
        net.units[1].unit.set_real(&[0], &[6.0]).unwrap();
        r.step_complete(&mut net, &bonds, 1.0, false).unwrap();
        net.units[1].unit.set_real(&[0], &[7.0]).unwrap();
        r.step_complete(&mut net, &bonds, 2.0, false).unwrap();
        assert_eq!(r.rows[1], [5.0, 7.0], "read at t = 0 and 2, not at 1");
    }

    #[test]
    fn bond_rows_hold_mean_powers_since_the_last_row_and_cumulative_energies() {
        let (mut net, mut bonds) = network();
        let cols = columns();
        let mut r = Recorder::new(&cols, 1, plan(Cadence::EveryNth(2), false), None);
        r.start(&mut net, &bonds, 0.0).unwrap();
        for (t, ea, eb) in [(1.0, 3.0, -2.0), (2.0, 8.0, -6.0)] {
            bonds.bonds[0].sides[0].e_total = ea;
            bonds.bonds[0].sides[1].e_total = eb;
            r.step_complete(&mut net, &bonds, t, false).unwrap();
        }
        // power_a, power_b, residual_power, energy (b), residual_energy
        let row: Vec<f64> = r.bond_rows.iter().map(|c| c[1]).collect();
        assert_eq!(
            row,
            [4.0, -3.0, 1.0, -6.0, 2.0],
            "over the 2 s since the first row"
        );
    }

    #[test]
    fn an_early_end_adds_the_rows_at_the_time_reached_once() {
        let (mut net, bonds) = network();
        let cols = columns();
        let mut r = Recorder::new(&cols, 1, plan(Cadence::EveryNth(4), false), None);
        r.start(&mut net, &bonds, 0.0).unwrap();
        r.step_complete(&mut net, &bonds, 1.0, false).unwrap();
        r.final_rows(&mut net, &bonds, 1.0).unwrap();
        assert_eq!(
            (r.time.clone(), r.bond_time.clone()),
            (vec![0.0, 1.0], vec![0.0, 1.0])
        );
        // Ending right after a recorded step records nothing twice.
        for t in [2.0, 3.0, 4.0] {
            r.step_complete(&mut net, &bonds, t, false).unwrap();
        }
        assert_eq!(r.time, [0.0, 1.0, 4.0], "the 4th completed step is due");
        r.final_rows(&mut net, &bonds, 4.0).unwrap();
        assert_eq!((r.time.len(), r.bond_time.len()), (3, 3));
    }

    /// The headers a sink was given, and (table, time) per row.
    type Given = (Vec<Vec<String>>, Vec<(Table, f64)>);

    #[derive(Default)]
    struct Kept(Arc<Mutex<Given>>);

    impl RowSink for Kept {
        fn begin(
            &mut self,
            _: Table,
            names: &[String],
            _: &[String],
            _: &[VarType],
        ) -> Result<(), String> {
            self.0.lock().unwrap().0.push(names.to_vec());
            Ok(())
        }
        fn row(&mut self, table: Table, time: f64, _: &[f64]) -> Result<(), String> {
            self.0.lock().unwrap().1.push((table, time));
            if time > 1.5 {
                return Err("disk full".into());
            }
            Ok(())
        }
    }

    #[test]
    fn with_a_sink_rows_are_handed_over_not_kept_and_its_errors_stop_the_run() {
        let (mut net, bonds) = network();
        let cols = columns();
        let seen = Kept::default();
        let shared = Arc::clone(&seen.0);
        let mut r = Recorder::new(
            &cols,
            1,
            plan(Cadence::EveryNth(1), false),
            Some(Box::new(seen)),
        );
        r.start(&mut net, &bonds, 0.0).unwrap();
        r.step_complete(&mut net, &bonds, 1.0, false).unwrap();
        let Err(Halt::Sink(message)) = r.step_complete(&mut net, &bonds, 2.0, false) else {
            panic!("the sink's error stops the run");
        };
        assert_eq!(message, "disk full");
        assert!(
            r.time.is_empty() && r.bond_time.is_empty(),
            "nothing kept in memory"
        );
        let (headers, rows) = &*shared.lock().unwrap();
        assert_eq!(headers[0], ["U0.y", "U1.u"]);
        assert_eq!(headers[1].len(), 5, "the bond table's header");
        assert_eq!(
            rows[..4],
            [
                (Table::Results, 0.0),
                (Table::Bonds, 0.0),
                (Table::Bonds, 1.0),
                (Table::Results, 1.0)
            ]
        );
    }
}
