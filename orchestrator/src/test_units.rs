//! Small in-memory units for tests, benchmarks and examples: they implement [`Unit`]
//! exactly like an FMU would (value references, held inputs, outputs at the end of the
//! step) without any FFI, so the master can be tested and measured on its own.
//!
//! - [`Inertia`]: `J dω/dt = -load_torque`; port `shaft` (effort `torque` in, flow
//!   `speed` out, power leaves the unit).
//! - [`SpringInertia`]: a shaft spring driven at `speed_in` with an inertia behind it;
//!   port `shaft` (flow `speed_in` in, effort `torque` = the spring's load torque out,
//!   power enters the unit) and port `drive` (the same with effort `reaction` = −torque,
//!   the torque on the driving shaft, power sign flipped) for drivers such as the Rotor
//!   FMU, whose torque input accelerates it.
//! - [`Gain`]: `y = k u + c`, direct feed-through.
//! - [`Integrator`]: `dy/dt = u`, no feed-through.
//! - [`Clock`]: `y = t`.
//! - [`Failing`]: fails in `do_step` from a given time on, logging why.
//! - [`Picky`]: answers `fmi2Discard` to steps longer than a limit.
//! - [`Stopper`]: a clock that ends the simulation itself at a given time, the way an
//!   FMU does (`fmi2Discard`, then `fmi2Terminated` true).
//!
//! All allocate nothing in `get_*`, `set_*` and `do_step`.

use model_description::{EnergyDomain, PortInput, PowerPort};

use crate::unit::{Causality, FailureKind, Unit, UnitError, UnitInterface, VariableInfo};

fn bad_vr(unit: &str, vr: u32) -> UnitError {
    UnitError::error(format!(
        "unit '{unit}' has no Real variable with value reference {vr}"
    ))
}

fn port(name: &str, effort: &str, flow: &str, input: PortInput, into: bool) -> PowerPort {
    PowerPort {
        name: name.into(),
        domain: EnergyDomain::Rotational,
        effort: effort.into(),
        flow: flow.into(),
        input,
        power_into_unit: Some(into),
    }
}

/// A rigid inertia with a load torque: `J dω/dt = -torque` (exact for held inputs).
#[derive(Debug, Clone)]
pub struct Inertia {
    name: String,
    /// Inertia (kg.m2).
    pub j: f64,
    speed: f64,
    torque: f64,
    saved: (f64, f64),
}

impl Inertia {
    /// vr 0 `torque` (input, N.m), 1 `speed` (output, rad/s), 2 `J` (parameter), 3 `energy` (output, J).
    pub fn new(name: &str, j: f64, speed0: f64) -> Self {
        Inertia {
            name: name.into(),
            j,
            speed: speed0,
            torque: 0.0,
            saved: (0.0, 0.0),
        }
    }
}

impl Unit for Inertia {
    fn name(&self) -> &str {
        &self.name
    }
    fn interface(&self) -> UnitInterface {
        UnitInterface {
            variables: vec![
                VariableInfo::real("torque", 0, Causality::Input, "N.m", Some(0.0)),
                VariableInfo::real("speed", 1, Causality::Output, "rad/s", Some(self.speed)),
                VariableInfo::real("J", 2, Causality::Parameter, "kg.m2", Some(self.j)),
                VariableInfo::real("energy", 3, Causality::Output, "J", None),
            ],
            ports: vec![port("shaft", "torque", "speed", PortInput::Effort, false)],
            can_save_state: true,
            can_vary_step: true,
        }
    }
    fn setup_experiment(
        &mut self,
        _: f64,
        _: Option<f64>,
        _: Option<f64>,
    ) -> Result<(), UnitError> {
        Ok(())
    }
    fn enter_initialization(&mut self) -> Result<(), UnitError> {
        Ok(())
    }
    fn exit_initialization(&mut self) -> Result<(), UnitError> {
        Ok(())
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), UnitError> {
        for (&vr, &v) in vrs.iter().zip(values) {
            match vr {
                0 => self.torque = v,
                1 => self.speed = v,
                2 => self.j = v,
                _ => return Err(bad_vr(&self.name, vr)),
            }
        }
        Ok(())
    }
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<(), UnitError> {
        for (&vr, o) in vrs.iter().zip(out) {
            *o = match vr {
                0 => self.torque,
                1 => self.speed,
                2 => self.j,
                3 => 0.5 * self.j * self.speed * self.speed,
                _ => return Err(bad_vr(&self.name, vr)),
            };
        }
        Ok(())
    }
    fn do_step(&mut self, _t: f64, h: f64) -> Result<(), UnitError> {
        self.speed -= self.torque / self.j * h;
        Ok(())
    }
    fn save_state(&mut self) -> Result<(), UnitError> {
        self.saved = (self.speed, self.torque);
        Ok(())
    }
    fn restore_state(&mut self) -> Result<(), UnitError> {
        (self.speed, self.torque) = self.saved;
        Ok(())
    }
    fn reset(&mut self) -> Result<(), UnitError> {
        Ok(())
    }
}

