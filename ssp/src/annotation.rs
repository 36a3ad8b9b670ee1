//! The `proper` annotations of an exported SSP: what a system file says beyond SSP 1.0,
//! kept in the standard's place for tool data (`ssd:Annotations/ssc:Annotation`, section
//! 5.4: one element of any namespace per annotation, ignored by other tools), so that
//! `proper`'s import restores the system exactly:
//!
//! - `proper.system` on the `ssd:System`: per-unit settings (`step_multiple`,
//!   `isolation`, `step_timeout`, which bound values are start values), the tables (each
//!   carried as a TableSource component), the bonds (`a`, `b` as in the system file),
//!   `[record]`, `[outputs_of_interest]`, `[[elements]]` and `[display_units]`;
//! - `proper.experiment` on the `ssd:DefaultExperiment`: step, algorithm, threads,
//!   order, output interval, tolerance and the variable step;
//! - `proper.bond` on each of a bond's two `ssd:Connection`s: the bond and which of its
//!   variables the connection carries.
//!
//! The elements are in the namespace [`PROPER_NS`], version 1; anything else in them is
//! refused (it is `proper`'s own format: a misspelling must not go unnoticed).

use std::collections::BTreeMap;

use model_description::xml::{Attrs, Writer};
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::SspError;
use crate::ssd::{Doc, Node, Ns};
use orchestrator::spec::{
    Algorithm, BondSideSpec, BondSpec, ExplicitPort, Interpolation, Isolation, PortInputSpec,
    RecordSpec, SampledElementSpec, VariableStepSpec,
};

/// Namespace of `proper`'s annotation elements.
pub const PROPER_NS: &str = "urn:proper:ssp:1";
/// `type` of the system annotation.
pub const SYSTEM_TYPE: &str = "proper.system";
/// `type` of the experiment annotation.
pub const EXPERIMENT_TYPE: &str = "proper.experiment";
/// `type` of a bond connection's annotation.
pub const BOND_TYPE: &str = "proper.bond";

/// What `proper` adds to the system.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ProperSystem {
    /// Settings of units (components) that differ from the defaults.
    pub units: Vec<ProperUnit>,
    /// The tables: components that are TableSource FMUs playing them.
    pub tables: Vec<ProperTable>,
    /// The bonds.
    pub bonds: Vec<BondSpec>,
    /// `[record]`.
    pub record: RecordSpec,
    /// `[outputs_of_interest]`.
    pub outputs_of_interest: Vec<String>,
    /// `[[elements]]`.
    pub elements: Vec<SampledElementSpec>,
    /// `[display_units]`.
    pub display_units: BTreeMap<String, String>,
}

/// A unit's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct ProperUnit {
    /// Unit (component) name.
    pub name: String,
    /// `step_multiple`.
    pub step_multiple: u32,
    /// `isolation`.
    pub isolation: Isolation,
    /// `step_timeout`.
    pub step_timeout: Option<f64>,
    /// Variables of its parameter set that the system file gives as `start` values.
    pub start: Vec<String>,
}

/// A table carried as a TableSource component of the same name.
#[derive(Debug, Clone, PartialEq)]
pub struct ProperTable {
    /// Table (and component) name.
    pub name: String,
    /// The CSV file's name in the system file (for the imported system's file name).
    pub file: String,
    /// Interpolation.
    pub interpolation: Interpolation,
}

/// The experiment beyond start and stop time.
#[derive(Debug, Clone, PartialEq)]
pub struct ProperExperiment {
    /// `step`.
    pub step: f64,
    /// `algorithm`.
    pub algorithm: Algorithm,
    /// `threads`.
    pub threads: usize,
    /// `order`.
    pub order: Option<Vec<String>>,
    /// `output_interval`.
    pub output_interval: Option<f64>,
    /// `tolerance`.
    pub tolerance: Option<f64>,
    /// `[experiment.variable_step]`.
    pub variable_step: Option<VariableStepSpec>,
}

