//! `smooth` for the PMC: the deployable optimum, the lowest peak torque over smooth re-timings
//! of the PMC's path at exactly its cycle time ([`crate::path::smooth`] holds the algorithm,
//! its program and its documentation). Here: the path dynamics of the PMC's evaluated
//! trajectory ([`PathCoefficients`]: `a`, `b`, `c` from `super::torque_coefficients`, the
//! motors' friction), the settings as the scenario, the CLI and Python know them
//! ([`SmoothSettings`]), and the core's result for the four motors ([`SmoothSolution`]), whose
//! spline becomes the schedule's [`super::SplineClock`].

use serde::{Deserialize, Serialize};

use pmc_dyn::Dynamics;
use pmc_kin::{Joints, Motor};

use super::{Evaluated, ScheduleError};
use crate::path::smooth::settings::Bad;
use crate::path::smooth::{self as core, all, SmoothLimits, SmoothOptions};
use crate::path::{Fields, Friction, Limits, PathProblem};

pub use crate::path::smooth::{
    Objective, PeriodicBSpline, DROP_MARGIN, ELASTIC_WEIGHT, FRICTION_TOLERANCE,
    MAX_REFINEMENT_POINTS, MAX_ROW_PASSES, PEAK_LEVEL, REFINE_TOLERANCE, RMS_TOLERANCE,
    TANGENT_TOLERANCE,
};

/// The path dynamics on a grid of the path parameter `s` in `[0, 1]` (see the module
/// documentation for the formulas).
#[derive(Clone, Debug, PartialEq)]
pub struct PathCoefficients {
    /// Grid of `s` (-), strictly increasing from 0 to 1.
    pub s: Vec<f64>,
    /// `a = I qp / T` (N m): coefficient of `u = d2s/dsigma2` in the torque.
    pub a: Vec<Joints>,
    /// `b = I qpp + C(q, qp) qp` (N m): coefficient of `beta = (ds/dsigma)^2` in the torque.
    pub b: Vec<Joints>,
    /// Gravity and external-wrench torque (N m), independent of the timing.
    pub c: Vec<Joints>,
    /// Original motor speeds `qp` (rad/s): `Psi_dot = qp sqrt(beta)`.
    pub qp: Vec<Joints>,
    /// Original motor accelerations `qpp` (rad/s^2): `Psi_ddot = qpp beta + qp u / T`.
    pub qpp: Vec<Joints>,
    /// Cycle time `T` (s).
    pub period: f64,
    /// Viscous damping at each motor `D` (N m s/rad): friction `D Psi_dot`.
    pub damping: f64,
    /// Coulomb friction torque `tau_c` (N m), 0 if off: friction `tau_c tanh(Psi_dot / w_c)`.
    pub coulomb: f64,
    /// Coulomb smoothing speed `w_c` (rad/s), positive if `coulomb` is not 0.
    pub coulomb_smoothing: f64,
    /// The path is a cycle run over and over (the trajectory closed:
    /// [`pmc_kin::CartesianTrajectory::is_closed`]), so that a re-timing moving through its
    /// ends keeps its path speed there ([`crate::path::PathSource::periodic`]).
    pub periodic: bool,
}

impl PathCoefficients {
    /// The path dynamics of an evaluated trajectory: one configuration per sample, `a`, `b`, `c`
    /// as for the optimal re-timing (`super::torque_coefficients`), friction from the dynamics'
    /// options. The trajectory must start at `t = 0`.
    pub fn from_evaluated(dynamics: &Dynamics, before: &Evaluated) -> Result<Self, ScheduleError> {
        let j = &before.joint;
        let period = before.cartesian.duration();
        let n = j.len();
        if !(period > 0.0) || !period.is_finite() {
            return Err(ScheduleError::Invalid {
                key: "trajectory duration",
                value: period,
                reason: "must be positive and finite",
            });
        }
        let t0 = j.t()[0];
        if t0 != 0.0 {
            return Err(ScheduleError::Invalid {
                key: "trajectory start time",
                value: t0,
                reason: "must be 0",
            });
        }
        let mut p = PathCoefficients {
            s: Vec::with_capacity(n),
            a: Vec::with_capacity(n),
            b: Vec::with_capacity(n),
            c: Vec::with_capacity(n),
            qp: Vec::with_capacity(n),
            qpp: Vec::with_capacity(n),
            period,
            damping: dynamics.damping,
            coulomb: if dynamics.options.coulomb {
                dynamics.coulomb_friction
            } else {
                0.0
            },
            coulomb_smoothing: dynamics.options.coulomb_smoothing,
            periodic: before.cartesian.is_closed(),
        };
        for k in 0..n {
            let cfg = dynamics
                .configuration(&j.psi()[k])
                .map_err(pmc_dyn::DynError::from)?;
            let qp = j.psi_d()[k];
            let qpp = j.psi_dd()[k];
            let (a, b, c) = super::torque_coefficients(dynamics, &cfg, &qp, &qpp, period);
            p.s.push(j.t()[k] / period);
            p.a.push(a);
            p.b.push(b);
            p.c.push(c);
            p.qp.push(qp);
            p.qpp.push(qpp);
        }
        if let Some(last) = p.s.last_mut() {
            *last = 1.0;
        }
        Ok(p)
    }