/// A torsion spring (stiffness `k`) whose input end turns at `speed_in` and whose other end
/// drives an inertia `J`: `dθ/dt = speed_in - ω`, `J dω/dt = k θ`; output torque `k θ`.
/// Integrated with RK4 in `substeps` substeps per communication step.
#[derive(Debug, Clone)]
pub struct SpringInertia {
    name: String,
    /// Stiffness (N.m/rad).
    pub k: f64,
    /// Inertia (kg.m2).
    pub j: f64,
    /// RK4 substeps per communication step.
    pub substeps: u32,
    theta: f64,
    speed: f64,
    speed_in: f64,
    saved: (f64, f64, f64),
}

impl SpringInertia {
    /// vr 0 `speed_in` (input, rad/s), 1 `torque` (output, N.m), 2 `speed` (output, rad/s),
    /// 3 `theta` (local, rad), 4 `energy` (output, J), 5 `k`, 6 `J` (parameters),
    /// 7 `reaction` (output, N.m, = −torque).
    pub fn new(name: &str, k: f64, j: f64, substeps: u32) -> Self {
        SpringInertia {
            name: name.into(),
            k,
            j,
            substeps: substeps.max(1),
            theta: 0.0,
            speed: 0.0,
            speed_in: 0.0,
            saved: (0.0, 0.0, 0.0),
        }
    }

    fn deriv(&self, theta: f64, speed: f64) -> (f64, f64) {
        (self.speed_in - speed, self.k * theta / self.j)
    }
}

impl Unit for SpringInertia {
    fn name(&self) -> &str {
        &self.name
    }
    fn interface(&self) -> UnitInterface {
        UnitInterface {
            variables: vec![
                VariableInfo::real("speed_in", 0, Causality::Input, "rad/s", Some(0.0)),
                VariableInfo::real("torque", 1, Causality::Output, "N.m", None),
                VariableInfo::real("speed", 2, Causality::Output, "rad/s", Some(0.0)),
                VariableInfo::real("theta", 3, Causality::Local, "rad", Some(0.0)),
                VariableInfo::real("energy", 4, Causality::Output, "J", None),
                VariableInfo::real("k", 5, Causality::Parameter, "N.m/rad", Some(self.k)),
                VariableInfo::real("J", 6, Causality::Parameter, "kg.m2", Some(self.j)),
                VariableInfo::real("reaction", 7, Causality::Output, "N.m", None),
            ],
            ports: vec![
                port("shaft", "torque", "speed_in", PortInput::Flow, true),
                port("drive", "reaction", "speed_in", PortInput::Flow, false),
            ],
            can_save_state: true,
            can_vary_step: true,
        }
    }
    fn setup_experiment(
        &mut self,
        _: f64,
        _: Option<f64>,
        _: Option<f64>,
    ) -> Result<(), UnitError> {
        Ok(())
    }
    fn enter_initialization(&mut self) -> Result<(), UnitError> {
        Ok(())
    }
    fn exit_initialization(&mut self) -> Result<(), UnitError> {
        Ok(())
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), UnitError> {
        for (&vr, &v) in vrs.iter().zip(values) {
            match vr {
                0 => self.speed_in = v,
                2 => self.speed = v,
                3 => self.theta = v,
                5 => self.k = v,
                6 => self.j = v,
                _ => return Err(bad_vr(&self.name, vr)),
            }
        }
        Ok(())
    }
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<(), UnitError> {
        for (&vr, o) in vrs.iter().zip(out) {
            *o = match vr {
                0 => self.speed_in,
                1 => self.k * self.theta,
                2 => self.speed,
                3 => self.theta,
                4 => {
                    0.5 * self.k * self.theta * self.theta + 0.5 * self.j * self.speed * self.speed
                }
                5 => self.k,
                6 => self.j,
                7 => -self.k * self.theta,
                _ => return Err(bad_vr(&self.name, vr)),
            };
        }
        Ok(())
    }
    fn do_step(&mut self, _t: f64, h: f64) -> Result<(), UnitError> {
        let dt = h / f64::from(self.substeps);
        for _ in 0..self.substeps {
            let (x, v) = (self.theta, self.speed);
            let k1 = self.deriv(x, v);
            let k2 = self.deriv(x + 0.5 * dt * k1.0, v + 0.5 * dt * k1.1);
            let k3 = self.deriv(x + 0.5 * dt * k2.0, v + 0.5 * dt * k2.1);
            let k4 = self.deriv(x + dt * k3.0, v + dt * k3.1);
            self.theta += dt / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
            self.speed += dt / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        }
        Ok(())
    }
    fn save_state(&mut self) -> Result<(), UnitError> {
        self.saved = (self.theta, self.speed, self.speed_in);
        Ok(())
    }
    fn restore_state(&mut self) -> Result<(), UnitError> {
        (self.theta, self.speed, self.speed_in) = self.saved;
        Ok(())
    }
    fn reset(&mut self) -> Result<(), UnitError> {
        self.theta = 0.0;
        self.speed = 0.0;
        Ok(())
    }
}

