//! Vehicle unit of the tractor semi-trailer case study (`shared/spec/tractor-semitrailer.md`):
//! an M916A1-class 6x6 tractor with an M870A2 lowbed semi-trailer — tractor sprung mass
//! 6 DOF, trailer 3 rotations about the fifth wheel, six solid axles with jounce and roll,
//! twelve wheel spins, 22 Magic Formula tyres with vertical compliance, suspension
//! springs and dampers, axle roll stiffness, fifth-wheel roll/pitch/yaw stiffness and
//! aerodynamic drag — exported as an FMI 2.0 Co-Simulation FMU.
//!
//! On the SDK's energy layer: the laws and rows are in [`model`] (with the kinematics of
//! [`frame`]), the parameters in [`params`], the element table in [`elements`], the tyre
//! in [`tyre`](mod@tyre); the layer derives the equations of any removal set. This module is the
//! declaration and the outputs.
#![forbid(unsafe_code)]

pub mod elements;
pub mod frame;
pub mod model;
pub mod params;
pub mod tyre;

use energy::{ElementInfo, EnergyDomain, Integrator, RemovalSet, Simulation};
use fmu_export::{Declarations, InstanceContext, ModelError, ModelInfo, Unit, UnitModel};
use model_description::{Initial, PortInput, PowerPort};

use elements::*;
use frame::*;
pub use model::{Inputs, N_PORTS, Vehicle};
use params::{Axle, N_AXLES, TRACTOR_AXLES};

/// The exported model type.
pub type Fmu = Unit<Vehicle>;

/// Default internal step (s), RK4 (see README: stable-step analysis).
pub const DEFAULT_INTERNAL_STEP: f64 = 1e-3;

/// Numerical growth per second tolerated by the stability check.
const TOLERATED_GROWTH: f64 = 0.1;

/// The outputs of the unit at its current state (zero before initialization).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Outputs {
    /// Tractor forward speed u (m/s).
    pub speed: f64,
    /// Tractor CG lateral acceleration, body frame: v̇ + r u − p w (m/s²).
    pub lateral_acceleration: f64,
    /// Tractor yaw rate r (rad/s).
    pub yaw_rate: f64,
    /// Trailer CG lateral acceleration, trailer frame (m/s²).
    pub trailer_lateral_acceleration: f64,
    /// Trailer yaw rate r_t (rad/s).
    pub trailer_yaw_rate: f64,
    /// Articulation angle: trailer yaw relative to the tractor (rad).
    pub articulation: f64,
    /// Axle 1 suspension force, left and right: spring + damper, incl. the static load (N).
    pub front_suspension: [f64; 2],
    /// Tractor CG position on the road (m) and heading (rad).
    pub position: [f64; 2],
    /// Heading ψ (rad).
    pub heading: f64,
    /// Steer-axle centre on the road (m).
    pub steer_axle: [f64; 2],
    /// Tractor and trailer roll angles relative to the road (rad, + right side down).
    pub roll: [f64; 2],
    /// Normal load of each axle (N).
    pub axle_load: [f64; N_AXLES],
    /// Load transfer ratio of the trailer axles: (left − right) / total.
    pub trailer_ltr: f64,
    /// The ports' flows: axles 1–3 mean wheel spin relative to the axle (rad/s).
    pub wheel_speed: [f64; N_PORTS],
}

/// Acceleration of element `e`'s row: `J v̇ + J̇ v`.
fn row_acceleration(s: &Simulation, e: usize) -> f64 {
    let r = s.layout.elem_row0[e];
    s.layout.row_dot(r, &s.eval.vdot) + s.layout.row_rate_dot(r, &s.eval.rates, &s.eval.v)
}

