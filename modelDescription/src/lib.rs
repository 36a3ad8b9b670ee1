//! FMI 2.0 `modelDescription.xml` as Rust types, read and written with quick-xml + serde,
//! with a `validate()` that lists violations of the standard's rules, and the `proper`
//! energy annotation (energy elements and power ports) carried in `VendorAnnotations`.
#![forbid(unsafe_code)]

mod types;
pub use types::*;

pub mod energy;
pub use energy::{EnergyAnnotation, EnergyDomain, EnergyElement, ElementKind, PowerPort, PortInput, Removal};

mod io;
pub use io::ParseError;

mod validate;
pub use validate::Problem;
