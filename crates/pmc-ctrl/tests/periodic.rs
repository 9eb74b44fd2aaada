//! `optimal` and `minimum_time` on periodic paths that move through their seam, run over and
//! over: the re-timing keeps its path speed at the seam (`b_0 = b_N > 0`).
//! - A single inertia `J` on `q = A sin(2 pi s)`: the periodic optimum is bang-bang between the
//!   turning points (`q' = 0` at `s = 1/4, 3/4`), `2A` in `T/2` each, peak torque
//!   `32 A J / T^2`; rest to rest it is `(4 + 2 sqrt 2)^2 A J / T^2`, and over `n` loops from
//!   rest in `n T`, `(4 + (4n - 2) sqrt 2)^2 A J / (n T)^2` (from above to the periodic one).
//!   `smooth` (a periodic spline `beta`) within a torque rate, which cannot switch in an
//!   instant, stays above the periodic bound; free of the rate it rounds the switches and
//!   comes within optimal's first-order grid error of it.
//! - A two-link arm (the test's own dynamics, `common::TwoLink`) tracing a circle in joint
//!   space, never at rest: its bound is strictly below the rest-to-rest bound of the same path
//!   (the same source, said not to be periodic), at or below `smooth`'s within a torque rate,
//!   within optimal's first-order grid error of `smooth`'s free of it (the optimum is smooth
//!   there), and certified by `minimum_time` at `lambda*` (the duration, to 1e-3); the
//!   rest-to-rest optimum of the loop repeated 5 and 10 times, over 5 and 10 times the duration,
//!   approaches it from above (the average of the loops' profiles is a periodic profile within
//!   the duration: without friction the rows are linear in `(u, b)`, the time convex in `b`).
//! - A pendulum turning full circles (a continuous-rotation joint, from its coefficients): the
//!   periodic optimum is the free motion, bound 0 to the grid (`pi m g l h`: one path
//!   acceleration per step against gravity varying over the step), its energy constant along the
//!   profile, and the free turn at that energy takes the duration (a quadrature of `dq / qdot`).
//! - A cycle at rest at its seam keeps its free ends, whether it says it is periodic or not.
//! - And from rest to rest, a pendulum swinging from one horizontal to the other faster than it
//!   falls: its bound lies below gravity alone (where the search on the bound starts), and
//!   `minimum_time` at it is the duration.

use std::f64::consts::{SQRT_2, TAU};
use std::time::Instant;

use pmc_ctrl::path::smooth::{smooth, Objective, Smooth, SmoothLimits, SmoothOptions, SplineClock};
use pmc_ctrl::path::{
    minimum_time, optimal, Fields, Friction, JointPath, Limits, OptimalRetiming, OptimalSettings,
    PathError, PathProblem, PathSource, RobotPath,
};
use pmc_kin::Clock;

mod common;
use common::{Inertia, TwoLink};

/// The same source, said not to be periodic: re-timed from and to rest.
struct Open<'a>(&'a dyn PathSource);

impl PathSource for Open<'_> {
    fn dof(&self) -> usize {
        self.0.dof()
    }
    fn duration(&self) -> f64 {
        self.0.duration()
    }
    fn samples(&self) -> &[f64] {
        self.0.samples()
    }
    fn friction(&self) -> &Friction {
        self.0.friction()
    }
    fn point(&self, s: f64, index: usize, out: &mut [f64]) -> Result<(), PathError> {
        self.0.point(s, index, out)
    }
}

/// `optimal` and its wall time (s).
fn timed(source: &dyn PathSource, limits: &Limits) -> (OptimalRetiming, f64) {
    let start = Instant::now();
    let r = optimal(source, limits, &OptimalSettings::default()).expect("optimal");
    (r, start.elapsed().as_secs_f64())
}

/// `smooth`'s limits: the peak objective on `limits`, the torque rate within `rate` (N m/s,
/// every joint) if given.
fn peak_limits(limits: &Limits, rate: Option<f64>) -> SmoothLimits {
    SmoothLimits {
        objective: Objective::PeakTorque,
        joints: limits.clone(),
        torque_rate: rate.map(|r| vec![r; limits.torque.len()]),
        jerk: None,
        rms_torque: None,
    }
}

