"""Benchmark (a script, not a test): ``robot.simulate`` against the same closed loop scripted in
Python with ``scipy.integrate.solve_ivp``.

    python tests/bench_sim_vs_solve_ivp.py [--duration 0.05] [--rtol 1e-8] [--repeat 5]

One Adept cycle at 4 Hz, the paper's LQR (eq. 17: ``tau = K (sigma_d - sigma) + tau_d``, gains
from ``pmc.lqr`` on ``robot.drive_state_space`` with the default weights and the rest of the
robot reflected at the start pose, as ``simulate`` designs them) at 10 kHz with a zero-order hold
on the torque:

(a) ``robot.simulate(cycle, controller="lqr", cycles=1)``: Rust, RK4 with one step per period,
    ``sigma_v`` from the minimum-order observer; the reference (inverse kinematics and the
    inverse-dynamics feed-forward at every control instant, which does not depend on the plant)
    is evaluated before the run over all cores, the closed loop itself is sequential;
(b) a Python loop: per period, the reference at ``t_k`` (the cycle sampled at the controller
    rate), the control law on the true ``sigma_v`` (no observer), and
    ``solve_ivp(rhs, (t_k, t_k + h), x, method="RK45")`` with ``rhs`` calling
    ``robot.forward_dynamics``.

(b) is run over the first ``--duration`` seconds and its time scaled to the cycle; the two
motor-angle and gripper-position histories are compared over that interval (they differ by the
observer's estimate and the integrators' errors).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import scipy.integrate
import scipy.linalg

import pmc

FREQUENCY = 4.0
SAMPLE_RATE = 10_000.0
#: `LqrWeights::default` of crates/pmc-ctrl/src/lqr.rs.
Q = np.diag([1e4, 1e4, 1 / 0.3**2, 1 / 0.3**2])
R = np.eye(2) / 1.27**2


def control_law(robot: pmc.Robot, cycle: pmc.CartesianTrajectory, feedback: bool = True):
    """Eq. (17) in Python: ``(reference, law)`` with ``law(k, psi, psi_d, sigma_v=None)`` the torque
    (N m) at period k; ``sigma_v`` (4,) replaces ``J_v psi_d`` if given (an estimate). Without
    ``feedback`` the feed-forward alone (open loop, as ``controller="feedforward"``)."""
    ref = robot.joint_trajectory(cycle)  # sampled at the controller rate: t_k = k h exactly
    tau_ff = robot.inverse_dynamics(ref.psi, ref.psi_d, ref.psi_dd)
    start = cycle.x[0]
    gains = [pmc.lqr(*robot.drive_state_space(i, FREQUENCY, limb_inertia_at=start), Q, R)[0] for i in (0, 1)]
    if not feedback:
        gains = [np.zeros_like(k) for k in gains]
    T = scipy.linalg.block_diag(pmc.j_p(robot.p, FREQUENCY), pmc.j_v(robot.p))

    def sigma(i, psi, psi_d):
        return T @ np.concatenate([psi[2 * i : 2 * i + 2], psi_d[2 * i : 2 * i + 2]])

    def law(k, psi, psi_d, sigma_v=None):
        """Eq. (17) at period k; ``sigma_v`` (4,) replaces J_v psi_d if given (an estimate)."""
        out = []
        for i in (0, 1):
            x = sigma(i, psi, psi_d)
            if sigma_v is not None:
                x[2:] = sigma_v[2 * i : 2 * i + 2]
            out.append(gains[i] @ (sigma(i, ref.psi[k], ref.psi_d[k]) - x) + tau_ff[k][2 * i : 2 * i + 2])
        return np.concatenate(out)

    return ref, law


def python_loop(robot: pmc.Robot, cycle: pmc.CartesianTrajectory, steps: int, rtol: float, atol: float, feedback: bool = True):
    """The closed loop in Python for ``steps`` control periods; returns (psi history, rhs calls)."""
    h = 1.0 / SAMPLE_RATE
    ref, law = control_law(robot, cycle, feedback)

    evaluations = 0

    def rhs(_t, x, tau):
        nonlocal evaluations
        evaluations += 1
        return np.concatenate([x[4:], robot.forward_dynamics(x[:4], x[4:], tau)])

    x = np.concatenate([ref.psi[0], ref.psi_d[0]])
    history = np.empty((steps, 4))
    for k in range(steps):
        psi, psi_d = x[:4], x[4:]
        history[k] = psi
        tau = law(k, psi, psi_d)
        sol = scipy.integrate.solve_ivp(rhs, (k * h, (k + 1) * h), x, method="RK45", args=(tau,), rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed at t = {k * h}: {sol.message}")
        x = sol.y[:, -1]
    return history, evaluations


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=0.05, help="seconds of the cycle run in Python (default 0.05)")
    ap.add_argument("--rtol", type=float, default=1e-8)
    ap.add_argument("--atol", type=float, default=1e-9)
    ap.add_argument("--repeat", type=int, default=5, help="runs of the Python loop (the Rust run: 4x as many); the best is kept (default 5)")
    args = ap.parse_args()

    robot = pmc.Robot()
    period = 1.0 / FREQUENCY
    per_cycle = round(period * SAMPLE_RATE)
    cycle = pmc.adept_cycle(FREQUENCY, samples=per_cycle + 1)

    # Both sides timed as the best of several runs (the usual guard against a busy machine):
    # --repeat runs of the Python loop, four times as many of the (cheap) Rust run.
    rust_repeat = 4 * args.repeat
    runs = []
    for _ in range(rust_repeat):
        start = time.perf_counter()
        a = robot.simulate(cycle, controller="lqr", sample_rate=SAMPLE_RATE, cycles=1)
        runs.append(time.perf_counter() - start)
    t_rust = min(runs)

    steps = min(per_cycle, round(args.duration * SAMPLE_RATE))
    runs = []
    for _ in range(args.repeat):
        start = time.perf_counter()
        psi_b, evaluations = python_loop(robot, cycle, steps, args.rtol, args.atol)
        runs.append(time.perf_counter() - start)
    t_python = min(runs) * per_cycle / steps

    psi_a = a.psi[:steps]
    pos_a = robot.forward_kinematics(psi_a)
    pos_b = robot.forward_kinematics(psi_b)
    d_psi = np.abs(psi_a - psi_b).max()
    d_pos = 1e3 * np.linalg.norm(pos_a[:, :3] - pos_b[:, :3], axis=1).max()
    err_b = 1e3 * np.linalg.norm(pos_b[:, :3] - a.pose_ref[:steps, :3], axis=1).max()

    print(f"Adept cycle at {FREQUENCY} Hz (T = {period} s), LQR at {SAMPLE_RATE:.0f} Hz, {per_cycle} control periods per cycle")
    print(f"(a) robot.simulate (Rust, RK4, observer):          {t_rust * 1e3:10.1f} ms per cycle (best of {rust_repeat})")
    print(f"(b) Python loop + solve_ivp RK45 (rtol {args.rtol:g}):   {t_python * 1e3:10.1f} ms per cycle "
          f"(best of {args.repeat}; ran {steps} periods = {steps / SAMPLE_RATE:.3f} s, scaled; {evaluations / steps:.1f} rhs calls per period)")
    print(f"ratio (b) / (a): {t_python / t_rust:.0f}x (target at least 100x; {os.cpu_count()} cores)")
    print(f"over the first {steps / SAMPLE_RATE:.3f} s: max |psi_a - psi_b| = {d_psi:.3e} rad, "
          f"max gripper position difference = {d_pos:.3e} mm "
          f"(tracking error there: (a) {a.position_error_mm[:steps].max():.3e} mm, (b) {err_b:.3e} mm; "
          "the LQR of (a) feeds back the observer's sigma_v, that of (b) the true one)")
    # The control law of (b), replayed on (a)'s states with (a)'s observer estimate, gives (a)'s
    # torques: the closed loops differ by the estimate only.
    _, law = control_law(robot, cycle)
    replay = np.array([law(k, a.psi[k], a.psi_d[k], a.sigma_v_hat[k]) for k in range(per_cycle)])
    true_v = np.array([law(k, a.psi[k], a.psi_d[k]) for k in range(per_cycle)])
    print(f"control law of (b) on (a)'s states and observer estimate: max |tau - tau_a| = {np.abs(replay - a.tau).max():.2e} N m; "
          f"with the true sigma_v instead: {np.abs(true_v - a.tau).max():.2e} N m (feedback torque of (a) up to {np.abs(a.tau_fb).max():.2e} N m)")
    # The same comparison without feedback: identical control, so only the integrators differ.
    ff = robot.simulate(cycle, controller="feedforward", sample_rate=SAMPLE_RATE, cycles=1)
    psi_c, _ = python_loop(robot, cycle, steps, args.rtol, args.atol, feedback=False)
    drift = np.abs(ff.psi[:steps] - ff.psi_ref[:steps]).max()
    print(f"open loop (feed-forward only, same {steps} periods): max |psi_a - psi_b| = {np.abs(ff.psi[:steps] - psi_c).max():.3e} rad "
          f"(drift from the reference {drift:.3e} rad): the plants agree to the integrators' error")


if __name__ == "__main__":
    main()