/// `y = k u + c` with direct feed-through. vr 0 `u` (input), 1 `y` (output), 2 `k`, 3 `c`.
#[derive(Debug, Clone)]
pub struct Gain {
    name: String,
    k: f64,
    c: f64,
    u: f64,
}

impl Gain {
    /// A gain unit.
    pub fn new(name: &str, k: f64, c: f64) -> Self {
        Gain {
            name: name.into(),
            k,
            c,
            u: 0.0,
        }
    }
}

/// The interface of a signal unit (no ports, any step size): `u` in (vr 0, start 0), `y`
/// out (vr 1, start `y_start`), then `more`.
pub(crate) fn signal_interface(
    y_start: Option<f64>,
    more: Vec<VariableInfo>,
    can_save_state: bool,
) -> UnitInterface {
    let mut variables = vec![
        VariableInfo::real("u", 0, Causality::Input, "", Some(0.0)),
        VariableInfo::real("y", 1, Causality::Output, "", y_start),
    ];
    variables.extend(more);
    UnitInterface {
        variables,
        ports: Vec::new(),
        can_save_state,
        can_vary_step: true,
    }
}

macro_rules! trivial_lifecycle {
    () => {
        fn setup_experiment(
            &mut self,
            _: f64,
            _: Option<f64>,
            _: Option<f64>,
        ) -> Result<(), UnitError> {
            Ok(())
        }
        fn enter_initialization(&mut self) -> Result<(), UnitError> {
            Ok(())
        }
        fn exit_initialization(&mut self) -> Result<(), UnitError> {
            Ok(())
        }
    };
}
/// For the master's own unit tests (`system/testing.rs`).
#[cfg(test)]
pub(crate) use trivial_lifecycle;

impl Unit for Gain {
    fn name(&self) -> &str {
        &self.name
    }
    fn interface(&self) -> UnitInterface {
        signal_interface(
            None,
            vec![
                VariableInfo::real("k", 2, Causality::Parameter, "", Some(self.k)),
                VariableInfo::real("c", 3, Causality::Parameter, "", Some(self.c)),
            ],
            true,
        )
    }
    trivial_lifecycle!();
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), UnitError> {
        for (&vr, &v) in vrs.iter().zip(values) {
            match vr {
                0 => self.u = v,
                2 => self.k = v,
                3 => self.c = v,
                _ => return Err(bad_vr(&self.name, vr)),
            }
        }
        Ok(())
    }
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<(), UnitError> {
        for (&vr, o) in vrs.iter().zip(out) {
            *o = match vr {
                0 => self.u,
                1 => self.k * self.u + self.c,
                2 => self.k,
                3 => self.c,
                _ => return Err(bad_vr(&self.name, vr)),
            };
        }
        Ok(())
    }
    fn do_step(&mut self, _t: f64, _h: f64) -> Result<(), UnitError> {
        Ok(())
    }
    fn save_state(&mut self) -> Result<(), UnitError> {
        Ok(())
    }
    fn restore_state(&mut self) -> Result<(), UnitError> {
        Ok(())
    }
    fn reset(&mut self) -> Result<(), UnitError> {
        Ok(())
    }
}

/// `dy/dt = u` (explicit Euler, exact for held inputs). vr 0 `u`, 1 `y` (output, start 0).
#[derive(Debug, Clone)]
pub struct Integrator {
    name: String,
    u: f64,
    y: f64,
    saved: f64,
}

impl Integrator {
    /// An integrator starting at `y0`.
    pub fn new(name: &str, y0: f64) -> Self {
        Integrator {
            name: name.into(),
            u: 0.0,
            y: y0,
            saved: y0,
        }
    }
}