/// `smooth` with the peak objective on the source's samples, the torque rate within `rate`
/// (N m/s) if given.
fn smooth_of(source: &dyn PathSource, limits: &Limits, rate: Option<f64>) -> Smooth {
    let problem = PathProblem::sample(source).expect("the problem");
    assert_eq!(problem.periodic(), source.periodic());
    let limits = peak_limits(limits, rate);
    smooth(&problem, &limits, &SmoothOptions::default()).expect("smooth")
}

/// The profile's `beta` at its first and last knots.
fn seam(r: &OptimalRetiming) -> (f64, f64) {
    let b = r.profile.beta();
    (b[0], b[b.len() - 1])
}

/// `f(s)` per joint at `n + 1` uniform samples, `repeats` loops over `s` in `[0, 1]`.
fn loops(
    n: usize,
    repeats: usize,
    dof: usize,
    periodic: bool,
    f: impl Fn(f64) -> Vec<f64>,
) -> JointPath {
    let n = n * repeats;
    let s: Vec<f64> = (0..=n).map(|k| k as f64 / n as f64).collect();
    let q = s.iter().flat_map(|&x| f(repeats as f64 * x)).collect();
    JointPath::new(s, dof, q, periodic).expect("the path")
}

/// The inertia's loop: amplitude (rad), inertia (kg m^2), duration (s), torque limit (N m).
const A: f64 = 0.5;
const J: f64 = 0.02;
const T_SINE: f64 = 0.5;
const TAU_SINE: f64 = 1.0;

/// The least peak torque ratio over `n` loops of the sine from rest, in `n T` (bang-bang
/// between the turning points: two moves of `A`, `2n - 1` of `2A`).
fn from_rest(n: f64) -> f64 {
    (4.0 + (4.0 * n - 2.0) * SQRT_2).powi(2) * A * J / (n * T_SINE).powi(2) / TAU_SINE
}

/// The sine `repeats` times over `s` in `[0, 1]`, 400 samples a loop.
fn sine(repeats: usize, periodic: bool) -> JointPath {
    loops(400, repeats, 1, periodic, |x| vec![A * (TAU * x).sin()])
}

/// The periodic bang-bang bound of the sine.
const SINE_BOUND: f64 = 32.0 * A * J / (T_SINE * T_SINE) / TAU_SINE;

#[test]
fn an_inertia_on_a_sine_reaches_the_periodic_bang_bang_bound() {
    let limits = Limits::uniform(1, TAU_SINE, None);
    let path = sine(1, true);
    let inertia = Inertia(J);
    let source = RobotPath::new(&path, &inertia, T_SINE, Friction::none()).expect("the source");
    let (periodic, t_p) = timed(&source, &limits);
    let (rest, t_r) = timed(&Open(&source), &limits);
    let want = SINE_BOUND;
    let (b0, bn) = seam(&periodic);
    eprintln!(
        "sine: periodic bound {:.6} ({t_p:.3} s), bang-bang {want:.6} ({:+.2e}); seam b_0 \
         {b0:.6} b_N {bn:.6}; rest to rest {:.6} ({t_r:.3} s), bang-bang {:.6} ({:+.2e})",
        periodic.bound,
        periodic.bound / want - 1.0,
        rest.bound,
        from_rest(1.0),
        rest.bound / from_rest(1.0) - 1.0
    );
    assert!(
        (periodic.bound / want - 1.0).abs() < 1e-2,
        "{}",
        periodic.bound
    );
    assert!(
        (rest.bound / from_rest(1.0) - 1.0).abs() < 1e-2,
        "{}",
        rest.bound
    );
    assert!((b0 - bn).abs() <= 1e-6 * b0 && b0 > 0.1, "{b0} {bn}");
    // Five loops from rest in five times the duration: above the periodic bound, the analytic
    // value of five loops.
    let five = sine(5, false);
    let source5 = RobotPath::new(&five, &inertia, 5.0 * T_SINE, Friction::none()).expect("5");
    let (r5, _) = timed(&source5, &limits);
    eprintln!(
        "sine: five loops from rest {:.6}, bang-bang {:.6} ({:+.2e})",
        r5.bound,
        from_rest(5.0),
        r5.bound / from_rest(5.0) - 1.0
    );
    assert!(
        (r5.bound / from_rest(5.0) - 1.0).abs() < 1e-2,
        "{}",
        r5.bound
    );
    assert!(r5.bound > periodic.bound);
}

