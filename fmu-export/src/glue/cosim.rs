//! Co-simulation: the `t0 + n*h` clock, fmi2DoStep, fmi2CancelStep, the status
//! queries, and the derivative entry points this FMU does not provide.

use std::ffi::c_int;

use fmi2_sys::*;

use crate::model::{FmuModel, ModelError};

use super::instance::{Instance, c_out, guard};
use super::state::{Call, State};

/// Co-simulation time as `start + n * h` for the current run of equal steps, so a long
/// run of fixed steps cannot drift.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub(super) struct Clock {
    pub(super) base: f64,
    pub(super) step: f64,
    pub(super) count: u64,
}

impl Clock {
    pub(super) fn at(t: f64) -> Self {
        Clock {
            base: t,
            step: 0.0,
            count: 0,
        }
    }
    pub(super) fn now(&self) -> f64 {
        self.base + self.count as f64 * self.step
    }
    pub(super) fn advance(&mut self, h: f64) {
        if h.to_bits() != self.step.to_bits() {
            *self = Clock {
                base: self.now(),
                step: h,
                count: 0,
            };
        }
        self.count += 1;
    }
}

impl<M: FmuModel> Instance<M> {
    pub(super) fn first_non_finite_output(&self) -> Option<usize> {
        self.real_outputs
            .iter()
            .copied()
            .find(|&i| !self.real_value(i).is_finite())
    }
}

/// `fmi2GetDirectionalDerivative`: not provided (`providesDirectionalDerivative="false"`).
///
/// # Safety
/// `c` is null or a live component of `M` not in use by another call.
pub unsafe fn get_directional_derivative<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` is null or a live, unaliased component of `M` (contract).
    let instance = unsafe { Instance::<M>::from_component(c) };
    guard(
        instance,
        Call::DirectionalDerivative,
        "fmi2GetDirectionalDerivative",
        |inst| {
            inst.fail(
                fmi2Status::fmi2Error,
                "fmi2GetDirectionalDerivative: not provided by this FMU (providesDirectionalDerivative=\"false\")",
            )
        },
    )
}

/// `fmi2SetRealInputDerivatives`: not supported (`canInterpolateInputs="false"`).
///
/// # Safety
/// `c` is null or a live component of `M` not in use by another call.
pub unsafe fn set_real_input_derivatives<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` is null or a live, unaliased component of `M` (contract).
    let instance = unsafe { Instance::<M>::from_component(c) };
    guard(
        instance,
        Call::SetRealInputDerivatives,
        "fmi2SetRealInputDerivatives",
        |inst| {
            inst.fail(
                fmi2Status::fmi2Error,
                "fmi2SetRealInputDerivatives: not supported (canInterpolateInputs=\"false\")",
            )
        },
    )
}

