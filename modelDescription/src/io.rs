//! Reading and writing `modelDescription.xml`: the public entry points and the error type.

use std::path::{Path, PathBuf};

use crate::ModelDescription;

/// A file that is not a readable FMI 2.0 model description: where (file, 1-based line and
/// column; `0:0` when there is no position, e.g. the file could not be read) and what was
/// wrong or expected.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub struct ParseError {
    /// The file, when read with [`ModelDescription::from_file`].
    pub file: Option<PathBuf>,
    /// 1-based line (0 = no position).
    pub line: usize,
    /// 1-based column in characters (0 = no position).
    pub column: usize,
    /// What was wrong or expected.
    pub message: String,
}

impl std::fmt::Display for ParseError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if let Some(file) = &self.file {
            write!(f, "{}:", file.display())?;
        }
        if self.line > 0 {
            write!(f, "{}:{}:", self.line, self.column)?;
        }
        if self.file.is_some() || self.line > 0 {
            f.write_str(" ")?;
        }
        f.write_str(&self.message)
    }
}

impl ModelDescription {
    /// Parses a model description from XML text.
    ///
    /// Accepts what real exporters write: any attribute order, comments, processing
    /// instructions, unknown attributes and elements, other tools' vendor annotations and
    /// `ScalarVariable/Annotations` (all skipped). Rejects malformed XML, a root other
    /// than `fmiModelDescription`, an `fmiVersion` other than `2.0`, missing required
    /// attributes and values of the wrong form, with the line and column.
    pub fn from_xml(xml: &str) -> Result<Self, ParseError> {
        let xml = xml.strip_prefix('\u{feff}').unwrap_or(xml);
        crate::read::read(xml)
    }

    /// Reads and parses a `modelDescription.xml` file; the error names the file.
    pub fn from_file(path: &Path) -> Result<Self, ParseError> {
        let with_file = |mut e: ParseError| {
            e.file = Some(path.to_path_buf());
            e
        };
        let bytes = std::fs::read(path).map_err(|e| {
            with_file(ParseError {
                file: None,
                line: 0,
                column: 0,
                message: format!("cannot read the file: {e}"),
            })
        })?;
        let text = match String::from_utf8(bytes) {
            Ok(text) => Ok(text),
            // Some exporters declare ISO-8859-1; every byte is then one character.
            Err(e) if declares_latin1(e.as_bytes()) => {
                Ok(e.as_bytes().iter().map(|&b| char::from(b)).collect())
            }
            Err(e) => Err(e),
        }
        .map_err(|e| {
            let offset = e.utf8_error().valid_up_to();
            let valid = std::str::from_utf8(&e.as_bytes()[..offset]).unwrap_or("");
            let (line, column) = crate::xml::line_column(valid, offset);
            with_file(ParseError {
                file: None,
                line,
                column,
                message: "the file is not UTF-8 (FMI 2.0 model descriptions must be UTF-8)".into(),
            })
        })?;
        Self::from_xml(&text).map_err(with_file)
    }

    /// Writes the model description as XML (UTF-8, with declaration): elements in schema
    /// order, attributes in a fixed order, floats in shortest round-trip form. Reading the
    /// result with [`ModelDescription::from_xml`] gives back an equal value.
    pub fn to_xml(&self) -> String {
        crate::write::write(self)
    }
}

/// Whether the XML declaration says ISO-8859-1 (Latin-1).
fn declares_latin1(bytes: &[u8]) -> bool {
    let head = &bytes[..bytes.len().min(200)];
    let Some(end) = head.windows(2).position(|w| w == b"?>") else {
        return false;
    };
    let decl = String::from_utf8_lossy(&head[..end]).to_ascii_lowercase();
    decl.starts_with("<?xml")
        && (decl.contains("iso-8859-1") || decl.contains("latin1") || decl.contains("latin-1"))
}
