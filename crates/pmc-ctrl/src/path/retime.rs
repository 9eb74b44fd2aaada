//! `retime`: the one entry point that re-times a robot's joint path at a given duration, from
//! joint samples, a duration, the robot's dynamics and its limits, and measures the motion it
//! returns as run.
//!
//! **Path and original timing.** The samples `q_k` (rad) at parameters (or times) `s_k` are
//! normalised to `p_k = (s_k - s_0) / (s_N - s_0)` in `[0, 1]` and joined by a C2 cubic spline
//! `q(p)` ([`JointPath`]). The original timing of duration `T` (s) is a [`TimeLaw`]: for a
//! rest-to-rest path the quintic `p(sigma) = 10 sigma^3 - 15 sigma^4 + 6 sigma^5` in the
//! normalised time `sigma = t/T`, which rests at both ends (so a re-timing's path speed there is
//! free); for a periodic path the periodic spline and the uniform timing `p = sigma`.
//!
//! **Dynamics.** One of
//! - a robot's inverse dynamics per point ([`RobotDynamics`]), read exactly at every point an
//!   algorithm asks for ([`RobotPath`]);
//! - the same over many points at once ([`BatchDynamics`]): TOPP-RA's coefficients in the path
//!   parameter `p`, `c = ID(q, 0, 0) = g`, `a_p = ID(q, 0, q_p) - c = M q_p`,
//!   `b_p = ID(q, q_p, q_pp) - c = M q_pp + C(q, q_p) q_p` (N m), evaluated in three calls on a
//!   grid [`BATCH_SUBSTEPS`] times finer than the samples and interpolated between (cubic
//!   Hermite, error `O(h^3)`);
//! - those coefficients given directly at the samples ([`Dynamics::Coefficients`]).
//!
//! From `a_p`, `b_p`, `c` the coefficients on the original timing follow by the chain rule
//! (`q' = q_p p'`, `q'' = q_pp p'^2 + q_p p''`, `C` quadratic in the speed): `a = a_p p' / T^2`,
//! `b = (b_p p'^2 + a_p p'') / T^2`, `c` (see [`super::source`]).
//!
//! **Methods.** [`Method::None`]: the original timing itself. [`Method::Optimal`]: the lowest
//! peak re-timing within the duration ([`mod@super::optimal`]), with its bound `lambda*`: no
//! re-timing of the path within `T` (periodic, for a cycle moving through its seam) keeps every
//! joint's torque below `lambda*` times its limit.
//! [`Method::Smooth`]: the lowest peak over smooth re-timings ([`super::smooth`]: `beta(s)` a C2
//! cubic B-spline, the torque-rate limit imposed), on the coefficients at the grid's points and
//! the spline's knots ([`JointPath::knot_grid`]); its bound is `optimal`'s `lambda*` too, so
//! that its distance from the bound is what smoothness costs. With
//! [`Objective::RmsTorque`] `smooth` minimises instead the largest RMS torque against the
//! joints' rated torques (`rms_torque`), every joint within its peak torque: the thermal,
//! continuous-duty objective (no bound is reported then). With the peak objective a rated RMS
//! torque given is a bound of `smooth`, and checked as run by every method.
//!
//! **The motion as planned**, exact at any time `t`: the re-timing's `(s, s_dot, s_ddot)` at
//! `t/T` ([`SpeedProfile::path_at`]; `(t/T, 1, 0)` for the original timing) and the spline's
//! `q`, `q'`, `q''` there give `q`, `q_dot = q' s_dot / T` (rad/s),
//! `q_ddot = (q'' s_dot^2 + q' s_ddot) / T^2` (rad/s^2).
//!
//! **As run.** On a uniform time grid of step `1 / check_rate` (s) over `[0, T]`, the torque
//! `tau = ID(q, q_dot, q_ddot) + f(q_dot)` (N m, friction `f` included; from the coefficients,
//! `tau = a s_ddot + b s_dot^2 + c + f`, when only they are known): per joint the peak `|tau|`
//! and its ratio to the limit, the RMS torque (trapezoidal time average), the peak speed and
//! acceleration, and the peak torque rate `|tau_{j+1} - tau_j| / dt` (N m/s) between grid
//! points (a jump of the torque, as the optimal re-timing's piecewise-constant path acceleration
//! makes at its knots, shows as `jump / dt`). Each given limit's margin is
//! `1 - peak / limit` (-): negative where the motion exceeds it. The torque-rate limit is
//! imposed by `smooth` and checked, not imposed, by `optimal` and `none`.

