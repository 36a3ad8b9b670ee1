//! One FMU instance (its address is the `fmi2Component`), its logging and error
//! mapping, and the guard every entry point runs through: null check, state check,
//! `catch_unwind`. Also the helpers that turn C arguments into Rust references; they
//! are the only places that dereference a host pointer, each call with its own
//! `SAFETY:` comment at the entry point that knows the argument's contract.

use std::ffi::{CStr, CString};
use std::panic::{AssertUnwindSafe, catch_unwind};

use fmi2_sys::*;

use crate::model::{FmuModel, InstanceContext, ModelError, Role, Variable};

use super::cosim::Clock;
use super::fmu_state::Snapshot;
use super::resources::BakedValue;
use super::state::{Call, State};

/// One FMU instance. Its address is the `fmi2Component`.
pub struct Instance<M: FmuModel> {
    pub(super) instance_name: CString,
    pub(super) logger: fmi2CallbackLogger,
    pub(super) environment: fmi2ComponentEnvironment,
    pub(super) logging_on: bool,
    pub(super) categories: [bool; 6],
    pub(super) state: State,
    pub(super) model: M,
    pub(super) context: InstanceContext,
    pub(super) baked: Vec<(usize, BakedValue)>,
    pub(super) vars: Vec<Variable<M>>,
    /// Index into `vars` of each value reference, per base type.
    pub(super) by_vr: [Vec<usize>; 4],
    /// The GUID this instance was instantiated with (its description's, or a regenerated
    /// FMU's from the baked-parameter file): serialized states carry and check it.
    pub(super) guid: String,
    pub(super) clock: Clock,
    pub(super) start_time: f64,
    /// The stop time of fmi2SetupExperiment, if defined: no step may end after it.
    pub(super) stop_time: Option<f64>,
    /// Index into `vars` of the model's `internal_step` parameter, if it declares one
    /// (bounds the internal steps one fmi2DoStep may take).
    pub(super) internal_step: Option<usize>,
    /// FMU states handed out and not yet freed. The `fmi2FMUstate` handle is the address
    /// of the boxed snapshot; it is only compared with these, never dereferenced, so a
    /// foreign or freed pointer is refused, not followed.
    pub(super) snapshots: Vec<Box<Snapshot<M>>>,
    /// Strings returned by fmi2GetString, valid until the next call.
    pub(super) strings: Vec<CString>,
    /// Real outputs, checked finite after every step (no NaN ever reaches a host).
    pub(super) real_outputs: Vec<usize>,
    /// A value was set, a state restored or Initialization Mode entered since the model
    /// last computed its calculated outputs: the next fmi2Get* in Initialization Mode
    /// calls [`FmuModel::update_initialization_outputs`] first.
    pub(super) outputs_stale: bool,
}

impl<M: FmuModel> Instance<M> {
    pub(super) fn log(&self, status: fmi2Status, category: &str, message: &str) {
        let category_index = crate::describe::LOG_CATEGORIES
            .iter()
            .position(|(n, _)| *n == category);
        let always = matches!(
            status,
            fmi2Status::fmi2Error | fmi2Status::fmi2Fatal | fmi2Status::fmi2Warning
        );
        let enabled = self.logging_on
            && category_index.is_some_and(|i| self.categories[i] || self.categories[5]);
        if !(always || enabled) {
            return;
        }
        let category = CString::new(category).unwrap_or_default();
        // SAFETY: `self.logger` was copied from the host's callback struct at
        // fmi2Instantiate; the host keeps it callable until fmi2FreeInstance (FMI 2.0
        // section 2.1.5), and `self` exists only until then.
        unsafe {
            call_logger(
                self.logger,
                self.environment,
                &self.instance_name,
                status,
                &category,
                message,
            )
        };
    }

    pub(super) fn fail(&mut self, status: fmi2Status, message: &str) -> fmi2Status {
        let category = match status {
            fmi2Status::fmi2Warning => "logStatusWarning",
            fmi2Status::fmi2Discard => "logStatusDiscard",
            fmi2Status::fmi2Fatal => "logStatusFatal",
            _ => "logStatusError",
        };
        self.log(status, category, message);
        status
    }

