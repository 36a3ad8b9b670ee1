//! The spelling of every enumerated attribute value as it appears in the XML, in one
//! table per type, used by both the reader and the writer.

use crate::energy::{ElementKind, EnergyDomain, PortInput, Removal};
use crate::{Causality, Initial, Variability, VariableNamingConvention};

/// An attribute value from a closed list.
pub(crate) trait XmlEnum: Sized + Copy + 'static {
    /// Every value with its XML spelling, in the schema's order.
    const TABLE: &'static [(Self, &'static str)];

    /// The accepted spellings, for error messages: "`a`, `b` or `c`".
    fn expected() -> String {
        let names: Vec<String> = Self::TABLE.iter().map(|(_, n)| format!("`{n}`")).collect();
        match names.split_last() {
            Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
            _ => names.join(""),
        }
    }
}

macro_rules! xml_enum {
    ($ty:ty { $($variant:ident => $name:literal),+ $(,)? }) => {
        impl XmlEnum for $ty {
            const TABLE: &'static [(Self, &'static str)] = &[$((<$ty>::$variant, $name)),+];
        }

        impl $ty {
            /// The value as written in the XML.
            pub fn as_str(self) -> &'static str {
                match self {
                    $(<$ty>::$variant => $name),+
                }
            }
        }

        impl std::str::FromStr for $ty {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, String> {
                <$ty as XmlEnum>::TABLE
                    .iter()
                    .find(|(_, n)| *n == s)
                    .map(|(v, _)| *v)
                    .ok_or_else(|| format!("`{s}` is not one of {}", <$ty as XmlEnum>::expected()))
            }
        }

        impl std::fmt::Display for $ty {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.as_str())
            }
        }
    };
}

xml_enum!(Causality {
    Parameter => "parameter",
    CalculatedParameter => "calculatedParameter",
    Input => "input",
    Output => "output",
    Local => "local",
    Independent => "independent",
});

xml_enum!(Variability {
    Constant => "constant",
    Fixed => "fixed",
    Tunable => "tunable",
    Discrete => "discrete",
    Continuous => "continuous",
});

xml_enum!(Initial {
    Exact => "exact",
    Approx => "approx",
    Calculated => "calculated",
});

xml_enum!(VariableNamingConvention {
    Flat => "flat",
    Structured => "structured",
});

xml_enum!(ElementKind {
    Inertia => "inertia",
    Compliance => "compliance",
    Resistance => "resistance",
    Transformer => "transformer",
    Gyrator => "gyrator",
    Source => "source",
});

xml_enum!(EnergyDomain {
    Translational => "translational",
    Rotational => "rotational",
    Hydraulic => "hydraulic",
    Electrical => "electrical",
    Thermal => "thermal",
    Chemical => "chemical",
});

xml_enum!(Removal {
    Massless => "massless",
    Rigid => "rigid",
    ZeroEffort => "zero-effort",
    ZeroFlow => "zero-flow",
    Ideal => "ideal",
    NotRemovable => "not-removable",
});

xml_enum!(PortInput {
    Effort => "effort",
    Flow => "flow",
});

#[cfg(test)]
mod tests {
    use super::*;

    /// The hand-written spellings must agree with the serde names on the types.
    #[test]
    fn spellings_match_serde_names() {
        fn check<T: XmlEnum + serde::Serialize>() {
            for (v, name) in T::TABLE {
                let json = serde_json_like(v);
                assert_eq!(json, *name);
            }
        }
        // serde's unit-variant name through a minimal serializer: quick-xml's attribute
        // serializer writes the bare name.
        fn serde_json_like<T: serde::Serialize>(v: &T) -> String {
            #[derive(serde::Serialize)]
            struct W<'a, T: serde::Serialize> {
                #[serde(rename = "@v")]
                v: &'a T,
            }
            let xml = quick_xml::se::to_string_with_root("w", &W { v }).unwrap();
            xml.split('"').nth(1).unwrap().to_string()
        }
        check::<Causality>();
        check::<Variability>();
        check::<Initial>();
        check::<VariableNamingConvention>();
        check::<ElementKind>();
        check::<EnergyDomain>();
        check::<Removal>();
        check::<PortInput>();
        assert_eq!("zero-flow".parse::<Removal>(), Ok(Removal::ZeroFlow));
        assert_eq!(
            "foo".parse::<Initial>().unwrap_err(),
            "`foo` is not one of `exact`, `approx` or `calculated`"
        );
    }
}