    /// Friction torque the motors supply at motor speed `w` (rad/s), N m.
    pub fn friction(&self, w: &Joints) -> Joints {
        let mut f = w * self.damping;
        if self.coulomb != 0.0 {
            f += w.map(|x| self.coulomb * (x / self.coulomb_smoothing).tanh());
        }
        f
    }

    /// Checks lengths, the grid, the period, friction and finiteness.
    pub fn validate(&self) -> Result<(), ScheduleError> {
        let n = self.s.len();
        if n < 3 {
            return Err(ScheduleError::Invalid {
                key: "path samples",
                value: n as f64,
                reason: "must be at least 3",
            });
        }
        for (key, v) in [
            ("path a", &self.a),
            ("path b", &self.b),
            ("path c", &self.c),
            ("path qp", &self.qp),
            ("path qpp", &self.qpp),
        ] {
            if v.len() != n {
                return Err(ScheduleError::Invalid {
                    key,
                    value: v.len() as f64,
                    reason: "length differs from the grid's",
                });
            }
            if v.iter().any(|x| x.iter().any(|y| !y.is_finite())) {
                return Err(ScheduleError::Invalid {
                    key,
                    value: f64::NAN,
                    reason: "has a non-finite entry",
                });
            }
        }
        self.validate_grid_and_friction()
    }

    /// Checks the grid, the period and friction.
    fn validate_grid_and_friction(&self) -> Result<(), ScheduleError> {
        let n = self.s.len();
        if self.s[0] != 0.0 || self.s[n - 1] != 1.0 {
            return Err(ScheduleError::Invalid {
                key: "path s",
                value: if self.s[0] != 0.0 {
                    self.s[0]
                } else {
                    self.s[n - 1]
                },
                reason: "must run from 0 to 1",
            });
        }
        for w in self.s.windows(2) {
            if !(w[1] > w[0]) {
                return Err(ScheduleError::Invalid {
                    key: "path s",
                    value: w[1],
                    reason: "must be strictly increasing",
                });
            }
        }
        if !(self.period > 0.0) || !self.period.is_finite() {
            return Err(ScheduleError::Invalid {
                key: "path period",
                value: self.period,
                reason: "must be positive and finite",
            });
        }
        if !(self.damping >= 0.0) || !self.damping.is_finite() {
            return Err(ScheduleError::Invalid {
                key: "path damping",
                value: self.damping,
                reason: "must be non-negative and finite",
            });
        }
        if !self.coulomb.is_finite() {
            return Err(ScheduleError::Invalid {
                key: "path coulomb",
                value: self.coulomb,
                reason: "must be finite",
            });
        }
        if self.coulomb != 0.0
            && (!(self.coulomb_smoothing > 0.0) || !self.coulomb_smoothing.is_finite())
        {
            return Err(ScheduleError::Invalid {
                key: "path coulomb_smoothing",
                value: self.coulomb_smoothing,
                reason: "must be positive and finite with Coulomb friction",
            });
        }
        Ok(())
    }
}

impl PathCoefficients {
    /// The same path dynamics as the core's [`PathProblem`] (checked).
    pub fn problem(&self) -> Result<PathProblem, ScheduleError> {
        self.validate()?;
        let flat =
            |v: &[Joints]| -> Vec<f64> { v.iter().flat_map(|x| x.iter().copied()).collect() };
        let (a, b, c, qp, qpp) = (
            flat(&self.a),
            flat(&self.b),
            flat(&self.c),
            flat(&self.qp),
            flat(&self.qpp),
        );
        let fields = Fields {
            a: &a,
            b: &b,
            c: &c,
            qp: &qp,
            qpp: &qpp,
        };
        let friction = Friction::uniform(4, self.damping, self.coulomb, self.coulomb_smoothing);
        Ok(
            PathProblem::new(self.s.clone(), 4, fields, self.period, friction)?
                .with_periodic(self.periodic),
        )
    }