#[test]
fn on_the_sine_smooth_stays_at_or_above_the_periodic_bound() {
    let limits = Limits::uniform(1, TAU_SINE, None);
    let path = sine(1, true);
    let inertia = Inertia(J);
    let source = RobotPath::new(&path, &inertia, T_SINE, Friction::none()).expect("the source");
    let (periodic, _) = timed(&source, &limits);
    let (rest, _) = timed(&Open(&source), &limits);
    // smooth's beta is a periodic spline: with the torque rate within 60 N m/s it cannot
    // switch in an instant, and its grid bound is above the periodic one (and below rest to
    // rest). Free of the rate it rounds the switches over its knot spacing and reaches the
    // bang-bang bound closer than optimal's first-order grid does.
    let rated = smooth_of(&source, &limits, Some(60.0));
    let free = smooth_of(&source, &limits, None);
    eprintln!(
        "sine: smooth within 60 N m/s: grid bound {:.6} ({:+.2} % from the periodic bound); \
         free of the rate: {:.6} ({:+.2e} from bang-bang)",
        rated.grid_bound,
        (rated.grid_bound / periodic.bound - 1.0) * 100.0,
        free.grid_bound,
        free.grid_bound / SINE_BOUND - 1.0
    );
    assert!(
        periodic.bound <= rated.grid_bound,
        "{} {}",
        periodic.bound,
        rated.grid_bound
    );
    assert!(rated.grid_bound < rest.bound);
    assert!((periodic.bound / free.grid_bound - 1.0).abs() < 5e-3);
}

/// The arm, its loop's duration (s), its limits.
const ARM: TwoLink = TwoLink {
    m: [2.0, 1.3],
    l: [0.5, 0.4],
};
const T: f64 = 0.8;

fn limits() -> Limits {
    Limits {
        torque: vec![30.0, 12.0],
        speed: Some(vec![12.0, 12.0]),
        acceleration: None,
    }
}

/// A circle in joint space (rad), never at rest.
fn circle(x: f64) -> Vec<f64> {
    let w = TAU * x;
    vec![0.3 + 0.5 * w.cos(), -0.4 + 0.6 * w.sin()]
}

#[test]
fn the_arm_s_loop_keeps_its_speed_at_the_seam_below_rest_to_rest() {
    let path = loops(200, 1, 2, true, circle);
    let friction = Friction::uniform(2, 0.05, 0.0, 0.0);
    let source = RobotPath::new(&path, &ARM, T, friction).expect("the source");
    assert!(source.periodic());
    let limits = limits();
    let (periodic, t_p) = timed(&source, &limits);
    let (rest, t_r) = timed(&Open(&source), &limits);
    let (b0, bn) = seam(&periodic);
    eprintln!(
        "circle: periodic bound {:.6} ({t_p:.3} s), rest to rest {:.6} ({t_r:.3} s), seam b_0 \
         {b0:.6} b_N {bn:.6}",
        periodic.bound, rest.bound
    );
    assert!((b0 - bn).abs() <= 1e-6 * b0, "b_0 {b0} against b_N {bn}");
    assert!(b0 > 0.1, "at rest at the seam: b_0 = {b0}");
    assert_eq!(seam(&rest), (0.0, 0.0));
    assert!(
        periodic.bound < rest.bound * 0.95,
        "periodic {} against rest to rest {}",
        periodic.bound,
        rest.bound
    );
    // The optimum is smooth here: smooth's periodic spline reaches it, to the first-order
    // error of optimal's grid.
    let sm = smooth_of(&source, &limits, None);
    eprintln!(
        "circle: smooth grid bound {:.6}, dense {:.6} (optimal's periodic bound {:+.3} %)",
        sm.grid_bound,
        sm.bound,
        (periodic.bound / sm.grid_bound - 1.0) * 100.0
    );
    assert!((periodic.bound / sm.grid_bound - 1.0).abs() < 5e-3);
    // Within a torque rate the spline's grid bound is at or above the periodic bound.
    let rated = smooth_of(&source, &limits, Some(1000.0));
    eprintln!(
        "circle: smooth within 1000 N m/s: grid bound {:.6} ({:+.3} % from the periodic bound)",
        rated.grid_bound,
        (rated.grid_bound / periodic.bound - 1.0) * 100.0
    );
    assert!(periodic.bound <= rated.grid_bound && rated.grid_bound < rest.bound);
}

