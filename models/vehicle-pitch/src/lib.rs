//! VehiclePitch unit of the class VI truck: a pitch-plane multibody (body in x, y and
//! pitch; two axles on leaf springs; lumped front wheels and rear duals with brakes,
//! bearings, rolling resistance, vertical tyre compliance and Pacejka traction; aero
//! drag) exported as an FMI 2.0 Co-Simulation FMU.
//!
//! On the SDK's energy layer: the elements' laws and kinematics are in [`model`], the
//! parameters in [`params`], the element table in [`elements`], the tyre curve in
//! [`tyre`]; the layer derives the equations of any removal set. This module is only the
//! declaration.
#![forbid(unsafe_code)]

pub mod elements;
pub mod kernels;
pub mod model;
pub mod params;
pub mod tyre;

use energy::{ElementInfo, EnergyDomain, Integrator, RemovalSet, Simulation};
use fmu_export::{Declarations, InstanceContext, ModelError, ModelInfo, Unit, UnitModel};
use model_description::{Initial, PortInput, PowerPort};

use elements::{
    AXLE_C_SUSP, AXLE_MX, BODY_MX, ELEMENTS, TIRE_B_SLIP, TIRE_B_TIRE, TIRE_C_TIRE, TIRE_JWHEEL,
    axle, tire,
};
pub use model::{Inputs, VehiclePitch};
use model::{POSITION, V, WF, WHEEL_PORT, WR};

/// The exported model type.
pub type Fmu = Unit<VehiclePitch>;

/// Default internal step (s): stable for Euler and RK4 in the full model (see README).
pub const DEFAULT_INTERNAL_STEP: f64 = 1e-3;

/// Numerical growth per second tolerated by the stability check (a lightly damped mode
/// under explicit Euler).
const TOLERATED_GROWTH: f64 = 0.1;

/// The outputs of the unit at its current state (zero before initialization).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Outputs {
    /// Forward speed (m/s).
    pub speed: f64,
    /// Forward acceleration (m/s²).
    pub acceleration: f64,
    /// Body pitch (rad, + nose up).
    pub pitch: f64,
    /// Distance travelled (m).
    pub position: f64,
    /// Normal loads front/rear (N).
    pub normal_load: [f64; 2],
    /// Traction forces front/rear (N); the constraint force when the slip is removed.
    pub traction: [f64; 2],
    /// Wheel speeds front/rear (rad/s).
    pub wheel_speed: [f64; 2],
    /// Grade power: gravity not balanced by the static spring preloads (W).
    pub gravity_power: f64,
}

/// The body pitch from the compliance displacements (each measured from the static
/// equilibrium; a rigid one stays at 0): z_i = −δ_tyre,i and y + p_i θ = z_i − δ_susp,i.
fn pitch(u: &Fmu, s: &Simulation) -> f64 {
    let der = &u.model.der;
    let side = |i: usize| {
        let z = -s.eval.delta[tire(i, TIRE_C_TIRE)];
        z - s.eval.delta[axle(i, AXLE_C_SUSP)]
    };
    (side(0) - side(1)) / (der.p[0] - der.p[1])
}

/// Sum of the vertical tyre forces of axle `i` (N; the tyre lifting off reads 0).
fn normal_load(s: &Simulation, i: usize) -> f64 {
    (s.effort(tire(i, TIRE_C_TIRE), 0) + s.effort(tire(i, TIRE_B_TIRE), 0)).max(0.0)
}

/// Longitudinal tyre force of axle `i` (N).
fn traction(s: &Simulation, i: usize) -> f64 {
    s.effort(tire(i, TIRE_B_SLIP), 0)
}

/// The outputs of `u`.
pub fn outputs(u: &Fmu) -> Outputs {
    let Some(s) = u.sim() else {
        return Outputs::default();
    };
    Outputs {
        speed: s.velocity(V),
        acceleration: s.acceleration(V),
        pitch: pitch(u, s),
        position: s.own(POSITION),
        normal_load: [normal_load(s, 0), normal_load(s, 1)],
        traction: [traction(s, 0), traction(s, 1)],
        wheel_speed: [s.velocity(WF), s.velocity(WR)],
        gravity_power: s.eval.source_power,
    }
}

/// One output variable: name, unit, description, and its value from the unit and its
/// simulation. Each computes only its own value: the glue reads every output after each
/// step (to refuse a non-finite one), so a getter that computed all of them would make
/// the step pay for all outputs once per output.
type OutputRow = (
    &'static str,
    &'static str,
    &'static str,
    fn(&Fmu, &Simulation) -> f64,
);