use pmc_kin::{Clock, SpeedProfile};

use super::error::check_interrupt;
use super::limits::per_joint;
use super::optimal::{optimal, OptimalSettings};
use super::problem::{Fields, PathProblem};
use super::robot::{JointPath, RobotDynamics, RobotPath, TimeLaw};
use super::smooth::{smooth, Objective, SmoothLimits, SmoothOptions};
use super::source::{PathSource, FIELDS};
use super::{Friction, Limits, PathError};

/// Default rate (Hz) of the time grid on which the motion is measured as run.
pub const DEFAULT_CHECK_RATE: f64 = 1000.0;

/// Default method: `smooth`, the deployable re-timing (a C2 path speed, the torque-rate limit
/// imposed), reported beside `optimal`'s bound.
pub const DEFAULT_METHOD: Method = Method::Smooth;

/// Default Coulomb smoothing speed `w_c` (rad/s) of a call's friction (see [`Friction`]).
pub const DEFAULT_COULOMB_SMOOTHING: f64 = 0.05;

/// Grid steps per sample interval at which a [`BatchDynamics`] is evaluated.
pub const BATCH_SUBSTEPS: usize = 4;

/// Most points of the as-run time grid (about 100 MB of motion per joint at most).
pub const MAX_CHECK_POINTS: usize = 2_000_000;

/// How the path is re-timed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// The original timing (the quintic rest-to-rest law, or the uniform periodic timing).
    None,
    /// The lowest peak torque within the duration ([`fn@super::optimal`]).
    Optimal,
    /// The lowest peak torque over smooth re-timings ([`super::smooth`]).
    Smooth,
}

