//! Drives the C entry points in-process (no dlopen) with a probe model: the state
//! table, argument checks, panic guard, time bookkeeping and FMU-state round trips.
//! Log messages are checked through a real host (tests/c_host.rs and the workspace
//! integration tests).
// Calling the C entry points with bad pointers needs `unsafe` (denied workspace-wide).
#![allow(unsafe_code)]

use std::ffi::c_int;
use std::ptr::{null, null_mut};

use crate::common::{DISCARD, ERR, FATAL, Host, OK};
use fmu_export::fmi2_sys::*;
use fmu_export::{Declarations, FmuModel, InstanceContext, ModelError, ModelInfo, glue};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct Probe {
    u: f64,
    y: f64,
    gain: f64,
    tunable: f64,
    label: String,
    flag: bool,
    count: i32,
    panic_at: f64,
    internal_step: f64,
    order: i32,
}

impl FmuModel for Probe {
    const INFO: ModelInfo = ModelInfo {
        model_name: "Probe",
        model_identifier: "Probe",
        description: "test probe",
        author: "",
        version: "1",
        start_time: 0.0,
        stop_time: 1.0,
        step_size: 0.1,
    };
    fn declare(v: &mut Declarations<Self>) {
        v.input("u", "", |m| m.u, |m, x| m.u = x);
        v.output("y", "", |m| m.y);
        v.parameter("gain", "", |m| m.gain, |m, x| m.gain = x);
        v.tunable("tunable", "", |m| m.tunable, |m, x| m.tunable = x);
        v.parameter("panic_at", "s", |m| m.panic_at, |m, x| m.panic_at = x);
        v.string_parameter("label", |m| m.label.clone(), |m, s| m.label = s);
        v.boolean_parameter("flag", |m| m.flag, |m, b| m.flag = b);
        v.integer_output("count", |m| m.count);
        v.parameter(
            "internal_step",
            "s",
            |m| m.internal_step,
            |m, x| m.internal_step = x,
        )
        .min(1e-9);
        v.integer_parameter("order", |m| m.order, |m, x| m.order = x)
            .range(0.0, 4.0);
    }
    fn validate_state(&self) -> Result<(), ModelError> {
        if self.count < 0 {
            return Err(ModelError::Error(format!("count = {} < 0", self.count)));
        }
        Ok(())
    }
    fn instantiate(_: &InstanceContext) -> Result<Self, ModelError> {
        Ok(Probe {
            gain: 1.0,
            panic_at: f64::MAX,
            internal_step: 1e-3,
            label: "probe".into(),
            ..Probe::default()
        })
    }
    fn do_step(&mut self, time: f64, step: f64) -> Result<(), ModelError> {
        if time >= self.panic_at {
            panic!("probe asked to panic at t = {time}");
        }
        if self.u.is_sign_negative() && self.u != 0.0 {
            return Err(ModelError::Discard("u < 0".into()));
        }
        self.y += self.gain * self.u * step;
        if self.u > 1e300 {
            self.y = f64::INFINITY;
        }
        self.count += 1;
        Ok(())
    }
}

// Real value references in declaration order: u=0, y=1, gain=2, tunable=3, panic_at=4,
// internal_step=5; Boolean: flag=0.
const U: u32 = 0;
const Y: u32 = 1;
const GAIN: u32 = 2;
const TUNABLE: u32 = 3;
const PANIC_AT: u32 = 4;
const INTERNAL_STEP: u32 = 5;
const FLAG: u32 = 0;

type H = Host<Probe>;

#[test]
fn instantiate_rejects_wrong_guid_type_and_null_name() {
    let callbacks = crate::common::callbacks();
    let good = fmu_export::guid_of::<Probe>();
    let bad = "{00000000-0000-0000-0000-000000000000}";
    let cs = fmi2Type::fmi2CoSimulation as c_int;
    let inst = |name: &str, kind: c_int, guid: &str| {
        let c = crate::common::instantiate::<Probe>(name, kind, guid, &callbacks);
        // SAFETY: null or a fresh instance, freed once.
        unsafe { glue::free_instance::<Probe>(c) };
        c.is_null()
    };
    assert!(inst("x", cs, bad));
    assert!(inst("", cs, &good));
    assert!(inst("x", fmi2Type::fmi2ModelExchange as c_int, &good));
    assert!(!inst("x", cs, &good));
    let name = std::ffi::CString::new("x").unwrap();
    let guid = std::ffi::CString::new(good).unwrap();
    // SAFETY: null name and null callbacks are allowed by the contract (and refused).
    unsafe {
        let c = glue::instantiate::<Probe>(null(), cs, guid.as_ptr(), null(), &*callbacks, 0, 0);
        assert!(c.is_null());
        let c = glue::instantiate::<Probe>(name.as_ptr(), cs, guid.as_ptr(), null(), null(), 0, 0);
        assert!(c.is_null());
    }
}