impl UnitModel for VehiclePitch {
    const INFO: ModelInfo = ModelInfo {
        model_name: "VehiclePitch",
        model_identifier: "VehiclePitch",
        description: "Class VI truck pitch-plane vehicle: body, axles on leaf springs, wheels with brakes, bearings, rolling resistance, tyre compliance and Pacejka traction, aero drag",
        author: "proper developers",
        version: env!("CARGO_PKG_VERSION"),
        start_time: 0.0,
        stop_time: 100.0,
        step_size: 1e-3,
    };
    const INTEGRATOR: Integrator = Integrator::Euler;
    const INTERNAL_STEP: f64 = DEFAULT_INTERNAL_STEP;

    fn elements() -> Vec<ElementInfo> {
        ELEMENTS.iter().map(ElementInfo::from).collect()
    }

    fn ports() -> Vec<PowerPort> {
        vec![energy::port(
            "wheel",
            EnergyDomain::Rotational,
            "drive_torque",
            "wheel_speed",
            PortInput::Effort,
        )]
    }

    #[rustfmt::skip]
    fn declare(v: &mut Declarations<Fmu>) {
        fmu_export::real!(v, Fmu, Input, "drive_torque", "N.m", "drive torque on the rear (driven) wheels, total (port effort)", rw model.inputs.drive_torque);
        fmu_export::real!(v, Fmu, Input, "brake", "", "brake command 0..1 (clamped)", rw model.inputs.brake).range(0.0, 1.0);
        fmu_export::real!(v, Fmu, Input, "slope", "rad", "road grade, + uphill", rw model.inputs.slope);
        let outputs_table: [OutputRow; 7] = [
            ("wheel_speed", "rad/s", "rear (driven) wheel speed (port flow)", |_, s| s.velocity(WR)),
            ("speed", "m/s", "vehicle forward speed", |_, s| s.velocity(V)),
            ("acceleration", "m/s2", "vehicle forward acceleration", |_, s| s.acceleration(V)),
            ("pitch", "rad", "body pitch, + nose up", pitch),
            ("position", "m", "distance travelled", |_, s| s.own(POSITION)),
            ("normal_load_front", "N", "front axle normal load", |_, s| normal_load(s, 0)),
            ("normal_load_rear", "N", "rear axle normal load", |_, s| normal_load(s, 1)),
        ];
        for (name, unit, text, get) in outputs_table {
            v.output(name, unit, move |u: &Fmu| u.sim().map_or(0.0, |s| get(u, s))).describe(text).initial(Initial::Exact);
        }
        let locals: [OutputRow; 4] = [
            ("front_wheel_speed", "rad/s", "front wheel speed", |_, s| s.velocity(WF)),
            ("traction_front", "N", "front tyre longitudinal force", |_, s| traction(s, 0)),
            ("traction_rear", "N", "rear tyre longitudinal force", |_, s| traction(s, 1)),
            ("gravity.P", "W", "grade power (gravity not balanced by the static spring preloads)", |_, s| s.eval.source_power),
        ];
        for (name, unit, text, get) in locals {
            v.local(name, unit, move |u: &Fmu| u.sim().map_or(0.0, |s| get(u, s))).describe(text);
        }
        v.local("port_energy", "J", |u: &Fmu| u.with_sim(|s| s.port_energy[WHEEL_PORT])).describe("energy in through the wheel port");
        v.local("total_activity", "J", |u: &Fmu| u.with_sim(Simulation::total_activity)).describe("sum of all element activities");
        fmu_export::real!(v, Fmu, Parameter, "v_start", "m/s", "initial forward speed (wheels rolling freely)", rw model.v_start);
        fmu_export::real!(v, Fmu, Parameter, "m_body", "kg", "sprung (body) mass", rw model.par.m_body);
        fmu_export::real!(v, Fmu, Parameter, "m_axle_front", "kg", "front axle mass incl. wheels", rw model.par.m_axle_front);
        fmu_export::real!(v, Fmu, Parameter, "m_axle_rear", "kg", "rear axle mass incl. duals", rw model.par.m_axle_rear);
        fmu_export::real!(v, Fmu, Parameter, "J_body", "kg.m2", "pitch inertia of the sprung mass", rw model.par.j_body);
        fmu_export::real!(v, Fmu, Parameter, "h_cg", "m", "height of the sprung CG above the road", rw model.par.h_cg);
        fmu_export::real!(v, Fmu, Parameter, "wheelbase", "m", "wheelbase", rw model.par.wheelbase);
        fmu_export::real!(v, Fmu, Parameter, "front_load_fraction", "", "share of the static weight on the front axle", rw model.par.front_load_fraction);
        fmu_export::real!(v, Fmu, Parameter, "CdA", "m2", "drag coefficient x frontal area", rw model.par.cda);
        fmu_export::real!(v, Fmu, Parameter, "rho_air", "kg/m3", "air density", rw model.par.rho_air);
        fmu_export::real!(v, Fmu, Parameter, "r_wheel", "m", "effective rolling radius (also the axle height)", rw model.par.r_wheel);
        fmu_export::real!(v, Fmu, Parameter, "k_susp_front", "N/m", "front suspension rate, both sides", rw model.par.k_susp_front);
        fmu_export::real!(v, Fmu, Parameter, "k_susp_rear", "N/m", "rear suspension rate, both sides", rw model.par.k_susp_rear);
        fmu_export::real!(v, Fmu, Parameter, "c_susp_front", "N.s/m", "front shock damping, both sides", rw model.par.c_susp_front);
        fmu_export::real!(v, Fmu, Parameter, "c_susp_rear", "N.s/m", "rear shock damping, both sides", rw model.par.c_susp_rear);
        fmu_export::real!(v, Fmu, Parameter, "k_tire", "N/m", "vertical stiffness per tyre", rw model.par.k_tire);
        fmu_export::real!(v, Fmu, Parameter, "c_tire", "N.s/m", "vertical damping per tyre", rw model.par.c_tire);
        fmu_export::real!(v, Fmu, Parameter, "J_wheel_front", "kg.m2", "spin inertia of both front wheels", rw model.par.j_wheel_front);
        fmu_export::real!(v, Fmu, Parameter, "J_wheel_rear", "kg.m2", "spin inertia of the four rear wheels", rw model.par.j_wheel_rear);
        fmu_export::real!(v, Fmu, Parameter, "T_brake_max_front", "N.m", "front axle brake torque at brake = 1", rw model.par.t_brake_max_front);
        fmu_export::real!(v, Fmu, Parameter, "T_brake_max_rear", "N.m", "rear axle brake torque at brake = 1", rw model.par.t_brake_max_rear);
        v.boolean_parameter("brake_stiction", |u: &Fmu| u.model.par.brake_stiction, |u: &mut Fmu, x| u.model.par.brake_stiction = x)
            .describe("a braked wheel at rest sticks (stiff spring-damper up to the brake's capacity); off: the regularised Coulomb torque alone (creeps)");
        v.boolean_parameter("brake_proportioning", |u: &Fmu| u.model.par.brake_proportioning, |u: &mut Fmu, x| u.model.par.brake_proportioning = x)
            .describe("share the total brake torque T_brake_max_front + T_brake_max_rear by static axle load; off: each axle's own T_brake_max");
        fmu_export::real!(v, Fmu, Parameter, "c_brake_visc", "N.m.s/rad", "viscous brake torque per wheel at brake = 1", rw model.par.c_brake_visc);
        fmu_export::real!(v, Fmu, Parameter, "omega_eps", "rad/s", "speed scale of the tanh regularisation of Coulomb torques", rw model.par.omega_eps);
        fmu_export::real!(v, Fmu, Parameter, "T_bearing", "N.m", "constant hub-bearing drag per wheel", rw model.par.t_bearing);
        fmu_export::real!(v, Fmu, Parameter, "c_bearing", "N.m.s/rad", "viscous hub-bearing drag per wheel", rw model.par.c_bearing);
        fmu_export::real!(v, Fmu, Parameter, "Crr", "", "rolling-resistance coefficient", rw model.par.crr);
        fmu_export::real!(v, Fmu, Parameter, "v_eps_rolling", "m/s", "speed scale of the smooth sign of rolling resistance", rw model.par.v_eps_rolling);
        fmu_export::real!(v, Fmu, Parameter, "sigma_x", "m", "longitudinal relaxation length", rw model.par.sigma_x);
        fmu_export::real!(v, Fmu, Parameter, "c_slip", "N.s/m", "carcass damping of the longitudinal slip per tyre", rw model.par.c_slip);
        fmu_export::real!(v, Fmu, Parameter, "g", "m/s2", "gravity", rw model.par.g);
        fmu_export::real!(v, Fmu, Parameter, "tire.Fz0", "N", "Magic Formula nominal load FNOMIN", rw model.par.pacejka.fz0);
        fmu_export::real!(v, Fmu, Parameter, "tire.LFZO", "", "nominal load scaling", rw model.par.pacejka.lfzo);
        fmu_export::real!(v, Fmu, Parameter, "tire.PCX1", "", "shape factor", rw model.par.pacejka.pcx1);
        fmu_export::real!(v, Fmu, Parameter, "tire.PDX1", "", "peak friction", rw model.par.pacejka.pdx1);
        fmu_export::real!(v, Fmu, Parameter, "tire.PDX2", "", "peak friction load dependence", rw model.par.pacejka.pdx2);
        fmu_export::real!(v, Fmu, Parameter, "tire.PEX1", "", "curvature", rw model.par.pacejka.pex1);
        fmu_export::real!(v, Fmu, Parameter, "tire.PEX2", "", "curvature load dependence", rw model.par.pacejka.pex2);
        fmu_export::real!(v, Fmu, Parameter, "tire.PEX3", "", "curvature load dependence (quadratic)", rw model.par.pacejka.pex3);
        fmu_export::real!(v, Fmu, Parameter, "tire.PEX4", "", "curvature asymmetry", rw model.par.pacejka.pex4);
        fmu_export::real!(v, Fmu, Parameter, "tire.PKX1", "", "slip stiffness per unit load", rw model.par.pacejka.pkx1);
        fmu_export::real!(v, Fmu, Parameter, "tire.PKX2", "", "slip stiffness load dependence", rw model.par.pacejka.pkx2);
        fmu_export::real!(v, Fmu, Parameter, "tire.PKX3", "", "slip stiffness exponent", rw model.par.pacejka.pkx3);
    }