impl Method {
    /// Its name (`"none"`, `"optimal"`, `"smooth"`).
    pub const fn name(self) -> &'static str {
        match self {
            Method::None => "none",
            Method::Optimal => "optimal",
            Method::Smooth => "smooth",
        }
    }

    /// Every method, by name.
    pub const ALL: [Method; 3] = [Method::Optimal, Method::Smooth, Method::None];

    /// The method of a name, if one.
    pub fn parse(name: &str) -> Option<Self> {
        Method::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// A robot's inverse dynamics over many points at once.
pub trait BatchDynamics: Sync {
    /// Number of joints `n`.
    fn dof(&self) -> usize;
    /// `tau = M(q) qdd + C(q, qd) qd + g(q)` (N m) at `rows` points, each argument and `tau`
    /// row-major `rows x n` (rad, rad/s, rad/s^2). An error is the row it concerns, if one, and
    /// why.
    fn inverse_dynamics_batch(
        &self,
        rows: usize,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        tau: &mut [f64],
    ) -> Result<(), (Option<usize>, String)>;
}

/// The robot's dynamics, in one of three forms (see the module documentation).
#[derive(Clone, Copy)]
pub enum Dynamics<'a> {
    /// Inverse dynamics per point.
    Robot(&'a dyn RobotDynamics),
    /// Inverse dynamics over many points at once.
    Batch(&'a dyn BatchDynamics),
    /// TOPP-RA's `a_p = M q_p`, `b_p = M q_pp + C(q, q_p) q_p`, `c = g` (N m) at the samples,
    /// row-major `N x n`, in the normalised parameter `p`.
    Coefficients {
        /// `a_p` (N m).
        a: &'a [f64],
        /// `b_p` (N m).
        b: &'a [f64],
        /// `c` (N m).
        c: &'a [f64],
    },
}

/// What to re-time, and how.
#[derive(Clone, Debug)]
pub struct Request<'a> {
    /// Path parameters or times `s_k` of the samples, strictly increasing (any unit).
    pub s: &'a [f64],
    /// Joint positions `q_k` (rad), row-major `N x dof`.
    pub q: &'a [f64],
    /// Number of joints.
    pub dof: usize,
    /// Duration `T` (s) of the original timing and of the re-timing.
    pub duration: f64,
    /// A cycle (last sample equal to the first): periodic spline, uniform timing, and a
    /// re-timing that keeps its path speed across the seam ([`PathSource::periodic`]);
    /// otherwise rest to rest on the quintic law.
    pub periodic: bool,
    /// Torque, speed and acceleration limits per joint.
    pub limits: Limits,
    /// Torque-rate limit per joint (N m/s): imposed by `smooth`, checked on the motion as run.
    pub torque_rate: Option<Vec<f64>>,
    /// Rated (continuous) RMS torque per joint (N m): `smooth`'s bound with the peak
    /// objective, what the RMS objective is measured against; checked on the motion as run.
    pub rms_torque: Option<Vec<f64>>,
    /// What `smooth` minimises (the other methods take only [`Objective::PeakTorque`]).
    pub objective: Objective,
    /// The joints' friction.
    pub friction: Friction,
    /// The method.
    pub method: Method,
    /// Rate (Hz) of the as-run time grid.
    pub check_rate: f64,
}

/// Per-joint figures of the motion as run (see the module documentation), one value per joint.
#[derive(Clone, Debug, PartialEq)]
pub struct AsRun {
    /// Points of the uniform time grid they were measured on.
    pub points: usize,
    /// Peak `|tau_m|` (N m).
    pub peak_torque: Vec<f64>,
    /// Peak `|tau_m|` over the torque limit (-).
    pub torque_ratio: Vec<f64>,
    /// RMS torque (N m).
    pub rms_torque: Vec<f64>,
    /// Peak `|q_dot_m|` (rad/s).
    pub peak_speed: Vec<f64>,
    /// Peak `|q_ddot_m|` (rad/s^2).
    pub peak_acceleration: Vec<f64>,
    /// Peak `|d tau_m / dt|` between grid points (N m/s).
    pub peak_torque_rate: Vec<f64>,
}

/// Margins `1 - peak / limit` (-) of each given limit, per joint.
#[derive(Clone, Debug, PartialEq)]
pub struct Margins {
    /// Of the torque limit.
    pub torque: Vec<f64>,
    /// Of the speed limit, if given.
    pub speed: Option<Vec<f64>>,
    /// Of the acceleration limit, if given.
    pub acceleration: Option<Vec<f64>>,
    /// Of the torque-rate limit, if given.
    pub torque_rate: Option<Vec<f64>>,
    /// Of the rated RMS torque, if given.
    pub rms_torque: Option<Vec<f64>>,
}

/// A re-timed path: the motion as planned, exact at any time, and its figures as run.
#[derive(Clone, Debug)]
pub struct Retiming {
    /// The method that made it.
    pub method: Method,
    /// Duration `T` (s).
    pub duration: f64,
    /// The optimal bound `lambda*` (-), for [`Method::Optimal`] and [`Method::Smooth`].
    pub bound: Option<f64>,
    /// The figures as run.
    pub as_run: AsRun,
    /// The margins of the limits as run.
    pub margins: Margins,
    path: JointPath,
    timing: Timing,
}

/// The re-timing `s(sigma)` of a [`Retiming`].
#[derive(Clone, Debug)]
enum Timing {
    /// The original timing, `s = sigma`.
    Original,
    /// `optimal`'s piecewise-linear `beta(s)`.
    Profile(SpeedProfile),
    /// `smooth`'s cubic B-spline `beta(s)`, inverted by its clock.
    Spline(super::smooth::SplineClock),
}

impl Retiming {
    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.path.dof()
    }

    /// `optimal`'s path-speed profile (`None` for the other methods).
    pub fn profile(&self) -> Option<&SpeedProfile> {
        match &self.timing {
            Timing::Profile(p) => Some(p),
            _ => None,
        }
    }

    /// The largest torque ratio as run over all joints (-).
    pub fn peak_ratio(&self) -> f64 {
        self.as_run
            .torque_ratio
            .iter()
            .fold(0.0_f64, |m, &v| m.max(v))
    }

    /// `(s, s_dot, s_ddot)` of the re-timing at time `t` (s; clamped to `[0, T]`): the original
    /// timing's normalised time and its rates in normalised time.
    pub fn clock(&self, t: f64) -> (f64, f64, f64) {
        let sigma = (t / self.duration).clamp(0.0, 1.0);
        match &self.timing {
            Timing::Original => (sigma, 1.0, 0.0),
            Timing::Profile(p) => p.path_at(sigma),
            Timing::Spline(c) => {
                let p = c.original_time(sigma * self.duration);
                (p.tau / self.duration, p.rate, p.accel * self.duration)
            }
        }
    }

    /// `q` (rad), `q_dot` (rad/s), `q_ddot` (rad/s^2) at time `t` (s; clamped to `[0, T]`),
    /// exactly, into the three slices (`dof` values each).
    pub fn at(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        let (s, v, a) = self.clock(t);
        self.path.eval(s, q, qd, qdd);
        let inv = 1.0 / self.duration;
        for m in 0..self.path.dof() {
            let (q1, q2) = (qd[m], qdd[m]);
            qd[m] = q1 * v * inv;
            qdd[m] = (q2 * v * v + q1 * a) * inv * inv;
        }
    }

    /// The motion at `rate` (Hz) from 0 to `T`, both included (steps of at most `1/rate`):
    /// times and row-major `q`, `q_dot`, `q_ddot`.
    pub fn sample(&self, rate: f64) -> Result<Sampled, PathError> {
        self.at_times(&time_grid(self.duration, rate, "rate")?)
    }

    /// The motion at the times `times` (s; each finite, clamped to `[0, T]`).
    pub fn at_times(&self, times: &[f64]) -> Result<Sampled, PathError> {
        if let Some(i) = times.iter().position(|t| !t.is_finite()) {
            return Err(PathError::Invalid {
                key: format!("t[{i}]"),
                value: times[i],
                reason: "must be finite",
            });
        }
        let times = times.to_vec();
        let n = self.dof();
        let mut out = Sampled {
            q: vec![0.0; times.len() * n],
            qd: vec![0.0; times.len() * n],
            qdd: vec![0.0; times.len() * n],
            t: times,
        };
        for (j, &t) in out.t.iter().enumerate() {
            let r = j * n..(j + 1) * n;
            self.at(
                t,
                &mut out.q[r.clone()],
                &mut out.qd[r.clone()],
                &mut out.qdd[r],
            );
        }
        Ok(out)
    }
}

