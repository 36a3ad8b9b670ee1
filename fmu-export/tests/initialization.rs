//! The initialization-mode hook: outputs with `initial="calculated"` are right when a host
//! reads them in Initialization Mode (FMI 2.0 section 2.2.7, `initial = "calculated"`:
//! computed from other variables during initialization; section 4.2.4: fmi2Get* is allowed
//! in Initialization Mode). A host that propagates outputs through a system before
//! `fmi2ExitInitializationMode` (as our orchestrator does) otherwise reads stale values.

use crate::common::{DISCARD, ERR, Host, OK};
use fmu_export::{Declarations, FmuModel, InstanceContext, ModelError, ModelInfo};
use serde::{Deserialize, Serialize};

/// `y = k u` (calculated output), with a counter of hook calls and a switch that makes the
/// hook fail (1: Discard, 2: Error).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct Gain {
    u: f64,
    k: f64,
    y: f64,
    start: f64,
    hook_calls: i32,
    fail: i32,
}

impl FmuModel for Gain {
    const INFO: ModelInfo = ModelInfo {
        model_name: "Gain",
        model_identifier: "Gain",
        description: "y = k u",
        author: "",
        version: "1",
        start_time: 0.0,
        stop_time: 1.0,
        step_size: 0.1,
    };
    fn declare(v: &mut Declarations<Self>) {
        v.input("u", "", |m| m.u, |m, x| m.u = x);
        v.parameter("k", "", |m| m.k, |m, x| m.k = x);
        v.output("y", "", |m| m.y)
            .initial(model_description::Initial::Calculated);
        v.local("start", "s", |m| m.start);
        v.integer_output("hook_calls", |m| m.hook_calls);
        v.integer_parameter("fail", |m| m.fail, |m, x| m.fail = x);
    }
    fn instantiate(_: &InstanceContext) -> Result<Self, ModelError> {
        Ok(Gain {
            k: 2.0,
            ..Gain::default()
        })
    }
    fn update_initialization_outputs(&mut self, start_time: f64) -> Result<(), ModelError> {
        self.hook_calls += 1;
        match self.fail {
            1 => return Err(ModelError::Discard("k u is not available yet".into())),
            2 => return Err(ModelError::Error("k u cannot be computed".into())),
            3 => self.k = f64::NAN,
            _ => {}
        }
        self.start = start_time;
        self.y = self.k * self.u;
        Ok(())
    }
    fn exit_initialization(&mut self, _: f64) -> Result<(), ModelError> {
        self.y = self.k * self.u;
        Ok(())
    }
    fn do_step(&mut self, _: f64, _: f64) -> Result<(), ModelError> {
        self.y = self.k * self.u;
        Ok(())
    }
}

// Real value references: u = 0, k = 1, y = 2, start = 3; Integer: hook_calls = 0, fail = 1.
const U: u32 = 0;
const K: u32 = 1;
const Y: u32 = 2;
const START: u32 = 3;
const HOOK_CALLS: u32 = 0;
const FAIL: u32 = 1;

type H = Host<Gain>;

#[test]
fn a_calculated_output_read_in_initialization_mode_follows_the_inputs_set() {
    let h = H::new();
    assert_eq!(h.set(U, 3.0), OK);
    assert_eq!(h.set(K, 4.0), OK);
    assert_eq!(h.setup(1.5, None), OK);
    assert_eq!(h.enter(), OK);
    assert_eq!(
        h.get(Y),
        12.0,
        "y = k u from the values set before entering"
    );
    assert_eq!(h.get(START), 1.5, "the hook is given the start time");
    // A new input in Initialization Mode (a master's fixed-point propagation).
    assert_eq!(h.set(U, -0.5), OK);
    assert_eq!(h.get(Y), -2.0);
    assert_eq!(h.exit(), OK);
    assert_eq!(h.get(Y), -2.0);
}

#[test]
fn the_hook_runs_only_when_something_was_set_since_it_last_ran() {
    let h = H::new();
    assert_eq!(h.enter(), OK);
    for _ in 0..3 {
        assert_eq!(h.get(Y), 0.0);
    }
    assert_eq!(
        h.get_integer(HOOK_CALLS),
        (OK, 1),
        "one call for three reads"
    );
    assert_eq!(h.set(U, 1.0), OK);
    assert_eq!(h.get(Y), 2.0);
    assert_eq!(h.get(Y), 2.0);
    assert_eq!(h.get_integer(HOOK_CALLS), (OK, 2));
    assert_eq!(h.exit(), OK);
    assert_eq!(h.set(U, 5.0), OK);
    assert_eq!(
        h.get(Y),
        2.0,
        "after initialization the outputs change by steps only"
    );
    assert_eq!(
        h.get_integer(HOOK_CALLS),
        (OK, 2),
        "not called outside Initialization Mode"
    );
}

#[test]
fn a_discard_from_the_hook_is_a_discard_and_a_later_set_retries() {
    let h = H::new();
    assert_eq!(h.set_integer(FAIL, 1), OK);
    assert_eq!(h.enter(), OK);
    assert_eq!(h.try_get(Y).0, DISCARD);
    assert_eq!(h.try_get(Y).0, DISCARD, "still stale: the hook runs again");
    assert_eq!(h.set_integer(FAIL, 0), OK);
    assert_eq!(h.set(U, 1.0), OK);
    assert_eq!(h.get(Y), 2.0);
}

#[test]
fn an_error_from_the_hook_is_an_error_and_the_instance_stops() {
    let h = H::new();
    assert_eq!(h.set_integer(FAIL, 2), OK);
    assert_eq!(h.enter(), OK);
    assert_eq!(h.try_get(Y).0, ERR);
    assert_eq!(h.exit(), ERR, "the instance is in the Error state");
}

#[test]
fn a_non_finite_calculated_output_is_an_error_not_a_value() {
    let h = H::new();
    assert_eq!(h.set_integer(FAIL, 3), OK);
    assert_eq!(h.set(U, 1.0), OK);
    assert_eq!(h.enter(), OK);
    assert_eq!(h.try_get(Y).0, ERR);
}
