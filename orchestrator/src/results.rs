//! What a run produces: recorded series (time first), per-step bond bookkeeping, per-bond
//! and per-unit summaries, final values of every variable; and CSV writers for them.

use std::collections::BTreeMap;
use std::io::Write;

use serde::Serialize;

/// Energy bookkeeping of one bond over the whole run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BondSummary {
    /// Bond name.
    pub name: String,
    /// Side a (`Unit.port`).
    pub a: String,
    /// Side b (`Unit.port`).
    pub b: String,
    /// Energy into side b over the run (J): what the bond transferred from a to b.
    pub energy_transferred: f64,
    /// Energy into side a (J); ideally `-energy_transferred`.
    pub energy_into_a: f64,
    /// Energy the coupling created (> 0) or destroyed (< 0): into a plus into b (J).
    pub residual_energy: f64,
    /// Largest |residual power| over a step (W).
    pub max_abs_residual_power: f64,
    /// Activity of the bond, integral of |power into b| (J), for relative measures.
    pub activity: f64,
}

/// Time spent in one unit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct UnitStats {
    /// Unit name.
    pub name: String,
    /// Wall time spent inside `do_step` (s); `None` when timing was off
    /// ([`RunOptions::no_unit_timing`](crate::RunOptions)).
    pub do_step_seconds: Option<f64>,
    /// Number of `do_step` calls.
    pub steps: u64,
}

/// The result of a run.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunResult {
    /// Recorded column names (`Unit.variable`, `bond.power`), without `time`.
    pub names: Vec<String>,
    /// Declared unit of each recorded column ("" when none).
    pub units: Vec<String>,
    /// Recorded times (s).
    pub time: Vec<f64>,
    /// Recorded values, one vector per name.
    pub columns: Vec<Vec<f64>>,
    /// Bond column names (per bond: `.power_a`, `.power_b`, `.residual_power`, `.energy`, `.residual_energy`).
    pub bond_names: Vec<String>,
    /// Times of the bond rows: the start and the end of every step (s).
    pub bond_time: Vec<f64>,
    /// Bond values, one vector per bond column.
    pub bond_columns: Vec<Vec<f64>>,
    /// Per-bond summary.
    pub bonds: Vec<BondSummary>,
    /// Per-unit timing.
    pub unit_stats: Vec<UnitStats>,
    /// Accepted communication steps.
    pub steps: u64,
    /// Rejected (rolled back) steps.
    pub rejected_steps: u64,
    /// Smallest and largest step taken (s).
    pub step_range: (f64, f64),
    /// Wall time of the run (s), initialization included.
    pub wall_time: f64,
    /// Time reached (s).
    pub final_time: f64,
    /// Final value of every Real, Integer and Boolean variable of every unit, by `Unit.variable`.
    pub final_values: BTreeMap<String, f64>,
    /// Warnings from loading and running.
    pub warnings: Vec<String>,
}

/// Appends a number in shortest round-trip form (`0`, `0.1`, `1e-7`, `NaN`, `inf`).
fn push_num(line: &mut String, x: f64, buf: &mut ryu::Buffer) {
    if x == 0.0 {
        line.push('0');
    } else if x.is_nan() {
        line.push_str("NaN");
    } else if x.is_infinite() {
        line.push_str(if x > 0.0 { "inf" } else { "-inf" });
    } else {
        line.push_str(buf.format_finite(x));
    }
}

fn write_table(
    mut w: impl Write,
    names: &[String],
    time: &[f64],
    columns: &[Vec<f64>],
) -> std::io::Result<()> {
    let mut line = String::from("time");
    for n in names {
        line.push(',');
        line.push_str(&csv_field(n));
    }
    line.push('\n');
    w.write_all(line.as_bytes())?;
    let mut buf = ryu::Buffer::new();
    for (r, t) in time.iter().enumerate() {
        line.clear();
        push_num(&mut line, *t, &mut buf);
        for c in columns {
            line.push(',');
            push_num(&mut line, c[r], &mut buf);
        }
        line.push('\n');
        w.write_all(line.as_bytes())?;
    }
    w.flush()
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

impl RunResult {
    /// The recorded series of a column by name (`time` gives the time vector).
    pub fn series(&self, name: &str) -> Option<&[f64]> {
        if name == "time" {
            return Some(&self.time);
        }
        if let Some(i) = self.names.iter().position(|n| n == name) {
            return Some(&self.columns[i]);
        }
        self.bond_names
            .iter()
            .position(|n| n == name)
            .map(|i| self.bond_columns[i].as_slice())
    }

    /// Final value of any variable of any unit (`Unit.variable`), recorded or not.
    pub fn final_value(&self, name: &str) -> Option<f64> {
        self.final_values.get(name).copied()
    }

    /// The bond summary by bond name.
    pub fn bond(&self, name: &str) -> Option<&BondSummary> {
        self.bonds.iter().find(|b| b.name == name)
    }

    /// Writes `time,<names...>` and one row per recorded time.
    pub fn write_csv(&self, w: impl Write) -> std::io::Result<()> {
        write_table(w, &self.names, &self.time, &self.columns)
    }

    /// Writes `name,unit` for `time` and every column (the units sidecar).
    pub fn write_units_csv(&self, mut w: impl Write) -> std::io::Result<()> {
        writeln!(w, "name,unit")?;
        writeln!(w, "time,s")?;
        for (n, u) in self.names.iter().zip(&self.units) {
            writeln!(w, "{},{}", csv_field(n), csv_field(u))?;
        }
        w.flush()
    }

    /// Writes the per-step bond table.
    pub fn write_bonds_csv(&self, w: impl Write) -> std::io::Result<()> {
        write_table(w, &self.bond_names, &self.bond_time, &self.bond_columns)
    }
}