/// A motion sampled on a time grid: `t` (s) and row-major `q` (rad), `qd` (rad/s), `qdd`
/// (rad/s^2), `t.len() x dof` each.
#[derive(Clone, Debug, PartialEq)]
pub struct Sampled {
    /// Times (s).
    pub t: Vec<f64>,
    /// Positions (rad).
    pub q: Vec<f64>,
    /// Speeds (rad/s).
    pub qd: Vec<f64>,
    /// Accelerations (rad/s^2).
    pub qdd: Vec<f64>,
}

/// Re-time the path of `request` with `dynamics` (see the module documentation).
pub fn retime(request: &Request<'_>, dynamics: Dynamics<'_>) -> Result<Retiming, PathError> {
    let path = validate(request, &dynamics)?;
    let table;
    let robot;
    let source: &dyn PathSource = match dynamics {
        Dynamics::Robot(d) => {
            robot = RobotPath::new(&path, d, request.duration, request.friction.clone())?;
            &robot
        }
        Dynamics::Batch(d) => {
            let (p, [a, b, c]) = batch_coefficients(&path, d)?;
            table = CoefficientPath::new(&path, p, [&a, &b, &c], request)?;
            &table
        }
        Dynamics::Coefficients { a, b, c } => {
            table = CoefficientPath::new(&path, path.knots().to_vec(), [a, b, c], request)?;
            &table
        }
    };
    let (bound, timing) = method(source, &path, request).map_err(|e| on_samples(e, &path))?;
    let mut out = Retiming {
        method: request.method,
        duration: request.duration,
        bound,
        as_run: AsRun::default_for(0),
        margins: Margins {
            torque: Vec::new(),
            speed: None,
            acceleration: None,
            torque_rate: None,
            rms_torque: None,
        },
        path: path.clone(),
        timing,
    };
    let torques = as_run_torques(&out, source, dynamics, request)?;
    out.as_run = measure(&out, &torques, request);
    out.margins = margins(&out.as_run, request);
    Ok(out)
}