#[test]
fn the_arm_s_periodic_bound_is_certified_by_minimum_time() {
    let path = loops(200, 1, 2, true, circle);
    let friction = Friction::uniform(2, 0.05, 0.0, 0.0);
    let source = RobotPath::new(&path, &ARM, T, friction).expect("the source");
    let limits = limits();
    let (periodic, _) = timed(&source, &limits);
    // The certificate: at lambda* times the torque limits the minimum time is the duration,
    // periodic too; a little below it the duration cannot be kept.
    let scaled = |f: f64| Limits {
        torque: limits
            .torque
            .iter()
            .map(|l| l * periodic.bound * f)
            .collect(),
        ..limits.clone()
    };
    let settings = OptimalSettings::default();
    let at = minimum_time(&source, &scaled(1.0), &settings).expect("time");
    eprintln!(
        "circle: minimum time at lambda* {:.6} s against {T} s ({:+.2e})",
        at.time,
        at.time / T - 1.0
    );
    assert!((at.time / T - 1.0).abs() < 1e-3, "{}", at.time);
    let fb = at.profile.beta();
    assert!((fb[0] - fb[fb.len() - 1]).abs() <= 1e-6 * fb[0] && fb[0] > 0.1);
    assert!(
        minimum_time(&source, &scaled(0.99), &settings)
            .expect("time")
            .time
            > T
    );
    // Rest to rest at the same torques takes longer.
    let open = minimum_time(&Open(&source), &scaled(1.0), &settings).expect("time");
    assert!(open.time > T * 1.01, "{}", open.time);
}

#[test]
fn loops_repeated_from_rest_approach_the_periodic_bound_from_above() {
    // No friction: the rows are then linear in (u, b) at a given bound.
    let limits = limits();
    let one = loops(200, 1, 2, true, circle);
    let source = RobotPath::new(&one, &ARM, T, Friction::none()).expect("the source");
    let (periodic, _) = timed(&source, &limits);
    let (rest, _) = timed(&Open(&source), &limits);
    let repeated = |n: usize| {
        let path = loops(200, n, 2, false, circle);
        let source = RobotPath::new(&path, &ARM, n as f64 * T, Friction::none()).expect("n");
        assert!(!source.periodic());
        timed(&source, &limits).0.bound
    };
    let (five, ten) = (repeated(5), repeated(10));
    eprintln!(
        "circle: from rest, one loop {:.6}, five {five:.6}, ten {ten:.6}; periodic {:.6} \
         (five {:+.3} %, ten {:+.3} %)",
        rest.bound,
        periodic.bound,
        (five / periodic.bound - 1.0) * 100.0,
        (ten / periodic.bound - 1.0) * 100.0
    );
    assert!(
        rest.bound > five && five > ten,
        "{} {five} {ten}",
        rest.bound
    );
    assert!(
        ten >= periodic.bound * (1.0 - 1e-3),
        "{ten} {}",
        periodic.bound
    );
    // Ten loops share their stop and start among ten: most of the way to the periodic bound.
    assert!(ten - periodic.bound < 0.2 * (rest.bound - periodic.bound));
}