/// Issue 13: `fmi2Instantiate` with `fmuType = 7` or `-1` returned a working instance
/// (FMI 2.0 section 2.1.5: fmuType is fmi2ModelExchange or fmi2CoSimulation).
#[test]
fn instantiate_with_an_fmu_type_outside_the_enum_is_refused() {
    let callbacks = crate::common::callbacks();
    let guid = fmu_export::guid_of::<Probe>();
    for kind in [7, -1, 2, c_int::MAX] {
        let c = crate::common::instantiate::<Probe>("x", kind, &guid, &callbacks);
        assert!(c.is_null(), "fmuType {kind} must be refused");
    }
}

/// Issue 13: `fmi2GetStatus(c, 4 or 99, &s)` and `fmi2GetRealStatus(c, 99, &r)` aborted the
/// process (an out-of-range C int became a Rust enum). Unknown kinds are fmi2Discard, as the
/// Reference FMUs answer (FMI 2.0 section 4.2.3).
#[test]
fn status_queries_with_a_kind_outside_the_enum_are_discarded() {
    let h = H::initialized();
    assert_eq!(h.step(0.0, 0.1), OK);
    for kind in [4, 99, -1, c_int::MIN] {
        let mut real = 0.0;
        let mut boolean = 0;
        // SAFETY: a live instance; the value pointers are live locals.
        unsafe {
            assert_eq!(
                glue::get_unavailable_status::<Probe>(h.c, "fmi2GetStatus", kind),
                DISCARD
            );
            assert_eq!(
                glue::get_real_status::<Probe>(h.c, kind, &mut real),
                DISCARD
            );
            assert_eq!(
                glue::get_boolean_status::<Probe>(h.c, kind, &mut boolean),
                DISCARD
            );
        }
    }
    assert_eq!(
        h.last_successful_time(),
        (OK, 0.1),
        "the instance still works"
    );
}

#[test]
fn illegal_call_sequences_return_errors() {
    let h = H::new();
    // doStep before initialization
    assert_eq!(h.step(0.0, 0.1), ERR);
    // exit before enter
    assert_eq!(h.exit(), ERR);
    // getReal before initialization mode
    assert_eq!(h.try_get(Y).0, ERR);
    assert_eq!(h.terminate(), ERR);
    assert_eq!(h.enter(), OK);
    assert_eq!(h.setup(0.0, None), ERR);
    assert_eq!(h.exit(), OK);
    assert_eq!(h.enter(), ERR);
    assert_eq!(h.terminate(), OK);
    assert_eq!(h.step(0.0, 0.1), ERR);
    // reset brings it back to Instantiated
    assert_eq!(h.reset(), OK);
    assert_eq!(h.enter(), OK);
}

#[test]
fn null_pointers_and_unknown_value_references_are_errors() {
    let h = H::initialized();
    // SAFETY: null pointers (with nvr > 0) are allowed by the contract and refused; the
    // other pointers are live locals.
    unsafe {
        let mut x = 0.0;
        assert_eq!(glue::get_real::<Probe>(h.c, null(), 1, &mut x), ERR);
        assert_eq!(glue::get_real::<Probe>(h.c, &Y, 1, null_mut()), ERR);
        assert_eq!(glue::set_real::<Probe>(h.c, &U, 1, null()), ERR);
        // nvr = 0 with null pointers is fine
        assert_eq!(glue::get_real::<Probe>(h.c, null(), 0, null_mut()), OK);
        assert_eq!(glue::get_real::<Probe>(null_mut(), &Y, 1, &mut x), ERR);
        assert_eq!(glue::do_step::<Probe>(null_mut(), 0.0, 0.1, 0), ERR);
        glue::free_instance::<Probe>(null_mut());
    }
    assert_eq!(h.try_get(99).0, ERR);
    assert_eq!(h.get_integer(5).0, ERR);
}

#[test]
fn setting_outputs_and_fixed_parameters_after_init_is_refused() {
    let h = H::initialized();
    assert_eq!(h.set(Y, 1.0), ERR);
    assert_eq!(h.set(GAIN, 2.0), ERR);
    assert_eq!(h.set(TUNABLE, 2.0), OK);
    assert_eq!(h.set(U, 2.0), OK);
    assert_eq!(h.set(U, f64::NAN), ERR);
}