/// The re-timing of `request.method` and its bound (`smooth` on the path dynamics sampled on
/// the path's [`JointPath::knot_grid`]).
fn method(
    source: &dyn PathSource,
    path: &JointPath,
    r: &Request<'_>,
) -> Result<(Option<f64>, Timing), PathError> {
    if r.method == Method::None {
        return Ok((None, Timing::Original));
    }
    let limits = SmoothLimits {
        objective: r.objective,
        joints: r.limits.clone(),
        torque_rate: r.torque_rate.clone(),
        jerk: None,
        rms_torque: r.rms_torque.clone(),
    };
    if r.method == Method::Smooth {
        // Its limits first, checked before any solve.
        limits.validate(r.dof)?;
    }
    let bound = match r.objective {
        Objective::PeakTorque => Some(optimal(source, &r.limits, &OptimalSettings::default())?),
        Objective::RmsTorque => None,
    };
    if let (Method::Optimal, Some(best)) = (r.method, &bound) {
        return Ok((Some(best.bound), Timing::Profile(best.profile.clone())));
    }
    let problem = PathProblem::sample_at(source, path.knot_grid())?;
    let s = smooth(&problem, &limits, &SmoothOptions::default())?;
    let clock = super::smooth::SplineClock::new(s.spline, r.duration);
    Ok((bound.map(|b| b.bound), Timing::Spline(clock)))
}

/// The one check of a request: shapes, finiteness, the limits, friction, rates; the spline and
/// its time law.
fn validate(r: &Request<'_>, dynamics: &Dynamics<'_>) -> Result<JointPath, PathError> {
    check_scalars(r)?;
    r.limits.validate(r.dof)?;
    per_joint("torque_rate_limit", r.torque_rate.as_deref(), r.dof)?;
    per_joint("rms_torque_limit", r.rms_torque.as_deref(), r.dof)?;
    if r.objective == Objective::RmsTorque && r.method != Method::Smooth {
        return Err(invalid(
            "objective",
            0.0,
            "rms_torque is an objective of method smooth only",
        ));
    }
    r.friction.validate(r.dof)?;
    let dof = match dynamics {
        Dynamics::Robot(d) => d.dof(),
        Dynamics::Batch(d) => d.dof(),
        Dynamics::Coefficients { .. } => r.dof,
    };
    if dof != r.dof {
        return Err(invalid(
            "inverse dynamics (joints)",
            dof as f64,
            "must match the path's joints",
        ));
    }
    joint_path(r)
}

fn invalid(key: &str, value: f64, reason: &'static str) -> PathError {
    PathError::Invalid {
        key: key.into(),
        value,
        reason,
    }
}

/// The request's shapes, duration, rate and samples.
fn check_scalars(r: &Request<'_>) -> Result<(), PathError> {
    let n = r.s.len();
    if r.dof == 0 || r.q.len() != n * r.dof {
        return Err(invalid(
            "q (length)",
            r.q.len() as f64,
            "must be the samples times the joints, at least one joint",
        ));
    }
    let positive = |key: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(invalid(key, v, "must be positive and finite"))
        }
    };
    positive("duration", r.duration)?;
    positive("check_rate", r.check_rate)?;
    if let Some(i) = r.s.iter().position(|x| !x.is_finite()) {
        return Err(invalid(&format!("s[{i}]"), r.s[i], "must be finite"));
    }
    if n >= 2 && !(r.s[n - 1] > r.s[0]) {
        return Err(invalid("s", r.s[n - 1], "must increase"));
    }
    Ok(())
}

/// The joint path through the samples at `p = (s - s_0) / (s_N - s_0)`, with its time law.
fn joint_path(r: &Request<'_>) -> Result<JointPath, PathError> {
    let n = r.s.len();
    let span = if n >= 2 { r.s[n - 1] - r.s[0] } else { 1.0 };
    let mut p: Vec<f64> = r.s.iter().map(|&x| (x - r.s[0]) / span).collect();
    if let Some(last) = p.last_mut() {
        *last = 1.0;
    }
    let law = if r.periodic {
        TimeLaw::Uniform
    } else {
        TimeLaw::Quintic
    };
    Ok(JointPath::new(p, r.dof, r.q.to_vec(), r.periodic)?.with_time_law(law))
}

