//! Parameters of the drivetrain unit with their documented defaults.
//!
//! Every field says what it means, its unit and where the value comes from: source ids
//! S1..S15 and confidence codes A/B/C/U refer to `shared/spec/parameters.md`. Values
//! marked "derived" follow from other parameters by the formula given. SI units.

use serde::{Deserialize, Serialize};

/// rpm -> rad/s.
pub const RPM: f64 = std::f64::consts::PI / 30.0;

/// All parameters of the drivetrain unit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Params {
    // --- torque converter (Allison TC290), parameters.md §4 ---
    /// Capacity factor at stall K0 = n_pump / sqrt(T_pump), in rpm/sqrt(N·m) (the customary
    /// unit of TC data; 75 -> stall near 1990 rpm at 700 N·m). Source §4, C.
    pub tc_k0_rpm: f64,
    /// Stall torque ratio TR0 = T_turbine / T_pump at speed ratio 0 (-). TC290: 1.72, S5/S7, A.
    /// The tabulated TR(SR) curve is rescaled so that TR(0) = TR0 and TR(0.85) stays 1.
    pub tc_tr0: f64,
    /// Turbine inertia plus the part of the input gearing that turns at turbine speed
    /// (kg·m²). 0.15, §4 (ADVISOR car TC scaled), C.
    pub j_turbine: f64,

    // --- transmission (Allison AT545), parameters.md §5 ---
    /// Gear ratios 1st..4th (input speed / output speed, -). 3.45/2.25/1.41/1.00, S6, B.
    pub gear_ratios: [f64; 4],
    /// Torque-proportional loss factor f_T of the gear transformer per gear (-):
    /// T_loss,in = f_T·|T_in|. VECTO fallback (S9 App. 8): 0.04 for 1st-3rd, 0.01 in 4th
    /// (direct), A as a generic rule / B for the AT545.
    pub gear_loss_factor: [f64; 4],
    /// Drag torque T_d of the VECTO loss rule at the transmission input (N·m):
    /// churning = T_d·g_gear·(1 + n_in/1000 rpm). T_d = 0.015·T_max,in with T_max,in ≈ 750 N·m,
    /// S9 App. 8, A (rule) / C (T_max,in).
    pub churning_t_d: f64,
    /// Gear-dependent churning factor g_gear per gear (-): 1 in 1st-3rd; 0.5 in 4th, where
    /// the planetary sets turn as a block and mesh spin losses vanish. C (estimate).
    pub churning_gear_factor: [f64; 4],
    /// Charging (front) pump torque at engine speed (N·m): Δp·V_d/(2π η_m) with 0.95 MPa,
    /// 30 cm³/rev, η_m 0.75 -> ≈ 6 N·m. §5, C.
    pub t_charging: f64,
    /// Inertia of the input gearing/clutch drums (node I1, input speed) (kg·m²). 0.10, §5
    /// ("input gearing"), C.
    pub j_trans_1: f64,
    /// Inertia of the output gearing, carrier and output shaft (node I2, output speed)
    /// (kg·m²). 0.08, C (estimate: planetary carrier + output shaft, AT545 159 kg dry).
    pub j_trans_2: f64,
    /// Input (turbine) shaft torsional stiffness, turbine -> I1 (N·m/rad). Ø30 mm × 0.3 m
    /// steel: G·J/L = 79.3 GPa·7.95e-8 m⁴/0.3 m ≈ 2.1e4 -> 2.0e4, C (computed).
    pub k_trans_1: f64,
    /// Planetary gear-set (mesh) torsional stiffness between I1 and the gear transformer,
    /// referred to the input speed (N·m/rad). 5.0e4, C (estimate).
    pub k_trans_2: f64,
    /// Output shaft stiffness, I2 -> first propshaft node (N·m/rad). Ø45 mm × 0.25 m
    /// steel ≈ 1.3e5 -> 1.0e5 with splines, C (computed).
    pub k_trans_3: f64,
    /// Structural damping parallel to C1 (N·m·s/rad). Derived: 2ζ·sqrt(k·J_eff), ζ = 0.04,
    /// J_eff = J_turbine·J_I1/(J_turbine + J_I1) -> 2.8 (§6 damping ratio, C).
    pub c_trans_1: f64,
    /// Damping parallel to C2 (N·m·s/rad). Derived as for C1 with I2 reflected through 1st
    /// gear -> 1.4, C.
    pub c_trans_2: f64,
    /// Damping parallel to C3 (N·m·s/rad). Derived (ζ = 0.04) -> 4.0, C.
    pub c_trans_3: f64,

    // --- propshafts, differential, axle shafts, parameters.md §6-§7 ---
    /// Propshaft node 1: transmission output yoke + half of the front tube (kg·m²). 0.035,
    /// §6 (0.09 total incl. yokes, S13 DANA 0.0965), B/C.
    pub j_prop_1: f64,
    /// Propshaft node 2: U-joint/centre bearing + two half tubes (kg·m²). 0.045, §6, B/C.
    pub j_prop_2: f64,
    /// Propshaft node 3: rear half tube, rear yoke, pinion flange and pinion (0.02, §7)
    /// (kg·m²). 0.06, B/C.
    pub j_prop_3: f64,
    /// Carrier, ring gear and half the axle shafts at axle speed (kg·m²). 0.5 (§7) + 0.05
    /// (§6) = 0.55, C.
    pub j_axle: f64,
    /// Stiffness of each 1.5 m propshaft segment (N·m/rad). 1.3e5 (GJ 2.0e5 N·m²/rad /
    /// 1.5 m), §6, C.
    pub k_prop_1: f64,
    /// Second propshaft segment (N·m/rad). 1.3e5, §6, C.
    pub k_prop_2: f64,
    /// Pinion shaft / pinion bearing compliance between propshaft node 3 and the
    /// differential transformer (pinion side) (N·m/rad). 8.0e4, C (estimate).
    pub k_axle_in: f64,
    /// Both axle shafts in parallel, axle node -> wheel (N·m/rad). 2 × 2.3e4 = 4.6e4, §6, C.
    pub k_axle_out: f64,
    /// Damping parallel to propshaft segment 1 (N·m·s/rad). Derived ζ = 0.04 -> 4.0, C.
    pub c_prop_1: f64,
    /// Damping parallel to propshaft segment 2 (N·m·s/rad). Derived ζ = 0.04 -> 4.6, C.
    pub c_prop_2: f64,
    /// Damping parallel to C_axle_in (N·m·s/rad). Derived ζ = 0.04 -> 3.1, C.
    pub c_axle_in: f64,
    /// Damping parallel to C_axle_out (N·m·s/rad). Derived ζ = 0.04 with J_axle -> 13, C.
    pub c_axle_out: f64,
    /// Axle (differential) ratio, pinion speed / axle speed (-). 4.44, S15/S7, B/C.
    pub axle_ratio: f64,
    /// Torque-proportional loss factor of the differential (-): efficiency 1 - f = 0.965,
    /// §7 (0.96-0.97), C.
    pub diff_loss_factor: f64,
    /// Constant part of the differential churning drag, at the pinion (N·m). 8, §7
    /// (10-20 N·m total drag), C.
    pub diff_churning_t0: f64,
    /// Speed-proportional part of the differential churning drag, at the pinion
    /// (N·m·s/rad): 0.02 gives 5.4 N·m at 272 rad/s (top speed), §7, C.
    pub diff_churning_c1: f64,

    // --- shift logic, parameters.md §5 ---
    /// WOT upshift output speeds 1->2, 2->3, 3->4 (rad/s). 690/1060/1680 rpm, §5, C.
    pub upshift_wot: [f64; 3],
    /// Light-throttle upshift speeds as a fraction of the WOT ones (-). 0.55, §5, C.
    pub upshift_light_factor: f64,
    /// Throttle at and below which the light-throttle points apply (-). 0.2, C.
    pub throttle_light: f64,
    /// Throttle at and above which the WOT points apply (-), linear in between. 0.9, C.
    pub throttle_full: f64,
    /// Downshift k -> k-1 below this fraction of the (k-1 -> k) upshift speed at the same
    /// throttle (-). 0.70, §5 (65-75 %), C.
    pub downshift_factor: f64,
    /// Duration of the ratio/torque blend of a shift (s). 0.6, §5 (0.5-0.8), C.
    pub shift_duration: f64,
    /// Minimum time in a gear before the next shift (from the end of the last blend) (s).
    /// 1.5, C (prevents hunting).
    pub min_time_in_gear: f64,
    /// Gear at the start (1..4). 1 (launch from standstill).
    pub initial_gear: i32,

    // --- numerics ---
    /// Speed scale of the smooth sign tanh(ω/ω_s) used by Coulomb-like losses (churning,
    /// charging pump, torque-proportional gear/differential loss) (rad/s). 2.0: a numerical
    /// regularisation, well below any driving speed.
    pub omega_smooth: f64,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            tc_k0_rpm: 75.0,
            tc_tr0: 1.72,
            j_turbine: 0.15,
            gear_ratios: [3.45, 2.25, 1.41, 1.00],
            gear_loss_factor: [0.04, 0.04, 0.04, 0.01],
            churning_t_d: 0.015 * 750.0,
            churning_gear_factor: [1.0, 1.0, 1.0, 0.5],
            t_charging: 6.0,
            j_trans_1: 0.10,
            j_trans_2: 0.08,
            k_trans_1: 2.0e4,
            k_trans_2: 5.0e4,
            k_trans_3: 1.0e5,
            c_trans_1: 2.8,
            c_trans_2: 1.4,
            c_trans_3: 4.0,
            j_prop_1: 0.035,
            j_prop_2: 0.045,
            j_prop_3: 0.06,
            j_axle: 0.55,
            k_prop_1: 1.3e5,
            k_prop_2: 1.3e5,
            k_axle_in: 8.0e4,
            k_axle_out: 4.6e4,
            c_prop_1: 4.0,
            c_prop_2: 4.6,
            c_axle_in: 3.1,
            c_axle_out: 13.0,
            axle_ratio: 4.44,
            diff_loss_factor: 0.035,
            diff_churning_t0: 8.0,
            diff_churning_c1: 0.02,
            upshift_wot: [690.0 * RPM, 1060.0 * RPM, 1680.0 * RPM],
            upshift_light_factor: 0.55,
            throttle_light: 0.2,
            throttle_full: 0.9,
            downshift_factor: 0.70,
            shift_duration: 0.6,
            min_time_in_gear: 1.5,
            initial_gear: 1,
            omega_smooth: 2.0,
        }
    }
}