/// The outputs of `u`.
pub fn outputs(u: &Fmu) -> Outputs {
    let Some(s) = u.sim() else {
        return Outputs::default();
    };
    let m = &u.model;
    let v = |c| s.velocity(c);
    let own: [f64; N_OWN] = std::array::from_fn(|j| s.own(j));
    let a_y = s.acceleration(V) + v(R) * v(U) - v(P) * v(W);
    // Trailer CG: velocity from its rows, acceleration J v̇ + J̇ v + ω_t × v_t.
    let vt: [f64; 3] = std::array::from_fn(|j| s.flow(TRAILER + j, 0));
    let wt = [v(PT), v(QT), v(RT)];
    let transport = cross(wt, vt);
    let a_ty = row_acceleration(s, TRAILER + 1) + transport[1];
    let suspension = |k: usize| {
        let e = axle(0) + AXLE_SUSP + 2 * k;
        s.effort(e, 0) + s.effort(e + 1, 0)
    };
    let r_tractor = rotation(own[YAW], own[PITCH], own[ROLL]);
    let front = mat_vec(&r_tractor, m.der.r_axle[0]);
    let r_trailer = {
        let ra = rotation(own[ART_YAW], own[ART_PITCH], own[ART_ROLL]);
        let mut out = [[0.0; 3]; 3];
        for (i, row) in out.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x = (0..3).map(|k| r_tractor[i][k] * ra[k][j]).sum();
            }
        }
        out
    };
    let load = |i: usize, t: usize| {
        (s.effort(tyre(i, t, FZ), 0) + s.effort(TYRE_DAMPER + tyre_index(i, t), 0)).max(0.0)
    };
    let axle_load: [f64; N_AXLES] =
        std::array::from_fn(|i| (0..tyres_on(i)).map(|t| load(i, t)).sum());
    let (mut left, mut right) = (0.0, 0.0);
    for i in TRACTOR_AXLES..N_AXLES {
        for t in 0..tyres_on(i) {
            if tyre_side(i, t) == 0 {
                left += load(i, t);
            } else {
                right += load(i, t);
            }
        }
    }
    Outputs {
        speed: v(U),
        lateral_acceleration: a_y,
        yaw_rate: v(R),
        trailer_lateral_acceleration: a_ty,
        trailer_yaw_rate: v(RT),
        articulation: own[ART_YAW],
        front_suspension: [suspension(0), suspension(1)],
        position: [own[X_POS], own[Y_POS]],
        heading: own[YAW],
        steer_axle: [own[X_POS] + front[0], own[Y_POS] + front[1]],
        roll: [
            r_tractor[2][1].atan2(r_tractor[2][2]),
            r_trailer[2][1].atan2(r_trailer[2][2]),
        ],
        axle_load,
        trailer_ltr: if left + right > 0.0 {
            (left - right) / (left + right)
        } else {
            0.0
        },
        wheel_speed: std::array::from_fn(|p| s.port_flow(p)),
    }
}

type AxleField = (
    &'static str,
    &'static str,
    &'static str,
    fn(&Axle) -> f64,
    fn(&mut Axle, f64),
);

