//! The co-simulation master of `proper`.
#![forbid(unsafe_code)]

mod error;
mod fmu_unit;
pub mod names;
mod results;
pub mod spec;
mod system;
mod table;
pub mod test_units;
mod unit;

pub use error::{LoadError, RunError, UnitFailure};
pub use fmu_unit::{FmuUnit, interface_of};
pub use results::{BondSummary, RunResult, UnitStats};
pub use spec::{Algorithm, Interpolation, SystemSpec};
pub use system::{FmuLoader, RunOptions, System, UnitLoader};
pub use table::{TableError, TableUnit};
pub use unit::{
    Causality, FailureKind, Unit, UnitError, UnitInterface, Value, VarType, VariableInfo,
};
