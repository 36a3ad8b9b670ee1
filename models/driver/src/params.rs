//! Parameters of the driver unit. Controller settings, not vehicle data: sources are
//! "tuned" (chosen so the truck follows the cycle of `systems/class6-truck/`), conf C.

use serde::{Deserialize, Serialize};

/// Every parameter of the driver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DriverParams {
    /// `proportional_band`: speed error that gives full pedal from the P term alone
    /// (m/s); the proportional gain is 1/band per m/s. 1.0 m/s; tuned. Smaller = stiffer.
    pub proportional_band: f64,
    /// `integral_time`: PI reset time (s). 4 s; tuned. Smaller = faster removal of the
    /// steady error (cruise throttle, brake on a grade), more overshoot.
    pub integral_time: f64,
    /// `tracking_time`: anti-windup back-calculation time constant (s): while the pedal
    /// command is saturated the integral is pulled back so that the unsaturated command
    /// tracks the limit with this time constant. 0.5 s; tuned (≈ √(T_i·T_d) rule with no D).
    pub tracking_time: f64,
    /// `dead_band`: band of the controller output around zero where neither pedal is
    /// pressed, so throttle and brake never overlap (-). 0.02; tuned.
    pub dead_band: f64,
    /// `brake_gain`: brake command per unit of negative controller output beyond the dead
    /// band, relative to the throttle's (-). 1.0.
    pub brake_gain: f64,
    /// `hold_brake`: brake command held while the reference is zero and the vehicle is
    /// (nearly) stopped (-). 0.3; tuned (holds the truck against an idling, stalled
    /// torque converter).
    pub hold_brake: f64,
    /// `hold_speed`: below this measured speed with a zero reference the brake is held
    /// (m/s). 0.1 m/s.
    pub hold_speed: f64,
}

impl Default for DriverParams {
    fn default() -> Self {
        Self {
            proportional_band: 1.0,
            integral_time: 4.0,
            tracking_time: 0.5,
            dead_band: 0.02,
            brake_gain: 1.0,
            hold_brake: 0.3,
            hold_speed: 0.1,
        }
    }
}