impl Params {
    /// Checks ranges; the message names the parameter and the value.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("TC.K0", self.tc_k0_rpm),
            ("Transmission.ratio_1", self.gear_ratios[0]),
            ("Transmission.ratio_2", self.gear_ratios[1]),
            ("Transmission.ratio_3", self.gear_ratios[2]),
            ("Transmission.ratio_4", self.gear_ratios[3]),
            ("Prop_Diff.ratio", self.axle_ratio),
            ("Transmission.k_C1", self.k_trans_1),
            ("Transmission.k_C2", self.k_trans_2),
            ("Transmission.k_C3", self.k_trans_3),
            ("Prop_Diff.k_C1", self.k_prop_1),
            ("Prop_Diff.k_C2", self.k_prop_2),
            ("Prop_Diff.k_C_axle_in", self.k_axle_in),
            ("Prop_Diff.k_C_axle_out", self.k_axle_out),
            ("Shift.duration", self.shift_duration),
            ("omega_smooth", self.omega_smooth),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("parameter {name} must be finite and > 0, got {v}"));
            }
        }
        let non_negative = [
            ("TC.J_turbine", self.j_turbine),
            ("Transmission.J_I1", self.j_trans_1),
            ("Transmission.J_I2", self.j_trans_2),
            ("Prop_Diff.J_I1", self.j_prop_1),
            ("Prop_Diff.J_I2", self.j_prop_2),
            ("Prop_Diff.J_I3", self.j_prop_3),
            ("Prop_Diff.J_axle", self.j_axle),
            ("Transmission.c_B1", self.c_trans_1),
            ("Transmission.c_B2", self.c_trans_2),
            ("Transmission.c_B3", self.c_trans_3),
            ("Prop_Diff.c_B1", self.c_prop_1),
            ("Prop_Diff.c_B2", self.c_prop_2),
            ("Prop_Diff.c_B_axle_in", self.c_axle_in),
            ("Prop_Diff.c_B_axle_out", self.c_axle_out),
            ("Transmission.T_d", self.churning_t_d),
            ("Transmission.T_charging", self.t_charging),
            ("Prop_Diff.T_churn0", self.diff_churning_t0),
            ("Prop_Diff.c_churn", self.diff_churning_c1),
            ("Shift.min_time_in_gear", self.min_time_in_gear),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("parameter {name} must be finite and >= 0, got {v}"));
            }
        }
        for (g, f) in self.gear_loss_factor.iter().enumerate() {
            if !(0.0..0.5).contains(f) {
                return Err(format!(
                    "parameter Transmission.f_T_{} must be in [0, 0.5), got {f}",
                    g + 1
                ));
            }
        }
        if !(0.0..0.5).contains(&self.diff_loss_factor) {
            return Err(format!(
                "parameter Prop_Diff.f_loss must be in [0, 0.5), got {}",
                self.diff_loss_factor
            ));
        }
        if !(1.0..=3.0).contains(&self.tc_tr0) {
            return Err(format!(
                "parameter TC.TR0 must be in [1, 3], got {}",
                self.tc_tr0
            ));
        }
        if !(1..=4).contains(&self.initial_gear) {
            return Err(format!(
                "parameter Shift.initial_gear must be 1..4, got {}",
                self.initial_gear
            ));
        }
        if !(self.upshift_wot[0] > 0.0
            && self.upshift_wot[0] < self.upshift_wot[1]
            && self.upshift_wot[1] < self.upshift_wot[2])
        {
            return Err(format!(
                "parameters Shift.up_12 < Shift.up_23 < Shift.up_34 must be increasing and > 0, got {:?} rad/s",
                self.upshift_wot
            ));
        }
        if !(self.downshift_factor > 0.0 && self.downshift_factor < 1.0) {
            return Err(format!(
                "parameter Shift.down_factor must be in (0, 1), got {}",
                self.downshift_factor
            ));
        }
        if !(self.upshift_light_factor > 0.0 && self.upshift_light_factor <= 1.0) {
            return Err(format!(
                "parameter Shift.light_factor must be in (0, 1], got {}",
                self.upshift_light_factor
            ));
        }
        if !(self.throttle_light < self.throttle_full) {
            return Err(format!(
                "parameters Shift.throttle_light ({}) must be below Shift.throttle_full ({})",
                self.throttle_light, self.throttle_full
            ));
        }
        Ok(())
    }
}