/// The per-axle parameters, declared as `axleN.<name>`.
const AXLE_FIELDS: [AxleField; 16] = [
    (
        "x",
        "m",
        "position: tractor axles rearward of the steer axle, trailer axles rearward of the kingpin",
        |a| a.x,
        |a, x| a.x = x,
    ),
    (
        "mass",
        "kg",
        "unsprung mass incl. wheels and tyres",
        |a| a.mass,
        |a, x| a.mass = x,
    ),
    (
        "J_roll",
        "kg.m2",
        "roll and yaw inertia of the axle",
        |a| a.j_roll,
        |a, x| a.j_roll = x,
    ),
    (
        "J_pitch",
        "kg.m2",
        "pitch inertia of the axle (0: the spins are their own DOF)",
        |a| a.j_pitch,
        |a, x| a.j_pitch = x,
    ),
    (
        "J_spin",
        "kg.m2",
        "spin inertia of one side's wheel(s)",
        |a| a.j_spin,
        |a, x| a.j_spin = x,
    ),
    (
        "track",
        "m",
        "track between the sides' tyre (or dual-pair) centres",
        |a| a.track,
        |a, x| a.track = x,
    ),
    (
        "dual_spacing",
        "m",
        "centre spacing of a dual pair (0: single tyres)",
        |a| a.dual_spacing,
        |a, x| a.dual_spacing = x,
    ),
    (
        "spring_spacing",
        "m",
        "lateral spacing of the suspension springs",
        |a| a.spring_spacing,
        |a, x| a.spring_spacing = x,
    ),
    (
        "k_susp",
        "N/m",
        "suspension stiffness per side",
        |a| a.k_susp,
        |a, x| a.k_susp = x,
    ),
    (
        "c_susp",
        "N.s/m",
        "suspension damping per side",
        |a| a.c_susp,
        |a, x| a.c_susp = x,
    ),
    (
        "k_roll",
        "N.m/rad",
        "auxiliary roll stiffness",
        |a| a.k_roll,
        |a, x| a.k_roll = x,
    ),
    (
        "h_roll_centre",
        "m",
        "roll-centre height above the road",
        |a| a.h_roll_centre,
        |a, x| a.h_roll_centre = x,
    ),
    (
        "k_tyre",
        "N/m",
        "vertical stiffness per tyre",
        |a| a.k_tyre,
        |a, x| a.k_tyre = x,
    ),
    (
        "c_tyre",
        "N.s/m",
        "vertical damping per tyre",
        |a| a.c_tyre,
        |a, x| a.c_tyre = x,
    ),
    (
        "r_loaded",
        "m",
        "static loaded radius (wheel-centre height)",
        |a| a.r_loaded,
        |a, x| a.r_loaded = x,
    ),
    (
        "r_rolling",
        "m",
        "effective rolling radius",
        |a| a.r_rolling,
        |a, x| a.r_rolling = x,
    ),
];

impl UnitModel for Vehicle {
    const INFO: ModelInfo = ModelInfo {
        model_name: "Vehicle",
        model_identifier: "Vehicle",
        description: "Tractor semi-trailer (M916A1-class 6x6 tractor, M870A2 lowbed): 33 DOF, 22 Magic Formula tyres, suspensions, fifth wheel; 169 energy elements",
        author: "proper developers",
        version: env!("CARGO_PKG_VERSION"),
        start_time: 0.0,
        stop_time: 10.0,
        step_size: 1e-3,
    };
    const INTEGRATOR: Integrator = Integrator::Rk4;
    const INTERNAL_STEP: f64 = DEFAULT_INTERNAL_STEP;

    fn elements() -> Vec<ElementInfo> {
        table()
    }

    fn internal_elements() -> Vec<String> {
        internal_names()
    }

    fn ports() -> Vec<PowerPort> {
        (1..=N_PORTS)
            .map(|i| {
                energy::port(
                    &format!("axle{i}"),
                    EnergyDomain::Rotational,
                    &format!("drive_torque_axle{i}"),
                    &format!("wheel_speed_axle{i}"),
                    PortInput::Effort,
                )
            })
            .collect()
    }