/// An error at a point of the core's grid (the original timing's normalised time) restated at
/// the sample at or before it and its normalised parameter `p`.
fn on_samples(e: PathError, path: &JointPath) -> PathError {
    let at = |sigma: f64| {
        let p = path.time_law().at(sigma).0;
        let k = path.knots().partition_point(|&v| v <= p).saturating_sub(1);
        (k.min(path.knots().len() - 1), p)
    };
    match e {
        PathError::Dynamics { s, message, .. } => {
            let (index, s) = at(s);
            PathError::Dynamics { index, s, message }
        }
        PathError::NonFinite { what, s, .. } => {
            let (index, s) = at(s);
            PathError::NonFinite { what, index, s }
        }
        PathError::Infeasible { s, reason, .. } => {
            let (index, s) = at(s);
            PathError::Infeasible { index, s, reason }
        }
        e => e,
    }
}

/// TOPP-RA's `a_p`, `b_p`, `c` of a batched dynamics on the samples' grid refined
/// [`BATCH_SUBSTEPS`] times: the grid and the three fields (row-major).
fn batch_coefficients(
    path: &JointPath,
    d: &dyn BatchDynamics,
) -> Result<(Vec<f64>, [Vec<f64>; 3]), PathError> {
    let knots = path.knots();
    let n = path.dof();
    let mut p = Vec::with_capacity((knots.len() - 1) * BATCH_SUBSTEPS + 1);
    for w in knots.windows(2) {
        p.extend(
            (0..BATCH_SUBSTEPS).map(|i| w[0] + (w[1] - w[0]) * i as f64 / BATCH_SUBSTEPS as f64),
        );
    }
    p.push(1.0);
    let rows = p.len();
    let (mut q, mut q1, mut q2) = (
        vec![0.0; rows * n],
        vec![0.0; rows * n],
        vec![0.0; rows * n],
    );
    for (j, &x) in p.iter().enumerate() {
        let r = j * n..(j + 1) * n;
        path.eval_geometric(x, &mut q[r.clone()], &mut q1[r.clone()], &mut q2[r]);
    }
    let zero = vec![0.0; rows * n];
    let call = |qd: &[f64], qdd: &[f64]| -> Result<Vec<f64>, PathError> {
        check_interrupt()?;
        let mut tau = vec![0.0; rows * n];
        d.inverse_dynamics_batch(rows, &q, qd, qdd, &mut tau)
            .map_err(|(row, message)| batch_error(&p, row, message))?;
        if let Some(i) = tau.iter().position(|v| !v.is_finite()) {
            return Err(batch_error(
                &p,
                Some(i / n),
                format!("a non-finite torque ({}) at joint {}", tau[i], i % n),
            ));
        }
        Ok(tau)
    };
    let c = call(&zero, &zero)?;
    let mut a = call(&zero, &q1)?;
    let mut b = call(&q1, &q2)?;
    for i in 0..rows * n {
        a[i] -= c[i];
        b[i] -= c[i];
    }
    Ok((p, [a, b, c]))
}

/// A batched call's error at `row` of the fine grid `p`, at the sample at or before it.
fn batch_error(p: &[f64], row: Option<usize>, message: String) -> PathError {
    match row {
        Some(j) if j < p.len() => PathError::Dynamics {
            index: j / BATCH_SUBSTEPS,
            s: p[j],
            message,
        },
        _ => PathError::Dynamics {
            index: 0,
            s: 0.0,
            message: format!("in the batch of {} points: {message}", p.len()),
        },
    }
}

/// A [`PathSource`] from TOPP-RA's coefficients in `p` on a grid (interpolated), the spline
/// and its time law: `a = a_p p' / T^2`, `b = (b_p p'^2 + a_p p'') / T^2`, `c`.
struct CoefficientPath<'a> {
    path: &'a JointPath,
    table: PathProblem,
    duration: f64,
    friction: Friction,
}

impl<'a> CoefficientPath<'a> {
    fn new(
        path: &'a JointPath,
        p: Vec<f64>,
        [a, b, c]: [&[f64]; 3],
        r: &Request<'_>,
    ) -> Result<Self, PathError> {
        let zero = vec![0.0; p.len() * r.dof];
        let fields = Fields {
            a,
            b,
            c,
            qp: &zero,
            qpp: &zero,
        };
        let table = PathProblem::new(p, r.dof, fields, r.duration, Friction::none())?;
        Ok(CoefficientPath {
            path,
            table,
            duration: r.duration,
            friction: r.friction.clone(),
        })
    }
}