    /// The path coefficients at the points `s` (in `[0, 1]`), interpolated between the samples
    /// exactly as the solver and the dense check do (cubic Hermite, finite-difference slopes);
    /// `period` and friction are copied. At the collocation points
    /// ([`SmoothSettings::collocation_points`]) these are the coefficients of the program's
    /// rows, for an independent formulation of the same program.
    pub fn interpolated(&self, s: &[f64]) -> Result<PathCoefficients, ScheduleError> {
        let problem = self.problem()?;
        if let Some(&x) = s.iter().find(|x| !(0.0..=1.0).contains(*x)) {
            return Err(ScheduleError::Invalid {
                key: "interpolation point",
                value: x,
                reason: "must be in [0, 1]",
            });
        }
        let mut out = PathCoefficients {
            s: s.to_vec(),
            a: Vec::with_capacity(s.len()),
            b: Vec::with_capacity(s.len()),
            c: Vec::with_capacity(s.len()),
            qp: Vec::with_capacity(s.len()),
            qpp: Vec::with_capacity(s.len()),
            ..self.clone()
        };
        let mut row = [0.0; 20];
        for &x in s {
            problem.on(problem.interval(x), x, &mut row);
            let f = |i: usize| Joints::from_column_slice(&row[4 * i..4 * i + 4]);
            out.a.push(f(0));
            out.b.push(f(1));
            out.c.push(f(2));
            out.qp.push(f(3));
            out.qpp.push(f(4));
        }
        Ok(out)
    }
}

/// Default bound on the torque rate of `smooth`, relative to the unscheduled trajectory's
/// peak torque rate (-).
pub const DEFAULT_RELATIVE_TORQUE_RATE: f64 = 2.0;

/// Settings of the smooth re-timing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SmoothSettings {
    /// What is minimised: the peak-torque ratio (`peak_torque`, default) or, within the
    /// motors' peak torque, the RMS-torque ratio against the motors' rated torque
    /// (`rms_torque`: the thermal objective, for continuous duty).
    pub objective: Objective,
    /// Number of B-spline coefficients `K` (at least 8).
    pub knots: usize,
    /// Collocation points per knot span (at least 1).
    pub collocation: usize,
    /// Bound on `|d tau_m / dt|` (N m/s), none if `None`.
    pub torque_rate_limit: Option<f64>,
    /// When neither `torque_rate_limit` nor `jerk_limit` is set: bound the torque rate at this
    /// multiple of the unscheduled trajectory's peak torque rate (as run), in
    /// [`super::schedule`]. `None` for no rate bound. The default, 2, was chosen from the
    /// trade-off measured on the default robot's Adept cycle
    /// (`cargo test --release -p pmc-ctrl --test as_run -- --ignored --nocapture smooth_rate_tradeoff`).
    pub relative_torque_rate_limit: Option<f64>,
    /// Bound on the motor jerk `|d Psi_ddot_m / dt|` (rad/s^3), none if `None`.
    pub jerk_limit: Option<f64>,
    /// Keep the motor speeds within the motor's maximum speed (at the collocation points).
    pub speed_limit: bool,
    /// Keep every motor's RMS torque over the cycle within the motor's rated (continuous)
    /// torque, `Motor::rated_torque` (exact convex rows; see the module documentation).
    pub rms_torque_limit: bool,
    /// Maximum number of convex solves.
    pub max_iterations: usize,
    /// Lower bound on the B-spline coefficients, hence on `beta` everywhere (-).
    pub min_beta: f64,
    /// Relative tolerance on the rate bounds as checked on the dense grid (-).
    pub rate_tolerance: f64,
    /// Dense check: intervals per collocation interval.
    pub dense_factor: usize,
    /// Solve on a quarter of the knots first and start from that solution (`knots >= 64`).
    pub warm_start: bool,
    /// Add torque rows at dense points where the bound is exceeded between collocation points
    /// and solve again (default). Off, the program keeps exactly the collocation rows
    /// ([`SmoothSettings::collocation_points`]): without friction and rate bounds it is then
    /// solved once on the full knots (a warm start changes nothing but the linearisation point,
    /// which such a program does not use), so that an independent formulation of the same
    /// finite program can be compared with it; the dense `bound` may then exceed `grid_bound`.
    pub refine: bool,
}

impl Default for SmoothSettings {
    fn default() -> Self {
        SmoothSettings {
            objective: Objective::PeakTorque,
            knots: 200,
            collocation: 2,
            torque_rate_limit: None,
            relative_torque_rate_limit: Some(DEFAULT_RELATIVE_TORQUE_RATE),
            jerk_limit: None,
            speed_limit: true,
            rms_torque_limit: false,
            max_iterations: 20,
            min_beta: 1e-4,
            rate_tolerance: 0.01,
            dense_factor: 10,
            warm_start: true,
            refine: true,
        }
    }
}

