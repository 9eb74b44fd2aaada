//! The conditioning check of a trajectory, the one both the pipeline and the Python bindings
//! (`Robot.schedule`, `Robot.simulate`) apply: every sample reachable, the Jacobian's condition
//! number `kappa(d Psi / d x)` (-) at most `dynamics.max_condition` (default
//! [`DEFAULT_MAX_CONDITION`]), and no sign change of `det(d Psi / d x)` between two samples (a
//! parallel singularity crossed between them).

use pmc_kin::{CartesianTrajectory, Kinematics, TrajectoryError};

use crate::error::CliError;
use crate::summary::Reachability;

pub use crate::scenario::DEFAULT_MAX_CONDITION;

/// What [`scan`] found on a trajectory that passed it.
#[derive(Clone, Debug, PartialEq)]
pub struct Scan {
    /// Condition number at each sample (-).
    pub condition: Vec<f64>,
    /// Reachability of all samples (all reachable, as the scan passed).
    pub reachability: Reachability,
}

/// `max_condition` must be finite and above 1 (the condition number of any matrix is at least
/// 1); the message names `dynamics.max_condition`.
pub fn check_max_condition(max_condition: f64) -> Result<(), String> {
    if max_condition.is_finite() && max_condition > 1.0 {
        Ok(())
    } else {
        Err(format!(
            "dynamics.max_condition = {max_condition}: must be finite and above 1"
        ))
    }
}

/// Check a trajectory against the robot before any dynamics: an unreachable sample
/// ([`CliError::Unreachable`], naming the first), a condition number above `max_condition`
/// or a singularity crossed between samples ([`CliError::IllConditioned`]). On success, the
/// condition numbers and the reachability.
pub fn scan(
    cartesian: &CartesianTrajectory,
    kin: &Kinematics,
    max_condition: f64,
) -> Result<Scan, CliError> {
    check_max_condition(max_condition).map_err(|m| CliError::scenario("settings", m))?;
    let (condition, reachability, crossing) = condition_numbers(cartesian, kin);
    if let Some(first) = &reachability.first_error {
        return Err(CliError::Unreachable {
            samples: cartesian.len(),
            unreachable: reachability.unreachable_samples,
            first: first.clone(),
        });
    }
    check_conditioning(cartesian, &condition, crossing, max_condition)?;
    Ok(Scan {
        condition,
        reachability,
    })
}

/// Stop on a trajectory too near a singularity: a condition number above `max` (the first
/// sample over it is named), or a sign change of `det(d Psi / d x)` between two samples.
fn check_conditioning(
    cartesian: &CartesianTrajectory,
    condition: &[f64],
    crossing: Option<String>,
    max: f64,
) -> Result<(), CliError> {
    if let Some(i) = condition.iter().position(|&c| !(c <= max)) {
        return Err(CliError::IllConditioned(format!(
            "condition number {:.4e} at sample {i} (t = {} s) exceeds dynamics.max_condition = \
             {max:e} (raise it to accept the trajectory)",
            condition[i],
            cartesian.t()[i]
        )));
    }
    match crossing {
        Some(c) => Err(CliError::IllConditioned(c)),
        None => Ok(()),
    }
}

/// Condition number at each sample (NaN where unreachable), the reachability of all samples,
/// and the first sign change of `det(d Psi / d x)` between reachable samples (a singularity
/// crossed between them), if any.
pub(crate) fn condition_numbers(
    cartesian: &CartesianTrajectory,
    kin: &Kinematics,
) -> (Vec<f64>, Reachability, Option<String>) {
    let mut condition = Vec::with_capacity(cartesian.len());
    let mut last_det: Option<(usize, f64)> = None;
    let mut crossing: Option<String> = None;
    let mut reach = Reachability {
        all_reachable: true,
        unreachable_samples: 0,
        first_error: None,
    };
    for (index, (x, &t)) in cartesian.x().iter().zip(cartesian.t()).enumerate() {
        match kin.configuration(x) {
            Ok(cfg) => {
                condition.push(kin.condition_number(&cfg));
                let det = kin.jacobian(&cfg).determinant();
                if let Some((i0, d0)) = last_det {
                    if d0 * det < 0.0 && crossing.is_none() {
                        crossing = Some(format!(
                            "det(dPsi/dx) changes sign between samples {i0} and {index} (t = {t} s): \
                             the path crosses a singularity"
                        ));
                    }
                }
                last_det = Some((index, det));
            }
            Err(source) => {
                condition.push(f64::NAN);
                reach.all_reachable = false;
                reach.unreachable_samples += 1;
                reach.first_error.get_or_insert_with(|| {
                    TrajectoryError::Kinematics { index, t, source }.to_string()
                });
            }
        }
    }
    (condition, reach, crossing)
}