#[test]
fn communication_points_are_checked_at_full_precision() {
    let h = H::initialized();
    assert_eq!(h.set(U, 1.0), OK);
    let mut t = 0.0;
    for n in 0..1000 {
        // A host that accumulates t += h drifts from t0 + n h by ~1e-13 here: accepted.
        assert_eq!(h.step(t, 0.001), OK, "step {n}");
        t += 0.001;
    }
    assert!((h.get(Y) - 1.0).abs() < 1e-12);
    assert_eq!(
        h.step(t + 1e-6, 0.001),
        ERR,
        "a skipped interval is refused"
    );
    assert_eq!(h.step(t, 0.0), ERR);
    assert_eq!(h.step(t, -1.0), ERR);
    // A variable step size continues from the current point.
    assert_eq!(h.step(1.0, 0.25), OK);
    assert_eq!(h.step(1.25, 0.5), OK);
    assert_eq!(h.last_successful_time(), (OK, 1.75));
}

#[test]
fn a_panic_becomes_fatal_and_never_unwinds_into_the_host() {
    let h = H::new();
    assert_eq!(h.set(PANIC_AT, 0.2), OK);
    assert_eq!(h.setup(0.0, None), OK);
    assert_eq!(h.enter(), OK);
    assert_eq!(h.exit(), OK);
    assert_eq!(h.step(0.0, 0.1), OK);
    assert_eq!(h.step(0.1, 0.1), OK);
    assert_eq!(h.step(0.2, 0.1), FATAL);
    // After Fatal every call answers Fatal.
    assert_eq!(h.set(U, 1.0), FATAL);
}

#[test]
fn discard_moves_to_step_failed() {
    let h = H::initialized();
    assert_eq!(h.set(U, -1.0), OK);
    assert_eq!(h.step(0.0, 0.1), DISCARD);
    assert_eq!(h.step(0.0, 0.1), ERR, "no doStep in StepFailed");
    assert_eq!(h.terminate(), OK);
}

#[test]
fn serialized_state_continues_bit_identically() {
    let a = H::initialized();
    assert_eq!(a.set(U, 0.3), OK);
    for n in 0..10 {
        assert_eq!(a.step(n as f64 * 0.1, 0.1), OK);
    }
    // Save, serialize, deserialize into another instance, continue both.
    let (status, mut s) = a.get_state();
    assert_eq!(status, OK);
    let bytes = a.serialize(s);
    let mut buf = vec![0 as fmi2Byte; bytes.len()];
    // SAFETY: a live instance; `buf` has at least `len - 1` writable bytes.
    let short =
        unsafe { glue::serialize_fmu_state::<Probe>(a.c, s, buf.as_mut_ptr(), bytes.len() - 1) };
    assert_eq!(short, ERR, "a buffer of the wrong size is refused");
    assert_eq!(a.free_state(&mut s), OK);
    assert!(s.is_null());

    let b = H::initialized();
    assert_eq!(b.deserialize(&bytes[..bytes.len() - 3]).0, ERR);
    let (status, mut s) = b.deserialize(&bytes);
    assert_eq!(status, OK);
    assert_eq!(b.set_state(s), OK);
    // A pointer this instance never handed out is refused, not followed.
    assert_eq!(a.set_state(s), ERR);
    assert_eq!(b.free_state(&mut s), OK);
    for n in 10..20 {
        let t = n as f64 * 0.1;
        assert_eq!(a.step(t, 0.1), OK);
        assert_eq!(b.step(t, 0.1), OK);
    }
    assert_eq!(a.get(Y).to_bits(), b.get(Y).to_bits());
}

#[test]
fn strings_and_booleans_round_trip() {
    let h = H::new();
    assert_eq!(h.set_string(0, "hello"), OK);
    assert_eq!(h.set_boolean(0, fmi2True), OK);
    assert_eq!(h.enter(), OK);
    assert_eq!(h.get_string(0), (OK, "hello".to_string()));
    assert_eq!(h.get_boolean(0), (OK, fmi2True));
}

#[test]
fn a_non_finite_output_is_an_error_not_a_result() {
    let h = H::initialized();
    assert_eq!(h.set(U, 1e301), OK);
    assert_eq!(h.step(0.0, 0.1), ERR);
    assert_eq!(h.step(0.0, 0.1), ERR, "the instance is in the Error state");
    assert_eq!(h.try_get(Y).0, OK, "values stay readable for diagnosis");
}

