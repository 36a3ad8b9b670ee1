//! Parameters of the engine unit: Navistar T444E-type 7.3 L V8 turbo diesel, 210 hp
//! rating (parameters.md §2, §3). SI units throughout; the source id (S1..S15 of
//! parameters.md) and confidence (A published, B analog, C estimate, U unverified) are
//! given per field.

use serde::{Deserialize, Serialize};

/// rad/s per rpm.
pub const RAD_S_PER_RPM: f64 = std::f64::consts::PI / 30.0;

/// Engine speeds (rpm) of the full-load torque curve A (parameters.md §2).
pub const FULL_LOAD_RPM: [f64; 13] = [
    700.0, 1000.0, 1200.0, 1400.0, 1500.0, 1600.0, 1800.0, 2000.0, 2200.0, 2300.0, 2400.0, 2600.0,
    2850.0,
];

/// Full-load brake torque (N·m) of curve A at [`FULL_LOAD_RPM`]: T444E 210 hp estimate
/// anchored to S2 (540 lb·ft @ 1500, 215 hp @ 2400, governed 2600); conf C. The segment
/// 2600 -> 2850 rpm is the governor droop to zero brake torque at high idle.
pub const FULL_LOAD_TORQUE: [f64; 13] = [
    420.0, 560.0, 640.0, 715.0, 732.0, 730.0, 720.0, 700.0, 670.0, 655.0, 637.0, 560.0, 0.0,
];

