//! The part of SSP 1.0 that `proper` reads and writes, as Rust values: the system
//! structure description (`SystemStructure.ssd`: one system of FMU components,
//! connectors, connections with linear transformations, parameter bindings, units, the
//! default experiment) and parameter sets (`.ssv`). [`read_ssd`] and [`read_ssv`] turn
//! the XML into these values, refusing every element that would change the meaning of
//! the system and that `proper` does not implement, with the file, line and column;
//! [`write_ssd`] and [`write_ssv`] write them (elements in the schemas' order,
//! attributes in a fixed order: the same value gives the same bytes).
//!
//! Section numbers are those of the SSP 1.0 standard (Modelica Association, 2019); the
//! schemas are the standard's `SystemStructureDescription.xsd`,
//! `SystemStructureCommon.xsd` and `SystemStructureParameterValues.xsd`.

use std::rc::Rc;

use model_description::xml::{self, Attrs, Element, Writer};

use crate::SspError;
use crate::annotation::{self, BondMember, ProperExperiment, ProperSystem};

/// `ssd:` namespace.
pub const SSD_NS: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
/// `ssc:` namespace.
pub const SSC_NS: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
/// `ssv:` namespace.
pub const SSV_NS: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";
/// `ssm:` namespace (parameter mappings: refused).
pub const SSM_NS: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterMapping";
/// `ssb:` namespace (signal dictionaries: refused).
pub const SSB_NS: &str = "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary";

/// The MIME type of an FMU component (the default of `ssd:Component/@type`).
pub const FMU_TYPE: &str = "application/x-fmu-sharedlibrary";
/// The MIME type of a parameter set (the default of `ssd:ParameterBinding/@type`).
pub const PARAMETER_SET_TYPE: &str = "application/x-ssp-parameter-set";

/// `SystemStructure.ssd`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Ssd {
    /// `name` of the description.
    pub name: String,
    /// `version` (`1.0`).
    pub version: String,
    /// `generationTool`.
    pub generation_tool: Option<String>,
    /// The (one) system.
    pub system: System,
    /// `ssd:Units`.
    pub units: Vec<UnitDefinition>,
    /// `ssd:DefaultExperiment`.
    pub default_experiment: Option<DefaultExperiment>,
}

/// `ssd:System` (one level: components only).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct System {
    /// `name`.
    pub name: String,
    /// `ssd:Elements/ssd:Component`.
    pub components: Vec<Component>,
    /// `ssd:Connections/ssd:Connection`.
    pub connections: Vec<Connection>,
    /// `ssd:ParameterBindings` of the system (names are `Component.variable`).
    pub bindings: Vec<Binding>,
    /// The `proper` annotation of the system.
    pub proper: Option<ProperSystem>,
}

/// `ssd:Component` of type FMU.
#[derive(Debug, Clone, PartialEq)]
pub struct Component {
    /// `name`.
    pub name: String,
    /// `source` (URI relative to the SSD: `resources/Engine.fmu`).
    pub source: String,
    /// `ssd:Connectors`.
    pub connectors: Vec<Connector>,
    /// `ssd:ParameterBindings`.
    pub bindings: Vec<Binding>,
    /// Byte offset in the SSD (for messages).
    pub offset: usize,
}

/// `kind` of a connector.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// `input`.
    Input,
    /// `output`.
    Output,
    /// `parameter`.
    Parameter,
    /// `calculatedParameter`.
    CalculatedParameter,
    /// `inout` (signal dictionaries only).
    Inout,
}

impl Kind {
    /// The XML spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Kind::Input => "input",
            Kind::Output => "output",
            Kind::Parameter => "parameter",
            Kind::CalculatedParameter => "calculatedParameter",
            Kind::Inout => "inout",
        }
    }
}

/// The type element of a connector (`ssc:GTypeChoice`).
#[derive(Debug, Clone, PartialEq)]
pub enum ConnectorType {
    /// `ssc:Real`, with its `unit`.
    Real(Option<String>),
    /// `ssc:Integer`.
    Integer,
    /// `ssc:Boolean`.
    Boolean,
    /// `ssc:String`.
    String,
    /// `ssc:Enumeration` (an Integer to the master).
    Enumeration,
}

/// `ssd:Connector`.
#[derive(Debug, Clone, PartialEq)]
pub struct Connector {
    /// `name` (the FMU variable's).
    pub name: String,
    /// `kind`.
    pub kind: Kind,
    /// The type, if given.
    pub ty: Option<ConnectorType>,
    /// Byte offset in the SSD.
    pub offset: usize,
}

/// `ssd:Connection` between two component connectors.
#[derive(Debug, Clone, PartialEq)]
pub struct Connection {
    /// `startElement`.
    pub start_element: String,
    /// `startConnector`.
    pub start_connector: String,
    /// `endElement`.
    pub end_element: String,
    /// `endConnector`.
    pub end_connector: String,
    /// `ssc:LinearTransformation` (factor, offset).
    pub transformation: Option<(f64, f64)>,
    /// `suppressUnitConversion`.
    pub suppress_unit_conversion: bool,
    /// The `proper` annotation: this connection is one of a bond's two.
    pub bond: Option<BondMember>,
    /// Byte offset in the SSD.
    pub offset: usize,
}

/// `ssd:ParameterBinding` of a parameter set.
#[derive(Debug, Clone, PartialEq)]
pub struct Binding {
    /// `source` (an `.ssv` file), or None for inline values.
    pub source: Option<String>,
    /// `sourceBase="component"`: `source` is inside the component's FMU.
    pub source_in_component: bool,
    /// `prefix` prepended to every name of the set.
    pub prefix: String,
    /// The inline set (`ssd:ParameterValues/ssv:ParameterSet`).
    pub values: Option<ParameterSet>,
    /// Byte offset in the SSD.
    pub offset: usize,
}

