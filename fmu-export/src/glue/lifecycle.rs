//! Lifecycle entry points: fmi2Instantiate, fmi2FreeInstance, fmi2SetDebugLogging,
//! fmi2SetupExperiment, fmi2Enter/ExitInitializationMode, fmi2Terminate, fmi2Reset.

use std::ffi::{CString, c_int};
use std::panic::{AssertUnwindSafe, catch_unwind};

use fmi2_sys::*;

use crate::describe::{base_type_index, declarations, guid_of, value_references};
use crate::model::{Accessor, FmuModel, INTERNAL_STEP, InstanceContext, Role};

use super::cosim::Clock;
use super::instance::{Instance, c_slice, c_str, guard, log_without_instance};
use super::resources::{BAKED_PARAMETERS_FILE, read_baked, resource_dir_from_uri};
use super::state::{Call, State};

/// `fmi2Instantiate`.
///
/// # Safety
/// Each string argument is null or NUL-terminated and valid for the call; `functions` is
/// null or points to the host's callback struct, whose logger stays callable until
/// fmi2FreeInstance (FMI 2.0 section 2.1.5).
pub unsafe fn instantiate<M: FmuModel>(
    instance_name: fmi2String,
    fmu_type: c_int,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    // SAFETY: `functions` is null or a valid callback struct (this function's contract);
    // it is only read.
    let functions = unsafe { functions.as_ref() };
    // SAFETY: each string is null or NUL-terminated and valid for this call (contract);
    // the `&str`s are used only inside it (the name and URI are copied).
    let (name, guid, resource_location) =
        unsafe { (c_str(instance_name), c_str(guid), c_str(resource_location)) };
    let result = catch_unwind(|| {
        let name_c = CString::new(name.unwrap_or("?")).unwrap_or_default();
        let fail = |message: String| {
            // SAFETY: `functions` is the host's callback struct of this call (contract).
            unsafe {
                log_without_instance(functions, &name_c, &format!("fmi2Instantiate: {message}"))
            };
            std::ptr::null_mut()
        };
        let Some(name) = name.filter(|n| !n.is_empty()) else {
            return fail("instanceName must be a non-empty string".into());
        };
        let Some(f) = functions else {
            return std::ptr::null_mut();
        };
        match fmi2Type::from_raw(fmu_type) {
            Some(fmi2Type::fmi2CoSimulation) => {}
            Some(other) => {
                return fail(format!(
                    "fmuType is {other:?}; this FMU supports only fmi2CoSimulation"
                ));
            }
            None => {
                return fail(format!(
                    "fmuType {fmu_type} is not an fmi2Type (0 = fmi2ModelExchange, 1 = fmi2CoSimulation)"
                ));
            }
        }
        let resource_dir = resource_location.and_then(resource_dir_from_uri);
        let vars = declarations::<M>();
        let (baked_guid, baked) = match &resource_dir {
            Some(dir) => match read_baked(&dir.join(BAKED_PARAMETERS_FILE), &vars) {
                Ok(b) => b,
                Err(e) => return fail(e),
            },
            None => (None, Vec::new()),
        };
        let expected_guid = baked_guid.unwrap_or_else(guid_of::<M>);
        match guid {
            Some(g) if g == expected_guid => {}
            // A regenerated or table FMU names its GUID in its resources: without their
            // location the GUID cannot be checked, and the missing location is the fault.
            Some(g) if resource_dir.is_none() => {
                return fail(format!(
                    "the resource location is missing (fmuResourceLocation is {}): GUID {g} is not this binary's own ({expected_guid}), and a regenerated or table FMU names its GUID and baked values in resources/{BAKED_PARAMETERS_FILE}, which cannot be read without it; pass the file:// URI of the extracted FMU's resources folder (FMI 2.0 section 2.1.5)",
                    match resource_location {
                        None => "null".to_string(),
                        Some(uri) => format!("'{uri}', not a file:// URI"),
                    }
                ));
            }
            other => {
                return fail(format!(
                    "GUID mismatch: expected {expected_guid}, got {}",
                    other.unwrap_or("null")
                ));
            }
        }
        let context = InstanceContext {
            instance_name: name.to_string(),
            resource_dir,
        };
        let model = match M::instantiate(&context) {
            Ok(m) => m,
            Err(e) => return fail(e.message().to_string()),
        };
        let vrs = value_references(&vars);
        let mut by_vr: [Vec<usize>; 4] = Default::default();
        for (i, (v, vr)) in vars.iter().zip(&vrs).enumerate() {
            let list = &mut by_vr[base_type_index(&v.accessor)];
            debug_assert_eq!(list.len(), *vr as usize);
            list.push(i);
        }
        let internal_step = vars.iter().position(|v| {
            v.name == INTERNAL_STEP
                && matches!(v.role, Role::Parameter | Role::TunableParameter)
                && matches!(v.accessor, Accessor::Real(..))
        });
        let real_outputs = (0..vars.len())
            .filter(|&i| {
                vars[i].role == Role::Output && matches!(vars[i].accessor, Accessor::Real(..))
            })
            .collect();
        let mut instance = Box::new(Instance {
            instance_name: name_c.clone(),
            logger: f.logger,
            environment: f.componentEnvironment,
            logging_on: logging_on != fmi2False,
            categories: [true; 6],
            state: State::Instantiated,
            model,
            context,
            baked,
            vars,
            by_vr,
            guid: expected_guid,
            clock: Clock::at(0.0),
            start_time: 0.0,
            stop_time: None,
            internal_step,
            snapshots: Vec::new(),
            strings: Vec::new(),
            real_outputs,
            outputs_stale: true,
        });
        instance.apply_baked();
        instance.log(
            fmi2Status::fmi2OK,
            "logEvents",
            &format!("fmi2Instantiate: {} ({})", name, M::INFO.model_name),
        );
        Box::into_raw(instance) as fmi2Component
    });
    result.unwrap_or(std::ptr::null_mut())
}