    fn new(_ctx: &InstanceContext) -> Result<Self, ModelError> {
        Ok(VehiclePitch::default())
    }

    fn prepare(&mut self, _start_time: f64, removed: &RemovalSet) -> Result<(), String> {
        VehiclePitch::prepare(self)?;
        // No mass in x at all: the truck would have no longitudinal inertia but its wheels'
        // (reached only through tyre slip). Well posed numerically, not physically: refuse.
        let name = |e: usize| ELEMENTS[e].name;
        let x_masses = [BODY_MX, axle(0, AXLE_MX), axle(1, AXLE_MX)];
        let rolls = (0..2).any(|i| {
            !removed.contains(tire(i, TIRE_JWHEEL)) && removed.contains(tire(i, TIRE_B_SLIP))
        });
        if x_masses.iter().all(|&e| removed.contains(e)) && !rolls {
            return Err(format!(
                "ill-posed removal set ({} removed): the longitudinal motion has no mass. Keep {} or one of the axle \
                 masses in x, or keep a wheel inertia with its tyre slip removed (rolling without slip)",
                x_masses.map(name).join(", "),
                name(BODY_MX)
            ));
        }
        // Own states: the distance, the transient slip of each kept tyre, then the wheel
        // angle of each kept brake (stiction).
        let mut next = POSITION + 1;
        for i in 0..2 {
            self.slip_state[i] = if removed.contains(tire(i, TIRE_B_SLIP)) {
                None
            } else {
                next += 1;
                Some(next - 1)
            };
        }
        for i in 0..2 {
            self.brake_state[i] =
                if self.par.brake_stiction && !removed.contains(tire(i, elements::TIRE_B_BRAKE)) {
                    next += 1;
                    Some(next - 1)
                } else {
                    None
                };
        }
        self.stick = [model::Stick {
            armed: true,
            ..model::Stick::default()
        }; 2];
        Ok(())
    }