/// `ssv:ParameterSet`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ParameterSet {
    /// `name`.
    pub name: String,
    /// `ssv:Parameters/ssv:Parameter`.
    pub parameters: Vec<Parameter>,
    /// `ssv:Units` (for the parameters' `unit`s).
    pub units: Vec<UnitDefinition>,
}

/// `ssv:Parameter`.
#[derive(Debug, Clone, PartialEq)]
pub struct Parameter {
    /// `name`.
    pub name: String,
    /// The value.
    pub value: ParameterValue,
    /// Where it is: `file:line:column`.
    pub at: String,
}

/// The value of an `ssv:Parameter`.
#[derive(Debug, Clone, PartialEq)]
pub enum ParameterValue {
    /// `ssv:Real` with its `unit`.
    Real(f64, Option<String>),
    /// `ssv:Integer`.
    Integer(i32),
    /// `ssv:Boolean`.
    Boolean(bool),
    /// `ssv:String`.
    String(String),
}

impl ParameterValue {
    /// The element name (`ssv:Real`, ...).
    pub fn type_name(&self) -> &'static str {
        match self {
            ParameterValue::Real(..) => "ssv:Real",
            ParameterValue::Integer(_) => "ssv:Integer",
            ParameterValue::Boolean(_) => "ssv:Boolean",
            ParameterValue::String(_) => "ssv:String",
        }
    }
}

/// `ssc:Unit`: a name and its SI base-unit exponents, factor and offset (section 5.5:
/// value in SI = factor * value + offset).
#[derive(Debug, Clone, PartialEq)]
pub struct UnitDefinition {
    /// `name`.
    pub name: String,
    /// Exponents of kg, m, s, A, K, mol, cd, rad.
    pub exponents: [i32; 8],
    /// `factor`.
    pub factor: f64,
    /// `offset`.
    pub offset: f64,
}

/// The base units' attribute names, in [`UnitDefinition::exponents`] order.
pub const BASE_UNITS: [&str; 8] = ["kg", "m", "s", "A", "K", "mol", "cd", "rad"];

impl UnitDefinition {
    /// The unit of an FMU's `<Unit>` definition, if it has a `<BaseUnit>`.
    pub fn from_fmi(u: &model_description::Unit) -> Option<UnitDefinition> {
        let b = u.base_unit.as_ref()?;
        Some(UnitDefinition {
            name: u.name.clone(),
            exponents: [b.kg, b.m, b.s, b.a, b.k, b.mol, b.cd, b.rad],
            factor: b.factor.unwrap_or(1.0),
            offset: b.offset.unwrap_or(0.0),
        })
    }
}

/// `ssd:DefaultExperiment`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DefaultExperiment {
    /// `startTime`.
    pub start_time: Option<f64>,
    /// `stopTime`.
    pub stop_time: Option<f64>,
    /// The `proper` annotation: step, algorithm, output interval, ...
    pub proper: Option<ProperExperiment>,
}

/// An XML namespace the reader knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Ns {
    Ssd,
    Ssc,
    Ssv,
    Ssm,
    Ssb,
    Proper,
    Other,
}

impl Ns {
    fn of(uri: Option<&str>) -> Ns {
        match uri {
            Some(SSD_NS) => Ns::Ssd,
            Some(SSC_NS) => Ns::Ssc,
            Some(SSV_NS) => Ns::Ssv,
            Some(SSM_NS) => Ns::Ssm,
            Some(SSB_NS) => Ns::Ssb,
            Some(annotation::PROPER_NS) => Ns::Proper,
            _ => Ns::Other,
        }
    }
}

/// An element with the namespace declarations in scope.
#[derive(Clone)]
pub(crate) struct Node<'a> {
    pub el: &'a Element,
    scope: Rc<Vec<(String, String)>>,
}

impl<'a> Node<'a> {
    fn root(el: &'a Element) -> Node<'a> {
        Node::with_scope(el, &Rc::new(Vec::new()))
    }

    fn with_scope(el: &'a Element, parent: &Rc<Vec<(String, String)>>) -> Node<'a> {
        let declared: Vec<(String, String)> = el
            .attributes
            .iter()
            .filter_map(|a| {
                let prefix = if a.name == "xmlns" {
                    ""
                } else {
                    a.name.strip_prefix("xmlns:")?
                };
                Some((prefix.to_string(), a.value.clone()))
            })
            .collect();
        let scope = if declared.is_empty() {
            parent.clone()
        } else {
            let mut s = (**parent).clone();
            s.extend(declared);
            Rc::new(s)
        };
        Node { el, scope }
    }

    /// The namespace URI bound to `prefix` here.
    pub(crate) fn uri(&self, prefix: &str) -> Option<&str> {
        self.scope
            .iter()
            .rev()
            .find(|(p, _)| p == prefix)
            .map(|(_, u)| u.as_str())
    }

    /// Namespace and local name.
    pub fn name(&self) -> (Ns, &'a str) {
        let (prefix, local) = self.el.name.split_once(':').unwrap_or(("", &self.el.name));
        (Ns::of(self.uri(prefix)), local)
    }

    /// Whether this is `ns:local`.
    pub fn is(&self, ns: Ns, local: &str) -> bool {
        self.name() == (ns, local)
    }

    /// The namespace URI of the element (for messages).
    pub fn namespace(&self) -> Option<&str> {
        let prefix = self.el.name.split_once(':').map_or("", |(p, _)| p);
        self.uri(prefix)
    }

    /// The child elements.
    pub fn children(&self) -> impl Iterator<Item = Node<'a>> + '_ {
        self.el
            .children
            .iter()
            .map(|c| Node::with_scope(c, &self.scope))
    }

    /// An unprefixed attribute.
    pub fn attr(&self, name: &str) -> Option<&'a str> {
        self.el.attribute(name).map(|a| a.value.as_str())
    }

    /// The element as written, for messages: `<ssd:Component name="Engine">`.
    pub fn label(&self) -> String {
        match self.attr("name") {
            Some(n) => format!("<{} name=\"{n}\">", self.el.name),
            None => format!("<{}>", self.el.name),
        }
    }

    pub fn offset(&self) -> usize {
        self.el.offset
    }
}

/// A document being read: its text (for line and column) and its name in messages.
pub(crate) struct Doc<'t> {
    pub text: &'t str,
    pub file: String,
}