#[test]
fn a_cycle_at_rest_at_its_seam_keeps_its_free_ends() {
    // q = A (1 - cos 2 pi s): at rest at s = 0 and 1, a cycle.
    let path = loops(200, 1, 2, true, |x| {
        let c = 1.0 - (TAU * x).cos();
        vec![0.2 + 0.4 * c, -0.5 + 0.3 * c]
    });
    let source = RobotPath::new(&path, &ARM, T, Friction::none()).expect("the source");
    let limits = limits();
    let (cycle, _) = timed(&source, &limits);
    let (open, _) = timed(&Open(&source), &limits);
    assert_eq!(cycle.bound, open.bound);
    assert_eq!(cycle.profile, open.profile);
    assert!(seam(&cycle).0 > 0.0);
}

/// The pendulum: inertia about its axis (kg m^2), `m g l` (N m), one turn's duration (s).
const PJ: f64 = 0.05;
const MGL: f64 = 0.6;
const PT: f64 = 0.7;

/// A pendulum turning full circles, `q = 2 pi n s` in `n PT`, given by its coefficients
/// (`tau = J qdd + m g l cos q`: `a = J qp / T`, `b = 0`, `c = m g l cos q`): a joint turning
/// without end, whose dynamics are periodic though `q(1) != q(0)`.
fn pendulum(n: usize, periodic: bool) -> PathProblem {
    let t = PT * n as f64;
    let k = 200 * n;
    let s: Vec<f64> = (0..=k).map(|i| i as f64 / k as f64).collect();
    let qp = TAU * n as f64 / t;
    let a = vec![PJ * qp / t; s.len()];
    let zero = vec![0.0; s.len()];
    let c: Vec<f64> = s
        .iter()
        .map(|&x| MGL * (TAU * n as f64 * x).cos())
        .collect();
    let qpv = vec![qp; s.len()];
    let fields = Fields {
        a: &a,
        b: &zero,
        c: &c,
        qp: &qpv,
        qpp: &zero,
    };
    PathProblem::new(s, 1, fields, t, Friction::none())
        .expect("the pendulum")
        .with_periodic(periodic)
}

#[test]
fn a_turning_pendulum_swings_freely_when_periodic() {
    // Fast enough, a pendulum turns full circles with no torque at all, its energy
    // `E = J qdot^2 / 2 + m g l sin q` constant, at the energy whose turn takes the duration.
    // The periodic optimum is that motion (bound 0 to the grid); from rest to rest it is not.
    let limits = Limits::uniform(1, 1.0, None);
    let (p, _) = timed(&pendulum(1, true), &limits);
    let (r, _) = timed(&pendulum(1, false), &limits);
    let (r5, _) = timed(&pendulum(5, false), &limits);
    // The energy along the profile: qdot = qp sqrt(beta).
    let qp = TAU / PT;
    let (x, b) = (p.profile.knots(), p.profile.beta());
    let e: Vec<f64> = x
        .iter()
        .zip(&b)
        .map(|(&s, &b)| 0.5 * PJ * qp * qp * b + MGL * (TAU * s).sin())
        .collect();
    let (lo, hi) = e
        .iter()
        .fold((f64::INFINITY, 0.0_f64), |(l, h), &v| (l.min(v), h.max(v)));
    let mean = e.iter().sum::<f64>() / e.len() as f64;
    // The period of the free motion at that energy, int dq / qdot (midpoint rule, 20,000 steps).
    let m = 20_000;
    let period: f64 = (0..m)
        .map(|i| {
            let q = TAU * (i as f64 + 0.5) / m as f64;
            (TAU / m as f64) / (2.0 * (mean - MGL * q.sin()) / PJ).sqrt()
        })
        .sum();
    eprintln!(
        "pendulum: periodic bound {:.3e} (pi m g l h = {:.3e}; seam {:?}), from rest {:.6}, \
         five turns from rest {:.6}; energy {mean:.6} J within {:.2e}, its free turn \
         {period:.6} s against {PT} s",
        p.bound,
        std::f64::consts::PI * MGL / 200.0,
        seam(&p),
        r.bound,
        r5.bound,
        (hi - lo) / mean
    );
    // 0 but for the grid: one path acceleration per step against gravity varying by
    // `2 pi m g l h` over it leaves half of that, `pi m g l h` (h = 1/200).
    let grid = std::f64::consts::PI * MGL / 200.0;
    assert!(p.bound <= 1.01 * grid, "{} against {grid}", p.bound);
    assert!(p.between_ratio <= 1.0 + 2e-3, "{}", p.between_ratio);
    assert!(r.bound > 1.0 && r5.bound > 0.1 && r5.bound < r.bound);
    // The energy moves by the work of the torque left, at most `bound * 2 pi` over a turn
    // (against 0.6 J of potential energy changing along it).
    assert!(hi - lo <= p.bound * TAU, "{lo} {hi}");
    assert!((period / PT - 1.0).abs() < 1e-3, "{period}");
}