    pub(super) fn check_state(&mut self, call: Call, function: &str) -> Result<(), fmi2Status> {
        if call.allowed() & (self.state as u16) != 0 {
            return Ok(());
        }
        let message = format!(
            "{function} is not allowed in state {:?}; expected state {}",
            self.state,
            call.expected_states()
        );
        Err(self.fail(fmi2Status::fmi2Error, &message))
    }

    pub(super) fn model_error(&mut self, function: &str, error: ModelError) -> fmi2Status {
        match error {
            ModelError::Discard(m) => {
                self.fail(fmi2Status::fmi2Discard, &format!("{function}: {m}"))
            }
            ModelError::Error(m) => {
                self.state = State::Error;
                self.fail(fmi2Status::fmi2Error, &format!("{function}: {m}"))
            }
        }
    }

    pub(super) fn variable_index(
        &mut self,
        base: usize,
        vr: fmi2ValueReference,
        function: &str,
    ) -> Result<usize, fmi2Status> {
        match self.by_vr[base].get(vr as usize) {
            Some(&i) => Ok(i),
            None => {
                let n = self.by_vr[base].len();
                let kind = ["Real", "Integer", "Boolean", "String"][base];
                let range = if n == 0 {
                    "none".to_string()
                } else {
                    format!("0..={}", n - 1)
                };
                Err(self.fail(
                    fmi2Status::fmi2Error,
                    &format!("{function}: unknown value reference {vr} (this model's {kind} value references: {range})"),
                ))
            }
        }
    }

    /// Whether variable `i` may be set now, by its role and the state.
    pub(super) fn check_settable(&mut self, i: usize, function: &str) -> Result<(), fmi2Status> {
        let v = &self.vars[i];
        let problem = match (v.role, self.state) {
            (Role::Output | Role::Local, _) => Some(format!(
                "{} is {:?}; only inputs and parameters can be set",
                v.name, v.role
            )),
            (Role::Parameter, State::StepComplete) => Some(format!(
                "{} is a fixed parameter; it can be set only before fmi2ExitInitializationMode",
                v.name
            )),
            _ => None,
        };
        match problem {
            Some(p) => Err(self.fail(fmi2Status::fmi2Error, &format!("{function}: {p}"))),
            None => Ok(()),
        }
    }
}

pub(super) fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic payload".to_string()
    }
}

impl<M: FmuModel> Instance<M> {
    /// The instance behind a component pointer; `None` for null.
    ///
    /// # Safety
    /// `c` must be null or a component returned by `instantiate::<M>` and not yet freed,
    /// and no other reference to that instance may be live. The host guarantees the
    /// latter: FMI 2.0 section 2.1.5 forbids calling one instance from two threads at once,
    /// and no entry point calls another.
    pub(super) unsafe fn from_component<'a>(c: fmi2Component) -> Option<&'a mut Instance<M>> {
        // SAFETY: by this function's contract `c` is null or points to a live
        // `Instance<M>` leaked by `Box::into_raw` in `instantiate`, with no other
        // reference to it; `as_mut` turns null into `None`.
        unsafe { c.cast::<Instance<M>>().as_mut() }
    }
}

/// Runs an entry point body on an instance: null check (fmi2Error), a Fatal instance
/// stays Fatal, state check against the call's allowed mask, and the body under
/// `catch_unwind` (a panic is logged, the instance becomes Fatal).
pub(super) fn guard<M: FmuModel>(
    instance: Option<&mut Instance<M>>,
    call: Call,
    function: &str,
    body: impl FnOnce(&mut Instance<M>) -> fmi2Status,
) -> fmi2Status {
    let Some(instance) = instance else {
        return fmi2Status::fmi2Error;
    };
    if instance.state == State::Fatal {
        return fmi2Status::fmi2Fatal;
    }
    if let Err(status) = instance.check_state(call, function) {
        return status;
    }
    // AssertUnwindSafe: after a panic the instance is marked Fatal and only freed.
    match catch_unwind(AssertUnwindSafe(|| body(&mut *instance))) {
        Ok(status) => status,
        Err(payload) => {
            instance.state = State::Fatal;
            let message = format!("{function} panicked: {}", panic_message(&*payload));
            instance.fail(fmi2Status::fmi2Fatal, &message)
        }
    }
}