impl Doc<'_> {
    /// `file:line:column: message` as bad input.
    pub fn error(&self, offset: usize, message: impl std::fmt::Display) -> SspError {
        SspError::Invalid(format!("{}: {message}", self.at(offset)))
    }

    /// `file:line:column`.
    pub fn at(&self, offset: usize) -> String {
        let (line, column) = xml::line_column(self.text, offset);
        format!("{}:{line}:{column}", self.file)
    }

    pub fn required<'n>(&self, node: &Node<'n>, name: &str) -> Result<&'n str, SspError> {
        node.attr(name).ok_or_else(|| {
            self.error(
                node.offset(),
                format!("{} has no `{name}` attribute (required)", node.label()),
            )
        })
    }

    pub fn double(&self, node: &Node, name: &str) -> Result<Option<f64>, SspError> {
        match node.attr(name) {
            None => Ok(None),
            Some(v) => match v.trim().parse::<f64>() {
                Ok(x) if x.is_finite() => Ok(Some(x)),
                _ => Err(self.error(
                    node.offset(),
                    format!(
                        "{}: `{name}` = \"{}\" is not a finite number",
                        node.label(),
                        tables::clip(v)
                    ),
                )),
            },
        }
    }

    pub fn boolean(&self, node: &Node, name: &str) -> Result<Option<bool>, SspError> {
        match node.attr(name).map(str::trim) {
            None => Ok(None),
            Some("true" | "1") => Ok(Some(true)),
            Some("false" | "0") => Ok(Some(false)),
            Some(v) => Err(self.error(
                node.offset(),
                format!(
                    "{}: `{name}` = \"{}\" is not true or false",
                    node.label(),
                    tables::clip(v)
                ),
            )),
        }
    }

    pub fn int(&self, node: &Node, name: &str) -> Result<Option<i32>, SspError> {
        match node.attr(name) {
            None => Ok(None),
            Some(v) => v.trim().parse().map(Some).map_err(|_| {
                self.error(
                    node.offset(),
                    format!(
                        "{}: `{name}` = \"{}\" is not an integer",
                        node.label(),
                        tables::clip(v)
                    ),
                )
            }),
        }
    }

    /// An element `proper` does not implement, refused (never silently ignored).
    pub fn unsupported(&self, node: &Node, why: &str) -> SspError {
        self.error(
            node.offset(),
            format!("{} is not supported: {why}", node.label()),
        )
    }

    /// An element that has no place here.
    pub fn unexpected(&self, node: &Node, parent: &Node) -> SspError {
        self.error(
            node.offset(),
            format!(
                "unexpected {} in {} (namespace {})",
                node.label(),
                parent.label(),
                node.namespace().unwrap_or("none")
            ),
        )
    }
}

/// Elements that only place things on a diagram (sections 5.3.3, 5.3.4): no meaning
/// for a simulation, skipped.
fn graphical(node: &Node) -> bool {
    matches!(
        node.name(),
        (
            Ns::Ssd,
            "ElementGeometry"
                | "ConnectorGeometry"
                | "ConnectionGeometry"
                | "SystemGeometry"
                | "GraphicalElements"
        )
    )
}

fn check_version(doc: &Doc, node: &Node, what: &str) -> Result<String, SspError> {
    let version = doc.required(node, "version")?;
    // SSP 1.0 writes "1.0" (the schemas allow 1.x and pre-release suffixes).
    if version == "1.0" || version.starts_with("1.0-") {
        Ok(version.to_string())
    } else {
        Err(doc.error(
            node.offset(),
            format!(
                "{what} version \"{}\" is not supported: proper reads SSP 1.0 (version=\"1.0\")",
                tables::clip(version)
            ),
        ))
    }
}