impl SmoothSettings {
    /// The program's `M + 1` collocation points `s_j = j / M`, `M = knots * collocation` (both
    /// ends included; the last is exactly 1), before any refinement point.
    pub fn collocation_points(&self) -> Vec<f64> {
        self.options().collocation_points()
    }

    /// The discretisation and stopping rules as the core reads them.
    pub fn options(&self) -> SmoothOptions {
        SmoothOptions {
            knots: self.knots,
            collocation: self.collocation,
            max_iterations: self.max_iterations,
            min_beta: self.min_beta,
            rate_tolerance: self.rate_tolerance,
            dense_factor: self.dense_factor,
            warm_start: self.warm_start,
            refine: self.refine,
        }
    }

    /// Checks every setting, naming the first invalid one.
    pub fn validate(&self) -> Result<(), ScheduleError> {
        let invalid = |(key, value, reason): Bad| ScheduleError::Invalid { key, value, reason };
        self.options().check().map_err(invalid)?;
        let positive = |key: &'static str, v: Option<f64>, reason: &'static str| match v {
            Some(r) if !(r > 0.0) || !r.is_finite() => Err(invalid((key, r, reason))),
            _ => Ok(()),
        };
        positive(
            "smooth.torque_rate_limit",
            self.torque_rate_limit,
            "must be positive and finite (N m/s)",
        )?;
        positive(
            "smooth.relative_torque_rate_limit",
            self.relative_torque_rate_limit,
            "must be positive and finite (a multiple of the unscheduled peak torque rate)",
        )?;
        positive(
            "smooth.jerk_limit",
            self.jerk_limit,
            "must be positive and finite (rad/s^3)",
        )?;
        if self.rms_torque_limit && self.objective == Objective::RmsTorque {
            return Err(invalid((
                "smooth.rms_torque_limit",
                1.0,
                "is a bound of the peak_torque objective: with smooth.objective = \"rms_torque\" \
                 the RMS torque is what is minimised (leave it out)",
            )));
        }
        Ok(())
    }

    /// The PMC motor's limits as the core reads them: the same at the four motors.
    pub fn limits(&self, motor: &Motor) -> SmoothLimits {
        let rms = self.rms_torque_limit || self.objective == Objective::RmsTorque;
        SmoothLimits {
            objective: self.objective,
            joints: Limits {
                torque: all(4, motor.peak_torque),
                speed: self.speed_limit.then(|| all(4, motor.max_speed)),
                acceleration: None,
            },
            torque_rate: self.torque_rate_limit.map(|r| all(4, r)),
            jerk: self.jerk_limit.map(|j| all(4, j)),
            rms_torque: rms.then(|| all(4, motor.rated_torque)),
        }
    }
}

/// Figures of a re-timing measured on a dense uniform grid of `s`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DenseCheck {
    /// Number of dense intervals.
    pub intervals: usize,
    /// Peak `|tau_m|` per motor (N m), exact friction.
    pub peak_torque: [f64; 4],
    /// Largest `|tau_m| / tau_peak` over the motors (-).
    pub bound: f64,
    /// RMS torque per motor over the cycle, `(int_0^1 tau_m^2 beta^(-1/2) ds)^(1/2)` (N m; the
    /// cycle time is 1 in these units), by the trapezoid on the dense grid, exact friction.
    pub rms_torque: [f64; 4],
    /// Largest mean `|d tau_m / dt|` over a dense interval, over the motors (N m/s).
    pub torque_rate: f64,
    /// Largest mean `|d Psi_ddot_m / dt|` over a dense interval, over the motors (rad/s^3).
    pub jerk: f64,
    /// Largest `|Psi_dot_m| / omega_max` (-).
    pub speed_ratio: f64,
    /// Smallest and largest `beta` on the grid (-).
    pub beta_range: [f64; 2],
}

impl DenseCheck {
    /// The core's check for the four motors; the speed ratio against the motor's maximum
    /// speed.
    fn of(c: &core::DenseCheck, motor: &Motor) -> Self {
        let four = |v: &[f64]| -> [f64; 4] { std::array::from_fn(|m| v[m]) };
        let max = |v: &[f64]| v.iter().fold(0.0_f64, |a, &b| a.max(b));
        DenseCheck {
            intervals: c.intervals,
            peak_torque: four(&c.peak_torque),
            bound: c.bound,
            rms_torque: four(&c.rms_torque),
            torque_rate: max(&c.torque_rate),
            jerk: max(&c.jerk),
            speed_ratio: max(&c.peak_speed) / motor.max_speed,
            beta_range: c.beta_range,
        }
    }
}

