//! Energy-based model reduction (MORA, `shared/spec/reduction.md`): every energy
//! element of every unit gets its activity `A = integral |P| dt`; one ranking over all
//! units; the least active elements below a cumulative threshold are removed; each
//! unit's FMU is *regenerated* without them (same binary, slimmer description, the
//! removal baked into `resources/`), and the reduced system is re-simulated and compared
//! with the full one.
#![forbid(unsafe_code)]

pub mod compare;
pub mod pipeline;
pub mod ranking;
pub mod reduce;
pub mod regenerate;
pub mod report;
pub mod sampled;
pub mod target;

pub use pipeline::{ReduceError, RunSettings, Scenario, Window};
pub use ranking::{ElementActivity, RankedElement, Ranking, Threshold};
pub use reduce::{ActivityReport, ReduceOptions, ReduceReport, activity, reduce, write_activity};
pub use regenerate::{RegenerateError, regenerate_fmu};
pub use target::Target;