/// Issue 13: `fmi2DoStep(c, NAN, h)` returned OK and advanced time, 100 times in a row.
/// FMI 2.0 section 4.2.3: currentCommunicationPoint is the current time of the slave.
#[test]
fn do_step_with_a_nan_communication_point_is_an_error_every_time() {
    let h = H::initialized();
    for _ in 0..100 {
        assert_eq!(h.step(f64::NAN, 0.1), ERR);
    }
    assert_eq!(h.step(f64::INFINITY, 0.1), ERR);
    assert_eq!(h.step(0.0, f64::NAN), ERR);
    assert_eq!(h.step(0.0, f64::INFINITY), ERR);
    assert_eq!(h.last_successful_time(), (OK, 0.0), "time did not advance");
    assert_eq!(h.step(0.0, 0.1), OK);
}

/// Issue 13: `fmi2SetupExperiment(stopTimeDefined, 0.005)` then `fmi2DoStep(0, 0.01)`
/// returned OK. FMI 2.0 section 2.1.6: "if the environment tries to compute past stopTime
/// the FMU has to return fmi2Status = fmi2Error".
#[test]
fn a_step_past_a_defined_stop_time_is_an_error() {
    let h = H::new();
    assert_eq!(h.setup(0.0, Some(0.005)), OK);
    assert_eq!(h.enter(), OK);
    assert_eq!(h.exit(), OK);
    assert_eq!(h.step(0.0, 0.01), ERR);
    assert_eq!(h.last_successful_time(), (OK, 0.0));
    // Up to the stop time (within rounding) is fine, one step more is not.
    assert_eq!(h.step(0.0, 0.001), OK);
    let mut t = 0.001;
    for _ in 0..4 {
        assert_eq!(h.step(t, 0.001), OK, "step at {t}");
        t += 0.001;
    }
    assert_eq!(h.step(t, 0.001), ERR);
    // Without a defined stop time (stopTimeDefined = fmi2False) stopTime is meaningless.
    let free = H::new();
    assert_eq!(free.setup(0.0, None), OK);
    assert_eq!(free.enter(), OK);
    assert_eq!(free.exit(), OK);
    assert_eq!(free.step(0.0, 10.0), OK);
}

#[test]
fn setup_experiment_refuses_a_stop_time_or_tolerance_that_is_no_number() {
    let h = H::new();
    assert_eq!(h.setup(0.0, Some(f64::NAN)), ERR);
    assert_eq!(h.setup(0.0, Some(f64::INFINITY)), ERR);
    assert_eq!(h.setup(1.0, Some(0.5)), ERR);
    // SAFETY: a live instance.
    let tolerance = |tol| unsafe { glue::setup_experiment::<Probe>(h.c, 1, tol, 0.0, 0, 0.0) };
    assert_eq!(tolerance(f64::NAN), ERR);
    assert_eq!(tolerance(-1.0), ERR);
    assert_eq!(tolerance(1e-6), OK);
}

/// Issue 13: `fmi2SetBoolean` with 2 was accepted silently. FMI 2.0 section 2.1.2 defines
/// fmi2Boolean by fmi2True = 1 and fmi2False = 0 only.
#[test]
fn set_boolean_accepts_only_fmi2_true_and_fmi2_false() {
    let h = H::new();
    for bad in [2, -1, c_int::MAX] {
        assert_eq!(h.set_boolean(FLAG, bad), ERR, "{bad}");
    }
    assert_eq!(h.set_boolean(FLAG, fmi2True), OK);
    assert_eq!(h.set_boolean(FLAG, fmi2False), OK);
    assert_eq!(h.enter(), OK);
    assert_eq!(h.get_boolean(FLAG), (OK, fmi2False));
}

