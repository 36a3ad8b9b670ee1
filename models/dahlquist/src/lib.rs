//! Test bed: the Dahlquist test equation `x' = -k x`, `x(t0) = x0`, integrated with
//! fixed-step RK4 (or explicit Euler) at an internal step; its exact solution
//! `x0 exp(-k (t - t0))` checks the whole export -> import -> simulate chain.
#![forbid(unsafe_code)]

use energy::Integrator;
use fmu_export::{Declarations, FmuModel, InstanceContext, ModelError, ModelInfo};
use model_description::Initial;
use serde::{Deserialize, Serialize};

/// The Dahlquist model.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Dahlquist {
    /// Decay rate k (1/s).
    pub k: f64,
    /// Initial value x0.
    pub x0: f64,
    /// Internal integration step (s).
    pub internal_step: f64,
    /// 0 = explicit Euler, 1 = RK4.
    pub integrator: i32,
    /// The state x.
    pub x: f64,
    /// Time derivative of x (1/s).
    pub der_x: f64,
    scheme: Integrator,
}

impl Default for Dahlquist {
    fn default() -> Self {
        Dahlquist {
            k: 1.0,
            x0: 1.0,
            internal_step: 1e-3,
            integrator: 1,
            x: 1.0,
            der_x: -1.0,
            scheme: Integrator::Rk4,
        }
    }
}

/// The exported model type.
pub type Fmu = Dahlquist;

impl FmuModel for Dahlquist {
    const INFO: ModelInfo = ModelInfo {
        model_name: "Dahlquist",
        model_identifier: "Dahlquist",
        description: "Dahlquist test equation x' = -k x (proper test bed)",
        author: "proper developers",
        version: env!("CARGO_PKG_VERSION"),
        start_time: 0.0,
        stop_time: 10.0,
        step_size: 0.1,
    };

    fn declare(v: &mut Declarations<Self>) {
        v.output("x", "", |m| m.x)
            .describe("the state")
            .initial(Initial::Exact);
        v.local("der(x)", "1/s", |m| m.der_x)
            .describe("time derivative of x");
        v.parameter("k", "1/s", |m| m.k, |m, k| m.k = k)
            .describe("decay rate");
        v.parameter("x0", "", |m| m.x0, |m, x| m.x0 = x)
            .describe("initial value of x");
        v.parameter(
            "internal_step",
            "s",
            |m| m.internal_step,
            |m, h| m.internal_step = h,
        )
        .describe("internal fixed integration step; the communication step must be a multiple")
        .min(1e-9);
        v.integer_parameter("integrator", |m| m.integrator, |m, i| m.integrator = i)
            .describe("0 = explicit Euler, 1 = classical RK4")
            .range(0.0, 1.0);
    }

    fn instantiate(_ctx: &InstanceContext) -> Result<Self, ModelError> {
        Ok(Dahlquist::default())
    }

    fn exit_initialization(&mut self, _start_time: f64) -> Result<(), ModelError> {
        self.scheme = Integrator::from_parameters(self.integrator, self.internal_step)
            .map_err(ModelError::Error)?;
        self.x = self.x0;
        self.der_x = -self.k * self.x;
        Ok(())
    }

    fn do_step(&mut self, time: f64, step: f64) -> Result<(), ModelError> {
        let n = energy::substeps(step, self.internal_step).map_err(ModelError::Error)?;
        let h = step / n as f64;
        let k = self.k;
        let mut x = [self.x];
        for i in 0..n {
            self.scheme
                .step(1, time + i as f64 * h, &mut x, h, |_, x, dx| {
                    dx[0] = -k * x[0]
                });
        }
        self.x = x[0];
        self.der_x = -k * self.x;
        Ok(())
    }
}

#[cfg(feature = "export")]
fmu_export::export_fmu!(Dahlquist);

#[cfg(test)]
mod tests {
    use super::*;

    fn run(integrator: i32, internal_step: f64, t_end: f64, h: f64) -> f64 {
        let mut m = Dahlquist::instantiate(&InstanceContext {
            instance_name: "t".into(),
            resource_dir: None,
        })
        .unwrap();
        m.integrator = integrator;
        m.internal_step = internal_step;
        m.k = 2.0;
        m.x0 = 3.0;
        m.exit_initialization(0.0).unwrap();
        let n = (t_end / h).round() as usize;
        for i in 0..n {
            m.do_step(i as f64 * h, h).unwrap();
        }
        m.x
    }

    #[test]
    fn rk4_matches_the_exact_solution() {
        let exact = 3.0 * (-2.0f64 * 1.0).exp();
        assert!((run(1, 1e-3, 1.0, 0.1) - exact).abs() < 1e-12);
    }

    #[test]
    fn euler_is_first_order() {
        let exact = 3.0 * (-2.0f64).exp();
        let e1 = (run(0, 1e-3, 1.0, 0.1) - exact).abs();
        let e2 = (run(0, 5e-4, 1.0, 0.1) - exact).abs();
        assert!((e1 / e2 - 2.0).abs() < 0.02, "error ratio {}", e1 / e2);
    }

    #[test]
    fn non_multiple_step_is_an_error_not_a_nan() {
        let mut m = Dahlquist::default();
        m.exit_initialization(0.0).unwrap();
        let err = m.do_step(0.0, 1.5e-3).unwrap_err();
        assert!(err.message().contains("not an integer multiple"), "{err}");
    }
}