/// Reads a C string argument, `None` if null or not UTF-8.
///
/// # Safety
/// `s` must be null or point to a NUL-terminated string that stays valid and unchanged
/// for `'a`.
pub(super) unsafe fn c_str<'a>(s: fmi2String) -> Option<&'a str> {
    if s.is_null() {
        return None;
    }
    // SAFETY: non-null, and NUL-terminated and valid for 'a by this function's contract.
    unsafe { CStr::from_ptr(s) }.to_str().ok()
}

/// Builds a slice from a C array argument; `Err` for a null pointer with `n > 0`.
///
/// # Safety
/// A non-null `p` must point to `n` initialized elements, valid and not written by
/// anyone else for `'a`.
pub(super) unsafe fn c_slice<'a, T>(p: *const T, n: usize) -> Result<&'a [T], ()> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(());
    }
    // SAFETY: non-null, and `n` valid elements for 'a by this function's contract.
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

/// Mutable variant of [`c_slice`], for output arrays.
///
/// # Safety
/// A non-null `p` must point to `n` writable elements (initialized: they are plain C
/// numbers or pointers), not accessed by anyone else for `'a`.
pub(super) unsafe fn c_slice_mut<'a, T>(p: *mut T, n: usize) -> Result<&'a mut [T], ()> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(());
    }
    // SAFETY: non-null, and `n` writable elements for 'a by this function's contract.
    Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

/// One output argument (`*mut T`), `None` if null.
///
/// # Safety
/// A non-null `p` must point to a writable, initialized `T` not accessed by anyone else
/// for `'a`.
pub(super) unsafe fn c_out<'a, T>(p: *mut T) -> Option<&'a mut T> {
    // SAFETY: null becomes None; otherwise valid and unaliased by this function's contract.
    unsafe { p.as_mut() }
}

/// Logs through the host's logger before an instance exists (instantiate failures).
///
/// # Safety
/// `functions` must be `None` or the host's callback struct of the current
/// fmi2Instantiate call (its logger null or callable).
pub(super) unsafe fn log_without_instance(
    functions: Option<&fmi2CallbackFunctions>,
    name: &CStr,
    message: &str,
) {
    let Some(f) = functions else {
        return;
    };
    // SAFETY: the logger of the host's callback struct, per this function's contract.
    unsafe {
        call_logger(
            f.logger,
            f.componentEnvironment,
            name,
            fmi2Status::fmi2Error,
            c"logStatusError",
            message,
        )
    };
}

/// Calls the host's logger (if any) with the format `"%s"` and `message` (a NUL in the
/// message is replaced by a space).
///
/// # Safety
/// `logger` must be null or a callable logger the host passed in its
/// `fmi2CallbackFunctions` (FMI 2.0 section 2.1.5).
unsafe fn call_logger(
    logger: fmi2CallbackLogger,
    environment: fmi2ComponentEnvironment,
    instance_name: &CStr,
    status: fmi2Status,
    category: &CStr,
    message: &str,
) {
    let Some(logger) = logger else {
        return;
    };
    let message = CString::new(message.replace('\0', " ")).unwrap_or_default();
    // SAFETY: `logger` is the host's callback (this function's contract) and is
    // C-variadic (`fmi2CallbackLogger`); the format is the
    // literal "%s" with exactly one matching NUL-terminated string argument. Every
    // pointer passed lives until the call returns; `environment` is the host's own value,
    // passed back unchanged.
    unsafe {
        logger(
            environment,
            instance_name.as_ptr(),
            status,
            category.as_ptr(),
            c"%s".as_ptr(),
            message.as_ptr(),
        );
    }
}

/// `Err` naming the variable and its declared range if `value` is outside it.
pub(super) fn check_range<M>(v: &Variable<M>, value: f64) -> Result<(), String> {
    let below = v.min.is_some_and(|min| value < min);
    let above = v.max.is_some_and(|max| value > max);
    if below || above {
        let bound = |b: Option<f64>| b.map_or("unbounded".to_string(), |x| format!("{x:e}"));
        return Err(format!(
            "{} = {value:e} is outside its range [{}, {}]",
            v.name,
            bound(v.min),
            bound(v.max)
        ));
    }
    Ok(())
}
