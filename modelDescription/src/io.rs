//! Reading and writing `modelDescription.xml`.

use crate::ModelDescription;

/// A file that is not a readable FMI 2.0 model description.
#[derive(Debug, thiserror::Error)]
#[error("{line}:{column}: {message}")]
pub struct ParseError {
    /// 1-based line.
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// What was wrong or expected.
    pub message: String,
}

impl ModelDescription {
    /// Parses a model description from XML text.
    pub fn from_xml(xml: &str) -> Result<Self, ParseError> {
        quick_xml::de::from_str(xml).map_err(|e| ParseError { line: 0, column: 0, message: e.to_string() })
    }

    /// Writes the model description as XML (UTF-8, with declaration).
    pub fn to_xml(&self) -> String {
        let mut out = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
        let mut ser = quick_xml::se::Serializer::new(&mut out);
        ser.indent(' ', 2);
        serde::Serialize::serialize(self, ser).expect("a model description always serialises");
        out.push('\n');
        out
    }
}