/// Parses `SystemStructure.ssd`; `file` names it in messages.
pub fn read_ssd(text: &str, file: &str) -> Result<Ssd, SspError> {
    let doc = Doc {
        text,
        file: file.to_string(),
    };
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let root = xml::parse_document(text, "ssd:SystemStructureDescription")
        .map_err(|e| doc.error(e.offset, e.message))?;
    let root = Node::root(&root);
    if root.name().1 != "SystemStructureDescription"
        || !root.is(Ns::Ssd, "SystemStructureDescription")
    {
        return Err(doc.error(
            root.offset(),
            format!(
                "the root element is {} in namespace {}; an SSP 1.0 system structure description is <ssd:SystemStructureDescription> in {SSD_NS}",
                root.label(),
                root.namespace().unwrap_or("none")
            ),
        ));
    }
    annotation::refuse_stray_attributes(&doc, &root)?;
    let mut ssd = Ssd {
        name: doc.required(&root, "name")?.to_string(),
        version: check_version(&doc, &root, "SystemStructureDescription")?,
        generation_tool: root.attr("generationTool").map(str::to_string),
        ..Ssd::default()
    };
    let mut system = None;
    for child in root.children() {
        match child.name() {
            (Ns::Ssd, "System") => system = Some(read_system(&doc, &child)?),
            // Named enumeration types: names only; an Enumeration connector is an
            // Integer to the master.
            (Ns::Ssd, "Enumerations") => {}
            (Ns::Ssd, "Units") => ssd.units = read_units(&doc, &child)?,
            (Ns::Ssd, "DefaultExperiment") => {
                let mut de = DefaultExperiment {
                    start_time: doc.double(&child, "startTime")?,
                    stop_time: doc.double(&child, "stopTime")?,
                    proper: None,
                };
                for a in annotations(&child) {
                    if let Some(x) = annotation::read_experiment(&doc, &a)? {
                        de.proper = Some(x);
                    }
                }
                ssd.default_experiment = Some(de);
            }
            (Ns::Ssd, "Annotations") => {}
            _ => return Err(doc.unexpected(&child, &root)),
        }
    }
    ssd.system = system.ok_or_else(|| {
        doc.error(
            root.offset(),
            "<ssd:SystemStructureDescription> has no <ssd:System>",
        )
    })?;
    Ok(ssd)
}

/// The `ssc:Annotation`s of an element's `ssd:Annotations` child.
fn annotations<'a>(node: &Node<'a>) -> Vec<Node<'a>> {
    node.children()
        .filter(|c| c.is(Ns::Ssd, "Annotations"))
        .flat_map(|a| a.children().collect::<Vec<_>>())
        .filter(|a| a.is(Ns::Ssc, "Annotation"))
        .collect()
}

fn read_system(doc: &Doc, node: &Node) -> Result<System, SspError> {
    let mut system = System {
        name: doc.required(node, "name")?.to_string(),
        ..System::default()
    };
    for child in node.children() {
        match child.name() {
            (Ns::Ssd, "Connectors") => {
                return Err(doc.unsupported(
                    &child,
                    "connectors of the system itself (an interface to an enclosing system); connect the components to each other",
                ));
            }
            (Ns::Ssd, "ParameterBindings") => system.bindings = read_bindings(doc, &child)?,
            (Ns::Ssd, "Elements") => {
                for element in child.children() {
                    match element.name() {
                        (Ns::Ssd, "Component") => {
                            system.components.push(read_component(doc, &element)?)
                        }
                        (Ns::Ssd, "System") => {
                            return Err(doc.unsupported(
                                &element,
                                &format!(
                                    "a system nested in system '{}' (proper runs one level of FMU components)",
                                    system.name
                                ),
                            ));
                        }
                        (Ns::Ssd, "SignalDictionaryReference") => {
                            return Err(doc.unsupported(&element, "signal dictionaries"));
                        }
                        _ => return Err(doc.unexpected(&element, &child)),
                    }
                }
            }
            (Ns::Ssd, "Connections") => {
                for c in child.children() {
                    if !c.is(Ns::Ssd, "Connection") {
                        return Err(doc.unexpected(&c, &child));
                    }
                    system.connections.push(read_connection(doc, &c)?);
                }
            }
            (Ns::Ssd, "SignalDictionaries") => {
                return Err(doc.unsupported(&child, "signal dictionaries"));
            }
            (Ns::Ssd, "Annotations") => {
                for a in annotations(node) {
                    if let Some(p) = annotation::read_system(doc, &a)? {
                        system.proper = Some(p);
                    }
                }
            }
            _ if graphical(&child) => {}
            _ => return Err(doc.unexpected(&child, node)),
        }
    }
    Ok(system)
}

fn read_component(doc: &Doc, node: &Node) -> Result<Component, SspError> {
    let name = doc.required(node, "name")?.to_string();
    let ty = node.attr("type").unwrap_or(FMU_TYPE);
    if ty != FMU_TYPE {
        return Err(doc.unsupported(
            node,
            &format!("component type \"{ty}\" (proper runs FMUs, type \"{FMU_TYPE}\")"),
        ));
    }
    match node.attr("implementation").unwrap_or("any") {
        "any" | "CoSimulation" => {}
        other => {
            return Err(doc.unsupported(
                node,
                &format!("implementation=\"{other}\" (proper runs FMUs for Co-Simulation)"),
            ));
        }
    }
    let mut component = Component {
        name,
        source: doc.required(node, "source")?.to_string(),
        connectors: Vec::new(),
        bindings: Vec::new(),
        offset: node.offset(),
    };
    for child in node.children() {
        match child.name() {
            (Ns::Ssd, "Connectors") => {
                for c in child.children() {
                    if !c.is(Ns::Ssd, "Connector") {
                        return Err(doc.unexpected(&c, &child));
                    }
                    component.connectors.push(read_connector(doc, &c)?);
                }
            }
            (Ns::Ssd, "ParameterBindings") => component.bindings = read_bindings(doc, &child)?,
            (Ns::Ssd, "Annotations") => {}
            _ if graphical(&child) => {}
            _ => return Err(doc.unexpected(&child, node)),
        }
    }
    Ok(component)
}

