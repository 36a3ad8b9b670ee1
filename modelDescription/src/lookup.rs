//! Convenience lookups (by name, by causality, effective defaults of the standard) and
//! [`ModelDescription::without_variables`], the consistent removal of variables used when
//! a reduced FMU is regenerated.

use std::collections::{HashMap, HashSet};

use crate::energy::{EnergyAnnotation, TOOL_NAME};
use crate::*;

/// The FMI 2.0 base type a variable is accessed through (`fmi2GetReal`, ...).
/// Enumerations are accessed as Integer, so they share its value-reference space.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum BaseType {
    /// `fmi2Real`.
    Real,
    /// `fmi2Integer` (also Enumeration).
    Integer,
    /// `fmi2Boolean`.
    Boolean,
    /// `fmi2String`.
    String,
}

impl VariableKind {
    /// Element name of the type: `Real`, `Integer`, `Boolean`, `String` or `Enumeration`.
    pub fn type_name(&self) -> &'static str {
        match self {
            VariableKind::Real(_) => "Real",
            VariableKind::Integer(_) => "Integer",
            VariableKind::Boolean(_) => "Boolean",
            VariableKind::String(_) => "String",
            VariableKind::Enumeration(_) => "Enumeration",
        }
    }
}

impl ScalarVariable {
    /// Causality, `local` when absent (the standard's default).
    pub fn causality(&self) -> Causality {
        self.causality.unwrap_or(Causality::Local)
    }

    /// Variability, `continuous` when absent (the standard's default, also for
    /// non-Real variables, for which it is then illegal).
    pub fn variability(&self) -> Variability {
        self.variability.unwrap_or(Variability::Continuous)
    }

    /// The effective `initial`: the attribute if given, otherwise the default of the FMI
    /// 2.0 table for this causality and variability (`exact` for constants and
    /// parameters, `calculated` for calculated parameters, outputs and locals). `None`
    /// where `initial` does not apply (input, independent) or the causality/variability
    /// combination is illegal.
    pub fn initial_or_default(&self) -> Option<Initial> {
        if self.initial.is_some() {
            return self.initial;
        }
        use Causality as C;
        use Variability as V;
        match (self.causality(), self.variability()) {
            (C::Output | C::Local, V::Constant) => Some(Initial::Exact),
            (C::Parameter, V::Fixed | V::Tunable) => Some(Initial::Exact),
            (C::CalculatedParameter | C::Local, V::Fixed | V::Tunable) => Some(Initial::Calculated),
            (C::Output | C::Local, V::Discrete | V::Continuous) => Some(Initial::Calculated),
            _ => None,
        }
    }

    /// The base type used to get and set this variable.
    pub fn base_type(&self) -> BaseType {
        match self.kind {
            VariableKind::Real(_) => BaseType::Real,
            VariableKind::Integer(_) | VariableKind::Enumeration(_) => BaseType::Integer,
            VariableKind::Boolean(_) => BaseType::Boolean,
            VariableKind::String(_) => BaseType::String,
        }
    }

    /// Whether a start value is given.
    pub fn has_start(&self) -> bool {
        match &self.kind {
            VariableKind::Real(r) => r.start.is_some(),
            VariableKind::Integer(i) => i.start.is_some(),
            VariableKind::Boolean(b) => b.start.is_some(),
            VariableKind::String(s) => s.start.is_some(),
            VariableKind::Enumeration(e) => e.start.is_some(),
        }
    }

    /// The `declaredType` attribute, if any.
    pub fn declared_type(&self) -> Option<&str> {
        match &self.kind {
            VariableKind::Real(r) => r.declared_type.as_deref(),
            VariableKind::Integer(i) => i.declared_type.as_deref(),
            VariableKind::Boolean(b) => b.declared_type.as_deref(),
            VariableKind::String(s) => s.declared_type.as_deref(),
            VariableKind::Enumeration(e) => Some(&e.declared_type),
        }
    }

    /// The Real part, if this is a Real variable.
    pub fn as_real(&self) -> Option<&RealVariable> {
        match &self.kind {
            VariableKind::Real(r) => Some(r),
            _ => None,
        }
    }
}