/// Issue 13: `fmi2DoStep` with h = 1e6 s took 32 s (Rotor) and could not be cancelled.
/// One call may take at most `FmuModel::MAX_SUBSTEPS` internal steps; fmi2CancelStep is
/// never allowed (FMI 2.0 section 4.2.3: it cancels an asynchronous, fmi2Pending step).
#[test]
fn a_step_needing_more_internal_steps_than_the_bound_is_refused_at_once() {
    let h = H::initialized();
    let started = std::time::Instant::now();
    assert_eq!(h.step(0.0, 1e6), ERR, "1e9 internal steps of 1 ms");
    assert!(
        started.elapsed().as_secs_f64() < 0.5,
        "refused before any work"
    );
    let limit = Probe::MAX_SUBSTEPS as f64 * 1e-3;
    assert_eq!(h.step(0.0, limit), OK, "exactly the bound is allowed");
    // SAFETY: a live instance.
    assert_eq!(unsafe { glue::cancel_step::<Probe>(h.c) }, ERR);
    // The bound follows the model's internal_step parameter.
    let coarse = H::new();
    assert_eq!(coarse.set(INTERNAL_STEP, 1e-2), OK);
    assert_eq!(coarse.setup(0.0, None), OK);
    assert_eq!(coarse.enter(), OK);
    assert_eq!(coarse.exit(), OK);
    assert_eq!(coarse.step(0.0, 2.0 * limit * 10.0), ERR);
    assert_eq!(coarse.step(0.0, limit * 10.0), OK);
}

/// A state of `h` after 10 steps, serialized.
fn serialized_state(h: &H) -> Vec<u8> {
    assert_eq!(h.set(U, 0.3), OK);
    for n in 0..10 {
        assert_eq!(h.step(n as f64 * 0.1, 0.1), OK);
    }
    let (status, mut s) = h.get_state();
    assert_eq!(status, OK);
    let bytes = h.serialize(s);
    assert_eq!(h.free_state(&mut s), OK);
    bytes
}

/// Re-computes the trailing CRC-32 after a deliberate change (an attacker or a bug that
/// keeps the checksum right), so that the value checks behind it are exercised.
fn rechecksum(bytes: &mut [u8]) {
    let n = bytes.len() - 4;
    let crc = crc32fast::hash(&bytes[..n]);
    bytes[n..].copy_from_slice(&crc.to_le_bytes());
}

/// Issue 13: every single-bit flip of a serialized Rotor/Engine state was accepted, and a
/// valid state plus 16 trailing bytes too. The checksum refuses every flip.
#[test]
fn every_single_bit_flip_of_a_serialized_state_is_refused() {
    let a = H::initialized();
    let bytes = serialized_state(&a);
    let b = H::initialized();
    let mut flipped = bytes.clone();
    for bit in 0..bytes.len() * 8 {
        flipped[bit / 8] ^= 1 << (bit % 8);
        let (status, _) = b.deserialize(&flipped);
        assert_eq!(status, ERR, "bit {bit} flipped was accepted");
        flipped[bit / 8] ^= 1 << (bit % 8);
    }
    let mut longer = bytes.clone();
    longer.extend_from_slice(&[0; 16]);
    assert_eq!(b.deserialize(&longer).0, ERR, "16 trailing bytes");
    rechecksum(&mut longer);
    assert_eq!(
        b.deserialize(&longer).0,
        ERR,
        "16 trailing bytes, checksum fixed"
    );
    let (status, mut s) = b.deserialize(&bytes);
    assert_eq!(status, OK, "the intact state is accepted");
    assert_eq!(b.free_state(&mut s), OK);
}

/// The serialized form of a Probe state made here, field by field as the glue writes it
/// (magic, identifier, NUL, GUID, NUL, postcard of {model, clock {base, step, count},
/// start_time, initialized}, CRC-32), so tests can hand the glue states a bit flip cannot
/// make.
fn craft(model: &Probe, time: f64) -> Vec<u8> {
    #[derive(Serialize)]
    struct Snapshot<'a> {
        model: &'a Probe,
        clock: (f64, f64, u64),
        start_time: f64,
        initialized: bool,
    }
    let snapshot = Snapshot {
        model,
        clock: (time, 0.0, 0),
        start_time: 0.0,
        initialized: true,
    };
    let mut bytes = b"properS3Probe\0".to_vec();
    bytes.extend(fmu_export::guid_of::<Probe>().as_bytes());
    bytes.push(0);
    bytes.extend(postcard::to_allocvec(&snapshot).unwrap());
    bytes.extend([0; 4]);
    rechecksum(&mut bytes);
    bytes
}

fn probe() -> Probe {
    Probe::instantiate(&InstanceContext {
        instance_name: "p".into(),
        resource_dir: None,
    })
    .unwrap()
}