    fn check_inputs(&self, time: f64) -> Result<(), String> {
        let i = &self.inputs;
        if !(i.brake.is_finite() && i.slope.is_finite()) {
            return Err(format!(
                "non-finite input at t = {time} s: brake = {}, slope = {}",
                i.brake, i.slope
            ));
        }
        Ok(())
    }

    /// Rejects an internal step outside the scheme's stability region for the modes of
    /// this configuration at its initial state (e.g. the fast pitch mode left when
    /// `body\J` goes with the axle masses while the springs stay).
    fn initialized(&mut self, sim: &Simulation) -> Result<(), String> {
        if !self.check_stability {
            return Ok(());
        }
        let stable = sim.stable_step_with_growth(self, None, TOLERATED_GROWTH)?;
        if sim.internal_step <= stable.step {
            return Ok(());
        }
        let removed: Vec<&str> = sim
            .layout
            .removed
            .indices()
            .map(|i| ELEMENTS[i].name)
            .collect();
        Err(format!(
            "internal_step = {:e} s is outside the {:?} stability region of this configuration{}: it has a mode \
             λ = {:.1}{:+.1}i 1/s at the initial state; use internal_step <= {:.3e} s",
            sim.internal_step,
            sim.integrator,
            if removed.is_empty() {
                String::new()
            } else {
                format!(" ({} removed)", removed.join(", "))
            },
            stable.re,
            stable.im,
            stable.step
        ))
    }
}

#[cfg(feature = "export")]
fmu_export::export_fmu!(Fmu);