/// `fmi2FreeInstance` (its FMU states are freed with it).
///
/// # Safety
/// `c` is null or a component returned by [`instantiate`] for the same `M`, not yet
/// freed and not in use by another call; the host does not use it afterwards.
pub unsafe fn free_instance<M: FmuModel>(c: fmi2Component) {
    if c.is_null() {
        return;
    }
    // SAFETY: a non-null `c` came from `Box::into_raw` in `instantiate::<M>` and is
    // freed exactly once, here (contract).
    let instance = unsafe { Box::from_raw(c.cast::<Instance<M>>()) };
    let _ = catch_unwind(AssertUnwindSafe(move || drop(instance)));
}

/// `fmi2SetDebugLogging`.
///
/// # Safety
/// `c` as for [`free_instance`] (null allowed); a non-null `categories` points to `n`
/// strings, each null or NUL-terminated, valid for the call.
pub unsafe fn set_debug_logging<M: FmuModel>(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    // SAFETY: `c` is null or a live, unaliased component of `M` (contract).
    let instance = unsafe { Instance::<M>::from_component(c) };
    // SAFETY: a non-null `categories` has `n` entries valid for this call (contract).
    let list = unsafe { c_slice(categories, n) };
    guard(
        instance,
        Call::SetDebugLogging,
        "fmi2SetDebugLogging",
        |inst| {
            let Ok(list) = list else {
                return inst.fail(
                    fmi2Status::fmi2Error,
                    "fmi2SetDebugLogging: categories is null but nCategories > 0",
                );
            };
            inst.logging_on = logging_on != fmi2False;
            if list.is_empty() {
                inst.categories = [true; 6];
                return fmi2Status::fmi2OK;
            }
            let mut enabled = [false; 6];
            for &p in list {
                // SAFETY: each entry is null or a C string valid for this call (contract).
                let name = unsafe { c_str(p) };
                match name.and_then(|n| {
                    crate::describe::LOG_CATEGORIES
                        .iter()
                        .position(|(c, _)| *c == n)
                }) {
                    Some(i) => enabled[i] = true,
                    None => {
                        let m = format!(
                            "fmi2SetDebugLogging: unknown log category {:?}",
                            name.unwrap_or("null")
                        );
                        return inst.fail(fmi2Status::fmi2Error, &m);
                    }
                }
            }
            inst.categories = enabled;
            fmi2Status::fmi2OK
        },
    )
}