/// `fmi2GetRealOutputDerivatives`: not supported (`maxOutputDerivativeOrder="0"`).
///
/// # Safety
/// `c` is null or a live component of `M` not in use by another call.
pub unsafe fn get_real_output_derivatives<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` is null or a live, unaliased component of `M` (contract).
    let instance = unsafe { Instance::<M>::from_component(c) };
    guard(
        instance,
        Call::GetRealOutputDerivatives,
        "fmi2GetRealOutputDerivatives",
        |inst| {
            inst.fail(
                fmi2Status::fmi2Error,
                "fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder=\"0\")",
            )
        },
    )
}

/// `fmi2DoStep`. Refused with fmi2Error (nothing computed): a step that is not positive
/// and finite, a communication point that is not the current time (NaN included), a step
/// past the stop time of fmi2SetupExperiment (FMI 2.0 section 2.1.6: "if the environment
/// tries to compute past stopTime the FMU has to return fmi2Status = fmi2Error"), and a
/// step that needs more than [`FmuModel::MAX_SUBSTEPS`] internal steps of the model's
/// `internal_step` parameter.
///
/// # Safety
/// `c` is null or a live component of `M` not in use by another call.
pub unsafe fn do_step<M: FmuModel>(
    c: fmi2Component,
    current_communication_point: fmi2Real,
    communication_step_size: fmi2Real,
    _no_set_fmu_state_prior: fmi2Boolean,
) -> fmi2Status {
    // SAFETY: `c` is null or a live, unaliased component of `M` (contract).
    let instance = unsafe { Instance::<M>::from_component(c) };
    guard(instance, Call::DoStep, "fmi2DoStep", |inst| {
        let h = communication_step_size;
        let now = inst.clock.now();
        if let Err(m) = inst.check_step(current_communication_point, h) {
            return inst.fail(fmi2Status::fmi2Error, &format!("fmi2DoStep: {m}"));
        }
        match inst.model.do_step(now, inst.model_step(now, h)) {
            Ok(()) => {
                if let Some(bad) = inst.first_non_finite_output() {
                    let message = format!(
                        "fmi2DoStep from t = {now:.17e} with step {h:e}: output {} became {} (the step is too large for this model, or its inputs are out of range)",
                        inst.vars[bad].name,
                        inst.real_value(bad)
                    );
                    inst.state = State::Error;
                    return inst.fail(fmi2Status::fmi2Error, &message);
                }
                inst.clock.advance(h);
                fmi2Status::fmi2OK
            }
            Err(ModelError::Discard(m)) => {
                inst.state = State::StepFailed;
                inst.fail(
                    fmi2Status::fmi2Discard,
                    &format!("fmi2DoStep at t = {now:.17e}: {m}"),
                )
            }
            Err(e) => inst.model_error(&format!("fmi2DoStep at t = {now:.17e}"), e),
        }
    })
}

/// The step a model with internal step `dt` takes for the host's `h` from `now`: `h`
/// itself, unless it misses a whole number of internal steps by more than the model's
/// check allows (1e-9 of the step, [`energy::substeps`]) but by no more than the rounding
/// of the time: then that whole number of internal steps. A host that hands the
/// difference of two communication points as `communicationStepSize` (FMI 2.0 section
/// 4.2.2) hands the time's rounding with it: 1.6e-12 s at t = 8192 s, already 1.6e-9 of
/// a 1 ms step, and more at larger times.
pub(super) fn whole_step(now: f64, h: f64, dt: f64) -> f64 {
    if !(dt > 0.0 && h > 0.0) {
        return h;
    }
    let n = (h / dt).round();
    let whole = n * dt;
    let error = (h - whole).abs();
    let slack = 16.0 * f64::EPSILON * (now.abs() + h);
    if n >= 1.0 && error > 1e-9 * whole && error <= slack {
        whole
    } else {
        h
    }
}

impl<M: FmuModel> Instance<M> {
    /// The step the model takes for the host's step `h` from `now` ([`whole_step`] of the
    /// model's `internal_step`, if it declares one).
    fn model_step(&self, now: f64, h: f64) -> f64 {
        match self.internal_step {
            Some(i) => whole_step(now, h, self.real_value(i)),
            None => h,
        }
    }

    /// Why `fmi2DoStep(t, h)` may not run now, if it may not (the message without the
    /// function name).
    fn check_step(&self, t: f64, h: f64) -> Result<(), String> {
        if !(h > 0.0 && h.is_finite()) {
            return Err(format!(
                "communicationStepSize must be positive and finite, was {h:e}"
            ));
        }
        let now = self.clock.now();
        let tolerance = 1e-9 * now.abs().max(1.0);
        // Written so that a NaN communication point fails the comparison.
        if !((t - now).abs() <= tolerance) {
            return Err(format!(
                "expected currentCommunicationPoint = {now:.17e} but was {t:.17e}"
            ));
        }
        if let Some(stop) = self.stop_time
            && now + h > stop + 1e-9 * stop.abs().max(1.0)
        {
            return Err(format!(
                "a step of {h:e} s from t = {now:.17e} s ends at {:.17e} s, past the stopTime {stop:.17e} s set by fmi2SetupExperiment (FMI 2.0 section 2.1.6)",
                now + h
            ));
        }
        if let Some(i) = self.internal_step {
            let dt = self.real_value(i);
            let substeps = h / dt;
            if dt > 0.0 && substeps > M::MAX_SUBSTEPS as f64 * (1.0 + 1e-9) {
                return Err(format!(
                    "a step of {h:e} s needs {substeps:.3e} internal steps of internal_step = {dt:e} s; one fmi2DoStep may take at most {} (split the interval into several steps)",
                    M::MAX_SUBSTEPS
                ));
            }
        }
        Ok(())
    }
}

/// `fmi2CancelStep`: never allowed. FMI 2.0 section 4.2.3 defines it for a step that
/// returned fmi2Pending (asynchronous, `canRunAsynchronuously`, which these FMUs declare
/// false); a synchronous fmi2DoStep holds the host's thread and the standard forbids a
/// second call into the instance meanwhile, so there is never a step to cancel. How long
/// one fmi2DoStep can run is bounded instead by [`FmuModel::MAX_SUBSTEPS`].
///
/// # Safety
/// `c` is null or a live component of `M` not in use by another call.
pub unsafe fn cancel_step<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` is null or a live, unaliased component of `M` (contract).
    let instance = unsafe { Instance::<M>::from_component(c) };
    guard(instance, Call::CancelStep, "fmi2CancelStep", |_| {
        fmi2Status::fmi2Error
    })
}

