//! Engine equations and the unit's internal fixed-step solver. Knows nothing of FMI.
//!
//! Crank: `J dω/dt = T_i − T_B − T_load`, where
//! - `T_i = k_T·q` is the indicated torque of the delivered fuel per injection `q`
//!   (Willans line: indicated work = η_i·LHV·fuel, so `k_T = η_i·LHV·z/(2π)` with `z`
//!   injections per revolution), the source of the unit's power;
//! - `T_B = (T0 + c1|ω| + c2ω² + T_acc)·tanh(ω/ω_s)` is the friction element `Engine\B`
//!   (motoring friction incl. pumping, plus accessory drag), `P_B = T_B·ω ≥ 0`;
//! - `T_load` is the torque-converter pump load at the `crankshaft` port (power leaves).
//!
//! Fuel-injection controller (continuous states, not energy elements):
//! - pedal fuel `throttle·q_full(ω)`, where `q_full` is the fuel that yields curve A's
//!   brake torque with the nominal friction, so the full-load line *is* curve A
//!   including the governor droop 2600 -> 2850 rpm, then fuel cut at `fuel_cut_speed`;
//! - low-idle PI governor (friction feed-forward + PI on `ω_idle − ω`, conditional
//!   integration) combined by `max` with the pedal fuel (min-max governor);
//! - smoke limit `q ≤ m_air(boost)/AFR_min` with first-order boost
//!   `dp/dt = (p_ss(ṁ_f) − p)/τ_turbo` (turbo lag);
//! - injection lag: `dq/dt = (q_cmd − q)/τ_inj`, `τ_inj = cycles·4π/ω`.
//!
//! Power balance per internal step (exact energy bookkeeping): the indicated power in
//! equals the port power out plus the change of kinetic energy ½Jω² plus the friction
//! dissipation; `power_residual` is the mismatch of the last internal step divided by
//! its length, i.e. the integration error of the energy balance.

use energy::{ActivityMeter, Integrator, RemovalSet, interp1};
use serde::{Deserialize, Serialize};

use crate::elements::{B, ELEMENTS, J};
use crate::params::{EngineParams, FULL_LOAD_RPM, FULL_LOAD_TORQUE, RAD_S_PER_RPM};

/// Number of entries of the state vector.
pub const N_X: usize = 5;
/// State index: crank speed ω (rad/s).
pub const OMEGA: usize = 0;
/// State index: delivered fuel per injection q (kg), after the injection lag.
pub const FUEL: usize = 1;
/// State index: boost pressure, gauge (Pa).
pub const BOOST: usize = 2;
/// State index: idle-governor integral (indicated torque, N·m).
pub const IDLE: usize = 3;
/// State index: fuel mass used (kg).
pub const FUEL_MASS: usize = 4;

/// Specific gas constant of air (J/(kg·K)).
const R_AIR: f64 = 287.05;
/// Points of the full-load fuel table: curve A plus the fuel-cut point.
const N_FULL: usize = FULL_LOAD_RPM.len() + 1;

/// Inputs held constant over a communication step.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Inputs {
    /// Driver demand 0..1 (values outside are clamped).
    pub throttle: f64,
    /// Load torque at the crankshaft (N·m), positive opposing positive speed.
    pub load_torque: f64,
}

/// Everything the equations give at one state and input.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Eval {
    /// Indicated torque (N·m).
    pub indicated_torque: f64,
    /// Friction torque of `Engine\B` (N·m), zero when removed.
    pub friction_torque: f64,
    /// Brake torque = indicated − friction (N·m).
    pub brake_torque: f64,
    /// Fuel rate (kg/s).
    pub fuel_rate: f64,
    /// Fuel per injection commanded by the controller before the lag (kg).
    pub fuel_command: f64,
    /// Smoke-limited fuel per injection at the present boost (kg).
    pub fuel_smoke_limit: f64,
    /// Indicated (fuel-derived) power entering the crank (W).
    pub indicated_power: f64,
    /// Power of `Engine\J`: rate of kinetic energy J·ω·dω/dt (W).
    pub p_j: f64,
    /// Power of `Engine\B`: friction dissipation T_B·ω ≥ 0 (W).
    pub p_b: f64,
    /// Power leaving through the crankshaft port, load_torque·ω (W).
    pub port_power_out: f64,
    /// State derivative.
    pub dx: [f64; N_X],
}