fn read_connector(doc: &Doc, node: &Node) -> Result<Connector, SspError> {
    let name = doc.required(node, "name")?.to_string();
    let kind = match doc.required(node, "kind")? {
        "input" => Kind::Input,
        "output" => Kind::Output,
        "parameter" => Kind::Parameter,
        "calculatedParameter" => Kind::CalculatedParameter,
        "inout" => Kind::Inout,
        other => {
            return Err(doc.error(
                node.offset(),
                format!(
                    "{}: kind \"{}\" is none of input, output, parameter, calculatedParameter, inout",
                    node.label(),
                    tables::clip(other)
                ),
            ));
        }
    };
    let mut ty = None;
    for child in node.children() {
        ty = Some(match child.name() {
            (Ns::Ssc, "Real") => ConnectorType::Real(child.attr("unit").map(str::to_string)),
            (Ns::Ssc, "Integer") => ConnectorType::Integer,
            (Ns::Ssc, "Boolean") => ConnectorType::Boolean,
            (Ns::Ssc, "String") => ConnectorType::String,
            (Ns::Ssc, "Enumeration") => ConnectorType::Enumeration,
            (Ns::Ssc, "Binary") => {
                return Err(doc.unsupported(&child, "Binary connectors"));
            }
            (Ns::Ssd, "Annotations") => continue,
            _ if graphical(&child) => continue,
            _ => return Err(doc.unexpected(&child, node)),
        });
    }
    Ok(Connector {
        name,
        kind,
        ty,
        offset: node.offset(),
    })
}

fn read_connection(doc: &Doc, node: &Node) -> Result<Connection, SspError> {
    let end = |element: &str, connector: &str| -> Result<(String, String), SspError> {
        let c = doc.required(node, connector)?.to_string();
        match node.attr(element) {
            Some(e) => Ok((e.to_string(), c)),
            None => Err(doc.unsupported(
                node,
                &format!(
                    "a connection to connector '{c}' of the system itself (no `{element}`): system connectors are not supported"
                ),
            )),
        }
    };
    let (start_element, start_connector) = end("startElement", "startConnector")?;
    let (end_element, end_connector) = end("endElement", "endConnector")?;
    let mut connection = Connection {
        start_element,
        start_connector,
        end_element,
        end_connector,
        transformation: None,
        suppress_unit_conversion: doc
            .boolean(node, "suppressUnitConversion")?
            .unwrap_or(false),
        bond: None,
        offset: node.offset(),
    };
    for child in node.children() {
        match child.name() {
            (Ns::Ssc, "LinearTransformation") => {
                connection.transformation = Some((
                    doc.double(&child, "factor")?.unwrap_or(1.0),
                    doc.double(&child, "offset")?.unwrap_or(0.0),
                ));
            }
            (
                Ns::Ssc,
                "BooleanMappingTransformation"
                | "IntegerMappingTransformation"
                | "EnumerationMappingTransformation",
            ) => {
                return Err(doc.unsupported(
                    &child,
                    "mapping transformations (proper applies ssc:LinearTransformation)",
                ));
            }
            (Ns::Ssd, "Annotations") => {
                for a in annotations(node) {
                    if let Some(b) = annotation::read_bond_member(doc, &a)? {
                        connection.bond = Some(b);
                    }
                }
            }
            _ if graphical(&child) => {}
            _ => return Err(doc.unexpected(&child, node)),
        }
    }
    Ok(connection)
}

fn read_bindings(doc: &Doc, node: &Node) -> Result<Vec<Binding>, SspError> {
    let mut bindings = Vec::new();
    for b in node.children() {
        if !b.is(Ns::Ssd, "ParameterBinding") {
            return Err(doc.unexpected(&b, node));
        }
        let ty = b.attr("type").unwrap_or(PARAMETER_SET_TYPE);
        if ty != PARAMETER_SET_TYPE {
            return Err(doc.unsupported(
                &b,
                &format!(
                    "parameter source type \"{ty}\" (proper reads SSP parameter sets, type \"{PARAMETER_SET_TYPE}\")"
                ),
            ));
        }
        let source_in_component = match b.attr("sourceBase").unwrap_or("SSD") {
            "SSD" => false,
            "component" => true,
            other => {
                return Err(doc.error(
                    b.offset(),
                    format!(
                        "{}: sourceBase \"{other}\" is neither SSD nor component",
                        b.label()
                    ),
                ));
            }
        };
        let mut binding = Binding {
            source: b.attr("source").map(str::to_string),
            source_in_component,
            prefix: b.attr("prefix").unwrap_or("").to_string(),
            values: None,
            offset: b.offset(),
        };
        for child in b.children() {
            match child.name() {
                (Ns::Ssd, "ParameterValues") => {
                    let mut sets = child.children().filter(|s| s.is(Ns::Ssv, "ParameterSet"));
                    let set = sets.next().ok_or_else(|| {
                        doc.error(
                            child.offset(),
                            "<ssd:ParameterValues> holds no <ssv:ParameterSet>",
                        )
                    })?;
                    binding.values = Some(read_parameter_set(doc, &set)?);
                }
                (Ns::Ssd, "ParameterMapping") => {
                    return Err(doc.unsupported(
                        &child,
                        "parameter mappings (name the FMU variables in the parameter set, or use `prefix`)",
                    ));
                }
                (Ns::Ssd, "Annotations") => {}
                _ => return Err(doc.unexpected(&child, &b)),
            }
        }
        match (&binding.source, &binding.values) {
            (Some(_), Some(_)) => {
                return Err(doc.error(
                    b.offset(),
                    "<ssd:ParameterBinding> has both a `source` and inline <ssd:ParameterValues> (section 5.3.5: the source attribute must be empty for inline values)",
                ));
            }
            (None, None) => {
                return Err(doc.error(
                    b.offset(),
                    "<ssd:ParameterBinding> has neither a `source` nor inline <ssd:ParameterValues>",
                ));
            }
            _ => {}
        }
        bindings.push(binding);
    }
    Ok(bindings)
}