impl PathSource for CoefficientPath<'_> {
    fn dof(&self) -> usize {
        self.path.dof()
    }

    fn duration(&self) -> f64 {
        self.duration
    }

    fn samples(&self) -> &[f64] {
        self.path.samples()
    }

    fn friction(&self) -> &Friction {
        &self.friction
    }

    fn periodic(&self) -> bool {
        self.path.periodic()
    }

    fn point(&self, s: f64, _index: usize, out: &mut [f64]) -> Result<(), PathError> {
        let n = self.dof();
        let (p, dp, ddp) = self.path.time_law().at(s.clamp(0.0, 1.0));
        // out = [a_p | b_p | c | 0 | 0] from the table, then the time law's chain rule in place.
        self.table.on(self.table.interval(p), p, out);
        let (abc, qpq) = out.split_at_mut(3 * n);
        let (qp, qpp) = qpq.split_at_mut(n);
        let mut stack = [0.0; 32];
        let mut heap = Vec::new();
        let q: &mut [f64] = if n <= stack.len() {
            &mut stack[..n]
        } else {
            heap.resize(n, 0.0);
            &mut heap
        };
        self.path.eval(s, q, qp, qpp);
        let t2 = self.duration * self.duration;
        let (a, bc) = abc.split_at_mut(n);
        let b = &mut bc[..n];
        for m in 0..n {
            b[m] = (b[m] * dp * dp + a[m] * ddp) / t2;
            a[m] *= dp / t2;
            qp[m] /= self.duration;
            qpp[m] /= t2;
        }
        Ok(())
    }
}

impl AsRun {
    fn default_for(dof: usize) -> Self {
        AsRun {
            points: 0,
            peak_torque: vec![0.0; dof],
            torque_ratio: vec![0.0; dof],
            rms_torque: vec![0.0; dof],
            peak_speed: vec![0.0; dof],
            peak_acceleration: vec![0.0; dof],
            peak_torque_rate: vec![0.0; dof],
        }
    }
}

/// Uniform times from 0 to `duration` with steps of at most `1 / rate`, both ends included.
fn time_grid(duration: f64, rate: f64, what: &str) -> Result<Vec<f64>, PathError> {
    let steps = (duration * rate * (1.0 - 1e-12)).ceil();
    if !(rate.is_finite() && rate > 0.0 && steps >= 1.0 && steps < MAX_CHECK_POINTS as f64) {
        return Err(PathError::Invalid {
            key: what.into(),
            value: rate,
            reason: "must be positive, with at most 2,000,000 steps over the duration",
        });
    }
    let steps = steps as usize;
    Ok((0..=steps)
        .map(|j| duration * j as f64 / steps as f64)
        .collect())
}

/// The motion on the as-run grid and its torques, friction included: the times, then `q_dot`,
/// `q_ddot` and `tau`, row-major.
struct Run {
    t: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    tau: Vec<f64>,
}

/// The torques of the motion as run (see the module documentation).
fn as_run_torques(
    motion: &Retiming,
    source: &dyn PathSource,
    dynamics: Dynamics<'_>,
    r: &Request<'_>,
) -> Result<Run, PathError> {
    let t = time_grid(r.duration, r.check_rate, "check_rate")?;
    let n = r.dof;
    let rows = t.len();
    let (mut q, mut qd, mut qdd) = (
        vec![0.0; rows * n],
        vec![0.0; rows * n],
        vec![0.0; rows * n],
    );
    for (j, &tj) in t.iter().enumerate() {
        let w = j * n..(j + 1) * n;
        motion.at(tj, &mut q[w.clone()], &mut qd[w.clone()], &mut qdd[w]);
    }
    let fail = |j: usize, message: String| {
        on_samples(
            PathError::Dynamics {
                index: 0,
                s: motion.clock(t[j]).0,
                message: format!("on the motion as run at t = {} s: {message}", t[j]),
            },
            &motion.path,
        )
    };
    let mut tau = vec![0.0; rows * n];
    let states = [q.as_slice(), qd.as_slice(), qdd.as_slice()];
    inverse_dynamics_on(motion, source, dynamics, (&t, states), &mut tau, &fail)?;
    for j in 0..rows {
        for m in 0..n {
            tau[j * n + m] += r.friction.torque(m, qd[j * n + m]);
        }
    }
    if let Some(i) = tau.iter().position(|v| !v.is_finite()) {
        return Err(fail(
            i / n,
            format!("a non-finite torque ({}) at joint {}", tau[i], i % n),
        ));
    }
    Ok(Run { t, qd, qdd, tau })
}