/// Why the configuration cannot run.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError(pub String);

/// Quantities derived from the parameters at initialization.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
struct Derived {
    /// Indicated torque per kg of fuel per injection (N·m/kg).
    k_t: f64,
    /// Full-load table speeds (rad/s).
    full_omega: [f64; N_FULL],
    /// Full-load fuel per injection (kg).
    full_fuel: [f64; N_FULL],
    /// Trapped air per injection per Pa of manifold pressure (kg/Pa).
    air_per_pa: f64,
}

/// The engine unit's physics and solver state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EngineSim {
    /// Parameters (set before [`EngineSim::initialize`]).
    pub params: EngineParams,
    /// Removed elements (indices into [`ELEMENTS`]).
    pub removed: RemovalSet,
    /// Internal scheme.
    pub integrator: Integrator,
    /// Internal step (s).
    pub internal_step: f64,
    /// Inputs of the current communication step.
    pub inputs: Inputs,
    derived: Derived,
    x: [f64; N_X],
    now: Eval,
    meters: [ActivityMeter; 2],
    power_residual: f64,
    initialized: bool,
}

impl Default for EngineSim {
    fn default() -> Self {
        Self::new(EngineParams::default())
    }
}

impl EngineSim {
    /// A not yet initialized engine with these parameters, Euler at 1 ms.
    pub fn new(params: EngineParams) -> Self {
        Self {
            params,
            removed: RemovalSet::NONE,
            integrator: Integrator::Euler,
            internal_step: 1e-3,
            inputs: Inputs::default(),
            derived: Derived::default(),
            x: [0.0; N_X],
            now: Eval::default(),
            meters: [ActivityMeter::default(); 2],
            power_residual: 0.0,
            initialized: false,
        }
    }

    /// Checks the parameters and removal set, derives the maps and sets the initial
    /// state: crank at `omega_start`, controller in steady state for the present inputs
    /// (so an engine started idling against a load does not first dip).
    pub fn initialize(&mut self) -> Result<(), ConfigError> {
        if self.removed.contains(J) {
            return Err(ConfigError(format!(
                "removing `{}` is ill-posed: the crankshaft port takes the load torque as input and returns the \
                 crank speed, which only the crank inertia (engine plus converter pump) can integrate; a massless \
                 crank would need the speed as an input. Keep `{}`, or move the inertia into the Drivetrain unit \
                 and swap the crankshaft port's causality there",
                ELEMENTS[J].name, ELEMENTS[J].name
            )));
        }
        self.check_parameters()?;
        if !self.inputs.throttle.is_finite() || !self.inputs.load_torque.is_finite() {
            return Err(ConfigError(format!(
                "non-finite start input: throttle = {}, load_torque = {} N.m",
                self.inputs.throttle, self.inputs.load_torque
            )));
        }
        let p = &self.params;
        let k_t = p.indicated_efficiency * p.lower_heating_value * p.injections_per_rev
            / (2.0 * std::f64::consts::PI);
        let mut full_omega = [0.0; N_FULL];
        let mut full_fuel = [0.0; N_FULL];
        for i in 0..FULL_LOAD_RPM.len() {
            let omega = FULL_LOAD_RPM[i] * RAD_S_PER_RPM;
            full_omega[i] = omega;
            full_fuel[i] = ((FULL_LOAD_TORQUE[i] + nominal_loss(p, omega)) / k_t).max(0.0);
        }
        full_omega[N_FULL - 1] = p.fuel_cut_speed;
        full_fuel[N_FULL - 1] = 0.0;
        let cylinder_volume = p.displacement / p.cylinders;
        let air_per_pa =
            p.volumetric_efficiency * cylinder_volume / (R_AIR * p.manifold_temperature);
        self.derived = Derived {
            k_t,
            full_omega,
            full_fuel,
            air_per_pa,
        };

        self.x = [0.0; N_X];
        self.x[OMEGA] = self.params.omega_start;
        self.settle_controller();
        self.now = self.eval(&self.x, &self.inputs);
        self.meters = [ActivityMeter::default(); 2];
        for (i, m) in self.meters.iter_mut().enumerate() {
            m.reset_power(if i == J { self.now.p_j } else { self.now.p_b });
        }
        self.power_residual = 0.0;
        self.initialized = true;
        Ok(())
    }

