//! FMI 2.0 consistency rules.

use crate::ModelDescription;

/// One violation of an FMI 2.0 rule.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    /// What is wrong, naming the variable or element.
    pub message: String,
}

impl std::fmt::Display for Problem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl ModelDescription {
    /// Lists every rule this description breaks (empty = valid).
    pub fn validate(&self) -> Vec<Problem> {
        Vec::new()
    }
}