    #[rustfmt::skip]
    fn declare(v: &mut Declarations<Fmu>) {
        fmu_export::real!(v, Fmu, Input, "steer", "rad", "road-wheel steer angle of axle 1, + left", rw model.inputs.steer);
        for p in 0..N_PORTS {
            v.input(
                format!("drive_torque_axle{}", p + 1),
                "N.m",
                move |u: &Fmu| u.model.inputs.drive_torque[p],
                move |u: &mut Fmu, x| u.model.inputs.drive_torque[p] = x,
            )
            .describe("drive torque on the axle, split equally left/right (port effort)");
            v.output(format!("wheel_speed_axle{}", p + 1), "rad/s", move |u: &Fmu| outputs(u).wheel_speed[p])
                .describe("mean wheel spin of the axle relative to it (port flow)")
                .initial(Initial::Exact);
        }
        type Out = (&'static str, &'static str, &'static str, fn(&Outputs) -> f64);
        let table: [Out; 13] = [
            ("speed", "m/s", "tractor forward speed", |o| o.speed),
            ("lateral_acceleration", "m/s2", "tractor CG lateral acceleration (body frame)", |o| o.lateral_acceleration),
            ("yaw_rate", "rad/s", "tractor yaw rate", |o| o.yaw_rate),
            ("trailer_lateral_acceleration", "m/s2", "trailer CG lateral acceleration (trailer frame)", |o| o.trailer_lateral_acceleration),
            ("trailer_yaw_rate", "rad/s", "trailer yaw rate", |o| o.trailer_yaw_rate),
            ("articulation", "rad", "trailer yaw relative to the tractor, + left", |o| o.articulation),
            ("front_suspension_left", "N", "axle 1 left suspension force (spring + damper, incl. static load)", |o| o.front_suspension[0]),
            ("front_suspension_right", "N", "axle 1 right suspension force", |o| o.front_suspension[1]),
            ("x", "m", "tractor CG position along the road", |o| o.position[0]),
            ("y", "m", "tractor CG lateral position, + left", |o| o.position[1]),
            ("heading", "rad", "tractor heading, + left", |o| o.heading),
            ("steer_axle_x", "m", "steer-axle centre along the road", |o| o.steer_axle[0]),
            ("steer_axle_y", "m", "steer-axle centre lateral position, + left", |o| o.steer_axle[1]),
        ];
        for (name, unit, text, get) in table {
            v.output(name, unit, move |u: &Fmu| get(&outputs(u))).describe(text).initial(Initial::Exact);
        }
        let locals: [Out; 3] = [
            ("roll", "rad", "tractor roll angle, + right side down", |o| o.roll[0]),
            ("trailer_roll", "rad", "trailer roll angle, + right side down", |o| o.roll[1]),
            ("trailer_ltr", "", "trailer axles' load transfer ratio (left - right) / total", |o| o.trailer_ltr),
        ];
        for (name, unit, text, get) in locals {
            v.local(name, unit, move |u: &Fmu| get(&outputs(u))).describe(text);
        }
        for i in 0..N_AXLES {
            v.local(format!("axle{}.load", i + 1), "N", move |u: &Fmu| outputs(u).axle_load[i]).describe("normal load of the axle's tyres");
        }
        v.local("total_activity", "J", |u: &Fmu| u.with_sim(Simulation::total_activity)).describe("sum of all element activities");
        fmu_export::real!(v, Fmu, Parameter, "v_start", "m/s", "initial forward speed (wheels rolling freely)", rw model.v_start);
        fmu_export::real!(v, Fmu, Parameter, "m_tractor", "kg", "tractor sprung mass", rw model.par.m_tractor);
        fmu_export::real!(v, Fmu, Parameter, "x_tractor_cg", "m", "tractor sprung CG rearward of the steer axle", rw model.par.x_tractor_cg);
        fmu_export::real!(v, Fmu, Parameter, "h_tractor_cg", "m", "tractor sprung CG height", rw model.par.h_tractor_cg);
        for (j, axis) in ["xx", "yy", "zz"].into_iter().enumerate() {
            v.parameter(format!("J_tractor_{axis}"), "kg.m2", move |u: &Fmu| u.model.par.j_tractor[j], move |u: &mut Fmu, x| u.model.par.j_tractor[j] = x)
                .describe("tractor sprung-mass moment of inertia about its CG");
            v.parameter(format!("J_trailer_{axis}"), "kg.m2", move |u: &Fmu| u.model.par.j_trailer[j], move |u: &mut Fmu, x| u.model.par.j_trailer[j] = x)
                .describe("trailer sprung-mass moment of inertia about its CG");
        }
        fmu_export::real!(v, Fmu, Parameter, "m_trailer", "kg", "trailer sprung mass incl. payload", rw model.par.m_trailer);
        fmu_export::real!(v, Fmu, Parameter, "x_trailer_cg", "m", "trailer sprung CG rearward of the kingpin", rw model.par.x_trailer_cg);
        fmu_export::real!(v, Fmu, Parameter, "h_trailer_cg", "m", "trailer sprung CG height", rw model.par.h_trailer_cg);
        fmu_export::real!(v, Fmu, Parameter, "x_kingpin", "m", "kingpin rearward of the steer axle", rw model.par.x_kingpin);
        fmu_export::real!(v, Fmu, Parameter, "h_kingpin", "m", "fifth-wheel height", rw model.par.h_kingpin);
        fmu_export::real!(v, Fmu, Parameter, "k_hitch_roll", "N.m/rad", "fifth-wheel roll stiffness beyond the lash", rw model.par.k_hitch_roll);
        fmu_export::real!(v, Fmu, Parameter, "hitch_roll_lash", "rad", "fifth-wheel roll lash each way", rw model.par.hitch_roll_lash);
        fmu_export::real!(v, Fmu, Parameter, "k_hitch_pitch", "N.m/rad", "fifth-wheel pitch stiffness between the stops", rw model.par.k_hitch_pitch);
        fmu_export::real!(v, Fmu, Parameter, "k_hitch_pitch_stop", "N.m/rad", "fifth-wheel pitch stop stiffness", rw model.par.k_hitch_pitch_stop);
        fmu_export::real!(v, Fmu, Parameter, "k_hitch_yaw", "N.m/rad", "fifth-wheel yaw (articulation) stiffness", rw model.par.k_hitch_yaw);
        fmu_export::real!(v, Fmu, Parameter, "CdA", "m2", "drag coefficient x frontal area", rw model.par.cda);
        fmu_export::real!(v, Fmu, Parameter, "rho_air", "kg/m3", "air density", rw model.par.rho_air);
        fmu_export::real!(v, Fmu, Parameter, "Crr", "", "rolling-resistance coefficient", rw model.par.crr);
        fmu_export::real!(v, Fmu, Parameter, "v_min_slip", "m/s", "smallest contact speed normalising the slips", rw model.par.v_min_slip);
        fmu_export::real!(v, Fmu, Parameter, "g", "m/s2", "gravity", rw model.par.g);
        for i in 0..N_AXLES {
            for (name, unit, text, get, set) in AXLE_FIELDS {
                v.parameter(format!("axle{}.{name}", i + 1), unit, move |u: &Fmu| get(&u.model.par.axles[i]), move |u: &mut Fmu, x| set(&mut u.model.par.axles[i], x))
                    .describe(text);
            }
            v.parameter(format!("axle{}.cornering_factor", i + 1), "", move |u: &Fmu| u.model.par.axles[i].cornering_factor, move |u: &mut Fmu, x| u.model.par.axles[i].cornering_factor = x)
                .describe("scale of the tyres' cornering stiffness (steering compliance)");
        }
    }

    fn new(_ctx: &InstanceContext) -> Result<Self, ModelError> {
        Ok(Vehicle::default())
    }

    fn prepare(&mut self, _start_time: f64, removed: &RemovalSet) -> Result<(), String> {
        Vehicle::prepare(self, removed)
    }

    fn check_inputs(&self, time: f64) -> Result<(), String> {
        let s = self.inputs.steer;
        if !s.is_finite() || s.abs() > 0.7 {
            return Err(format!(
                "steer = {s} rad at t = {time} s: expected a finite road-wheel angle within ±0.7 rad (40°)"
            ));
        }
        Ok(())
    }

    /// Rejects an internal step outside the scheme's stability region for the modes of
    /// this configuration at its initial state.
    fn initialized(&mut self, sim: &Simulation) -> Result<(), String> {
        let stable = sim.stable_step_with_growth(self, None, TOLERATED_GROWTH)?;
        if sim.internal_step <= stable.step {
            return Ok(());
        }
        Err(format!(
            "internal_step = {:e} s is outside the {:?} stability region of this configuration: it has a mode \
             λ = {:.1}{:+.1}i 1/s at the initial state; use internal_step <= {:.3e} s",
            sim.internal_step, sim.integrator, stable.re, stable.im, stable.step
        ))
    }
}

#[cfg(feature = "export")]
fmu_export::export_fmu!(Fmu);