fn read_units(doc: &Doc, node: &Node) -> Result<Vec<UnitDefinition>, SspError> {
    let mut units = Vec::new();
    for u in node.children() {
        if !u.is(Ns::Ssc, "Unit") {
            return Err(doc.unexpected(&u, node));
        }
        let base = u
            .children()
            .find(|b| b.is(Ns::Ssc, "BaseUnit"))
            .ok_or_else(|| doc.error(u.offset(), format!("{} has no <ssc:BaseUnit>", u.label())))?;
        let mut exponents = [0; 8];
        for (e, name) in exponents.iter_mut().zip(BASE_UNITS) {
            *e = doc.int(&base, name)?.unwrap_or(0);
        }
        let factor = doc.double(&base, "factor")?.unwrap_or(1.0);
        if factor == 0.0 {
            return Err(doc.error(base.offset(), format!("{}: factor is 0", u.label())));
        }
        units.push(UnitDefinition {
            name: doc.required(&u, "name")?.to_string(),
            exponents,
            factor,
            offset: doc.double(&base, "offset")?.unwrap_or(0.0),
        });
    }
    Ok(units)
}

/// Parses an `.ssv` file (an `ssv:ParameterSet` document).
pub fn read_ssv(text: &str, file: &str) -> Result<ParameterSet, SspError> {
    let doc = Doc {
        text,
        file: file.to_string(),
    };
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let root = xml::parse_document(text, "ssv:ParameterSet")
        .map_err(|e| doc.error(e.offset, e.message))?;
    let root = Node::root(&root);
    if !root.is(Ns::Ssv, "ParameterSet") {
        return Err(doc.error(
            root.offset(),
            format!(
                "the root element is {} in namespace {}; an SSP 1.0 parameter set is <ssv:ParameterSet> in {SSV_NS}",
                root.label(),
                root.namespace().unwrap_or("none")
            ),
        ));
    }
    read_parameter_set(&doc, &root)
}

fn read_parameter_set(doc: &Doc, node: &Node) -> Result<ParameterSet, SspError> {
    check_version(doc, node, "ParameterSet")?;
    let mut set = ParameterSet {
        name: doc.required(node, "name")?.to_string(),
        ..ParameterSet::default()
    };
    for child in node.children() {
        match child.name() {
            (Ns::Ssv, "Parameters") => {
                for p in child.children() {
                    if !p.is(Ns::Ssv, "Parameter") {
                        return Err(doc.unexpected(&p, &child));
                    }
                    set.parameters.push(read_parameter(doc, &p)?);
                }
            }
            (Ns::Ssv, "Units") => set.units = read_units(doc, &child)?,
            (Ns::Ssv, "Enumerations" | "Annotations") => {}
            _ => return Err(doc.unexpected(&child, node)),
        }
    }
    Ok(set)
}

fn read_parameter(doc: &Doc, node: &Node) -> Result<Parameter, SspError> {
    let name = doc.required(node, "name")?.to_string();
    let mut value = None;
    for v in node.children() {
        let required = |what: &str| doc.required(&v, what);
        value = Some(match v.name() {
            (Ns::Ssv, "Real") => {
                required("value")?;
                ParameterValue::Real(
                    doc.double(&v, "value")?.expect("required"),
                    v.attr("unit").map(str::to_string),
                )
            }
            (Ns::Ssv, "Integer") => {
                required("value")?;
                ParameterValue::Integer(doc.int(&v, "value")?.expect("required"))
            }
            (Ns::Ssv, "Boolean") => {
                required("value")?;
                ParameterValue::Boolean(doc.boolean(&v, "value")?.expect("required"))
            }
            (Ns::Ssv, "String") => ParameterValue::String(required("value")?.to_string()),
            (Ns::Ssv, "Enumeration") => {
                return Err(doc.unsupported(
                    &v,
                    &format!("enumeration values (parameter '{name}'); give the Integer value"),
                ));
            }
            (Ns::Ssv, "Binary") => {
                return Err(doc.unsupported(&v, &format!("binary values (parameter '{name}')")));
            }
            (Ns::Ssv, "Annotations") => continue,
            _ => return Err(doc.unexpected(&v, node)),
        });
    }
    let value = value.ok_or_else(|| {
        doc.error(
            node.offset(),
            format!(
                "{} has no value (<ssv:Real value=\"...\"/> or another type)",
                node.label()
            ),
        )
    })?;
    Ok(Parameter {
        name,
        value,
        at: doc.at(node.offset()),
    })
}

/// The namespace declarations of a written SSD.
fn ssd_namespaces(attrs: Attrs) -> Attrs {
    attrs
        .str("xmlns:ssd", SSD_NS)
        .str("xmlns:ssc", SSC_NS)
        .str("xmlns:ssv", SSV_NS)
}

/// Writes `SystemStructure.ssd`.
pub fn write_ssd(ssd: &Ssd) -> String {
    let mut w = Writer::new();
    let root = ssd_namespaces(Attrs::default())
        .str("version", &ssd.version)
        .str("name", &ssd.name)
        .opt_str("generationTool", &ssd.generation_tool);
    w.element("ssd:SystemStructureDescription", root, |w| {
        write_system(w, &ssd.system);
        if !ssd.units.is_empty() {
            w.element("ssd:Units", Attrs::default(), |w| {
                write_units(w, &ssd.units)
            });
        }
        if let Some(de) = &ssd.default_experiment {
            let attrs = Attrs::default()
                .f64("startTime", de.start_time)
                .f64("stopTime", de.stop_time);
            w.element("ssd:DefaultExperiment", attrs, |w| {
                if let Some(p) = &de.proper {
                    annotation::write_experiment(w, p);
                }
            });
        }
    });
    w.finish()
}