/// Checks a re-timing `beta(s)` of a path on `intervals` uniform intervals of `s`: torques with
/// the exact friction, mean torque rate and jerk per interval (interval time by 3-point Gauss
/// quadrature of `beta^(-1/2)`), speeds. Path coefficients are interpolated as in the solver.
pub fn check_dense(
    path: &PathCoefficients,
    motor: &Motor,
    spline: &PeriodicBSpline,
    intervals: usize,
) -> Result<DenseCheck, ScheduleError> {
    let problem = path.problem()?;
    check_motor(motor, &SmoothSettings::default())?;
    let c = core::check_dense(
        &problem,
        &all(4, motor.peak_torque),
        None,
        spline,
        intervals,
    )?;
    Ok(DenseCheck::of(&c, motor))
}

/// Result of the smooth re-timing.
#[derive(Clone, Debug, PartialEq)]
pub struct SmoothSolution {
    /// `beta(s) = (ds/dsigma)^2` (-), scaled to the cycle time exactly.
    pub spline: PeriodicBSpline,
    /// Largest `|tau_m| / tau_peak` over the motors on the dense grid, after the scaling (-).
    pub bound: f64,
    /// The program's `lambda` in the last solve (collocation points, linearised friction) (-).
    pub grid_bound: f64,
    /// Cycle time of the returned spline, `int_0^1 beta^(-1/2) ds` (-, 1 to 1e-9).
    pub cycle_time: f64,
    /// Number of convex solves.
    pub iterations: usize,
    /// Interior-point iterations over all solves.
    pub solver_iterations: u32,
    /// Every rate bound holds on the dense grid within the tolerance and the bound settled.
    pub converged: bool,
    /// The dense check of the returned spline.
    pub check: DenseCheck,
    /// Bound given to the program for the torque rate in the last solve (N m/s): the limit,
    /// tightened if the dense grid saw more than the collocation.
    pub effective_torque_rate_limit: Option<f64>,
    /// Bound given to the program for the jerk in the last solve (rad/s^3).
    pub effective_jerk_limit: Option<f64>,
    /// Bound given to the program for each motor's RMS torque in the last solve (N m): the
    /// rated torque, rescaled if the dense grid saw more or less than the collocation.
    pub effective_rms_torque_limit: Option<f64>,
}

/// The motor's limits that `settings` use: positive and finite.
fn check_motor(motor: &Motor, settings: &SmoothSettings) -> Result<(), ScheduleError> {
    let bad = |v: f64| !(v > 0.0) || !v.is_finite();
    if bad(motor.peak_torque) {
        return Err(ScheduleError::Invalid {
            key: "motor.peak_torque",
            value: motor.peak_torque,
            reason: "must be positive and finite",
        });
    }
    if settings.speed_limit && bad(motor.max_speed) {
        return Err(ScheduleError::Invalid {
            key: "motor.max_speed",
            value: motor.max_speed,
            reason: "must be positive and finite",
        });
    }
    let rms = settings.rms_torque_limit || settings.objective == Objective::RmsTorque;
    if rms && bad(motor.rated_torque) {
        return Err(ScheduleError::Invalid {
            key: "motor.rated_torque",
            value: motor.rated_torque,
            reason: "must be positive and finite with smooth.rms_torque_limit or the rms_torque objective",
        });
    }
    Ok(())
}

/// The smooth re-timing of the PMC's path (see [`crate::path::smooth`]): the periodic cubic
/// B-spline `beta(s)` with the lowest peak-torque ratio at the cycle time, within the rate
/// bounds, the same limits at the four motors.
pub fn smooth_retiming(
    path: &PathCoefficients,
    motor: &Motor,
    settings: &SmoothSettings,
) -> Result<SmoothSolution, ScheduleError> {
    settings.validate()?;
    let problem = path.problem()?;
    check_motor(motor, settings)?;
    let s = core::smooth(&problem, &settings.limits(motor), &settings.options())?;
    let first = |v: Option<Vec<f64>>| v.map(|v| v[0]);
    Ok(SmoothSolution {
        check: DenseCheck::of(&s.check, motor),
        spline: s.spline,
        bound: s.bound,
        grid_bound: s.grid_bound,
        cycle_time: s.cycle_time,
        iterations: s.iterations,
        solver_iterations: s.solver_iterations,
        converged: s.converged,
        effective_torque_rate_limit: first(s.effective_torque_rate),
        effective_jerk_limit: first(s.effective_jerk),
        effective_rms_torque_limit: first(s.effective_rms_torque),
    })
}