/// Issue 13: a flipped exponent of the stored `internal_step` made the next fmi2DoStep
/// never return. A state with a valid checksum is still checked value by value.
#[test]
fn restored_values_are_checked_finite_and_in_range_before_use() {
    let b = H::initialized();
    let (status, mut s) = b.deserialize(&craft(&probe(), 0.5));
    assert_eq!(
        status, OK,
        "a crafted valid state is accepted (the format is as written)"
    );
    assert_eq!(b.set_state(s), OK);
    assert_eq!(b.last_successful_time(), (OK, 0.5));
    assert_eq!(b.free_state(&mut s), OK);
    for (value, why) in [
        (f64::NAN, "NaN"),
        (f64::INFINITY, "infinite"),
        (1e-300, "below min = 1e-9"),
        (-1e-3, "negative"),
    ] {
        let bad = Probe {
            internal_step: value,
            ..probe()
        };
        assert_eq!(
            b.deserialize(&craft(&bad, 0.0)).0,
            ERR,
            "internal_step {why}"
        );
    }
    let nan_input = Probe {
        u: f64::NAN,
        ..probe()
    };
    assert_eq!(b.deserialize(&craft(&nan_input, 0.0)).0, ERR, "a NaN input");
    let order = Probe {
        order: 9,
        ..probe()
    };
    assert_eq!(
        b.deserialize(&craft(&order, 0.0)).0,
        ERR,
        "order outside 0..=4"
    );
    assert_eq!(
        b.deserialize(&craft(&probe(), f64::NAN)).0,
        ERR,
        "a NaN time"
    );
}

#[test]
fn the_models_validate_state_hook_can_refuse_a_restored_state() {
    let b = H::initialized();
    let negative = Probe {
        count: -1,
        ..probe()
    };
    assert_eq!(b.deserialize(&craft(&negative, 0.0)).0, ERR, "count = -1");
    let (status, mut s) = b.deserialize(&craft(
        &Probe {
            count: 3,
            ..probe()
        },
        0.0,
    ));
    assert_eq!(status, OK);
    assert_eq!(b.free_state(&mut s), OK);
}

#[test]
fn a_state_of_the_previous_format_is_refused_with_a_clear_reason() {
    let a = H::initialized();
    let bytes = serialized_state(&a);
    let b = H::initialized();
    for old in [b"properS1", b"properS2"] {
        let mut bytes = bytes.clone();
        bytes[..8].copy_from_slice(old);
        assert_eq!(b.deserialize(&bytes).0, ERR);
    }
}

/// An instance of a regenerated build of the Probe: the same binary with a
/// `resources/proper-baked.txt` that names another GUID and bakes a parameter (what
/// `proper reduce` writes), instantiated through a `file://` resource URI.
fn regenerated(dir: &std::path::Path, guid: &str) -> H {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(
        dir.join("proper-baked.txt"),
        format!("guid = {guid}\ngain = 2\n"),
    )
    .unwrap();
    let uri = format!("file://{}", dir.display());
    let h = H::with_resources(&uri, guid);
    assert_eq!(h.setup(0.0, None), OK);
    assert_eq!(h.enter(), OK);
    assert_eq!(h.exit(), OK);
    h
}

/// Issue 27: the regenerated Drivetrain's state (another GUID) loaded into the full one
/// and turned it into the reduced one. FMI 2.0 section 2.1.8: an FMU state belongs to
/// the FMU that made it; the serialized form carries the GUID and a state of another
/// build (same binary and identifier, other GUID) is refused, either way round, while
/// each build still restores its own.
#[test]
fn a_state_serialized_by_another_build_of_the_fmu_is_refused() {
    let dir = std::env::temp_dir().join(format!("glue-guid-{}", std::process::id()));
    let full = H::initialized();
    let reduced = regenerated(&dir, "{00000000-0000-5000-8000-000000000001}");
    let from_full = serialized_state(&full);
    let from_reduced = serialized_state(&reduced);
    assert_eq!(
        reduced.deserialize(&from_full).0,
        ERR,
        "full -> regenerated"
    );
    assert_eq!(
        full.deserialize(&from_reduced).0,
        ERR,
        "regenerated -> full"
    );
    for (h, own) in [(&full, &from_full), (&reduced, &from_reduced)] {
        let (status, mut s) = h.deserialize(own);
        assert_eq!(status, OK, "its own state is accepted");
        assert_eq!(h.set_state(s), OK);
        assert_eq!(h.free_state(&mut s), OK);
    }
    // A second instance of the same build accepts it too.
    let other = H::initialized();
    let (status, mut s) = other.deserialize(&from_full);
    assert_eq!(status, OK);
    assert_eq!(other.free_state(&mut s), OK);
    drop(reduced);
    std::fs::remove_dir_all(&dir).unwrap();
}