/// Which variable of a bond a connection carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Carries {
    /// The flow, from the side that supplies it.
    Flow,
    /// The effort, back to that side.
    Effort,
}

/// A connection that is one of a bond's two.
#[derive(Debug, Clone, PartialEq)]
pub struct BondMember {
    /// The bond's name.
    pub bond: String,
    /// What it carries.
    pub carries: Carries,
}

/// The serde name of a unit enum value (`"gauss-seidel"`, `"process"`).
fn name_of<T: Serialize>(value: &T) -> String {
    match serde_json::to_value(value) {
        Ok(serde_json::Value::String(s)) => s,
        other => format!("{other:?}"),
    }
}

fn parse_name<T: DeserializeOwned>(doc: &Doc, node: &Node, attr: &str) -> Result<T, SspError> {
    let text = doc.required(node, attr)?;
    serde_json::from_value(serde_json::Value::String(text.to_string())).map_err(|e| {
        doc.error(
            node.offset(),
            format!(
                "{}: `{attr}` = \"{}\": {e}",
                node.label(),
                tables::clip(text)
            ),
        )
    })
}

/// The `proper` element of an `ssc:Annotation` of `kind`, or None for another tool's;
/// it takes `version` and the `accepted` attributes.
fn proper_root<'a>(
    doc: &Doc,
    annotation: &Node<'a>,
    kind: &str,
    element: &str,
    accepted: &[&str],
) -> Result<Option<Node<'a>>, SspError> {
    if annotation.attr("type") != Some(kind) {
        return Ok(None);
    }
    let Some(root) = annotation.children().next() else {
        return Err(doc.error(
            annotation.offset(),
            format!("<ssc:Annotation type=\"{kind}\"> is empty (expected <proper:{element}>)"),
        ));
    };
    if !root.is(Ns::Proper, element) {
        return Err(doc.error(
            root.offset(),
            format!(
                "<ssc:Annotation type=\"{kind}\"> holds {} in namespace {}; expected <proper:{element}> in {PROPER_NS}",
                root.label(),
                root.namespace().unwrap_or("none")
            ),
        ));
    }
    if let Some(v) = root.attr("version")
        && v != "1"
    {
        return Err(doc.error(
            root.offset(),
            format!(
                "{}: version \"{}\" is not 1 (this proper reads version 1)",
                root.label(),
                tables::clip(v)
            ),
        ));
    }
    let accepted: Vec<&str> = std::iter::once("version")
        .chain(accepted.iter().copied())
        .collect();
    check_attributes(doc, &root, &accepted)?;
    Ok(Some(root))
}

fn children<'a>(doc: &Doc, node: &Node<'a>, allowed: &[&str]) -> Result<Vec<Node<'a>>, SspError> {
    let mut out = Vec::new();
    for c in node.children() {
        match c.name() {
            (Ns::Proper, local) if allowed.contains(&local) => out.push(c),
            _ => return Err(doc.unexpected(&c, node)),
        }
    }
    Ok(out)
}