fn write_system(w: &mut Writer, system: &System) {
    w.element(
        "ssd:System",
        Attrs::default().str("name", &system.name),
        |w| {
            write_bindings(w, &system.bindings);
            w.element("ssd:Elements", Attrs::default(), |w| {
                for c in &system.components {
                    write_component(w, c);
                }
            });
            if !system.connections.is_empty() {
                w.element("ssd:Connections", Attrs::default(), |w| {
                    for c in &system.connections {
                        write_connection(w, c);
                    }
                });
            }
            if let Some(p) = &system.proper {
                annotation::write_system(w, p);
            }
        },
    );
}

fn write_component(w: &mut Writer, c: &Component) {
    let attrs = Attrs::default()
        .str("name", &c.name)
        .str("type", FMU_TYPE)
        .str("source", &c.source)
        .str("implementation", "CoSimulation");
    w.element("ssd:Component", attrs, |w| {
        if !c.connectors.is_empty() {
            w.element("ssd:Connectors", Attrs::default(), |w| {
                for k in &c.connectors {
                    let attrs = Attrs::default()
                        .str("name", &k.name)
                        .str("kind", k.kind.as_str());
                    w.element("ssd:Connector", attrs, |w| match &k.ty {
                        Some(ConnectorType::Real(unit)) => {
                            w.empty("ssc:Real", Attrs::default().opt_str("unit", unit))
                        }
                        Some(ConnectorType::Integer) => w.empty("ssc:Integer", Attrs::default()),
                        Some(ConnectorType::Boolean) => w.empty("ssc:Boolean", Attrs::default()),
                        Some(ConnectorType::String) => w.empty("ssc:String", Attrs::default()),
                        // Its type name would need ssd:Enumerations: left to the FMU.
                        Some(ConnectorType::Enumeration) | None => {}
                    });
                }
            });
        }
        write_bindings(w, &c.bindings);
    });
}

fn write_bindings(w: &mut Writer, bindings: &[Binding]) {
    if bindings.is_empty() {
        return;
    }
    w.element("ssd:ParameterBindings", Attrs::default(), |w| {
        for b in bindings {
            let mut attrs = Attrs::default().opt_str("source", &b.source);
            if !b.prefix.is_empty() {
                attrs = attrs.str("prefix", &b.prefix);
            }
            w.element("ssd:ParameterBinding", attrs, |w| {
                if let Some(set) = &b.values {
                    w.element("ssd:ParameterValues", Attrs::default(), |w| {
                        write_parameter_set(w, set, false)
                    });
                }
            });
        }
    });
}

fn write_connection(w: &mut Writer, c: &Connection) {
    let mut attrs = Attrs::default()
        .str("startElement", &c.start_element)
        .str("startConnector", &c.start_connector)
        .str("endElement", &c.end_element)
        .str("endConnector", &c.end_connector);
    if c.suppress_unit_conversion {
        attrs = attrs.str("suppressUnitConversion", "true");
    }
    w.element("ssd:Connection", attrs, |w| {
        if let Some((factor, offset)) = c.transformation {
            w.empty(
                "ssc:LinearTransformation",
                Attrs::default()
                    .f64("factor", Some(factor))
                    .f64("offset", Some(offset)),
            );
        }
        if let Some(b) = &c.bond {
            annotation::write_bond_member(w, b);
        }
    });
}

fn write_units(w: &mut Writer, units: &[UnitDefinition]) {
    for u in units {
        w.element("ssc:Unit", Attrs::default().str("name", &u.name), |w| {
            let mut attrs = Attrs::default();
            for (e, name) in u.exponents.iter().zip(BASE_UNITS) {
                attrs = attrs.exponent(name, *e);
            }
            if u.factor != 1.0 {
                attrs = attrs.f64("factor", Some(u.factor));
            }
            if u.offset != 0.0 {
                attrs = attrs.f64("offset", Some(u.offset));
            }
            w.empty("ssc:BaseUnit", attrs);
        });
    }
}

/// Writes an `.ssv` file.
pub fn write_ssv(set: &ParameterSet) -> String {
    let mut w = Writer::new();
    write_parameter_set(&mut w, set, true);
    w.finish()
}