impl Unit for Integrator {
    fn name(&self) -> &str {
        &self.name
    }
    fn interface(&self) -> UnitInterface {
        signal_interface(Some(self.y), Vec::new(), true)
    }
    trivial_lifecycle!();
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), UnitError> {
        for (&vr, &v) in vrs.iter().zip(values) {
            match vr {
                0 => self.u = v,
                1 => self.y = v,
                _ => return Err(bad_vr(&self.name, vr)),
            }
        }
        Ok(())
    }
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<(), UnitError> {
        for (&vr, o) in vrs.iter().zip(out) {
            *o = match vr {
                0 => self.u,
                1 => self.y,
                _ => return Err(bad_vr(&self.name, vr)),
            };
        }
        Ok(())
    }
    fn do_step(&mut self, _t: f64, h: f64) -> Result<(), UnitError> {
        self.y += self.u * h;
        Ok(())
    }
    fn save_state(&mut self) -> Result<(), UnitError> {
        self.saved = self.y;
        Ok(())
    }
    fn restore_state(&mut self) -> Result<(), UnitError> {
        self.y = self.saved;
        Ok(())
    }
    fn reset(&mut self) -> Result<(), UnitError> {
        self.y = 0.0;
        Ok(())
    }
}

/// `y = t` (the time at the end of the last step). vr 0 `y` (output).
#[derive(Debug, Clone)]
pub struct Clock {
    name: String,
    t: f64,
}

impl Clock {
    /// A clock.
    pub fn new(name: &str) -> Self {
        Clock {
            name: name.into(),
            t: 0.0,
        }
    }
}