/// A pendulum swinging from rest at one horizontal, `q = 0`, down through the bottom to rest
/// at the other, `q = -pi`, along `q = -pi s` in `duration` (given by its coefficients, as
/// [`pendulum`]), re-timed from and to rest.
fn swing(duration: f64) -> PathProblem {
    let k = 400;
    let s: Vec<f64> = (0..=k).map(|i| i as f64 / k as f64).collect();
    let qp = -std::f64::consts::PI / duration;
    let a = vec![PJ * qp / duration; s.len()];
    let zero = vec![0.0; s.len()];
    let c: Vec<f64> = s
        .iter()
        .map(|&x| MGL * (std::f64::consts::PI * x).cos())
        .collect();
    let qpv = vec![qp; s.len()];
    let fields = Fields {
        a: &a,
        b: &zero,
        c: &c,
        qp: &qpv,
        qpp: &zero,
    };
    PathProblem::new(s, 1, fields, duration, Friction::none()).expect("the swing")
}

#[test]
fn a_swing_from_rest_needs_less_than_gravity_alone() {
    // Falling freely, the pendulum swings from one horizontal to the other with no torque at
    // all, in half the period at a 90-degree amplitude: `2 K(sin 45 deg) / omega_0`,
    // `omega_0 = sqrt(m g l / J)` (K the complete elliptic integral of the first kind). In
    // four fifths of that it pushes the fall and brakes the rise, with less than gravity's
    // `m g l` at the ends (where the search on the bound starts): the bound lies below gravity
    // alone, the minimum time at it is the duration, and a little below it longer.
    let k45 = 1.854_074_677_301_372;
    let free = 2.0 * k45 / (MGL / PJ).sqrt();
    let problem = swing(0.8 * free);
    let limits = Limits::uniform(1, MGL, None);
    let (r, _) = timed(&problem, &limits);
    let scaled = |f: f64| Limits::uniform(1, MGL * r.bound * f, None);
    let settings = OptimalSettings::default();
    let at = minimum_time(&problem, &scaled(1.0), &settings).expect("time");
    let below = minimum_time(&problem, &scaled(0.99), &settings).map(|m| m.time);
    eprintln!(
        "swing: free in {free:.6} s; in {:.6} s the bound {:.4} of m g l, the minimum time at it \
         {:.6} s ({:+.1e}), at 0.99 of it {below:?}",
        0.8 * free,
        r.bound,
        at.time,
        at.time / (0.8 * free) - 1.0
    );
    assert!(r.bound > 0.0 && r.bound < 0.9, "{}", r.bound);
    assert!((at.time / (0.8 * free) - 1.0).abs() < 1e-3, "{}", at.time);
    assert!(below.is_err() || below.is_ok_and(|t| t > 0.8 * free));
}