/// `fmi2SetupExperiment`. A non-finite start time, a defined stop time that is not
/// finite or before the start, and a defined tolerance that is not finite and >= 0 are
/// fmi2Error.
///
/// # Safety
/// `c` as for [`free_instance`] (null allowed).
pub unsafe fn setup_experiment<M: FmuModel>(
    c: fmi2Component,
    tolerance_defined: fmi2Boolean,
    tolerance: fmi2Real,
    start_time: fmi2Real,
    stop_time_defined: fmi2Boolean,
    stop_time: fmi2Real,
) -> fmi2Status {
    // SAFETY: `c` is null or a live, unaliased component of `M` (contract).
    let instance = unsafe { Instance::<M>::from_component(c) };
    guard(
        instance,
        Call::SetupExperiment,
        "fmi2SetupExperiment",
        |inst| {
            if !start_time.is_finite() {
                return inst.fail(
                    fmi2Status::fmi2Error,
                    &format!("fmi2SetupExperiment: startTime {start_time} is not finite"),
                );
            }
            if tolerance_defined != fmi2False && !(tolerance >= 0.0 && tolerance.is_finite()) {
                let m = format!(
                    "fmi2SetupExperiment: tolerance {tolerance} is not a finite number >= 0"
                );
                return inst.fail(fmi2Status::fmi2Error, &m);
            }
            let stop = (stop_time_defined != fmi2False).then_some(stop_time);
            if let Some(stop) = stop
                && !(stop >= start_time && stop.is_finite())
            {
                let m = format!(
                    "fmi2SetupExperiment: stopTime {stop:e} must be finite and not before startTime {start_time:e}"
                );
                return inst.fail(fmi2Status::fmi2Error, &m);
            }
            inst.start_time = start_time;
            inst.stop_time = stop;
            inst.clock = Clock::at(start_time);
            fmi2Status::fmi2OK
        },
    )
}

/// `fmi2EnterInitializationMode`.
///
/// # Safety
/// `c` as for [`free_instance`] (null allowed).
pub unsafe fn enter_initialization_mode<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` is null or a live, unaliased component of `M` (contract).
    let instance = unsafe { Instance::<M>::from_component(c) };
    guard(
        instance,
        Call::EnterInitializationMode,
        "fmi2EnterInitializationMode",
        |inst| {
            inst.state = State::InitializationMode;
            inst.outputs_stale = true;
            fmi2Status::fmi2OK
        },
    )
}

/// `fmi2ExitInitializationMode`.
///
/// # Safety
/// `c` as for [`free_instance`] (null allowed).
pub unsafe fn exit_initialization_mode<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` is null or a live, unaliased component of `M` (contract).
    let instance = unsafe { Instance::<M>::from_component(c) };
    guard(
        instance,
        Call::ExitInitializationMode,
        "fmi2ExitInitializationMode",
        |inst| {
            let start = inst.start_time;
            match inst.model.exit_initialization(start) {
                Ok(()) => {
                    inst.state = State::StepComplete;
                    fmi2Status::fmi2OK
                }
                Err(e) => inst.model_error("fmi2ExitInitializationMode", e),
            }
        },
    )
}

/// `fmi2Terminate`.
///
/// # Safety
/// `c` as for [`free_instance`] (null allowed).
pub unsafe fn terminate<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` is null or a live, unaliased component of `M` (contract).
    let instance = unsafe { Instance::<M>::from_component(c) };
    guard(instance, Call::Terminate, "fmi2Terminate", |inst| {
        inst.state = State::Terminated;
        fmi2Status::fmi2OK
    })
}

/// `fmi2Reset`.
///
/// # Safety
/// `c` as for [`free_instance`] (null allowed).
pub unsafe fn reset<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` is null or a live, unaliased component of `M` (contract).
    let instance = unsafe { Instance::<M>::from_component(c) };
    guard(
        instance,
        Call::Reset,
        "fmi2Reset",
        |inst| match M::instantiate(&inst.context) {
            Ok(model) => {
                inst.model = model;
                inst.apply_baked();
                inst.state = State::Instantiated;
                inst.clock = Clock::at(0.0);
                inst.start_time = 0.0;
                inst.stop_time = None;
                fmi2Status::fmi2OK
            }
            Err(e) => inst.model_error("fmi2Reset", e),
        },
    )
}
