//! The driver's control law and its internal fixed-step solver. Knows nothing of FMI.
//!
//! One PI controller on the speed error `e = v_ref − v` gives a command `u` in −1..1:
//! `u_raw = (e + s/T_i)/band`, `u = clamp(u_raw, −1, 1)`, with the integral state `s`
//! (m) obeying `ds/dt = e + (T_i·band/T_t)·(u − u_raw)` (back-calculation anti-windup:
//! while saturated, `u_raw` is pulled to the limit with time constant `T_t`).
//! Pedals: throttle = `(u − d)/(1 − d)` for `u > d`, brake = `g·(−u − d)/(1 − d)` for
//! `u < −d`, both clamped to 0..1 — by construction never both pressed.
//! Standstill hold: with `v_ref ≤ 0` and `v < hold_speed` the brake is held at
//! `hold_brake`, throttle 0, and `s` bleeds to zero (`ds/dt = −s/T_t`) so the next
//! launch starts from a clean integral.

use energy::Integrator;
use serde::{Deserialize, Serialize};

use crate::params::DriverParams;

/// Inputs held constant over a communication step.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Inputs {
    /// Reference speed from the driving cycle (m/s).
    pub speed_ref: f64,
    /// Measured vehicle speed (m/s).
    pub speed: f64,
}

/// Pedal commands, both 0..1, never both > 0.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Pedals {
    /// Throttle (accelerator) command.
    pub throttle: f64,
    /// Brake command.
    pub brake: f64,
    /// Saturated controller output −1..1 (0 while holding).
    pub command: f64,
    /// Whether the standstill brake hold is active.
    pub holding: bool,
}

/// The driver's controller state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DriverSim {
    /// Parameters (tunable between steps).
    pub params: DriverParams,
    /// Internal scheme.
    pub integrator: Integrator,
    /// Internal step (s).
    pub internal_step: f64,
    /// Inputs of the current communication step.
    pub inputs: Inputs,
    integral: f64,
    initialized: bool,
}

impl Default for DriverSim {
    fn default() -> Self {
        Self::new(DriverParams::default())
    }
}

impl DriverSim {
    /// A driver with these parameters, Euler at 1 ms, not yet initialized.
    pub fn new(params: DriverParams) -> Self {
        Self {
            params,
            integrator: Integrator::Euler,
            internal_step: 1e-3,
            inputs: Inputs::default(),
            integral: 0.0,
            initialized: false,
        }
    }

    /// Checks the parameters and clears the integral.
    pub fn initialize(&mut self) -> Result<(), String> {
        self.check()?;
        if !(self.internal_step.is_finite() && self.internal_step > 0.0) {
            return Err(format!(
                "parameter `internal_step` must be finite and > 0 s, got {}",
                self.internal_step
            ));
        }
        self.integral = 0.0;
        self.initialized = true;
        Ok(())
    }

    /// Parameter checks, also run before every step because the gains are tunable.
    fn check(&self) -> Result<(), String> {
        let p = &self.params;
        for (name, v) in [
            ("proportional_band", p.proportional_band),
            ("integral_time", p.integral_time),
            ("tracking_time", p.tracking_time),
            ("brake_gain", p.brake_gain),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!(
                    "parameter `{name}` must be finite and > 0, got {v}"
                ));
            }
        }
        if !(0.0..0.5).contains(&p.dead_band) {
            return Err(format!(
                "parameter `dead_band` must be in [0, 0.5), got {}",
                p.dead_band
            ));
        }
        if !(0.0..=1.0).contains(&p.hold_brake) {
            return Err(format!(
                "parameter `hold_brake` must be in [0, 1], got {}",
                p.hold_brake
            ));
        }
        if !(p.hold_speed.is_finite() && p.hold_speed >= 0.0) {
            return Err(format!(
                "parameter `hold_speed` must be finite and >= 0 m/s, got {}",
                p.hold_speed
            ));
        }
        Ok(())
    }

    fn holding(&self, u: &Inputs) -> bool {
        u.speed_ref <= 0.0 && u.speed < self.params.hold_speed
    }

    fn raw_command(&self, integral: f64, u: &Inputs) -> f64 {
        let error = u.speed_ref - u.speed;
        (error + integral / self.params.integral_time) / self.params.proportional_band
    }

    /// Rate of the integral state.
    fn integral_rate(&self, integral: f64, u: &Inputs) -> f64 {
        let p = &self.params;
        if self.holding(u) {
            return -integral / p.tracking_time;
        }
        let raw = self.raw_command(integral, u);
        let saturated = raw.clamp(-1.0, 1.0);
        (u.speed_ref - u.speed)
            + p.integral_time * p.proportional_band / p.tracking_time * (saturated - raw)
    }

    fn pedals_at(&self, integral: f64, u: &Inputs) -> Pedals {
        let p = &self.params;
        if self.holding(u) {
            return Pedals {
                throttle: 0.0,
                brake: p.hold_brake,
                command: 0.0,
                holding: true,
            };
        }
        let command = self.raw_command(integral, u).clamp(-1.0, 1.0);
        let span = 1.0 - p.dead_band;
        let (throttle, brake) = if command > p.dead_band {
            (((command - p.dead_band) / span).min(1.0), 0.0)
        } else if command < -p.dead_band {
            (
                0.0,
                (p.brake_gain * (-command - p.dead_band) / span).min(1.0),
            )
        } else {
            (0.0, 0.0)
        };
        Pedals {
            throttle,
            brake,
            command,
            holding: false,
        }
    }

    /// Advances by `step` (an integer multiple of the internal step) with the present
    /// inputs held.
    pub fn advance(&mut self, step: f64) -> Result<(), String> {
        if !self.initialized {
            return Err("driver not initialized (exit_initialization not called)".into());
        }
        self.check()?;
        let u = self.inputs;
        if !u.speed_ref.is_finite() || !u.speed.is_finite() {
            return Err(format!(
                "non-finite input: speed_ref = {} m/s, speed = {} m/s",
                u.speed_ref, u.speed
            ));
        }
        let n = energy::substeps(step, self.internal_step)?;
        let h = step / n as f64;
        let mut x = [self.integral];
        for _ in 0..n {
            self.integrator.step(1, 0.0, &mut x, h, |_, x, dx| {
                dx[0] = self.integral_rate(x[0], &u)
            });
        }
        if !x[0].is_finite() {
            return Err(format!(
                "driver integral became non-finite with internal step {h} s: reduce internal_step"
            ));
        }
        self.integral = x[0];
        Ok(())
    }

    /// Pedal commands for the present integral and inputs (the speed error feeds
    /// through directly, so they follow inputs set after the last step).
    pub fn pedals(&self) -> Pedals {
        self.pedals_at(self.integral, &self.inputs)
    }

    /// The integral state `s` (m).
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// Number of continuous states: the PI integral.
    pub fn n_states(&self) -> usize {
        1
    }
}
