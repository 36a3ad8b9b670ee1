//! Between selection and regeneration: the removed elements MORA's assumption (low
//! activity = unimportant) does not cover. An element can carry force at little power —
//! a held brake, stiction holding a vehicle still, a stop, a preload — or the scenario
//! never exercised it (its driving input stayed zero). Ranked by activity it goes, and the
//! reduced model then behaves differently (the truck creeps with the brake held). This
//! step names such elements; `--keep-loaded` keeps them.
//!
//! The rule, on the full run, for each removed element of a unit whose FMU declares
//! element efforts (`<var>.effort`, units on the SDK's energy layer) and its structure:
//! - **loaded**: its removal drops its force (`removal = "zero-effort"`: rigid,
//!   zero-flow and massless removals keep the force path as a constraint) and, on some
//!   coordinate of its kinematic row, its peak generalized force `|coefficient| · max |e|`
//!   is at least [`LOADED_FRACTION`] of the largest peak generalized force of what stays
//!   on that coordinate (kept elements, power ports, and removed elements whose force
//!   stays as a constraint force: a rigid compliance still transmits its torque);
//! - **never exercised**: its effort stayed exactly 0 over the run and one of its unit's
//!   Real inputs never left 0 (not for inertias: their effort variable carries no force).
//!
//! The peaks come from the recorded samples (the output interval), and only the first
//! kinematic row of an element is read (the one its `<var>.effort` belongs to).

use std::collections::BTreeSet;

use model_description::{Causality, EnergyAnnotation, Removal};
use orchestrator::RunResult;
use serde::Serialize;

use crate::scenario::{Scenario, UnitInfo};

/// A removed element is loaded when its peak generalized force on a coordinate is at
/// least this fraction of the largest one that stays there. Why 10 %: the element's
/// force is then a first-order part of that coordinate's force balance at its peak (a
/// held brake against the drive torque is ~100 %), while the losses MORA rightly removes
/// (bearings, rolling resistance next to traction) are a few percent; the accuracy
/// targets users set are of the same order (2-5 % NRMS), so a force removed above 10 %
/// can break them where the ranking scenario never shows it.
pub const LOADED_FRACTION: f64 = 0.1;

/// Why a removed element is reported.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum LoadReason {
    /// It carries a large force next to what stays on its coordinate.
    Loaded,
    /// The scenario never exercised it (effort 0, an input that never left 0).
    NeverExercised,
}

/// A removed element that carries load, or that the scenario never exercised.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoadedElement {
    /// Element name.
    pub element: String,
    /// Unit name.
    pub unit: String,
    /// Why it is reported.
    pub reason: LoadReason,
    /// Its peak |effort| over the run (in `effort_unit`).
    pub peak_effort: f64,
    /// The effort's unit.
    pub effort_unit: String,
    /// The coordinate where it is largest against what stays there.
    pub coordinate: Option<String>,
    /// The largest contribution that stays on that coordinate (element or `port NAME`),
    /// and its peak generalized force.
    pub largest_kept: Option<(String, f64)>,
    /// Its peak generalized force over the largest kept one (loaded elements).
    pub ratio: Option<f64>,
    /// Inputs of its unit that never left 0 (never-exercised elements).
    pub zero_inputs: Vec<String>,
    /// Kept in the reduced model (`--keep-loaded`).
    pub kept: bool,
    /// The sentence for the terminal and the report.
    pub message: String,
}

/// The variables the check reads from the full run: each element's and each power
/// port's effort, each Real input, of the units that declare element efforts.
pub fn recorded(scenario: &Scenario) -> Vec<String> {
    let mut out = Vec::new();
    for u in &scenario.units {
        let Some(energy) = checked(u) else { continue };
        out.extend(
            energy
                .elements
                .iter()
                .filter_map(|e| e.effort.as_ref())
                .chain(energy.ports.iter().map(|p| &p.effort))
                .map(|v| format!("{}.{v}", u.name)),
        );
        out.extend(real_inputs(u).map(|v| format!("{}.{v}", u.name)));
    }
    out.sort();
    out.dedup();
    out
}

/// The annotation of a unit the check covers: elements with both an activity and an
/// effort variable, and the structure (kinematic rows).
fn checked(u: &UnitInfo) -> Option<&EnergyAnnotation> {
    let energy = u.energy()?;
    let declares = energy
        .elements
        .iter()
        .any(|e| e.activity.is_some() && e.effort.is_some());
    (declares && energy.structure.is_some()).then_some(energy)
}

