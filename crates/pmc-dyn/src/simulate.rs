//! Uncontrolled forward simulation: the full 11-body model driven by a given torque, integrated
//! by RK4 with a fixed step.

use nalgebra::SVector;

use pmc_kin::{Configuration, Joints};

use crate::error::DynError;
use crate::model::Dynamics;
use crate::rk4::rk4_step;

/// Plant state `[Psi; Psi_dot]` (rad, rad/s).
pub type State = SVector<f64, 8>;

/// Pack motor angles and speeds into a state.
pub fn state(psi: &Joints, psi_d: &Joints) -> State {
    let mut x = State::zeros();
    x.fixed_rows_mut::<4>(0).copy_from(psi);
    x.fixed_rows_mut::<4>(4).copy_from(psi_d);
    x
}

/// Motor angles and speeds of a state.
pub fn split(x: &State) -> (Joints, Joints) {
    (
        x.fixed_rows::<4>(0).into_owned(),
        x.fixed_rows::<4>(4).into_owned(),
    )
}

impl Dynamics {
    /// State derivative `[Psi_dot; I^-1 (tau - bias)]`.
    pub fn state_derivative(&self, x: &State, tau: &Joints) -> Result<State, DynError> {
        let cfg = self.configuration(&x.fixed_rows::<4>(0).into())?;
        self.state_derivative_at(&cfg, x, tau)
    }

    /// [`Dynamics::state_derivative`] with the configuration of `x` already known
    /// (`cfg = self.configuration(psi)`).
    pub fn state_derivative_at(
        &self,
        cfg: &Configuration,
        x: &State,
        tau: &Joints,
    ) -> Result<State, DynError> {
        let psi_d: Joints = x.fixed_rows::<4>(4).into();
        let psi_dd = self.forward_dynamics_at(cfg, &psi_d, tau)?;
        Ok(state(&psi_d, &psi_dd))
    }
}

/// Result of an open-loop run: the state at every step.
#[derive(Clone, Debug, PartialEq)]
pub struct OpenLoopRun {
    /// Times (s).
    pub t: Vec<f64>,
    /// Motor angles (rad).
    pub psi: Vec<Joints>,
    /// Motor speeds (rad/s).
    pub psi_d: Vec<Joints>,
}

/// Simulate from `(psi0, psi_d0)` for `steps` RK4 steps of `dt` seconds under the torque
/// `torque(t, psi, psi_d)`, held constant over each step (zero-order hold at the step start).
/// Stops with [`DynError::Diverged`] (time and last good state) if the robot leaves its
/// workspace or a value stops being finite.
pub fn simulate_open_loop(
    dynamics: &Dynamics,
    psi0: &Joints,
    psi_d0: &Joints,
    mut torque: impl FnMut(f64, &Joints, &Joints) -> Joints,
    dt: f64,
    steps: usize,
) -> Result<OpenLoopRun, DynError> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(DynError::Invalid {
            key: "dt",
            value: dt,
            reason: "must be positive and finite",
        });
    }
    let mut x = state(psi0, psi_d0);
    let mut run = OpenLoopRun {
        t: Vec::with_capacity(steps + 1),
        psi: Vec::with_capacity(steps + 1),
        psi_d: Vec::with_capacity(steps + 1),
    };
    run.t.push(0.0);
    run.psi.push(*psi0);
    run.psi_d.push(*psi_d0);
    for k in 0..steps {
        let t = k as f64 * dt;
        let (psi, psi_d) = split(&x);
        let tau = torque(t, &psi, &psi_d);
        let diverged = |reason: String| DynError::Diverged {
            t,
            psi: psi.into(),
            psi_d: psi_d.into(),
            reason,
        };
        if !tau.iter().all(|v| v.is_finite()) {
            return Err(diverged(format!(
                "torque {:?} N m is not finite",
                tau.as_slice()
            )));
        }
        let mut f = |_t: f64, s: &State| dynamics.state_derivative(s, &tau);
        x = rk4_step(&mut f, t, &x, dt).map_err(|e| diverged(e.to_string()))?;
        if !x.iter().all(|v| v.is_finite()) {
            return Err(diverged("state is not finite".into()));
        }
        let (p, v) = split(&x);
        run.t.push((k + 1) as f64 * dt);
        run.psi.push(p);
        run.psi_d.push(v);
    }
    Ok(run)
}