impl Unit for Clock {
    fn name(&self) -> &str {
        &self.name
    }
    fn interface(&self) -> UnitInterface {
        UnitInterface {
            variables: vec![VariableInfo::real("y", 0, Causality::Output, "s", None)],
            ports: Vec::new(),
            can_save_state: false,
            can_vary_step: true,
        }
    }
    fn setup_experiment(
        &mut self,
        start: f64,
        _: Option<f64>,
        _: Option<f64>,
    ) -> Result<(), UnitError> {
        self.t = start;
        Ok(())
    }
    fn enter_initialization(&mut self) -> Result<(), UnitError> {
        Ok(())
    }
    fn exit_initialization(&mut self) -> Result<(), UnitError> {
        Ok(())
    }
    fn set_real(&mut self, vrs: &[u32], _: &[f64]) -> Result<(), UnitError> {
        match vrs.first() {
            None => Ok(()),
            Some(&vr) => Err(bad_vr(&self.name, vr)),
        }
    }
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<(), UnitError> {
        for (&vr, o) in vrs.iter().zip(out) {
            if vr != 0 {
                return Err(bad_vr(&self.name, vr));
            }
            *o = self.t;
        }
        Ok(())
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<(), UnitError> {
        self.t = t + h;
        Ok(())
    }
}

/// A clock that ends the simulation at `stop_at`: the step that would pass it goes only
/// as far as `stop_at` and answers `fmi2Discard`; [`Unit::terminated`] then says so, as
/// `fmi2GetBooleanStatus(fmi2Terminated)` and `fmi2LastSuccessfulTime` do (FMI 2.0 4.2.3).
/// vr 0 `y` (output) = time.
#[derive(Debug, Clone)]
pub struct Stopper {
    name: String,
    stop_at: f64,
    t: f64,
    done: bool,
}

impl Stopper {
    /// A clock that stops at `stop_at`.
    pub fn new(name: &str, stop_at: f64) -> Self {
        Stopper {
            name: name.into(),
            stop_at,
            t: 0.0,
            done: false,
        }
    }
}

impl Unit for Stopper {
    fn name(&self) -> &str {
        &self.name
    }
    fn interface(&self) -> UnitInterface {
        UnitInterface {
            variables: vec![VariableInfo::real("y", 0, Causality::Output, "s", None)],
            ports: Vec::new(),
            can_save_state: false,
            can_vary_step: true,
        }
    }
    fn setup_experiment(
        &mut self,
        start: f64,
        _: Option<f64>,
        _: Option<f64>,
    ) -> Result<(), UnitError> {
        self.t = start;
        Ok(())
    }
    fn enter_initialization(&mut self) -> Result<(), UnitError> {
        Ok(())
    }
    fn exit_initialization(&mut self) -> Result<(), UnitError> {
        Ok(())
    }
    fn set_real(&mut self, vrs: &[u32], _: &[f64]) -> Result<(), UnitError> {
        match vrs.first() {
            None => Ok(()),
            Some(&vr) => Err(bad_vr(&self.name, vr)),
        }
    }
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<(), UnitError> {
        for (&vr, o) in vrs.iter().zip(out) {
            if vr != 0 {
                return Err(bad_vr(&self.name, vr));
            }
            *o = self.t;
        }
        Ok(())
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<(), UnitError> {
        if self.done || t + h > self.stop_at + 1e-12 {
            self.t = self.stop_at.max(t);
            self.done = true;
            return Err(UnitError {
                kind: FailureKind::Discard,
                message: format!(
                    "fmi2DoStep returned fmi2Discard for instance '{}'",
                    self.name
                ),
                log: vec![format!(
                    "terminated: the end at t = {} was reached",
                    self.stop_at
                )],
            });
        }
        self.t = t + h;
        Ok(())
    }
    fn terminated(&mut self) -> Option<f64> {
        self.done.then_some(self.t)
    }
}

/// A clock that answers `fmi2Discard` to any step longer than `max_step` (like an FMU whose
/// internal solver cannot take it). vr 0 `y` (output) = time.
#[derive(Debug, Clone)]
pub struct Picky {
    name: String,
    max_step: f64,
    t: f64,
    saved: f64,
    /// Steps discarded so far.
    pub discarded: u32,
}

impl Picky {
    /// Discards steps longer than `max_step` (s).
    pub fn new(name: &str, max_step: f64) -> Self {
        Picky {
            name: name.into(),
            max_step,
            t: 0.0,
            saved: 0.0,
            discarded: 0,
        }
    }
}

impl Unit for Picky {
    fn name(&self) -> &str {
        &self.name
    }
    fn interface(&self) -> UnitInterface {
        UnitInterface {
            variables: vec![VariableInfo::real("y", 0, Causality::Output, "s", None)],
            ports: Vec::new(),
            can_save_state: true,
            can_vary_step: true,
        }
    }
    trivial_lifecycle!();
    fn set_real(&mut self, vrs: &[u32], _: &[f64]) -> Result<(), UnitError> {
        match vrs.first() {
            None => Ok(()),
            Some(&vr) => Err(bad_vr(&self.name, vr)),
        }
    }
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<(), UnitError> {
        for (&vr, o) in vrs.iter().zip(out) {
            if vr != 0 {
                return Err(bad_vr(&self.name, vr));
            }
            *o = self.t;
        }
        Ok(())
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<(), UnitError> {
        if h > self.max_step * (1.0 + 1e-12) {
            self.discarded += 1;
            return Err(UnitError {
                kind: FailureKind::Discard,
                message: format!("step {h} s is longer than {} s", self.max_step),
                log: Vec::new(),
            });
        }
        self.t = t + h;
        Ok(())
    }
    fn save_state(&mut self) -> Result<(), UnitError> {
        self.saved = self.t;
        Ok(())
    }
    fn restore_state(&mut self) -> Result<(), UnitError> {
        self.t = self.saved;
        Ok(())
    }
}

/// A feed-through unit (`y = u`) that returns an error from `do_step` once `t >= fail_at`,
/// with log lines like an FMU would send.
#[derive(Debug, Clone)]
pub struct Failing {
    name: String,
    fail_at: f64,
    u: f64,
    log: Vec<String>,
}

impl Failing {
    /// Fails at `fail_at` (s).
    pub fn new(name: &str, fail_at: f64) -> Self {
        Failing {
            name: name.into(),
            fail_at,
            u: 0.0,
            log: Vec::new(),
        }
    }
}

impl Unit for Failing {
    fn name(&self) -> &str {
        &self.name
    }
    fn interface(&self) -> UnitInterface {
        signal_interface(None, Vec::new(), false)
    }
    trivial_lifecycle!();
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), UnitError> {
        if let (Some(0), Some(v)) = (vrs.first(), values.first()) {
            self.u = *v;
        }
        Ok(())
    }
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<(), UnitError> {
        for (&vr, o) in vrs.iter().zip(out) {
            *o = if vr == 0 || vr == 1 {
                self.u
            } else {
                return Err(bad_vr(&self.name, vr));
            };
        }
        Ok(())
    }
    fn do_step(&mut self, t: f64, _h: f64) -> Result<(), UnitError> {
        if t >= self.fail_at - 1e-12 {
            self.log
                .push(format!("logStatusError: solver diverged at t = {t}"));
            return Err(UnitError {
                kind: FailureKind::Error,
                message: "fmi2DoStep returned fmi2Error".into(),
                log: vec![
                    format!("logStatusError: solver diverged at t = {t}"),
                    "logStatusError: state x = inf".into(),
                ],
            });
        }
        Ok(())
    }
    fn log_messages(&self) -> Vec<String> {
        self.log.clone()
    }
}