fn real_inputs(u: &UnitInfo) -> impl Iterator<Item = &str> {
    u.description
        .variables_by_causality(Causality::Input)
        .into_iter()
        .filter(|v| v.as_real().is_some())
        .map(|v| v.name.as_str())
}

fn peak(result: &RunResult, name: &str) -> Option<f64> {
    let s = result.series(name)?;
    Some(s.iter().fold(0.0f64, |m, v| m.max(v.abs())))
}

/// `coordinate -> |coefficient|` of the first kinematic row in `rows` (`c:k c:k;...`,
/// a leading `~` marking a modulated row, given at its start value).
fn first_row(rows: &str) -> Vec<(usize, f64)> {
    let row = rows.split(';').next().unwrap_or("").trim();
    let row = row.strip_prefix('~').unwrap_or(row);
    row.split_whitespace()
        .filter_map(|t| {
            let (c, k) = t.split_once(':')?;
            Some((c.parse().ok()?, k.parse::<f64>().ok()?.abs()))
        })
        .filter(|(_, k)| *k > 0.0)
        .collect()
}

/// The removed elements (`removed`) that carry load or were never exercised, in the
/// scenario's unit order, from the full run (which recorded [`recorded`]).
pub fn check(
    scenario: &Scenario,
    full: &RunResult,
    removed: &BTreeSet<String>,
) -> Vec<LoadedElement> {
    let mut found = Vec::new();
    for u in &scenario.units {
        let Some(energy) = checked(u) else { continue };
        let Some(structure) = &energy.structure else {
            continue;
        };
        let coordinate_name = |c: usize| {
            structure
                .coordinates
                .get(c)
                .cloned()
                .unwrap_or_else(|| format!("#{c}"))
        };
        // Each element and port acting on the unit's coordinates.
        struct Part<'a> {
            name: String,
            removed: bool,
            /// Its force stays in the reduced model: kept, a port, or removed as a
            /// constraint (rigid, zero-flow: the effort read is the constraint force).
            stays: bool,
            zero_effort: bool,
            /// An inertia: its effort variable carries no force (0), so it says nothing.
            inertia: bool,
            peak: f64,
            unit: &'a str,
            row: Vec<(usize, f64)>,
        }
        let mut parts = Vec::new();
        for e in &energy.elements {
            let (Some(effort), Some(law)) = (
                &e.effort,
                structure.laws.iter().find(|l| l.element == e.name),
            ) else {
                continue;
            };
            let Some(p) = peak(full, &format!("{}.{effort}", u.name)) else {
                continue;
            };
            let is_removed = removed.contains(&e.name);
            parts.push(Part {
                name: e.name.clone(),
                removed: is_removed,
                stays: !is_removed || matches!(e.removal, Removal::Rigid | Removal::ZeroFlow),
                zero_effort: e.removal == Removal::ZeroEffort,
                inertia: law.law == "inertia",
                peak: p,
                unit: u.description.real_unit(effort).unwrap_or(""),
                row: first_row(&law.rows),
            });
        }
        for (port, row) in energy.ports.iter().zip(&structure.port_rows) {
            if let Some(p) = peak(full, &format!("{}.{}", u.name, port.effort)) {
                parts.push(Part {
                    name: format!("port {}", port.name),
                    removed: false,
                    stays: true,
                    zero_effort: false,
                    inertia: false,
                    peak: p,
                    unit: "",
                    row: first_row(&row.row),
                });
            }
        }
        let zero_inputs: Vec<String> = real_inputs(u)
            .filter(|v| {
                full.series(&format!("{}.{v}", u.name))
                    .is_some_and(|s| !s.is_empty() && s.iter().all(|x| *x == 0.0))
            })
            .map(|v| format!("{}.{v}", u.name))
            .collect();
        for r in parts.iter().filter(|p| p.removed) {
            let base = LoadedElement {
                element: r.name.clone(),
                unit: u.name.clone(),
                reason: LoadReason::Loaded,
                peak_effort: r.peak,
                effort_unit: r.unit.to_string(),
                coordinate: None,
                largest_kept: None,
                ratio: None,
                zero_inputs: Vec::new(),
                kept: false,
                message: String::new(),
            };
            if r.peak == 0.0 && !r.inertia && !zero_inputs.is_empty() {
                found.push(LoadedElement {
                    reason: LoadReason::NeverExercised,
                    message: format!(
                        "{}: low activity, but the scenario never exercised it (its effort stayed 0; {} never left 0), so its activity says nothing about it",
                        r.name,
                        zero_inputs.join(", ")
                    ),
                    zero_inputs: zero_inputs.clone(),
                    ..base
                });
                continue;
            }
            if !r.zero_effort || r.peak == 0.0 {
                continue;
            }
            // The coordinate where the element matters most against what stays there.
            let mut worst: Option<(f64, usize, &str, f64)> = None;
            for &(c, k) in &r.row {
                let force = k * r.peak;
                let kept = parts
                    .iter()
                    .filter(|p| p.stays && p.name != r.name)
                    .filter_map(|p| {
                        let (_, kp) = p.row.iter().find(|(pc, _)| *pc == c)?;
                        Some((p.name.as_str(), kp * p.peak))
                    })
                    .max_by(|a, b| a.1.total_cmp(&b.1));
                let Some((name, kept_force)) = kept else {
                    continue;
                };
                let ratio = if kept_force > 0.0 {
                    force / kept_force
                } else {
                    f64::INFINITY
                };
                if worst.is_none_or(|w| ratio > w.0) {
                    worst = Some((ratio, c, name, kept_force));
                }
            }
            if let Some((ratio, c, name, kept_force)) = worst
                && ratio >= LOADED_FRACTION
            {
                let unit = if r.unit.is_empty() {
                    String::new()
                } else {
                    format!(" {}", r.unit)
                };
                found.push(LoadedElement {
                    coordinate: Some(coordinate_name(c)),
                    largest_kept: Some((name.to_string(), kept_force)),
                    ratio: Some(ratio),
                    message: format!(
                        "{}: low activity, but it carries load: peak effort {:.4e}{unit}, {:.0} % of the largest peak force kept on coordinate {} ({name}); without it the reduced model can move where the full one is held",
                        r.name,
                        r.peak,
                        100.0 * ratio.min(1e6),
                        coordinate_name(c)
                    ),
                    ..base
                });
            }
        }
    }
    found
}

