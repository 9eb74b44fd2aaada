//! The re-timing a schedule produces, in continuous time, and the scheduled motion it makes of
//! the path: what a controller samples, at any rate.
//!
//! Three clocks ([`pmc_kin::Clock`]): the Gaussian time-step scaling of eq. (1-2) (`none`,
//! `table1`, `auto`, `optimized`), the optimal's path-speed profile with constant path
//! acceleration per grid step ([`SpeedProfile`]), and the smooth re-timing's B-spline of
//! `beta(s) = (ds/dsigma)^2` ([`SplineClock`]).

use serde::{Deserialize, Serialize};

use pmc_kin::timescale::TimeScaling;
use pmc_kin::{CartesianTrajectory, Clock, ClockPoint, Hint, Motion, Pose, Retimed, SpeedProfile};

use crate::path::smooth::PeriodicBSpline;
pub use crate::path::smooth::SplineClock;

/// A re-timing of the path at fixed cycle time, in continuous time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Retiming {
    /// Gaussian time-step scaling, eq. (1-2) (the identity for `none`).
    Gaussian(TimeScaling),
    /// A path-speed profile (the optimal re-timing: constant path acceleration per grid step).
    Profile(SpeedProfile),
    /// A smooth path-speed profile (the `smooth` re-timing: `beta(s)` a periodic cubic B-spline).
    Spline(SplineClock),
}

impl Retiming {
    /// Check a re-timing read from outside (a pickled schedule), whose private tables serde
    /// fills without the constructors' checks: a Gaussian scaling is checked by its own
    /// deserialisation; a profile by [`SpeedProfile::check`]; a spline clock must be the one
    /// [`SplineClock::new`] builds from its spline and cycle time. The error names the field.
    pub fn check(&self) -> Result<(), String> {
        match self {
            Retiming::Gaussian(_) => Ok(()),
            Retiming::Profile(p) => p.check().map_err(|e| format!("Profile.{e}")),
            Retiming::Spline(c) => {
                let period = c.period();
                if !(period.is_finite() && period > 0.0) {
                    return Err(format!(
                        "Spline.period = {period}: must be positive and finite"
                    ));
                }
                let spline = PeriodicBSpline::new(c.spline().coefficients.clone())
                    .map_err(|e| format!("Spline.spline.coefficients: {e}"))?;
                if SplineClock::new(spline, period) != *c {
                    return Err(
                        "Spline: its clock table (total, s, sigma) is not the one of its spline"
                            .into(),
                    );
                }
                Ok(())
            }
        }
    }

    /// The original time at new time `t` (s).
    pub fn original_time(&self, t: f64) -> ClockPoint {
        match self {
            Retiming::Gaussian(c) => Clock::original_time(c, t),
            Retiming::Profile(c) => c.original_time(t),
            Retiming::Spline(c) => c.original_time(t),
        }
    }
}

/// A path run on a re-timing: the scheduled motion, exact at any instant.
#[derive(Clone, Copy, Debug)]
pub struct ScheduledMotion<'a> {
    /// The original trajectory (the path and its original timing).
    pub path: &'a CartesianTrajectory,
    /// The re-timing.
    pub retiming: &'a Retiming,
}

impl Motion for ScheduledMotion<'_> {
    fn duration(&self) -> f64 {
        self.path.duration()
    }
    fn state_at(&self, t: f64, hint: &mut Hint) -> (Pose, Pose, Pose) {
        let path = self.path;
        match self.retiming {
            Retiming::Gaussian(clock) => Retimed { path, clock }.at(t, hint),
            Retiming::Profile(clock) => Retimed { path, clock }.at(t, hint),
            Retiming::Spline(clock) => Retimed { path, clock }.at(t, hint),
        }
    }
}