/// Every parameter of the engine unit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EngineParams {
    /// `J`: everything that turns rigidly with the crank (kg·m²): crank, flexplate and
    /// damper 1.0 (S12 FMTV 6.6 L: 1.1; S13 OM936 crank only 0.43; conf C) plus the
    /// torque-converter pump — impeller, housing and ½ fluid — 0.35 (parameters.md §4,
    /// conf C), bolted to the flexplate. The Drivetrain unit starts at the fluid coupling
    /// and has no pump inertia, so it is lumped here: 1.35.
    pub j: f64,
    /// `B_T0`: constant term of the motoring friction T_f = T0 + c1·ω + c2·ω² (N·m).
    /// 50 N·m (= 50 + 0.015 n + 6e-6 n², n in rpm); S12 loss map as analog; conf C.
    pub friction_t0: f64,
    /// `B_c1`: linear friction coefficient (N·m·s/rad). 0.015 N·m/rpm = 0.1432; S12; conf C.
    pub friction_c1: f64,
    /// `B_c2`: quadratic friction coefficient (N·m·s²/rad² = kg·m²).
    /// 6e-6 N·m/rpm² = 5.471e-4; S12; conf C.
    pub friction_c2: f64,
    /// `T_acc`: accessory drag (alternator, steering pump, fan off), lumped into the
    /// friction element (N·m). 20 N·m (range 15–25); conf C. With it the Willans line
    /// gives idle fuel ≈ 0.33 g/s as parameters.md states.
    pub accessory_torque: f64,
    /// `B_omega_s`: speed below which friction fades smoothly to zero through
    /// tanh(ω/ω_s), so that a stopped crank does not chatter (rad/s). 1 rad/s; numerical.
    pub friction_smoothing_speed: f64,
    /// `eta_i`: indicated efficiency of the Willans line ṁ_f = T_i·ω/(η_i·LHV) (-).
    /// 0.43; parameters.md §2; conf C (gives BSFC ≈ 220 g/kWh at peak torque).
    pub indicated_efficiency: f64,
    /// Lower heating value of diesel (J/kg). 42.8 MJ/kg; standard; conf A.
    /// (Not an FMI parameter: J/kg is not in the project's unit list.)
    pub lower_heating_value: f64,
    /// Injections per crank revolution: 8 cylinders, 4-stroke -> 4 (-). Not an FMI parameter.
    pub injections_per_rev: f64,
    /// Swept volume of the engine (m³). 7.3 L; S2; conf A. Not an FMI parameter (m³ is
    /// not in the unit list).
    pub displacement: f64,
    /// Number of cylinders (-). 8; S2; conf A.
    pub cylinders: f64,
    /// Volumetric efficiency referred to intake-manifold density (-). 0.85; conf C.
    pub volumetric_efficiency: f64,
    /// Intake-manifold temperature after the intercooler (K). 330 K; conf C.
    pub manifold_temperature: f64,
    /// Ambient pressure (Pa). 101 325 Pa; standard.
    pub ambient_pressure: f64,
    /// `AFR_min`: smoke limit, minimum air/fuel ratio in transients (-). 18; §3; conf C.
    pub afr_min: f64,
    /// `p_boost_max`: maximum (wastegate) boost, gauge (Pa). 1.35 bar; §3; conf C.
    pub boost_max: f64,
    /// `tau_turbo`: turbo spool time constant (s). 1.0 (range 0.8–1.5); §3; conf C.
    pub tau_turbo: f64,
    /// `fuel_rate_wastegate`: fuel rate at which the steady boost reaches `p_boost_max`
    /// (exhaust energy ∝ fuel flow; the wastegate caps it) (kg/s). 6 g/s ≈ 85 % of the
    /// full-load fuel rate at 1500 rpm; conf C.
    pub fuel_rate_wastegate: f64,
    /// `injection_lag_cycles`: fuel-to-torque lag in engine cycles (2 revolutions each);
    /// first-order time constant = cycles·4π/ω (-). 1 cycle (45 ms @ 2600, 170 ms @ 700);
    /// §3; conf C.
    pub injection_lag_cycles: f64,
    /// `tau_injection_max`: cap on the injection lag when the crank nearly stops (s). 0.5 s.
    pub injection_lag_max: f64,
    /// `fuel_cut_speed`: speed above high idle where the governor has cut fuel to zero
    /// (rad/s). 2900 rpm; conf C (the droop 2600 -> 2850 rpm in curve A, then fuel off).
    pub fuel_cut_speed: f64,
    /// `omega_idle`: low-idle speed set point (rad/s). 700 rpm; §2; conf C.
    pub omega_idle: f64,
    /// `idle_kp`: idle-governor proportional gain, indicated torque per speed error
    /// (N·m·s/rad). 15; tuned: a 87 N·m converter load step at idle sags to 630 rpm, overshoot < 3 rpm
    /// (the one-cycle injection lag, 170 ms at 700 rpm, limits what a higher gain buys).
    pub idle_kp: f64,
    /// `idle_ki`: idle-governor integral gain (N·m/rad). 40; tuned.
    pub idle_ki: f64,
    /// `idle_band`: the idle integrator runs only below ω_idle + band, so it keeps the
    /// last idle load while the engine runs fast (rad/s). 20 rad/s ≈ 190 rpm; conf C.
    pub idle_band: f64,
    /// `idle_torque_max`: authority of the idle governor, indicated torque (N·m). 300; conf C.
    pub idle_torque_max: f64,
    /// `omega_start`: crank speed at the start (rad/s). 700 rpm (idling).
    pub omega_start: f64,
}

impl Default for EngineParams {
    fn default() -> Self {
        Self {
            j: 1.35,
            friction_t0: 50.0,
            friction_c1: 0.015 / RAD_S_PER_RPM,
            friction_c2: 6e-6 / (RAD_S_PER_RPM * RAD_S_PER_RPM),
            accessory_torque: 20.0,
            friction_smoothing_speed: 1.0,
            indicated_efficiency: 0.43,
            lower_heating_value: 42.8e6,
            injections_per_rev: 4.0,
            displacement: 7.3e-3,
            cylinders: 8.0,
            volumetric_efficiency: 0.85,
            manifold_temperature: 330.0,
            ambient_pressure: 101_325.0,
            afr_min: 18.0,
            boost_max: 1.35e5,
            tau_turbo: 1.0,
            fuel_rate_wastegate: 6e-3,
            injection_lag_cycles: 1.0,
            injection_lag_max: 0.5,
            fuel_cut_speed: 2900.0 * RAD_S_PER_RPM,
            omega_idle: 700.0 * RAD_S_PER_RPM,
            idle_kp: 15.0,
            idle_ki: 40.0,
            idle_band: 20.0,
            idle_torque_max: 300.0,
            omega_start: 700.0 * RAD_S_PER_RPM,
        }
    }
}