#[cfg(test)]
mod tests {
    use super::first_row;

    #[test]
    fn a_rows_first_row_gives_each_coordinates_absolute_coefficient() {
        assert_eq!(first_row("3:1 5:-0.5;2:1"), vec![(3, 1.0), (5, 0.5)]);
        assert_eq!(first_row("~4:-0.515"), vec![(4, 0.515)]);
        assert_eq!(first_row(""), Vec::<(usize, f64)>::new());
    }
}

#[cfg(test)]
mod rule_tests {
    use std::collections::BTreeSet;

    use model_description::ModelDescription;
    use orchestrator::RunResult;

    use super::{LoadReason, check, recorded};
    use crate::scenario::{Scenario, UnitInfo};

    /// One wheel coordinate: a kept inertia, a brake and a bearing loss removed (zero
    /// effort), a shaft compliance removed as rigid (its torque stays as a constraint
    /// force), an idle damper that never moved, and a port.
    const XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="U" guid="{0}">
  <CoSimulation modelIdentifier="U"/>
  <VendorAnnotations>
    <Tool name="proper">
      <Energy version="1">
        <Element name="U\J" kind="inertia" domain="rotational" power="J.P" activity="J.activity" effort="J.effort" flow="J.flow" removal="massless" removeParameter="J.removed"/>
        <Element name="U\B_brake" kind="resistance" domain="rotational" power="B_brake.P" activity="B_brake.activity" effort="B_brake.effort" flow="B_brake.flow" removal="zero-effort" removeParameter="B_brake.removed"/>
        <Element name="U\B_loss" kind="resistance" domain="rotational" power="B_loss.P" activity="B_loss.activity" effort="B_loss.effort" flow="B_loss.flow" removal="zero-effort" removeParameter="B_loss.removed"/>
        <Element name="U\C" kind="compliance" domain="rotational" power="C.P" activity="C.activity" effort="C.effort" flow="C.flow" removal="rigid" removeParameter="C.removed"/>
        <Element name="U\B_idle" kind="resistance" domain="rotational" power="B_idle.P" activity="B_idle.activity" effort="B_idle.effort" flow="B_idle.flow" removal="zero-effort" removeParameter="B_idle.removed"/>
        <Port name="shaft" domain="rotational" effort="tau" flow="w" input="effort"/>
        <Structure>
          <Coordinate name="wheel speed"/>
          <Coordinate name="hub speed"/>
          <Law element="U\J" law="inertia" value="1.0" rows="0:1"/>
          <Law element="U\B_brake" law="model" rows="0:1"/>
          <Law element="U\B_loss" law="model" rows="0:1"/>
          <Law element="U\C" law="spring" value="1000.0" rows="1:1 0:-1"/>
          <Law element="U\B_idle" law="damper" value="1.0" rows="1:1"/>
          <PortRow port="shaft" row="1:1"/>
        </Structure>
      </Energy>
    </Tool>
  </VendorAnnotations>
  <ModelVariables>
    <ScalarVariable name="brake" valueReference="0" causality="input" variability="continuous"><Real start="0.0"/></ScalarVariable>
    <ScalarVariable name="tau" valueReference="1" causality="input" variability="continuous"><Real start="0.0"/></ScalarVariable>
    <ScalarVariable name="B_brake.effort" valueReference="2" causality="local" variability="continuous"><Real unit="N.m"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure/>
</fmiModelDescription>"#;

