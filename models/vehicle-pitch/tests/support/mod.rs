//! The physics tests' view of the unit: a small simulator handle over the FMU model on
//! the energy layer, with the quantities the checks read (velocities, vertical positions,
//! deflections, loads) reconstructed from the layer's state.
#![allow(dead_code, unused_imports)]

use energy::{ActivityMeter, Integrator, RemovalSet};
use fmu_export::{FmuModel, InstanceContext};
use vehicle_pitch::elements::*;
use vehicle_pitch::model::{Inputs, TH, Y, ZF, ZR};
use vehicle_pitch::params::Params;
use vehicle_pitch::{Fmu, outputs};

/// Index of the velocity coordinates, as in the unit.
pub use vehicle_pitch::model::{V, WF, WR};

/// What the checks read after a step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Out {
    /// Velocities [v, θ̇, ẏ, ż_f, ż_r, ω_f, ω_r].
    pub p: [f64; 7],
    /// Vertical positions (deviation from the static equilibrium) in the y, θ, z_f, z_r
    /// entries.
    pub q: [f64; 7],
    /// Forward acceleration (m/s²).
    pub acceleration: f64,
    /// Normal loads front/rear (N).
    pub normal_load: [f64; 2],
    /// Traction front/rear (N).
    pub traction: [f64; 2],
    /// Suspension deflection from the free length (m).
    pub susp_deflection: [f64; 2],
    /// Tyre deflection from the free radius (m).
    pub tire_deflection: [f64; 2],
}

/// The unit under test.
#[derive(Clone)]
pub struct Sim {
    /// The FMU model.
    pub u: Fmu,
    /// The quantities after the last step.
    pub out: Out,
}

impl Sim {
    /// An initialized unit with these parameters, removals and numerics.
    pub fn new(
        par: Params,
        removed: RemovalSet,
        integrator: Integrator,
        h: f64,
        v_start: f64,
        inputs: &Inputs,
    ) -> Result<Sim, String> {
        let mut u = Fmu::instantiate(&InstanceContext {
            instance_name: "vehicle-pitch-test".into(),
            resource_dir: None,
        })
        .map_err(|e| e.to_string())?;
        u.model.par = par;
        u.model.v_start = v_start;
        u.model.inputs = *inputs;
        u.removed = removed;
        u.integrator_code = integrator.code();
        u.internal_step = h;
        u.initialize(0.0)?;
        let mut s = Sim {
            u,
            out: Out::default(),
        };
        s.refresh_out();
        Ok(s)
    }

    fn layer(&self) -> &energy::Simulation {
        self.u.sim().expect("initialized")
    }

    fn refresh_out(&mut self) {
        let o = outputs(&self.u);
        let s = self.layer();
        let der = self.u.model.der;
        let mut p = [0.0; 7];
        for (j, v) in p.iter_mut().enumerate() {
            *v = s.velocity(j);
        }
        let delta = |e: usize| s.eval.delta[e];
        let z = [-delta(tire(0, TIRE_C_TIRE)), -delta(tire(1, TIRE_C_TIRE))];
        let side = [
            z[0] - delta(axle(0, AXLE_C_SUSP)),
            z[1] - delta(axle(1, AXLE_C_SUSP)),
        ];
        let theta = (side[0] - side[1]) / (der.p[0] - der.p[1]);
        let mut q = [0.0; 7];
        q[TH] = theta;
        q[Y] = side[0] - der.p[0] * theta;
        q[ZF] = z[0];
        q[ZR] = z[1];
        self.out = Out {
            p,
            q,
            acceleration: o.acceleration,
            normal_load: o.normal_load,
            traction: o.traction,
            susp_deflection: [
                der.f_susp0[0] / der.k_susp[0] + delta(axle(0, AXLE_C_SUSP)),
                der.f_susp0[1] / der.k_susp[1] + delta(axle(1, AXLE_C_SUSP)),
            ],
            tire_deflection: [
                der.f_tire0[0] / der.k_tire[0] + delta(tire(0, TIRE_C_TIRE)),
                der.f_tire0[1] / der.k_tire[1] + delta(tire(1, TIRE_C_TIRE)),
            ],
        };
    }

    /// One communication step of length `h` with these inputs.
    pub fn step(&mut self, h: f64, inputs: &Inputs) -> Result<(), String> {
        self.u.model.inputs = *inputs;
        self.u.advance(h)?;
        self.refresh_out();
        Ok(())
    }

    /// Moves a vertical coordinate (y, θ, z_f or z_r) away from the static equilibrium
    /// by setting the compliance displacements; false if it is not free here.
    pub fn set_vertical_position(&mut self, j: usize, value: f64, inputs: &Inputs) -> bool {
        let mut q = self.out.q;
        q[j] = value;
        let der = self.u.model.der;
        let sim = self.u.sim.as_mut().expect("initialized");
        let nd = sim.layout.massive.len();
        let slot = |e: usize| sim.layout.compliance_states.iter().position(|&c| c == e);
        let targets = [
            (tire(0, TIRE_C_TIRE), -q[ZF]),
            (tire(1, TIRE_C_TIRE), -q[ZR]),
            (axle(0, AXLE_C_SUSP), q[ZF] - q[Y] - der.p[0] * q[TH]),
            (axle(1, AXLE_C_SUSP), q[ZR] - q[Y] - der.p[1] * q[TH]),
        ];
        let mut any = false;
        for (e, d) in targets {
            if let Some(k) = slot(e) {
                sim.x[nd + k] = d;
                any = true;
            }
        }
        if !any {
            return false;
        }
        self.u.model.inputs = *inputs;
        let sim = self.u.sim.as_mut().expect("initialized");
        sim.refresh(&self.u.model).expect("evaluates");
        self.refresh_out();
        true
    }

    /// Distance travelled (m).
    pub fn position(&self) -> f64 {
        outputs(&self.u).position
    }
    /// The state vector.
    pub fn state(&self) -> &[f64] {
        &self.layer().x
    }
    /// Number of continuous states.
    pub fn n_states(&self) -> usize {
        self.layer().n_states()
    }
    /// Sum of the element activities (J).
    pub fn total_activity(&self) -> f64 {
        self.layer().total_activity()
    }
    /// Meters of the elements.
    pub fn meters(&self) -> &[ActivityMeter] {
        &self.layer().meters
    }
    /// Energy in through the wheel port (J).
    pub fn port_energy(&self) -> f64 {
        self.layer().port_energy[0]
    }
    /// Energy of the grade (sources net of preloads) (J).
    pub fn gravity_energy(&self) -> f64 {
        self.layer().balance.source_in
    }
    /// The integrated energy-balance residual (J).
    pub fn residual_energy(&self) -> f64 {
        self.layer().balance.residual().abs()
    }
    /// Stored energy of every element now (J).
    pub fn energies(&self) -> Vec<f64> {
        self.layer().stored.clone()
    }
    /// Eigenvalues of the linearised equations at the current state.
    pub fn modes(&self) -> Vec<(f64, f64)> {
        self.layer()
            .linearised_modes(&self.u.model, None)
            .expect("linearises")
    }
}