    fn check_parameters(&self) -> Result<(), ConfigError> {
        let p = &self.params;
        let positive: [(&str, f64); 13] = [
            ("J", p.j),
            ("eta_i", p.indicated_efficiency),
            ("lower heating value", p.lower_heating_value),
            ("injections per revolution", p.injections_per_rev),
            ("displacement", p.displacement),
            ("cylinders", p.cylinders),
            ("volumetric efficiency", p.volumetric_efficiency),
            ("manifold temperature", p.manifold_temperature),
            ("AFR_min", p.afr_min),
            ("tau_turbo", p.tau_turbo),
            ("fuel_rate_wastegate", p.fuel_rate_wastegate),
            ("injection_lag_max", p.injection_lag_max),
            ("B_omega_s", p.friction_smoothing_speed),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(ConfigError(format!(
                    "parameter `{name}` must be finite and > 0, got {v}"
                )));
            }
        }
        let non_negative: [(&str, f64); 13] = [
            ("B_T0", p.friction_t0),
            ("B_c1", p.friction_c1),
            ("B_c2", p.friction_c2),
            ("T_acc", p.accessory_torque),
            ("ambient pressure", p.ambient_pressure),
            ("p_boost_max", p.boost_max),
            ("injection_lag_cycles", p.injection_lag_cycles),
            ("omega_idle", p.omega_idle),
            ("idle_kp", p.idle_kp),
            ("idle_ki", p.idle_ki),
            ("idle_band", p.idle_band),
            ("idle_torque_max", p.idle_torque_max),
            ("omega_start", p.omega_start),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ConfigError(format!(
                    "parameter `{name}` must be finite and >= 0, got {v}"
                )));
            }
        }
        if p.indicated_efficiency > 1.0 {
            return Err(ConfigError(format!(
                "parameter `eta_i` must be <= 1, got {}",
                p.indicated_efficiency
            )));
        }
        let high_idle = FULL_LOAD_RPM[FULL_LOAD_RPM.len() - 1] * RAD_S_PER_RPM;
        if !(p.fuel_cut_speed.is_finite() && p.fuel_cut_speed > high_idle) {
            return Err(ConfigError(format!(
                "parameter `fuel_cut_speed` must be above high idle {high_idle} rad/s (2850 rpm), got {}",
                p.fuel_cut_speed
            )));
        }
        if !(self.internal_step.is_finite() && self.internal_step > 0.0) {
            return Err(ConfigError(format!(
                "parameter `internal_step` must be finite and > 0 s, got {}",
                self.internal_step
            )));
        }
        Ok(())
    }

    /// Puts fuel lag, boost and idle integral at the steady state of the present crank
    /// speed and inputs (as if the engine had been running there for a while).
    fn settle_controller(&mut self) {
        self.x[IDLE] = 0.0;
        self.x[BOOST] = 0.0;
        // A few fixed-point sweeps: the idle integral that balances the load, the fuel
        // that follows, the boost that this fuel rate gives.
        for _ in 0..50 {
            let omega = self.x[OMEGA];
            if omega < self.params.omega_idle + self.params.idle_band {
                let needed = self.friction_torque(omega) + self.inputs.load_torque;
                let feed_forward = nominal_loss(&self.params, omega.max(0.0));
                let error = self.params.omega_idle - omega;
                let limit = self.params.idle_torque_max;
                self.x[IDLE] =
                    (needed - feed_forward - self.params.idle_kp * error).clamp(-limit, limit);
            }
            let ev = self.eval(&self.x, &self.inputs);
            self.x[FUEL] = ev.fuel_command;
            let ev = self.eval(&self.x, &self.inputs);
            self.x[BOOST] = self.steady_boost(ev.fuel_rate);
        }
    }

    fn steady_boost(&self, fuel_rate: f64) -> f64 {
        self.params.boost_max * (fuel_rate / self.params.fuel_rate_wastegate).clamp(0.0, 1.0)
    }

    /// Friction torque of `Engine\B` at crank speed ω (zero when removed).
    fn friction_torque(&self, omega: f64) -> f64 {
        if self.removed.contains(B) {
            0.0
        } else {
            nominal_loss(&self.params, omega.abs())
                * (omega / self.params.friction_smoothing_speed).tanh()
        }
    }

    /// Full-load fuel per injection at crank speed ω (kg): curve A with governor droop.
    pub fn full_load_fuel(&self, omega: f64) -> f64 {
        interp1(&self.derived.full_omega, &self.derived.full_fuel, omega).max(0.0)
    }

    /// The equations at state `x` and inputs `u`.
    pub fn eval(&self, x: &[f64; N_X], u: &Inputs) -> Eval {
        let p = &self.params;
        let d = &self.derived;
        let omega = x[OMEGA];
        let fuel = x[FUEL].max(0.0);
        let boost = x[BOOST];
        let idle_integral = x[IDLE];

        // Pedal: fraction of the full-load fuel (min-max governor).
        let full = self.full_load_fuel(omega);
        let pedal_fuel = u.throttle.clamp(0.0, 1.0) * full;

        // Low-idle governor: friction feed-forward + PI, output limited to its authority.
        let error = p.omega_idle - omega;
        let raw = nominal_loss(p, omega.max(0.0)) + p.idle_kp * error + idle_integral;
        let idle_torque = raw.clamp(0.0, p.idle_torque_max);
        let idle_fuel = idle_torque / d.k_t;
        let idle_in_control = idle_fuel >= pedal_fuel && omega < p.omega_idle + p.idle_band;
        let saturated = (raw >= p.idle_torque_max && error > 0.0) || (raw <= 0.0 && error < 0.0);
        let at_bound = (idle_integral >= p.idle_torque_max && error > 0.0)
            || (idle_integral <= -p.idle_torque_max && error < 0.0);
        let d_idle = if idle_in_control && !saturated && !at_bound {
            p.idle_ki * error
        } else {
            0.0
        };

        // Smoke limit from the trapped air at the present boost.
        let manifold_pressure = p.ambient_pressure + boost.max(0.0);
        let smoke = d.air_per_pa * manifold_pressure / p.afr_min;
        let command = pedal_fuel.max(idle_fuel).min(full).min(smoke);

        // One engine cycle (two revolutions) of lag between command and torque.
        let lag = if omega > 0.0 {
            (p.injection_lag_cycles * 4.0 * std::f64::consts::PI / omega).min(p.injection_lag_max)
        } else {
            p.injection_lag_max
        };
        let d_fuel = if lag > 0.0 {
            (command - x[FUEL]) / lag
        } else {
            0.0
        };

        // Combustion only while the crank turns forward.
        let turning = omega.max(0.0);
        let fuel_rate = fuel * p.injections_per_rev * turning / (2.0 * std::f64::consts::PI);
        let indicated_torque = if omega > 0.0 { d.k_t * fuel } else { 0.0 };
        let d_boost = (self.steady_boost(fuel_rate) - boost) / p.tau_turbo;

        let friction_torque = self.friction_torque(omega);
        let d_omega = (indicated_torque - friction_torque - u.load_torque) / p.j;

        Eval {
            indicated_torque,
            friction_torque,
            brake_torque: indicated_torque - friction_torque,
            fuel_rate,
            fuel_command: command,
            fuel_smoke_limit: smoke,
            indicated_power: indicated_torque * omega,
            p_j: p.j * omega * d_omega,
            p_b: friction_torque * omega,
            port_power_out: u.load_torque * omega,
            dx: [d_omega, d_fuel, d_boost, d_idle, fuel_rate],
        }
    }

    /// Advances by `step` (an integer multiple of the internal step) with the present
    /// inputs held constant.
    pub fn advance(&mut self, step: f64) -> Result<(), String> {
        if !self.initialized {
            return Err("engine not initialized (exit_initialization not called)".into());
        }
        if !self.inputs.throttle.is_finite() || !self.inputs.load_torque.is_finite() {
            return Err(format!(
                "non-finite input: throttle = {}, load_torque = {} N.m",
                self.inputs.throttle, self.inputs.load_torque
            ));
        }
        let n = energy::substeps(step, self.internal_step)?;
        let h = step / n as f64;
        let inputs = self.inputs;
        // Inputs jump at communication points: restart the power records there.
        self.now = self.eval(&self.x, &inputs);
        self.meters[J].reset_power(self.now.p_j);
        self.meters[B].reset_power(self.now.p_b);
        for _ in 0..n {
            let before = self.now;
            let omega0 = self.x[OMEGA];
            let mut x = self.x;
            let this = &*self;
            // `now` is the evaluation at this state with these inputs: the first stage.
            let mut first = Some(self.now.dx);
            self.integrator.step(N_X, 0.0, &mut x, h, |_, x, dx| {
                *dx = match first.take() {
                    Some(d) => d,
                    None => this.eval(x, &inputs).dx,
                }
            });
            if x.iter().any(|v| !v.is_finite()) {
                return Err(format!(
                    "engine state became non-finite (crank speed {} rad/s) with internal step {h} s: reduce internal_step",
                    x[OMEGA]
                ));
            }
            self.x = x;
            let after = self.eval(&self.x, &inputs);
            let omega1 = self.x[OMEGA];
            let trapezoid = |a: f64, b: f64| 0.5 * (a + b) * h;
            let source = trapezoid(before.indicated_power, after.indicated_power);
            let port = trapezoid(before.port_power_out, after.port_power_out);
            let friction = trapezoid(before.p_b, after.p_b);
            let kinetic = 0.5 * self.params.j * (omega1 * omega1 - omega0 * omega0);
            self.power_residual = (source - port - friction - kinetic) / h;
            self.meters[J].record(after.p_j, h);
            self.meters[B].record(after.p_b, h);
            self.now = after;
        }
        Ok(())
    }

    /// Number of continuous states of the configuration: crank speed, delivered fuel
    /// (injection lag), boost, idle integral and the fuel-mass integral.
    pub fn n_states(&self) -> usize {
        N_X
    }

    /// The state vector (see the `*` index constants).
    pub fn state(&self) -> &[f64; N_X] {
        &self.x
    }

    /// The equations evaluated at the present state and inputs.
    pub fn current(&self) -> &Eval {
        &self.now
    }

    /// Power (W) and activity (J) of element `i` (zero when removed).
    pub fn meter(&self, i: usize) -> ActivityMeter {
        if self.removed.contains(i) {
            ActivityMeter::default()
        } else {
            self.meters[i]
        }
    }

    /// Energy-balance mismatch of the last internal step divided by its length (W).
    pub fn power_residual(&self) -> f64 {
        self.power_residual
    }

    /// Whether [`EngineSim::initialize`] succeeded.
    pub fn is_initialized(&self) -> bool {
        self.initialized
    }

    /// Indicated torque per kg of fuel per injection (N·m/kg).
    pub fn torque_per_fuel(&self) -> f64 {
        self.derived.k_t
    }
}

/// Motoring friction plus accessory drag at speed ω ≥ 0 with the nominal parameters
/// (what the engine controller assumes, independent of structural removal) (N·m).
pub fn nominal_loss(p: &EngineParams, omega: f64) -> f64 {
    p.friction_t0 + p.friction_c1 * omega + p.friction_c2 * omega * omega + p.accessory_torque
}