impl ModelDescription {
    /// The variable called `name`.
    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.model_variables
            .variables
            .iter()
            .find(|v| v.name == name)
    }

    /// 1-based index (as used by `ModelStructure` and `derivative`) of the variable `name`.
    pub fn variable_index(&self, name: &str) -> Option<u32> {
        let i = self
            .model_variables
            .variables
            .iter()
            .position(|v| v.name == name)?;
        u32::try_from(i + 1).ok()
    }

    /// The variable at 1-based index `index`.
    pub fn variable_at(&self, index: u32) -> Option<&ScalarVariable> {
        let i = usize::try_from(index).ok()?.checked_sub(1)?;
        self.model_variables.variables.get(i)
    }

    /// Variables with the given (effective) causality, in file order.
    pub fn variables_by_causality(&self, causality: Causality) -> Vec<&ScalarVariable> {
        self.model_variables
            .variables
            .iter()
            .filter(|v| v.causality() == causality)
            .collect()
    }

    /// The unit of the Real variable `name`: its own `unit`, else that of its declared
    /// type. `None` if there is no such Real variable or it has no unit.
    pub fn real_unit(&self, name: &str) -> Option<&str> {
        let real = self.variable(name)?.as_real()?;
        if let Some(unit) = real.attributes.unit.as_deref() {
            return Some(unit);
        }
        match &self.simple_type(real.declared_type.as_deref()?)?.kind {
            SimpleTypeKind::Real(attributes) => attributes.unit.as_deref(),
            _ => None,
        }
    }

    /// The `SimpleType` called `name`.
    pub fn simple_type(&self, name: &str) -> Option<&SimpleType> {
        self.type_definitions
            .as_ref()?
            .simple_types
            .iter()
            .find(|t| t.name == name)
    }

    /// The `Unit` called `name`.
    pub fn unit_definition(&self, name: &str) -> Option<&Unit> {
        self.unit_definitions
            .as_ref()?
            .units
            .iter()
            .find(|u| u.name == name)
    }

    /// The co-simulation interface, if the FMU offers one.
    pub fn co_simulation(&self) -> Option<&CoSimulation> {
        self.co_simulation.as_ref()
    }

    /// The co-simulation `modelIdentifier` (the shared library's base name).
    pub fn model_identifier(&self) -> Option<&str> {
        Some(self.co_simulation.as_ref()?.model_identifier.as_str())
    }

    /// The 1-based indices, ascending, that FMI 2.0 requires in
    /// `ModelStructure/InitialUnknowns`: outputs with initial approx/calculated,
    /// calculated parameters, and the continuous states and state derivatives (of
    /// `Derivatives`) with initial approx/calculated.
    pub fn required_initial_unknowns(&self) -> Vec<u32> {
        let approx_or_calculated = |v: &ScalarVariable| {
            matches!(
                v.initial_or_default(),
                Some(Initial::Approx | Initial::Calculated)
            )
        };
        let mut required = std::collections::BTreeSet::new();
        for (i, v) in self.model_variables.variables.iter().enumerate() {
            if (v.causality() == Causality::Output && approx_or_calculated(v))
                || v.causality() == Causality::CalculatedParameter
            {
                required.insert(i as u32 + 1);
            }
        }
        for u in self
            .model_structure
            .derivatives
            .iter()
            .flat_map(|l| &l.unknowns)
        {
            let Some(derivative) = self.variable_at(u.index) else {
                continue;
            };
            if approx_or_calculated(derivative) {
                required.insert(u.index);
            }
            if let Some(state_index) = derivative.as_real().and_then(|r| r.derivative)
                && let Some(state) = self.variable_at(state_index)
                && approx_or_calculated(state)
            {
                required.insert(state_index);
            }
        }
        required.into_iter().collect()
    }

    /// Replaces (or with `None` removes) the `proper` energy annotation, keeping other
    /// tools' annotations.
    pub fn set_energy(&mut self, energy: Option<EnergyAnnotation>) {
        let annotations = self
            .vendor_annotations
            .get_or_insert_with(VendorAnnotations::default);
        match (
            annotations.tools.iter().position(|t| t.name == TOOL_NAME),
            energy,
        ) {
            (Some(i), Some(energy)) => {
                annotations.tools[i].energy = Some(energy);
                // A second `proper` tool would be ambiguous.
                let mut seen = false;
                annotations
                    .tools
                    .retain(|t| t.name != TOOL_NAME || !std::mem::replace(&mut seen, true));
            }
            (None, Some(energy)) => {
                annotations.tools.push(Tool {
                    name: TOOL_NAME.to_string(),
                    energy: Some(energy),
                });
            }
            (_, None) => annotations.tools.retain(|t| t.name != TOOL_NAME),
        }
        if annotations.tools.is_empty() {
            self.vendor_annotations = None;
        }
    }

    /// A copy without the variables in `names` (unknown names are ignored). Everything
    /// that refers to variables by index is rebuilt: `ModelStructure` indices and
    /// dependency lists (entries for removed variables dropped, with their kinds),
    /// `derivative` attributes (cleared when the state is removed, and such a variable
    /// leaves `Derivatives`). Lists that become empty are omitted, as the schema requires.
    /// In the energy annotation, elements and ports that use a removed variable are
    /// dropped (elements are added to `removed`), removed names leave `parameters`.
    pub fn without_variables(&self, names: &HashSet<String>) -> ModelDescription {
        let old = &self.model_variables.variables;
        // old 1-based index -> new 1-based index
        let mut new_index: HashMap<u32, u32> = HashMap::new();
        let mut next = 0u32;
        for (i, v) in old.iter().enumerate() {
            if !names.contains(&v.name) {
                next += 1;
                new_index.insert(i as u32 + 1, next);
            }
        }
        let mut out = self.clone();
        out.model_variables.variables = old
            .iter()
            .filter(|v| !names.contains(&v.name))
            .cloned()
            .map(|mut v| {
                if let VariableKind::Real(r) = &mut v.kind {
                    r.derivative = r.derivative.and_then(|d| new_index.get(&d).copied());
                }
                v
            })
            .collect();

        let remap_list =
            |list: &Option<UnknownList>, must_be_derivative: bool, vars: &[ScalarVariable]| {
                let unknowns: Vec<Unknown> = list
                    .as_ref()?
                    .unknowns
                    .iter()
                    .filter_map(|u| {
                        let index = *new_index.get(&u.index)?;
                        if must_be_derivative {
                            let v = vars.get(index as usize - 1)?;
                            v.as_real()?.derivative?;
                        }
                        let (dependencies, dependencies_kind) = remap_dependencies(u, &new_index);
                        Some(Unknown {
                            index,
                            dependencies,
                            dependencies_kind,
                        })
                    })
                    .collect();
                (!unknowns.is_empty()).then_some(UnknownList { unknowns })
            };
        let ms = &self.model_structure;
        out.model_structure = ModelStructure {
            outputs: remap_list(&ms.outputs, false, &out.model_variables.variables),
            derivatives: remap_list(&ms.derivatives, true, &out.model_variables.variables),
            initial_unknowns: remap_list(
                &ms.initial_unknowns,
                false,
                &out.model_variables.variables,
            ),
        };

        // A removed state turns its derivative into an ordinary local, which then leaves
        // InitialUnknowns; keep exactly the required set (a newly required entry, which
        // cannot happen by removal alone, would get "depends on all knowns").
        let required = out.required_initial_unknowns();
        let mut initial: Vec<Unknown> = out
            .model_structure
            .initial_unknowns
            .take()
            .map(|l| l.unknowns)
            .unwrap_or_default()
            .into_iter()
            .filter(|u| required.contains(&u.index))
            .collect();
        for index in &required {
            if !initial.iter().any(|u| u.index == *index) {
                initial.push(Unknown {
                    index: *index,
                    ..Default::default()
                });
            }
        }
        initial.sort_by_key(|u| u.index);
        out.model_structure.initial_unknowns =
            (!initial.is_empty()).then_some(UnknownList { unknowns: initial });

        if let Some(energy) = self.energy() {
            out.set_energy(Some(filter_energy(energy, names)));
        }
        out
    }

    /// A copy without the energy elements in `elements` and the variables only they use
    /// (power, activity, effort/flow when given, remove parameter, their `parameters`);
    /// the elements are listed in the annotation's `removed` attribute. Variables that a
    /// port or a kept element still uses are kept.
    pub fn without_energy_elements(&self, elements: &HashSet<String>) -> ModelDescription {
        let Some(energy) = self.energy() else {
            return self.clone();
        };
        let mut still_used: HashSet<&str> = HashSet::new();
        for port in &energy.ports {
            still_used.extend([port.effort.as_str(), port.flow.as_str()]);
        }
        for e in energy
            .elements
            .iter()
            .filter(|e| !elements.contains(&e.name))
        {
            still_used.extend(element_variables(e));
        }
        let mut names: HashSet<String> = HashSet::new();
        for e in energy
            .elements
            .iter()
            .filter(|e| elements.contains(&e.name))
        {
            names.extend(
                element_variables(e)
                    .filter(|v| !still_used.contains(v))
                    .map(str::to_string),
            );
        }
        let mut out = self.clone();
        let mut annotation = energy.clone();
        annotation.elements.retain(|e| !elements.contains(&e.name));
        let removed: Vec<&str> = energy
            .elements
            .iter()
            .filter(|e| elements.contains(&e.name))
            .map(|e| e.name.as_str())
            .collect();
        annotation.removed = join_removed(energy.removed.as_deref(), &removed);
        out.set_energy(Some(annotation));
        out.without_variables(&names)
    }
}

