//! A safe in-process host for the glue's entry points, generic over the model: every
//! `unsafe` call of the tests is in here, with live locals as arguments. Tests that pass
//! null or bad pointers on purpose call `glue` themselves.
#![allow(dead_code)]
// Each test binary uses a different part of the host.
// The in-process host calls the C entry points (`unsafe`, denied workspace-wide).
#![allow(unsafe_code)]

use std::ffi::{CStr, CString, c_int};
use std::ptr::{null, null_mut};

use fmu_export::fmi2_sys::*;
use fmu_export::{FmuModel, glue};

pub const OK: fmi2Status = fmi2Status::fmi2OK;
pub const ERR: fmi2Status = fmi2Status::fmi2Error;
pub const DISCARD: fmi2Status = fmi2Status::fmi2Discard;
pub const FATAL: fmi2Status = fmi2Status::fmi2Fatal;

/// Callbacks without a logger (the glue tolerates a null logger; messages are checked by
/// the C host test, which can define a variadic logger).
pub fn callbacks() -> Box<fmi2CallbackFunctions> {
    Box::new(fmi2CallbackFunctions {
        logger: None,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: null_mut(),
    })
}

/// One instance of `M`, freed on drop.
pub struct Host<M: FmuModel> {
    pub c: fmi2Component,
    _callbacks: Box<fmi2CallbackFunctions>,
    _model: std::marker::PhantomData<M>,
}

/// `glue::instantiate` with the given type code (the host's C int) and GUID.
pub fn instantiate<M: FmuModel>(
    name: &str,
    fmu_type: c_int,
    guid: &str,
    callbacks: &fmi2CallbackFunctions,
) -> fmi2Component {
    let name = CString::new(name).unwrap();
    let guid = CString::new(guid).unwrap();
    // SAFETY: NUL-terminated strings and a callback struct that outlive the call; a null
    // resource location is allowed.
    unsafe {
        glue::instantiate::<M>(
            name.as_ptr(),
            fmu_type,
            guid.as_ptr(),
            null(),
            callbacks,
            0,
            0,
        )
    }
}

impl<M: FmuModel> Host<M> {
    /// An instance in state Instantiated.
    pub fn new() -> Self {
        let callbacks = callbacks();
        let c = instantiate::<M>(
            "probe",
            fmi2Type::fmi2CoSimulation as c_int,
            &fmu_export::guid_of::<M>(),
            &callbacks,
        );
        assert!(!c.is_null(), "instantiate failed");
        Host {
            c,
            _callbacks: callbacks,
            _model: std::marker::PhantomData,
        }
    }

    /// An instance in state Instantiated with a `file://` resource location and `guid`.
    pub fn with_resources(uri: &str, guid: &str) -> Self {
        let callbacks = callbacks();
        let (name, guid, uri) = (
            CString::new("probe").unwrap(),
            CString::new(guid).unwrap(),
            CString::new(uri).unwrap(),
        );
        // SAFETY: NUL-terminated strings and a callback struct that outlive the call.
        let c = unsafe {
            glue::instantiate::<M>(
                name.as_ptr(),
                fmi2Type::fmi2CoSimulation as c_int,
                guid.as_ptr(),
                uri.as_ptr(),
                &*callbacks,
                0,
                0,
            )
        };
        assert!(!c.is_null(), "instantiate failed");
        Host {
            c,
            _callbacks: callbacks,
            _model: std::marker::PhantomData,
        }
    }

    /// An instance after setup (start 0, no stop time), enter and exit initialization.
    pub fn initialized() -> Self {
        let h = Self::new();
        assert_eq!(h.setup(0.0, None), OK);
        assert_eq!(h.enter(), OK);
        assert_eq!(h.exit(), OK);
        h
    }

    pub fn setup(&self, start: f64, stop: Option<f64>) -> fmi2Status {
        let (defined, stop) = match stop {
            Some(t) => (fmi2True, t),
            None => (fmi2False, 0.0),
        };
        // SAFETY: `self.c` is a live instance of `M` (freed only on drop).
        unsafe { glue::setup_experiment::<M>(self.c, 0, 0.0, start, defined, stop) }
    }
    pub fn enter(&self) -> fmi2Status {
        // SAFETY: `self.c` is a live instance of `M`.
        unsafe { glue::enter_initialization_mode::<M>(self.c) }
    }
    pub fn exit(&self) -> fmi2Status {
        // SAFETY: `self.c` is a live instance of `M`.
        unsafe { glue::exit_initialization_mode::<M>(self.c) }
    }
    pub fn terminate(&self) -> fmi2Status {
        // SAFETY: `self.c` is a live instance of `M`.
        unsafe { glue::terminate::<M>(self.c) }
    }
    pub fn reset(&self) -> fmi2Status {
        // SAFETY: `self.c` is a live instance of `M`.
        unsafe { glue::reset::<M>(self.c) }
    }
    pub fn step(&self, t: f64, h: f64) -> fmi2Status {
        // SAFETY: `self.c` is a live instance of `M`.
        unsafe { glue::do_step::<M>(self.c, t, h, fmi2True) }
    }

