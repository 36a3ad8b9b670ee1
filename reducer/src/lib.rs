//! Energy-based model reduction (MORA, `shared/spec/reduction.md`): every energy
//! element of every unit gets its activity `A = integral |P| dt`; one ranking over all
//! units; the least active elements below a cumulative threshold are removed; each
//! unit's FMU is *regenerated* without them (same binary, slimmer description, the
//! removal baked into `resources/`), and the reduced system is re-simulated and compared
//! with the full one.
//!
//! The modules follow the data, each step taking the previous step's value:
//!
//! | step | module | takes | gives |
//! |---|---|---|---|
//! | scenario | [`scenario`] | a system file | [`Scenario`] (spec + every FMU's description), name checks |
//! | run | [`run`] | scenario, [`RunSettings`] | a recorded `RunResult` |
//! | ranking | [`ranking`] | scenario, run | [`Ranking`] |
//! | selection | [`selection`], [`auto`] | ranking (+ targets) | [`Selection`] |
//! | load-bearing check | [`loaded`] | scenario, run, selection | removed elements that carry load (kept with `keep_loaded`) |
//! | regeneration | [`regenerate`] | scenario, ranking, selection | regenerated FMUs, `system.toml` |
//! | evaluation | [`evaluation`] | scenario, regenerated FMUs, full run | accuracy, states, timing, step search |
//! | report | [`report`] | everything above | [`ReduceReport`], `report.md`, `report.json`, figures |
//!
//! [`reduce()`] and [`activity()`] (the two verbs) only sequence the steps; each step has
//! its own error type and [`ReduceError`] has one variant per step. A third verb,
//! [`comparison::compare_systems`] (`proper compare`), puts several systems — a full
//! model and its reductions — side by side with the run, compare, state-counting and
//! timing steps.
#![forbid(unsafe_code)]

pub mod activity;
pub mod auto;
pub mod compare;
pub mod comparison;
pub mod dissipation;
pub mod error;
pub mod evaluation;
pub mod fit;
pub mod loaded;
pub mod ranking;
pub mod reduce;
pub mod regenerate;
pub mod report;
pub mod run;
pub mod sampled;
pub mod scenario;
pub mod selection;
pub mod target;

pub use activity::{ActivityReport, activity, write_activity};
pub use comparison::{Candidate, CompareOptions, ComparisonReport, FigureRequest, compare_systems};
pub use error::{FailureKind, ReduceError};
pub use ranking::{ElementActivity, RankedElement, Ranking, Threshold};
pub use reduce::{ReduceOptions, reduce};
pub use regenerate::{RegenerateError, regenerate_fmu};
pub use report::ReduceReport;
pub use run::{RunSettings, Window};
pub use scenario::Scenario;
pub use selection::Selection;
pub use target::Target;
