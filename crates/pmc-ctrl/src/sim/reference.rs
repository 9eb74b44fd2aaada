//! The reference motion at the control instants: [`Reference`] evaluates one cycle of the
//! Cartesian trajectory (inverse kinematics and the inverse-dynamics feed-forward `tau_d`) at
//! any time, [`ReferenceSamples`] holds it at the instants `t_k = k h` of a run.

use pmc_dyn::Dynamics;
use pmc_kin::{Hint, Joints, Motion, Pose};

use super::SimError;

/// The reference at one instant.
#[derive(Clone, Copy, Debug)]
pub(super) struct RefPoint {
    /// Reference pose `x` (m, rad).
    pub x: Pose,
    /// Reference motor angles `psi` (rad).
    pub psi: Joints,
    /// Reference motor speeds `psi_d` (rad/s).
    pub psi_d: Joints,
    /// Inverse-dynamics feed-forward torque `tau_d` (N m).
    pub tau_d: Joints,
}

/// A periodic reference built from one cycle of a Cartesian trajectory.
pub(super) struct Reference<'a> {
    /// One cycle of the Cartesian reference, over `[0, T]`.
    pub motion: &'a dyn Motion,
    /// The plant's model (inverse kinematics and dynamics).
    pub dynamics: &'a Dynamics,
    /// Cycle time `T` (s).
    pub period: f64,
}

impl<'a> Reference<'a> {
    /// The reference at time `t` (s): pose, motor angles and speeds by inverse kinematics, and
    /// the inverse-dynamics feed-forward. `hint` is the interpolation interval of the previous
    /// call (sequential access).
    pub(super) fn at(&self, t: f64, hint: &mut Hint) -> Result<RefPoint, SimError> {
        let local = t - (t / self.period).floor() * self.period;
        let (x, xd, xdd) = self.motion.state_at(local, hint);
        let kin = &self.dynamics.bodies.kin;
        let cfg = kin
            .configuration(&x)
            .map_err(|source| SimError::Reference { t, source })?;
        let js = kin.joint_state_at(&cfg, &xd, &xdd);
        let tau_d = self
            .dynamics
            .inverse_dynamics_at(&cfg, &js.psi_d, &js.psi_dd)
            .total;
        Ok(RefPoint {
            x,
            psi: js.psi,
            psi_d: js.psi_d,
            tau_d,
        })
    }

    /// The reference at the control instants `k h`, `k = 0..n`, evaluated in parallel (rayon;
    /// it does not depend on the plant). An unreachable point gives the error of the earliest.
    ///
    /// In fixed chunks of [`TABLE_CHUNK`] instants, each from a fresh [`Hint`]: the hint (the
    /// warm start of the lookups) changes the last bits of a point, so it must not depend on
    /// how rayon happens to split the work (with `map_init` it did, and a run's figures moved
    /// by up to 1e-11 relative from one call to the next on a loaded machine).
    fn table(&self, h: f64, n: usize) -> Result<Vec<RefPoint>, SimError> {
        use rayon::prelude::*;
        let chunks: Vec<Vec<Result<RefPoint, SimError>>> = (0..n.div_ceil(TABLE_CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut hint = Hint::default();
                (c * TABLE_CHUNK..n.min((c + 1) * TABLE_CHUNK))
                    .map(|k| self.at(k as f64 * h, &mut hint))
                    .collect()
            })
            .collect();
        chunks.into_iter().flatten().collect()
    }
}

/// Control instants per chunk of the reference table, each chunk evaluated by one thread from
/// a fresh hint (so that the table does not depend on the thread count or the scheduling).
const TABLE_CHUNK: usize = 256;

/// Most control periods of one cycle tabulated before a run (about 128 MB).
const MAX_TABLE: f64 = 1.0e6;

/// The reference at the control instants of a run.
pub(super) enum ReferenceSamples {
    /// One period's worth, evaluated before the run and reused every cycle: the period holds
    /// a whole number of control periods, so every cycle samples the same instants.
    Periodic(Vec<RefPoint>),
    /// Evaluated as the run reaches each instant (the sampling drifts from cycle to cycle).
    OnTheFly { hint: Hint },
}

impl ReferenceSamples {
    /// Tabulate the reference if the cycle holds a whole number of control periods `h` (s).
    pub(super) fn new(refs: &Reference, h: f64) -> Result<Self, SimError> {
        let per_period = refs.period / h;
        let n = per_period.round();
        // A table longer than MAX_TABLE (128 bytes a point) would cost more memory than
        // evaluating on the fly costs time.
        if (1.0..=MAX_TABLE).contains(&n) && (per_period - n).abs() <= 1e-9 * n {
            Ok(ReferenceSamples::Periodic(refs.table(h, n as usize)?))
        } else {
            Ok(ReferenceSamples::OnTheFly {
                hint: Hint::default(),
            })
        }
    }

    /// The reference at control period `k` (time `k h`).
    pub(super) fn get(&mut self, refs: &Reference, k: usize, h: f64) -> Result<RefPoint, SimError> {
        match self {
            ReferenceSamples::Periodic(table) => Ok(table[k % table.len()]),
            ReferenceSamples::OnTheFly { hint } => refs.at(k as f64 * h, hint),
        }
    }
}