/// Every variable name an element refers to.
fn element_variables(e: &crate::EnergyElement) -> impl Iterator<Item = &str> {
    [
        &e.power,
        &e.activity,
        &e.effort,
        &e.flow,
        &e.remove_parameter,
    ]
    .into_iter()
    .filter_map(|v| v.as_deref())
    .chain(e.parameters.as_deref().unwrap_or("").split_whitespace())
}

/// `removed` extended by `more`, without duplicates, space-separated.
fn join_removed(existing: Option<&str>, more: &[&str]) -> Option<String> {
    let mut all: Vec<&str> = existing.unwrap_or("").split_whitespace().collect();
    for name in more {
        if !all.contains(name) {
            all.push(name);
        }
    }
    (!all.is_empty()).then(|| all.join(" "))
}

fn filter_energy(energy: &EnergyAnnotation, names: &HashSet<String>) -> EnergyAnnotation {
    let gone = |v: &Option<String>| v.as_ref().is_some_and(|v| names.contains(v));
    let mut out = energy.clone();
    out.ports
        .retain(|p| !names.contains(&p.effort) && !names.contains(&p.flow));
    let dropped: Vec<&str> = energy
        .elements
        .iter()
        .filter(|e| {
            [
                &e.power,
                &e.activity,
                &e.effort,
                &e.flow,
                &e.remove_parameter,
            ]
            .into_iter()
            .any(gone)
        })
        .map(|e| e.name.as_str())
        .collect();
    out.elements.retain(|e| !dropped.contains(&e.name.as_str()));
    for e in &mut out.elements {
        if let Some(params) = &e.parameters {
            let kept: Vec<&str> = params
                .split_whitespace()
                .filter(|p| !names.contains(*p))
                .collect();
            e.parameters = (!kept.is_empty()).then(|| kept.join(" "));
        }
        if let Some(port) = &e.boundary_port
            && !out.ports.iter().any(|p| &p.name == port)
        {
            e.boundary_port = None;
        }
    }
    if gone(&out.states_variable) {
        out.states_variable = None;
    }
    if gone(&out.power_residual_variable) {
        out.power_residual_variable = None;
    }
    out.removed = join_removed(energy.removed.as_deref(), &dropped);
    out
}