fn write_parameter_set(w: &mut Writer, set: &ParameterSet, document: bool) {
    let mut attrs = Attrs::default();
    if document {
        attrs = attrs.str("xmlns:ssv", SSV_NS).str("xmlns:ssc", SSC_NS);
    }
    let attrs = attrs.str("version", "1.0").str("name", &set.name);
    w.element("ssv:ParameterSet", attrs, |w| {
        // Parameters is required, even when empty.
        w.element("ssv:Parameters", Attrs::default(), |w| {
            for p in &set.parameters {
                w.element(
                    "ssv:Parameter",
                    Attrs::default().str("name", &p.name),
                    |w| match &p.value {
                        ParameterValue::Real(x, unit) => w.empty(
                            "ssv:Real",
                            Attrs::default()
                                .f64("value", Some(*x))
                                .opt_str("unit", unit),
                        ),
                        ParameterValue::Integer(i) => {
                            w.empty("ssv:Integer", Attrs::default().num("value", Some(*i)))
                        }
                        ParameterValue::Boolean(b) => {
                            w.empty("ssv:Boolean", Attrs::default().bool("value", Some(*b)))
                        }
                        ParameterValue::String(s) => {
                            w.empty("ssv:String", Attrs::default().str("value", s))
                        }
                    },
                );
            }
        });
        if !set.units.is_empty() {
            w.element("ssv:Units", Attrs::default(), |w| {
                write_units(w, &set.units)
            });
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ssd(system: &str) -> String {
        format!(
            r#"<?xml version="1.0"?>
<ssd:SystemStructureDescription xmlns:ssd="{SSD_NS}" xmlns:ssc="{SSC_NS}" version="1.0" name="t">
  <ssd:System name="root">
{system}
  </ssd:System>
</ssd:SystemStructureDescription>"#
        )
    }

    fn refused(system: &str) -> String {
        match read_ssd(&ssd(system), "t.ssd") {
            Err(SspError::Invalid(m)) => m,
            other => panic!("accepted: {other:?}"),
        }
    }

    const COMPONENT: &str =
        r#"<ssd:Elements><ssd:Component name="A" source="resources/a.fmu"/></ssd:Elements>"#;

    /// What proper does not implement is refused naming the element and where it is,
    /// never skipped (issue 12).
    #[test]
    fn unsupported_elements_are_refused_with_their_position() {
        for (system, expected) in [
            (
                r#"<ssd:Connectors><ssd:Connector name="u" kind="input"/></ssd:Connectors>"#,
                "t.ssd:4:1: <ssd:Connectors> is not supported: connectors of the system itself",
            ),
            (
                r#"<ssd:Elements><ssd:Component name="A" source="a.ssp" type="application/x-ssp-package"/></ssd:Elements>"#,
                "<ssd:Component name=\"A\"> is not supported: component type \"application/x-ssp-package\"",
            ),
            (
                r#"<ssd:Elements><ssd:Component name="A" source="a.fmu" implementation="ModelExchange"/></ssd:Elements>"#,
                "implementation=\"ModelExchange\"",
            ),
            (
                r#"<ssd:Elements><ssd:Component name="A" source="a.fmu"><ssd:Connectors><ssd:Connector name="b" kind="input"><ssc:Binary/></ssd:Connector></ssd:Connectors></ssd:Component></ssd:Elements>"#,
                "<ssc:Binary> is not supported: Binary connectors",
            ),
            (
                r#"<ssd:ParameterBindings><ssd:ParameterBinding source="p.ssv"><ssd:ParameterMapping source="m.ssm"/></ssd:ParameterBinding></ssd:ParameterBindings>"#,
                "<ssd:ParameterMapping> is not supported: parameter mappings",
            ),
            (
                r#"<ssd:Connections><ssd:Connection startElement="A" startConnector="y" endElement="B" endConnector="u"><ssc:BooleanMappingTransformation><ssc:MapEntry source="true" target="false"/></ssc:BooleanMappingTransformation></ssd:Connection></ssd:Connections>"#,
                "<ssc:BooleanMappingTransformation> is not supported: mapping transformations",
            ),
            (
                r#"<ssd:Connections><ssd:Connection startConnector="y" endElement="B" endConnector="u"/></ssd:Connections>"#,
                "a connection to connector 'y' of the system itself (no `startElement`)",
            ),
            (
                r#"<ssd:SignalDictionaries><ssd:SignalDictionary name="d" source="d.ssb"/></ssd:SignalDictionaries>"#,
                "<ssd:SignalDictionaries> is not supported: signal dictionaries",
            ),
            (
                r#"<ssd:ParameterBindings><ssd:ParameterBinding/></ssd:ParameterBindings>"#,
                "has neither a `source` nor inline <ssd:ParameterValues>",
            ),
            (
                r#"<ssd:Elemnts/>"#,
                "t.ssd:4:1: unexpected <ssd:Elemnts> in <ssd:System name=\"root\">",
            ),
        ] {
            let m = refused(system);
            assert!(m.contains(expected), "expected '{expected}' in: {m}");
        }
    }

    /// Namespaces are resolved, not matched by prefix: any prefix (or the default
    /// namespace) bound to SSP 1.0's URIs reads, the usual prefix bound to another URI
    /// (a draft's) does not.
    #[test]
    fn names_are_matched_by_namespace_not_by_prefix() {
        let other_prefixes = format!(
            r#"<d:SystemStructureDescription xmlns:d="{SSD_NS}" version="1.0" name="t"><d:System name="r">{}</d:System><d:DefaultExperiment stopTime="5"/></d:SystemStructureDescription>"#,
            COMPONENT.replace("ssd:", "d:")
        );
        let read = read_ssd(&other_prefixes, "t.ssd").unwrap();
        assert_eq!(read.system.components[0].name, "A");
        assert_eq!(read.default_experiment.unwrap().stop_time, Some(5.0));
        let draft = ssd(COMPONENT).replace(
            SSD_NS,
            "http://www.pmsf.net/xsd/SystemStructureDescriptionDraft",
        );
        let e = read_ssd(&draft, "t.ssd").unwrap_err().to_string();
        assert!(
            e.contains("namespace http://www.pmsf.net/xsd/SystemStructureDescriptionDraft")
                && e.contains(
                    "an SSP 1.0 system structure description is <ssd:SystemStructureDescription>"
                ),
            "{e}"
        );
    }

    #[test]
    fn a_written_ssd_reads_back_as_it_was() {
        let mut original = read_ssd(&ssd(COMPONENT), "t.ssd").unwrap();
        original.system.connections.push(Connection {
            start_element: "A".into(),
            start_connector: "y".into(),
            end_element: "A".into(),
            end_connector: "u".into(),
            transformation: Some((2.5, -0.125)),
            suppress_unit_conversion: true,
            bond: None,
            offset: 0,
        });
        original.units.push(UnitDefinition {
            name: "degC".into(),
            exponents: [0, 0, 0, 0, 1, 0, 0, 0],
            factor: 1.0,
            offset: 273.15,
        });
        let again = read_ssd(&write_ssd(&original), "again.ssd").unwrap();
        assert_eq!(
            again.system.connections[0].transformation,
            Some((2.5, -0.125))
        );
        assert!(again.system.connections[0].suppress_unit_conversion);
        assert_eq!(again.units, original.units);
        assert_eq!(again.system.components[0].source, "resources/a.fmu");
    }
}
