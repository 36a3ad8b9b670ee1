//! The co-simulation master of `proper`: steps several FMI 2.0 co-simulation units
//! together, exchanging signals and **power bonds** (effort/flow pairs declared as ports
//! in the units' energy annotation), and books the power and energy every bond carries —
//! including the energy residual that sampled-and-held coupling creates or destroys.
//!
//! # Running a system
//!
//! ```no_run
//! use orchestrator::{RunOptions, System, Value};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let mut system = System::load("systems/class6-truck/system.toml".as_ref())?;
//! system.set_value("Drivetrain.Transmission.B1.removed", Value::Boolean(true))?;
//! let result = system.run(RunOptions { stop_time: Some(20.0), ..Default::default() })?;
//! let speed: &[f64] = result.series("VehiclePitch.speed").unwrap();   // recorded series
//! let time: &[f64] = result.series("time").unwrap();
//! let b1 = result.final_value("Drivetrain.Transmission.B1.activity"); // any variable, at the end
//! let crank = result.bond("crankshaft").unwrap();                      // bond energy summary
//! println!("{} rows, fuel {:?} kg, crankshaft moved {} J (residual {} J)",
//!          time.len(), result.final_value("Engine.fuel_mass"), crank.energy_transferred, crank.residual_energy);
//! # let _ = (speed, b1); Ok(()) }
//! ```
//!
//! - [`System::load`] reads a system file (format: `docs/system-file.md`), opens the FMUs
//!   with `fmu-import`, resolves every name to a value reference once and checks the
//!   system (unknown names with nearest-name suggestions, causality, types, units, bond
//!   causality, inputs driven twice; unconnected inputs are [`System::warnings`]).
//! - To replace a unit's FMU (e.g. by a regenerated, reduced one), edit the spec first:
//!   `let mut spec = SystemSpec::read(path)?; spec.unit_mut("Drivetrain").unwrap().fmu = new_path;`
//!   then [`System::build`]`(spec, base_dir, origin, &mut FmuLoader::default())`.
//! - Parameters and start values: [`System::set_value`] or [`RunOptions::set`]
//!   (`("Unit.variable", Value)`), applied before initialization.
//! - [`System::run`] returns a [`RunResult`]: recorded columns ([`RunResult::series`]),
//!   final values of *every* Real/Integer/Boolean variable of every unit
//!   ([`RunResult::final_value`]), per-step bond table (`<bond>.power_a`, `.power_b`,
//!   `.residual_power`, `.energy`, `.residual_energy`), per-bond [`BondSummary`], time per
//!   unit in `doStep` ([`UnitStats`]), steps, wall time. A unit failing mid-run gives
//!   [`RunError::Failed`] with the [`UnitFailure`] (unit, time, call, the FMU's log) and
//!   the partial result up to the last completed step. A system can run again (units are
//!   reset with `fmi2Reset`).
//! - [`SystemSpec::outputs_of_interest`](spec::SystemSpec) lists the variables a reduced
//!   model must preserve; they are always recorded.
//! - [`output_dir`]: the one policy by which every verb writes its results (which output
//!   folders are accepted, the `summary.json` marker, temporary file then rename).
//!
//! # The master
//!
//! - Initialization per FMI 2.0: parameters and start values, `setupExperiment`,
//!   `enterInitializationMode`, connected values propagated by fixed-point iteration (an
//!   unresolvable algebraic loop is reported with its units and connections),
//!   `exitInitializationMode`.
//! - Gauss–Seidel (default; order from the connection graph, tables last, or
//!   `experiment.order`) or Jacobi (every unit steps from the outputs at `t`; optionally
//!   in `experiment.threads` threads: persistent workers, units handed over by pointer
//!   through bounded channels, results identical to serial). Multi-rate:
//!   `step_multiple` per unit.
//! - Fixed step, or an ECCO-style variable step driven by the energy residual of the
//!   bonds, with min/max step, no rollback needed; with `rollback = true` and every unit
//!   able to save its state, a step whose residual exceeds the tolerance is redone smaller,
//!   and so is a step a unit answers with `fmi2Discard`. `quantum` keeps every step a whole
//!   multiple of an FMU's internal step.
//! - Bond bookkeeping: the power into each side is `sign * effort * flow` with that
//!   side's own values (held input, current output); the energy into a side over a step
//!   is the trapezoid of its power at the start and the end of the step. Side b's energy
//!   is what the bond transferred; a + b is the residual (ideally 0).
//! - The stepping loop allocates nothing (tested with a counting allocator, fixed step,
//!   Gauss–Seidel, Jacobi and threaded Jacobi): buffers are sized at build time and
//!   results are preallocated. Each unit's `doStep` is timed (two clock reads per unit and
//!   step) unless [`RunOptions::no_unit_timing`].
//!
//! # Units
//!
//! Anything implementing [`Unit`] can be stepped: [`FmuUnit`] (an FMU through
//! `fmu-import`), [`TableUnit`] (a CSV input table), or in-memory Rust models such as
//! the test fixtures of `test_units` (behind the `test-units` feature, which only this
//! crate's tests and benches enable); [`UnitLoader`] decides which unit a `[[units]]`
//! entry becomes. A unit with `isolation = "process"` runs in a child process of its own,
//! made by the [`Isolator`] the program installed ([`install_isolator`]; the `isolation`
//! crate has one, and `proper` installs it): a crash or hang in its FMU fails the run like
//! any unit failure instead of ending the process.
#![forbid(unsafe_code)]

mod error;
mod fmu_unit;
pub mod names;
pub mod output_dir;
mod results;
pub mod spec;
mod system;
mod table;
#[cfg(feature = "test-units")]
pub mod test_units;
mod unit;
pub mod units;

pub use error::{LoadError, RunError, UnitFailure};
pub use fmu_unit::{FmuUnit, interface_of};
pub use results::{
    BondSummary, CsvRows, RowSink, RunResult, RunStatus, Table, UnitEnergy, UnitStats,
    write_units_csv,
};
pub use spec::{Algorithm, Interpolation, Isolation, SystemSpec};
pub use system::{FmuLoader, Isolator, RunOptions, System, UnitLoader, install_isolator};
pub use table::{ColumnKind, MAX_TABLE_BYTES, TableError, TableUnit};
pub use unit::{
    Causality, FailureKind, Unit, UnitError, UnitInterface, Value, VarType, VariableInfo,
};