/// The host's status kind for a message: its name, or the integer and why it is none.
fn kind_name(raw: c_int) -> String {
    match fmi2StatusKind::from_raw(raw) {
        Some(kind) => format!("{kind:?}"),
        None => format!("{raw}, which is not an fmi2StatusKind (0..=3)"),
    }
}

/// `fmi2GetStatus`, `fmi2GetIntegerStatus`, `fmi2GetStringStatus`: no asynchronous
/// step, so no status of these kinds is available.
///
/// # Safety
/// `c` is null or a live component of `M` not in use by another call.
pub unsafe fn get_unavailable_status<M: FmuModel>(
    c: fmi2Component,
    function: &'static str,
    kind: c_int,
) -> fmi2Status {
    // SAFETY: `c` is null or a live, unaliased component of `M` (contract).
    let instance = unsafe { Instance::<M>::from_component(c) };
    guard(instance, Call::GetStatus, function, |inst| {
        inst.fail(
            fmi2Status::fmi2Discard,
            &format!(
                "{function}: status kind {} is not available (steps are synchronous)",
                kind_name(kind)
            ),
        )
    })
}

/// `fmi2GetRealStatus`: `fmi2LastSuccessfulTime` is the current communication point.
///
/// # Safety
/// `c` is null or a live component of `M` not in use by another call; a non-null `value`
/// points to a writable `fmi2Real`.
pub unsafe fn get_real_status<M: FmuModel>(
    c: fmi2Component,
    kind: c_int,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: `c` is null or a live, unaliased component of `M` (contract).
    let instance = unsafe { Instance::<M>::from_component(c) };
    // SAFETY: a non-null `value` is writable and the host's for this call (contract).
    let value = unsafe { c_out(value) };
    guard(instance, Call::GetStatus, "fmi2GetRealStatus", |inst| {
        let (Some(fmi2StatusKind::fmi2LastSuccessfulTime), Some(value)) =
            (fmi2StatusKind::from_raw(kind), value)
        else {
            let m = format!(
                "fmi2GetRealStatus: only fmi2LastSuccessfulTime with a non-null value is available, got {}",
                kind_name(kind)
            );
            return inst.fail(fmi2Status::fmi2Discard, &m);
        };
        *value = inst.clock.now();
        fmi2Status::fmi2OK
    })
}

