//! Safe loader for any FMI 2.0 Co-Simulation FMU: extract (with zip-slip, symlink and
//! size checks), parse and validate the description, load the platform binary, resolve
//! every symbol, and drive instances through a typed API whose errors carry the FMU's
//! own log messages.
//!
//! CONTRACT (signatures other crates build on; bodies being written).

use std::path::Path;
use std::sync::Arc;

use model_description::ModelDescription;

/// Why an FMU could not be opened or driven.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// Placeholder until the loader lands.
    #[error("{0}")]
    Other(String),
    /// An FMI call returned Discard, Error or Fatal.
    #[error("{function} returned {status:?} for instance '{instance}'{}", format_log(.log))]
    Call {
        /// The FMI function, e.g. `fmi2DoStep`.
        function: &'static str,
        /// Status returned.
        status: fmi2_sys::fmi2Status,
        /// Instance name.
        instance: String,
        /// The FMU's last log messages (category: message).
        log: Vec<String>,
    },
}

fn format_log(log: &[String]) -> String {
    if log.is_empty() { String::new() } else { format!(": {}", log.join("; ")) }
}

/// An opened FMU (extracted, parsed, library loaded). Cheap to clone; instances keep it alive.
#[derive(Clone)]
pub struct Fmu {
    inner: Arc<()>,
}

impl Fmu {
    /// Opens an `.fmu` file (or an already extracted directory).
    pub fn open(path: &Path) -> Result<Fmu, ImportError> {
        let _ = path;
        todo!()
    }
    /// The parsed model description.
    pub fn description(&self) -> &ModelDescription {
        todo!()
    }
    /// Value reference of a variable by name.
    pub fn value_reference(&self, name: &str) -> Option<u32> {
        let _ = name;
        todo!()
    }
    /// Instantiates a co-simulation slave.
    pub fn instantiate(&self, instance_name: &str, logging_on: bool) -> Result<Instance, ImportError> {
        let _ = (instance_name, logging_on, &self.inner);
        todo!()
    }
}

/// A saved FMU state (freed on drop).
pub struct FmuState {
    _p: (),
}

/// One co-simulation instance; `Drop` frees it.
pub struct Instance {
    _p: (),
}

impl Instance {
    /// `fmi2SetupExperiment`.
    pub fn setup_experiment(&mut self, tolerance: Option<f64>, start_time: f64, stop_time: Option<f64>) -> Result<(), ImportError> {
        let _ = (tolerance, start_time, stop_time);
        todo!()
    }
    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&mut self) -> Result<(), ImportError> {
        todo!()
    }
    /// `fmi2ExitInitializationMode`.
    pub fn exit_initialization_mode(&mut self) -> Result<(), ImportError> {
        todo!()
    }
    /// `fmi2SetReal`.
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), ImportError> {
        let _ = (vrs, values);
        todo!()
    }
    /// `fmi2GetReal` into `out` (same length as `vrs`).
    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<(), ImportError> {
        let _ = (vrs, out);
        todo!()
    }
    /// `fmi2SetInteger`.
    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), ImportError> {
        let _ = (vrs, values);
        todo!()
    }
    /// `fmi2GetInteger`.
    pub fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> Result<(), ImportError> {
        let _ = (vrs, out);
        todo!()
    }
    /// `fmi2SetBoolean`.
    pub fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<(), ImportError> {
        let _ = (vrs, values);
        todo!()
    }
    /// `fmi2GetBoolean`.
    pub fn get_boolean(&mut self, vrs: &[u32], out: &mut [bool]) -> Result<(), ImportError> {
        let _ = (vrs, out);
        todo!()
    }
    /// `fmi2SetString`.
    pub fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> Result<(), ImportError> {
        let _ = (vrs, values);
        todo!()
    }
    /// `fmi2GetString`.
    pub fn get_string(&mut self, vrs: &[u32]) -> Result<Vec<String>, ImportError> {
        let _ = vrs;
        todo!()
    }
    /// `fmi2DoStep`.
    pub fn do_step(&mut self, current_time: f64, step: f64, no_set_prior: bool) -> Result<(), ImportError> {
        let _ = (current_time, step, no_set_prior);
        todo!()
    }
    /// `fmi2GetFMUstate`.
    pub fn get_state(&mut self) -> Result<FmuState, ImportError> {
        todo!()
    }
    /// `fmi2SetFMUstate`.
    pub fn set_state(&mut self, state: &FmuState) -> Result<(), ImportError> {
        let _ = state;
        todo!()
    }
    /// `fmi2SerializedFMUstateSize` + `fmi2SerializeFMUstate`.
    pub fn serialize_state(&mut self, state: &FmuState) -> Result<Vec<u8>, ImportError> {
        let _ = state;
        todo!()
    }
    /// `fmi2DeSerializeFMUstate`.
    pub fn deserialize_state(&mut self, bytes: &[u8]) -> Result<FmuState, ImportError> {
        let _ = bytes;
        todo!()
    }
    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> Result<(), ImportError> {
        todo!()
    }
    /// `fmi2Reset`.
    pub fn reset(&mut self) -> Result<(), ImportError> {
        todo!()
    }
    /// The log messages received so far (category: message), oldest first, bounded.
    pub fn log_messages(&self) -> Vec<String> {
        todo!()
    }
}