#[test]
fn smooth_turns_the_pendulum_freely_too() {
    // `smooth` on the same turning pendulum, periodic: the optimum needs almost no torque, so
    // the torque is near zero at every point, and a solve that leaves out the rows of the sign
    // opposite to the torque's there must still be bounded below (`lambda >= 0`). Its spline
    // turns the pendulum with under 2 % of gravity's torque `m g l` (the cycle time's
    // quadrature and the bulges between collocation points), near `optimal`'s bound.
    let limits = Limits::uniform(1, 1.0, None);
    let smooth_limits = peak_limits(&limits, None);
    let p = smooth(
        &pendulum(1, true),
        &smooth_limits,
        &SmoothOptions::default(),
    )
    .expect("smooth on the pendulum");
    let (best, _) = timed(&pendulum(1, true), &limits);
    eprintln!(
        "pendulum, smooth: bound {:.4e} ({:.2} % of m g l; optimal {:.4e}), {} solves",
        p.bound,
        100.0 * p.bound / MGL,
        best.bound,
        p.iterations,
    );
    // As run: the motion on a 10 kHz time grid through its clock, the torque
    // `J qdd + m g l cos q` of the pendulum itself (`qdd = qp u / T` with
    // `u = d2s/dsigma2 = T d2tau/dt2`).
    let clock = SplineClock::new(p.spline.clone(), PT);
    let (qp, steps) = (TAU / PT, 7_000);
    let run = (0..steps)
        .map(|i| {
            let at = clock.original_time(i as f64 * PT / steps as f64);
            let u = at.accel * PT;
            (PJ * qp * u / PT + MGL * (TAU * at.tau / PT).cos()).abs()
        })
        .fold(0.0_f64, f64::max);
    eprintln!("pendulum, smooth as run at 10 kHz: peak {run:.4e}");
    assert!((p.cycle_time - 1.0).abs() < 1e-9, "{}", p.cycle_time);
    assert!(p.bound < 0.02 * MGL, "{}", p.bound);
    assert!(
        (run / p.bound - 1.0).abs() < 1e-2,
        "{run} against {}",
        p.bound
    );
    assert!(
        p.bound < 1.2 * best.bound,
        "{} against {}",
        p.bound,
        best.bound
    );
}

#[test]
fn smooth_refuses_a_path_moving_at_its_ends_that_is_not_a_cycle() {
    // `beta` is a periodic spline bounded below: the turning pendulum not marked periodic
    // moves at both ends, and `smooth` can neither start it from rest (as `optimal` does
    // there) nor keep its speed as a cycle's seam. The error names the first end and its
    // speed; marked periodic, the same path solves (the test above).
    let smooth_limits = peak_limits(&Limits::uniform(1, 1.0, None), None);
    let e = smooth(
        &pendulum(1, false),
        &smooth_limits,
        &SmoothOptions::default(),
    )
    .expect_err("a path moving at its ends, not periodic");
    let msg = e.to_string();
    eprintln!("{msg}");
    match e {
        PathError::Invalid { key, value, .. } => {
            assert!(key.contains("s = 0"), "{key}");
            assert!((value - TAU / PT).abs() < 1e-12, "{value}");
        }
        other => panic!("{other:?}"),
    }
    assert!(msg.contains("periodic") && msg.contains("rest"), "{msg}");
}

#[test]
fn a_profile_from_rest_to_rest_never_runs_backwards() {
    // The pendulum's two turns not marked periodic: `optimal` starts and ends them at rest. At
    // the end its clock's rate `dtau/dt` is zero, not the ulp below zero that rounding in the
    // last span's time leaves (`C_t = 1 / rate` was then about -9e15 in a schedule's report).
    let limits = Limits::uniform(1, 1.0, None);
    for n in [2, 3] {
        let (r, _) = timed(&pendulum(n, false), &limits);
        let t = PT * n as f64;
        let rates: Vec<f64> = (0..=20_000)
            .map(|i| r.profile.original_time(i as f64 * t / 20_000.0).rate)
            .collect();
        let (first, last) = (rates[0], rates[rates.len() - 1]);
        assert!(
            rates.iter().all(|&v| v >= 0.0),
            "{n} turns: a negative rate"
        );
        assert!(first < 1e-12 && last < 1e-12, "{n} turns: {first} {last}");
    }
}