/// Refuses an attribute of a `proper` element that it does not take: the annotation is
/// `proper`'s own format, so a misspelt attribute (`isolaton="process"`) would otherwise
/// be dropped and its setting silently left at the default. Namespace declarations and
/// attributes of other namespaces (`xml:lang`, another tool's) are not `proper`'s and pass.
fn check_attributes(doc: &Doc, node: &Node, accepted: &[&str]) -> Result<(), SspError> {
    for a in &node.el.attributes {
        if a.name == "xmlns" || a.name.starts_with("xmlns:") {
            continue;
        }
        let local = match a.name.split_once(':') {
            None => a.name.as_str(),
            Some((prefix, _)) if node.uri(prefix) != Some(PROPER_NS) => continue,
            // `proper:isolation`: attributes are unprefixed, so this one is never read.
            Some(_) => "",
        };
        if accepted.contains(&local) {
            continue;
        }
        let hint = orchestrator::names::did_you_mean(&orchestrator::names::nearest(
            a.name.rsplit(':').next().unwrap_or(&a.name),
            accepted.iter().copied(),
        ));
        return Err(doc.error(
            a.offset,
            format!(
                "{}: unknown attribute `{}`{hint}; <{}> takes {}",
                node.label(),
                tables::clip(&a.name),
                node.el.name,
                accepted
                    .iter()
                    .map(|a| format!("`{a}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ));
    }
    Ok(())
}

/// Refuses an attribute in `proper`'s namespace on an element that is not `proper`'s
/// (`<ssd:Component proper:isolation="process">`): `proper` reads its settings only from
/// its annotations, so such an attribute would be silently ignored.
pub fn refuse_stray_attributes(doc: &Doc, node: &Node) -> Result<(), SspError> {
    if node.name().0 == Ns::Proper {
        // Checked attribute by attribute where the annotation is read.
        return Ok(());
    }
    for a in &node.el.attributes {
        if let Some((prefix, _)) = a.name.split_once(':')
            && prefix != "xmlns"
            && node.uri(prefix) == Some(PROPER_NS)
        {
            return Err(doc.error(
                a.offset,
                format!(
                    "{}: attribute `{}` is in proper's namespace ({PROPER_NS}), which proper reads only in its annotations (docs/ssp.md)",
                    node.label(),
                    tables::clip(&a.name)
                ),
            ));
        }
    }
    for child in node.children() {
        refuse_stray_attributes(doc, &child)?;
    }
    Ok(())
}

/// Reads the `proper.system` annotation (None for other annotations).
pub fn read_system(doc: &Doc, annotation: &Node) -> Result<Option<ProperSystem>, SspError> {
    let Some(root) = proper_root(doc, annotation, SYSTEM_TYPE, "System", &[])? else {
        return Ok(None);
    };
    let mut p = ProperSystem::default();
    let items = children(
        doc,
        &root,
        &[
            "Unit",
            "Table",
            "Bond",
            "Record",
            "OutputOfInterest",
            "Element",
            "DisplayUnit",
        ],
    )?;
    for n in items {
        let name = || doc.required(&n, "name").map(str::to_string);
        match n.name().1 {
            "Unit" => {
                check_attributes(
                    doc,
                    &n,
                    &["name", "stepMultiple", "isolation", "stepTimeout"],
                )?;
                let start = children(doc, &n, &["Start"])?
                    .iter()
                    .map(|s| {
                        check_attributes(doc, s, &["variable"])?;
                        doc.required(s, "variable").map(str::to_string)
                    })
                    .collect::<Result<_, _>>()?;
                let step_multiple = match doc.int(&n, "stepMultiple")? {
                    None => 1,
                    Some(m) if m >= 1 => m as u32,
                    Some(m) => {
                        return Err(doc.error(
                            n.offset(),
                            format!("{}: stepMultiple {m} is not a positive integer", n.label()),
                        ));
                    }
                };
                p.units.push(ProperUnit {
                    name: name()?,
                    step_multiple,
                    isolation: match n.attr("isolation") {
                        None => Isolation::None,
                        Some(_) => parse_name(doc, &n, "isolation")?,
                    },
                    step_timeout: doc.double(&n, "stepTimeout")?,
                    start,
                });
            }
            "Table" => {
                check_attributes(doc, &n, &["name", "file", "interpolation"])?;
                p.tables.push(ProperTable {
                    name: name()?,
                    file: doc.required(&n, "file")?.to_string(),
                    interpolation: parse_name(doc, &n, "interpolation")?,
                })
            }
            "Bond" => {
                check_attributes(doc, &n, &["name"])?;
                let sides = children(doc, &n, &["Port", "Variables"])?;
                let [a, b] = sides.as_slice() else {
                    return Err(doc.error(
                        n.offset(),
                        format!(
                            "{} has {} sides; a bond joins two (<proper:Port> or <proper:Variables>)",
                            n.label(),
                            sides.len()
                        ),
                    ));
                };
                p.bonds.push(BondSpec {
                    name: name()?,
                    a: read_side(doc, a)?,
                    b: read_side(doc, b)?,
                });
            }
            "Record" => {
                check_attributes(doc, &n, &["bondPowers", "defaultVariables"])?;
                let patterns = children(doc, &n, &["Pattern"])?
                    .iter()
                    .map(|s| {
                        check_attributes(doc, s, &["name"])?;
                        doc.required(s, "name").map(str::to_string)
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                let default = doc.boolean(&n, "defaultVariables")?.unwrap_or(false);
                p.record = RecordSpec {
                    variables: (!default).then_some(patterns),
                    bond_powers: doc.boolean(&n, "bondPowers")?.unwrap_or(true),
                };
            }
            "OutputOfInterest" => {
                check_attributes(doc, &n, &["name"])?;
                p.outputs_of_interest.push(name()?)
            }
            "Element" => {
                check_attributes(
                    doc,
                    &n,
                    &["unit", "name", "kind", "domain", "effort", "flow"],
                )?;
                p.elements.push(SampledElementSpec {
                    unit: doc.required(&n, "unit")?.to_string(),
                    name: name()?,
                    kind: parse_name(doc, &n, "kind")?,
                    domain: parse_name(doc, &n, "domain")?,
                    effort: doc.required(&n, "effort")?.to_string(),
                    flow: doc.required(&n, "flow")?.to_string(),
                })
            }
            _ => {
                check_attributes(doc, &n, &["variable", "unit"])?;
                p.display_units.insert(
                    doc.required(&n, "variable")?.to_string(),
                    doc.required(&n, "unit")?.to_string(),
                );
            }
        }
    }
    Ok(Some(p))
}

fn read_side(doc: &Doc, n: &Node) -> Result<BondSideSpec, SspError> {
    if n.is(Ns::Proper, "Port") {
        check_attributes(doc, n, &["name"])?;
        return Ok(BondSideSpec::Port(doc.required(n, "name")?.to_string()));
    }
    check_attributes(
        doc,
        n,
        &["unit", "effort", "flow", "input", "powerIntoUnit"],
    )?;
    Ok(BondSideSpec::Explicit(ExplicitPort {
        unit: doc.required(n, "unit")?.to_string(),
        effort: doc.required(n, "effort")?.to_string(),
        flow: doc.required(n, "flow")?.to_string(),
        input: parse_name::<PortInputSpec>(doc, n, "input")?,
        power_into_unit: doc.boolean(n, "powerIntoUnit")?.unwrap_or(true),
    }))
}

/// Reads the `proper.experiment` annotation (None for other annotations).
pub fn read_experiment(doc: &Doc, annotation: &Node) -> Result<Option<ProperExperiment>, SspError> {
    let Some(root) = proper_root(
        doc,
        annotation,
        EXPERIMENT_TYPE,
        "Experiment",
        &[
            "step",
            "algorithm",
            "threads",
            "outputInterval",
            "tolerance",
        ],
    )?
    else {
        return Ok(None);
    };
    let mut order = None;
    let mut variable_step = None;
    for n in children(doc, &root, &["Order", "VariableStep"])? {
        if n.is(Ns::Proper, "Order") {
            check_attributes(doc, &n, &["unit"])?;
            order
                .get_or_insert_with(Vec::new)
                .push(doc.required(&n, "unit")?.to_string());
        } else {
            check_attributes(
                doc,
                &n,
                &["minStep", "maxStep", "rtol", "atol", "rollback", "quantum"],
            )?;
            let bound = |attr| {
                doc.required(&n, attr)?;
                Ok::<f64, SspError>(doc.double(&n, attr)?.expect("required"))
            };
            variable_step = Some(VariableStepSpec {
                min_step: bound("minStep")?,
                max_step: bound("maxStep")?,
                rtol: bound("rtol")?,
                atol: bound("atol")?,
                rollback: doc.boolean(&n, "rollback")?.unwrap_or(true),
                quantum: doc.double(&n, "quantum")?,
            });
        }
    }
    doc.required(&root, "step")?;
    let threads = doc.int(&root, "threads")?.unwrap_or(1);
    Ok(Some(ProperExperiment {
        step: doc.double(&root, "step")?.expect("required"),
        algorithm: parse_name(doc, &root, "algorithm")?,
        threads: usize::try_from(threads).map_err(|_| {
            doc.error(
                root.offset(),
                format!("{}: threads {threads} is negative", root.label()),
            )
        })?,
        order,
        output_interval: doc.double(&root, "outputInterval")?,
        tolerance: doc.double(&root, "tolerance")?,
        variable_step,
    }))
}

/// Reads a `proper.bond` annotation of a connection (None for other annotations).
pub fn read_bond_member(doc: &Doc, annotation: &Node) -> Result<Option<BondMember>, SspError> {
    let Some(root) = proper_root(doc, annotation, BOND_TYPE, "Bond", &["name", "carries"])? else {
        return Ok(None);
    };
    let carries = match doc.required(&root, "carries")? {
        "flow" => Carries::Flow,
        "effort" => Carries::Effort,
        other => {
            return Err(doc.error(
                root.offset(),
                format!(
                    "{}: carries \"{}\" is neither flow nor effort",
                    root.label(),
                    tables::clip(other)
                ),
            ));
        }
    };
    Ok(Some(BondMember {
        bond: doc.required(&root, "name")?.to_string(),
        carries,
    }))
}

/// Writes `ssd:Annotations` holding one `proper` annotation: `element` with `attrs`
/// after the namespace and version.
fn annotation(
    w: &mut Writer,
    kind: &str,
    element: &str,
    attrs: Attrs,
    body: impl FnOnce(&mut Writer),
) {
    w.element("ssd:Annotations", Attrs::default(), |w| {
        w.element("ssc:Annotation", Attrs::default().str("type", kind), |w| {
            let head = Attrs::default()
                .str("xmlns:proper", PROPER_NS)
                .str("version", "1");
            w.element(element, head.extend(attrs), body);
        });
    });
}

/// Writes the `proper.system` annotation.
pub fn write_system(w: &mut Writer, p: &ProperSystem) {
    annotation(w, SYSTEM_TYPE, "proper:System", Attrs::default(), |w| {
        for u in &p.units {
            let mut attrs = Attrs::default().str("name", &u.name);
            if u.step_multiple != 1 {
                attrs = attrs.num("stepMultiple", Some(u.step_multiple));
            }
            if u.isolation != Isolation::None {
                attrs = attrs.str("isolation", &name_of(&u.isolation));
            }
            attrs = attrs.f64("stepTimeout", u.step_timeout);
            w.element("proper:Unit", attrs, |w| {
                for s in &u.start {
                    w.empty("proper:Start", Attrs::default().str("variable", s));
                }
            });
        }
        for t in &p.tables {
            w.empty(
                "proper:Table",
                Attrs::default()
                    .str("name", &t.name)
                    .str("file", &t.file)
                    .str("interpolation", t.interpolation.as_str()),
            );
        }
        for b in &p.bonds {
            w.element("proper:Bond", Attrs::default().str("name", &b.name), |w| {
                for side in [&b.a, &b.b] {
                    match side {
                        BondSideSpec::Port(port) => {
                            w.empty("proper:Port", Attrs::default().str("name", port))
                        }
                        BondSideSpec::Explicit(x) => w.empty(
                            "proper:Variables",
                            Attrs::default()
                                .str("unit", &x.unit)
                                .str("effort", &x.effort)
                                .str("flow", &x.flow)
                                .str("input", &name_of(&x.input))
                                .bool("powerIntoUnit", Some(x.power_into_unit)),
                        ),
                    }
                }
            });
        }
        let record = Attrs::default()
            .bool("bondPowers", Some(p.record.bond_powers))
            .bool("defaultVariables", Some(p.record.variables.is_none()));
        w.element("proper:Record", record, |w| {
            for pattern in p.record.variables.iter().flatten() {
                w.empty("proper:Pattern", Attrs::default().str("name", pattern));
            }
        });
        for o in &p.outputs_of_interest {
            w.empty("proper:OutputOfInterest", Attrs::default().str("name", o));
        }
        for e in &p.elements {
            w.empty(
                "proper:Element",
                Attrs::default()
                    .str("unit", &e.unit)
                    .str("name", &e.name)
                    .str("kind", &name_of(&e.kind))
                    .str("domain", &name_of(&e.domain))
                    .str("effort", &e.effort)
                    .str("flow", &e.flow),
            );
        }
        for (variable, unit) in &p.display_units {
            w.empty(
                "proper:DisplayUnit",
                Attrs::default().str("variable", variable).str("unit", unit),
            );
        }
    });
}

/// Writes the `proper.experiment` annotation.
pub fn write_experiment(w: &mut Writer, x: &ProperExperiment) {
    let attrs = Attrs::default()
        .f64("step", Some(x.step))
        .str("algorithm", &name_of(&x.algorithm))
        .num("threads", Some(x.threads))
        .f64("outputInterval", x.output_interval)
        .f64("tolerance", x.tolerance);
    annotation(w, EXPERIMENT_TYPE, "proper:Experiment", attrs, |w| {
        for unit in x.order.iter().flatten() {
            w.empty("proper:Order", Attrs::default().str("unit", unit));
        }
        if let Some(v) = &x.variable_step {
            w.empty(
                "proper:VariableStep",
                Attrs::default()
                    .f64("minStep", Some(v.min_step))
                    .f64("maxStep", Some(v.max_step))
                    .f64("rtol", Some(v.rtol))
                    .f64("atol", Some(v.atol))
                    .bool("rollback", Some(v.rollback))
                    .f64("quantum", v.quantum),
            );
        }
    });
}

/// Writes the `proper.bond` annotation of a connection.
pub fn write_bond_member(w: &mut Writer, b: &BondMember) {
    let carries = match b.carries {
        Carries::Flow => "flow",
        Carries::Effort => "effort",
    };
    let attrs = Attrs::default()
        .str("name", &b.bond)
        .str("carries", carries);
    annotation(w, BOND_TYPE, "proper:Bond", attrs, |_| {});
}

#[cfg(test)]
mod tests {
    use crate::SspError;
    use crate::ssd::{SSC_NS, SSD_NS, read_ssd};
    use orchestrator::Isolation;

    /// A package's `SystemStructure.ssd` with each of `proper`'s annotations, written the
    /// way `export` writes them.
    fn ssd() -> String {
        format!(
            r#"<?xml version="1.0"?>
<ssd:SystemStructureDescription xmlns:ssd="{SSD_NS}" xmlns:ssc="{SSC_NS}" version="1.0" name="t">
  <ssd:System name="root">
    <ssd:Elements><ssd:Component name="A" source="resources/a.fmu"/></ssd:Elements>
    <ssd:Annotations>
      <ssc:Annotation type="proper.system">
        <proper:System xmlns:proper="urn:proper:ssp:1" version="1">
          <proper:Unit name="A" isolation="process" stepTimeout="2.5"/>
          <proper:Table name="drive" file="torque.csv" interpolation="step"/>
          <proper:Record bondPowers="false" defaultVariables="true"/>
        </proper:System>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="1">
    <ssd:Annotations>
      <ssc:Annotation type="proper.experiment">
        <proper:Experiment xmlns:proper="urn:proper:ssp:1" version="1" step="0.001" algorithm="jacobi" threads="1"/>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>"#
        )
    }

    /// Issue 27 item 17: a misspelt attribute in `proper`'s own annotation was dropped and
    /// its setting left at the default (`isolaton="process"` ran the unit in-process);
    /// each is refused naming the attribute, the element, the file, line and column, and
    /// what the element takes, with the nearest accepted name. (SSP 1.0 section 5.4
    /// leaves an annotation's content to its tool; this one is `proper`'s.)
    #[test]
    fn a_misspelt_attribute_of_a_proper_annotation_is_refused_naming_it() {
        let good = read_ssd(&ssd(), "t.ssd").unwrap();
        let proper = good.system.proper.as_ref().unwrap();
        assert_eq!(proper.units[0].isolation, Isolation::Process);
        assert_eq!(proper.units[0].step_timeout, Some(2.5));
        assert!(!proper.record.bond_powers);
        for (right, wrong, line, element, suggestion, takes) in [
            (
                "isolation=",
                "isolaton=",
                8,
                "<proper:Unit name=\"A\">",
                "isolation",
                "`name`, `stepMultiple`, `isolation`, `stepTimeout`",
            ),
            (
                "stepTimeout=",
                "steptimeout=",
                8,
                "<proper:Unit name=\"A\">",
                "stepTimeout",
                "`name`, `stepMultiple`, `isolation`, `stepTimeout`",
            ),
            (
                "interpolation=",
                "interpolaton=",
                9,
                "<proper:Table name=\"drive\">",
                "interpolation",
                "`name`, `file`, `interpolation`",
            ),
            (
                "bondPowers=",
                "bondpowers=",
                10,
                "<proper:Record>",
                "bondPowers",
                "`bondPowers`, `defaultVariables`",
            ),
            (
                " step=",
                " stpe=",
                18,
                "<proper:Experiment>",
                "step",
                "`version`, `step`, `algorithm`, `threads`, `outputInterval`, `tolerance`",
            ),
        ] {
            let text = ssd().replace(right, wrong);
            let attribute = wrong.trim().trim_end_matches('=');
            let message = match read_ssd(&text, "t.ssd") {
                Err(SspError::Invalid(m)) => m,
                other => panic!("{attribute}: accepted: {other:?}"),
            };
            let column = text.lines().nth(line - 1).unwrap().find(attribute).unwrap() + 1;
            assert_eq!(
                message,
                format!(
                    "t.ssd:{line}:{column}: {element}: unknown attribute `{attribute}` (did you mean '{suggestion}'?); <{}> takes {takes}",
                    element
                        .trim_start_matches('<')
                        .split([' ', '>'])
                        .next()
                        .unwrap()
                ),
            );
        }
    }

    /// An attribute in `proper`'s namespace on an SSP element is never read: refused.
    #[test]
    fn a_proper_attribute_on_an_ssp_element_is_refused() {
        let text = ssd().replace(
            "<ssd:Component name=\"A\"",
            "<ssd:Component xmlns:p=\"urn:proper:ssp:1\" p:isolation=\"process\" name=\"A\"",
        );
        match read_ssd(&text, "t.ssd") {
            Err(SspError::Invalid(m)) => assert!(
                m.starts_with("t.ssd:4:61: <ssd:Component name=\"A\">: attribute `p:isolation` is in proper's namespace"),
                "{m}"
            ),
            other => panic!("accepted: {other:?}"),
        }
    }

    /// Declarations and other namespaces' attributes on a `proper` element are not
    /// `proper`'s and pass; a `proper:`-prefixed one is not read, so it is refused too.
    #[test]
    fn foreign_attributes_pass_and_prefixed_proper_ones_are_refused() {
        let text = ssd().replace(
            "<proper:Unit name=\"A\"",
            "<proper:Unit xmlns:o=\"urn:other\" o:colour=\"red\" xml:lang=\"en\" name=\"A\"",
        );
        read_ssd(&text, "t.ssd").unwrap();
        let text = ssd().replace(" isolation=", " proper:isolation=");
        match read_ssd(&text, "t.ssd") {
            Err(SspError::Invalid(m)) => assert!(
                m.contains("unknown attribute `proper:isolation` (did you mean 'isolation'?)"),
                "{m}"
            ),
            other => panic!("accepted: {other:?}"),
        }
    }
}