    pub fn set(&self, vr: u32, x: f64) -> fmi2Status {
        // SAFETY: a live instance; `vr` and `x` are one-element locals.
        unsafe { glue::set_real::<M>(self.c, &vr, 1, &x) }
    }
    /// fmi2GetReal of one value: (status, value).
    pub fn try_get(&self, vr: u32) -> (fmi2Status, f64) {
        let mut x = f64::NAN;
        // SAFETY: a live instance; `vr` and `x` are one-element locals.
        let status = unsafe { glue::get_real::<M>(self.c, &vr, 1, &mut x) };
        (status, x)
    }
    /// fmi2GetReal of one value, which must succeed.
    pub fn get(&self, vr: u32) -> f64 {
        let (status, x) = self.try_get(vr);
        assert_eq!(status, OK, "fmi2GetReal({vr})");
        x
    }
    pub fn set_integer(&self, vr: u32, x: i32) -> fmi2Status {
        // SAFETY: a live instance; one-element locals.
        unsafe { glue::set_integer::<M>(self.c, &vr, 1, &x) }
    }
    pub fn get_integer(&self, vr: u32) -> (fmi2Status, i32) {
        let mut x = 0;
        // SAFETY: a live instance; one-element locals.
        let status = unsafe { glue::get_integer::<M>(self.c, &vr, 1, &mut x) };
        (status, x)
    }
    pub fn set_boolean(&self, vr: u32, x: fmi2Boolean) -> fmi2Status {
        // SAFETY: a live instance; one-element locals.
        unsafe { glue::set_boolean::<M>(self.c, &vr, 1, &x) }
    }
    pub fn get_boolean(&self, vr: u32) -> (fmi2Status, fmi2Boolean) {
        let mut x = -1;
        // SAFETY: a live instance; one-element locals.
        let status = unsafe { glue::get_boolean::<M>(self.c, &vr, 1, &mut x) };
        (status, x)
    }
    pub fn set_string(&self, vr: u32, text: &str) -> fmi2Status {
        let text = CString::new(text).unwrap();
        let p = text.as_ptr();
        // SAFETY: a live instance; one-element locals, the string outlives the call.
        unsafe { glue::set_string::<M>(self.c, &vr, 1, &p) }
    }
    pub fn get_string(&self, vr: u32) -> (fmi2Status, String) {
        let mut p: fmi2String = null();
        // SAFETY: a live instance; one-element locals.
        let status = unsafe { glue::get_string::<M>(self.c, &vr, 1, &mut p) };
        let text = if p.is_null() {
            String::new()
        } else {
            // SAFETY: the glue returned a NUL-terminated string valid until the next call
            // on this instance; it is copied at once.
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        };
        (status, text)
    }

    /// fmi2GetRealStatus(fmi2LastSuccessfulTime).
    pub fn last_successful_time(&self) -> (fmi2Status, f64) {
        let mut t = f64::NAN;
        let kind = fmi2StatusKind::fmi2LastSuccessfulTime as c_int;
        // SAFETY: a live instance; `t` is a local.
        let status = unsafe { glue::get_real_status::<M>(self.c, kind, &mut t) };
        (status, t)
    }

    /// fmi2GetFMUstate into a new state.
    pub fn get_state(&self) -> (fmi2Status, fmi2FMUstate) {
        let mut s: fmi2FMUstate = null_mut();
        // SAFETY: a live instance; `s` is a local.
        let status = unsafe { glue::get_fmu_state::<M>(self.c, &mut s) };
        (status, s)
    }
    pub fn set_state(&self, s: fmi2FMUstate) -> fmi2Status {
        // SAFETY: a live instance; the state handle is only compared by the glue.
        unsafe { glue::set_fmu_state::<M>(self.c, s) }
    }
    pub fn free_state(&self, s: &mut fmi2FMUstate) -> fmi2Status {
        // SAFETY: a live instance; `s` is the caller's local.
        unsafe { glue::free_fmu_state::<M>(self.c, s) }
    }
    /// Size query then serialization of `s`, which must both succeed.
    pub fn serialize(&self, s: fmi2FMUstate) -> Vec<u8> {
        let mut size = 0;
        // SAFETY: a live instance; `size` is a local.
        let status = unsafe { glue::serialized_fmu_state_size::<M>(self.c, s, &mut size) };
        assert_eq!(status, OK, "fmi2SerializedFMUstateSize");
        let mut buf = vec![0u8; size];
        // SAFETY: a live instance; `buf` has `size` writable bytes.
        let status =
            unsafe { glue::serialize_fmu_state::<M>(self.c, s, buf.as_mut_ptr().cast(), size) };
        assert_eq!(status, OK, "fmi2SerializeFMUstate");
        buf
    }
    /// fmi2DeSerializeFMUstate of `bytes` into a new state.
    pub fn deserialize(&self, bytes: &[u8]) -> (fmi2Status, fmi2FMUstate) {
        let mut s: fmi2FMUstate = null_mut();
        // SAFETY: a live instance; `bytes` is a live slice of the given length, `s` a local.
        let status = unsafe {
            glue::deserialize_fmu_state::<M>(self.c, bytes.as_ptr().cast(), bytes.len(), &mut s)
        };
        (status, s)
    }
}

impl<M: FmuModel> Drop for Host<M> {
    fn drop(&mut self) {
        // SAFETY: `self.c` came from instantiate and is freed once, here.
        unsafe { glue::free_instance::<M>(self.c) };
    }
}