/// Dependencies of `u` with removed variables dropped and indices renumbered. A
/// token that is not an index is kept as written (validate() reports it).
fn remap_dependencies(
    u: &Unknown,
    new_index: &HashMap<u32, u32>,
) -> (Option<String>, Option<String>) {
    let Some(deps) = &u.dependencies else {
        return (None, u.dependencies_kind.clone());
    };
    let kinds: Vec<&str> = u
        .dependencies_kind
        .as_deref()
        .unwrap_or("")
        .split_whitespace()
        .collect();
    let mut new_deps = Vec::new();
    let mut new_kinds = Vec::new();
    for (i, token) in deps.split_whitespace().enumerate() {
        let mapped = match token.parse::<u32>() {
            Ok(old) => match new_index.get(&old) {
                Some(new) => new.to_string(),
                None => continue,
            },
            Err(_) => token.to_string(),
        };
        new_deps.push(mapped);
        if let Some(kind) = kinds.get(i) {
            new_kinds.push(kind.to_string());
        }
    }
    let kinds_out = u.dependencies_kind.as_ref().map(|_| new_kinds.join(" "));
    (Some(new_deps.join(" ")), kinds_out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn var(
        causality: Option<Causality>,
        variability: Option<Variability>,
        initial: Option<Initial>,
    ) -> ScalarVariable {
        ScalarVariable {
            name: "x".into(),
            value_reference: 0,
            description: None,
            causality,
            variability,
            initial,
            can_handle_multiple_set_per_time_instant: None,
            kind: VariableKind::Real(RealVariable::default()),
        }
    }

    #[test]
    fn defaults_follow_the_fmi_2_table() {
        use Causality as C;
        use Initial as I;
        use Variability as V;
        let v = var(None, None, None);
        assert_eq!((v.causality(), v.variability()), (C::Local, V::Continuous));
        assert_eq!(v.initial_or_default(), Some(I::Calculated));
        let table = [
            (C::Output, V::Constant, Some(I::Exact)),
            (C::Local, V::Constant, Some(I::Exact)),
            (C::Parameter, V::Fixed, Some(I::Exact)),
            (C::Parameter, V::Tunable, Some(I::Exact)),
            (C::CalculatedParameter, V::Fixed, Some(I::Calculated)),
            (C::CalculatedParameter, V::Tunable, Some(I::Calculated)),
            (C::Local, V::Fixed, Some(I::Calculated)),
            (C::Local, V::Tunable, Some(I::Calculated)),
            (C::Output, V::Discrete, Some(I::Calculated)),
            (C::Output, V::Continuous, Some(I::Calculated)),
            (C::Local, V::Discrete, Some(I::Calculated)),
            (C::Local, V::Continuous, Some(I::Calculated)),
            (C::Input, V::Discrete, None),
            (C::Input, V::Continuous, None),
            (C::Independent, V::Continuous, None),
            // illegal combinations have no default
            (C::Parameter, V::Continuous, None),
            (C::Input, V::Constant, None),
        ];
        for (c, v, expected) in table {
            assert_eq!(
                var(Some(c), Some(v), None).initial_or_default(),
                expected,
                "{c} {v}"
            );
        }
        // An explicit initial wins.
        assert_eq!(
            var(Some(C::Output), None, Some(I::Exact)).initial_or_default(),
            Some(I::Exact)
        );
    }

    #[test]
    fn base_types() {
        let mut v = var(None, None, None);
        assert_eq!(v.base_type(), BaseType::Real);
        v.kind = VariableKind::Enumeration(EnumerationVariable {
            declared_type: "E".into(),
            ..Default::default()
        });
        assert_eq!(
            v.base_type(),
            BaseType::Integer,
            "enumerations use fmi2GetInteger"
        );
        assert_eq!(v.declared_type(), Some("E"));
        v.kind = VariableKind::Boolean(BooleanVariable::default());
        assert_eq!(v.base_type(), BaseType::Boolean);
        v.kind = VariableKind::String(StringVariable::default());
        assert_eq!(v.base_type(), BaseType::String);
    }
}