/// The torques without friction at the times `t` of states `[q, qd, qdd]` (row-major, `n`
/// per row) of `motion`, by `dynamics`; `fail(row, message)` the error of a failing call.
fn inverse_dynamics_on(
    motion: &Retiming,
    source: &dyn PathSource,
    dynamics: Dynamics<'_>,
    (t, [q, qd, qdd]): (&[f64], [&[f64]; 3]),
    tau: &mut [f64],
    fail: &dyn Fn(usize, String) -> PathError,
) -> Result<(), PathError> {
    let (n, rows) = (motion.dof(), t.len());
    match dynamics {
        Dynamics::Robot(d) => {
            for j in 0..rows {
                if j % 1024 == 0 {
                    check_interrupt()?;
                }
                let w = j * n..(j + 1) * n;
                d.inverse_dynamics(&q[w.clone()], &qd[w.clone()], &qdd[w.clone()], &mut tau[w])
                    .map_err(|m| fail(j, m))?;
            }
        }
        Dynamics::Batch(d) => {
            check_interrupt()?;
            d.inverse_dynamics_batch(rows, q, qd, qdd, tau)
                .map_err(|(row, m)| fail(row.unwrap_or(0).min(rows - 1), m))?;
        }
        Dynamics::Coefficients { .. } => {
            let mut row = vec![0.0; FIELDS * n];
            for (j, &tj) in t.iter().enumerate() {
                let (s, v, a) = motion.clock(tj);
                source.point(s, 0, &mut row)?;
                for m in 0..n {
                    tau[j * n + m] = row[m] * a + row[n + m] * v * v + row[2 * n + m];
                }
            }
        }
    }
    Ok(())
}

/// The per-joint figures of a run.
fn measure(motion: &Retiming, run: &Run, r: &Request<'_>) -> AsRun {
    let n = motion.dof();
    let rows = run.t.len();
    let mut out = AsRun::default_for(n);
    out.points = rows;
    let peak = |v: &[f64], m: usize| (0..rows).fold(0.0_f64, |x, j| x.max(v[j * n + m].abs()));
    for m in 0..n {
        out.peak_torque[m] = peak(&run.tau, m);
        out.torque_ratio[m] = out.peak_torque[m] / r.limits.torque[m];
        out.peak_speed[m] = peak(&run.qd, m);
        out.peak_acceleration[m] = peak(&run.qdd, m);
        let mut square = 0.0;
        let mut rate = 0.0_f64;
        for j in 0..rows - 1 {
            let dt = run.t[j + 1] - run.t[j];
            let (x, y) = (run.tau[j * n + m], run.tau[(j + 1) * n + m]);
            square += 0.5 * (x * x + y * y) * dt;
            rate = rate.max((y - x).abs() / dt);
        }
        out.rms_torque[m] = (square / r.duration).sqrt();
        out.peak_torque_rate[m] = rate;
    }
    out
}

/// `1 - peak / limit` of each given limit.
fn margins(a: &AsRun, r: &Request<'_>) -> Margins {
    let of = |peak: &[f64], limit: &[f64]| -> Vec<f64> {
        peak.iter().zip(limit).map(|(p, l)| 1.0 - p / l).collect()
    };
    Margins {
        torque: of(&a.peak_torque, &r.limits.torque),
        speed: r.limits.speed.as_ref().map(|l| of(&a.peak_speed, l)),
        acceleration: r
            .limits
            .acceleration
            .as_ref()
            .map(|l| of(&a.peak_acceleration, l)),
        torque_rate: r.torque_rate.as_ref().map(|l| of(&a.peak_torque_rate, l)),
        rms_torque: r.rms_torque.as_ref().map(|l| of(&a.rms_torque, l)),
    }
}