    fn scenario() -> Scenario {
        Scenario {
            path: "system.toml".into(),
            spec: Default::default(),
            base_dir: ".".into(),
            units: vec![UnitInfo {
                name: "U".into(),
                fmu: "U.fmu".into(),
                description: ModelDescription::from_xml(XML).unwrap(),
            }],
            declared: Vec::new(),
        }
    }

    fn run(series: &[(&str, [f64; 3])]) -> RunResult {
        RunResult {
            names: series.iter().map(|(n, _)| n.to_string()).collect(),
            columns: series.iter().map(|(_, v)| v.to_vec()).collect(),
            time: vec![0.0, 1.0, 2.0],
            final_time: 2.0,
            ..RunResult::default()
        }
    }

    #[test]
    fn a_removed_force_large_next_to_what_stays_is_loaded_and_an_idle_one_never_exercised() {
        let sc = scenario();
        let vars = recorded(&sc);
        for v in ["U.B_brake.effort", "U.C.effort", "U.tau", "U.brake"] {
            assert!(vars.iter().any(|x| x == v), "{v} recorded: {vars:?}");
        }
        let full = run(&[
            ("U.J.effort", [0.0, 0.0, 0.0]),
            // The brake holds 100 N.m at rest; the removed rigid shaft carries 500 N.m
            // onto the wheel (it stays as a constraint force): 20 %, loaded.
            ("U.B_brake.effort", [0.0, -100.0, 0.0]),
            ("U.C.effort", [0.0, 500.0, 200.0]),
            // A bearing loss of 10 N.m: 2 %, not loaded.
            ("U.B_loss.effort", [1.0, 10.0, 5.0]),
            ("U.B_idle.effort", [0.0, 0.0, 0.0]),
            ("U.tau", [0.0, 500.0, 200.0]),
            ("U.brake", [0.0, 0.0, 0.0]),
        ]);
        let removed: BTreeSet<String> = ["U\\B_brake", "U\\B_loss", "U\\C", "U\\B_idle"]
            .into_iter()
            .map(String::from)
            .collect();
        let found = check(&sc, &full, &removed);
        let names: Vec<&str> = found.iter().map(|l| l.element.as_str()).collect();
        assert_eq!(names, ["U\\B_brake", "U\\B_idle"], "{found:#?}");
        let brake = &found[0];
        assert_eq!(brake.reason, LoadReason::Loaded);
        assert!((brake.ratio.unwrap() - 0.2).abs() < 1e-12, "{brake:?}");
        assert_eq!(brake.largest_kept.as_ref().unwrap().0, "U\\C");
        assert_eq!(brake.coordinate.as_deref(), Some("wheel speed"));
        assert!(
            brake.message.contains("peak effort 1.0000e2 N.m, 20 %"),
            "{}",
            brake.message
        );
        let idle = &found[1];
        assert_eq!(idle.reason, LoadReason::NeverExercised);
        assert_eq!(idle.zero_inputs, ["U.brake"]);
        assert!(
            idle.message.contains("U.brake never left 0"),
            "{}",
            idle.message
        );

        // The same run with the brake input used: the idle damper is no longer reported
        // (the input left zero), the brake still is.
        let mut used = full.clone();
        let b = used.names.iter().position(|n| n == "U.brake").unwrap();
        used.columns[b] = vec![0.0, 0.3, 0.0];
        let found = check(&sc, &used, &removed);
        assert_eq!(found.len(), 1, "{found:#?}");
        assert_eq!(found[0].element, "U\\B_brake");
    }
}