/// `fmi2GetBooleanStatus`: `fmi2Terminated` is always false (the slave never ends a run).
///
/// # Safety
/// `c` is null or a live component of `M` not in use by another call; a non-null `value`
/// points to a writable `fmi2Boolean`.
pub unsafe fn get_boolean_status<M: FmuModel>(
    c: fmi2Component,
    kind: c_int,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: `c` is null or a live, unaliased component of `M` (contract).
    let instance = unsafe { Instance::<M>::from_component(c) };
    // SAFETY: a non-null `value` is writable and the host's for this call (contract).
    let value = unsafe { c_out(value) };
    guard(instance, Call::GetStatus, "fmi2GetBooleanStatus", |inst| {
        let (Some(fmi2StatusKind::fmi2Terminated), Some(value)) =
            (fmi2StatusKind::from_raw(kind), value)
        else {
            let m = format!(
                "fmi2GetBooleanStatus: only fmi2Terminated with a non-null value is available, got {}",
                kind_name(kind)
            );
            return inst.fail(fmi2Status::fmi2Discard, &m);
        };
        *value = fmi2False;
        fmi2Status::fmi2OK
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The clock counts `base + n h`: at 2^13 s and 2^17 s, after thousands of equal
    /// steps, it is exactly the host's `t0 + n h` (no drift from adding steps up).
    #[test]
    fn the_clock_at_large_times_is_start_plus_n_h() {
        for t0 in [8192.0 - 1.0, 131072.0 - 1.0] {
            let h = 1e-3;
            let mut clock = Clock::at(t0);
            for n in 1..=3000u64 {
                clock.advance(h);
                assert_eq!(clock.now(), t0 + n as f64 * h, "t0 = {t0}, n = {n}");
            }
        }
    }

    /// FMI 2.0 section 4.2.2: a host that hands the difference of two communication
    /// points as `communicationStepSize` hands the time's rounding with it (at 8192 s the
    /// 1 ms step arrives as 9.999999983847374e-4 s, which the models' whole-multiple check
    /// refuses): the model gets the whole internal steps. A step that really is no whole
    /// multiple, or that any check already accepts, is passed on as it came.
    #[test]
    fn a_step_off_a_whole_multiple_by_the_rounding_of_the_time_is_whole() {
        let dt = 1e-3;
        assert!(
            energy::substeps(9.999999983847374e-4, dt).is_err(),
            "the probe's step"
        );
        assert_eq!(whole_step(8192.005, 9.999999983847374e-4, dt), dt);
        for t0 in [8192.0, 16384.0, 131072.0, 1e6] {
            for n in [1.0, 10.0] {
                let mut refused = 0;
                for k in 0..200 {
                    let t = t0 + k as f64 * n * dt;
                    let h = (t0 + (k + 1) as f64 * n * dt) - t;
                    refused += usize::from(energy::substeps(h, dt).is_err());
                    let whole = whole_step(t, h, dt);
                    assert_eq!(
                        energy::substeps(whole, dt),
                        Ok(n as usize),
                        "from {t}: {h:e}"
                    );
                }
                assert!(
                    refused > 0 || n > 1.0,
                    "from {t0} some steps are refused as they come"
                );
            }
        }
        assert_eq!(whole_step(0.0, 1.5e-3, dt), 1.5e-3, "not a multiple");
        assert_eq!(whole_step(8192.0, 1.5e-3, dt), 1.5e-3, "not a multiple");
        assert_eq!(
            whole_step(0.0, 0.1 + 0.2, 0.1),
            0.1 + 0.2,
            "accepted as it is"
        );
        assert_eq!(
            whole_step(8192.0, 1e-3 + 1e-9, dt),
            1e-3 + 1e-9,
            "beyond rounding"
        );
        assert_eq!(whole_step(0.0, 1e-3, 0.0), 1e-3, "no internal step");
    }
}
