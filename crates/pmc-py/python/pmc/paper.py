"""Reproduce the paper's figures and numbers on the default PMC.

Karimi Eskandary, Belzile, Angeles: *Trajectory-Planning and Normalized-Variable Control for
Parallel Pick-and-Place Robots*. The paper's robot parameters are unpublished, so the numbers
here are pmc's default robot's (``robots/pmc.toml``); the report states, figure by figure, where
they agree with the paper and where they differ.

Usage::

    python -m pmc.paper --out DIR [--robot FILE] [--quick]

writes ``fig1.png``, ``fig3.png``, ``fig4.png``, ``fig5.png``, ``fig8.png``, ``fig9.png``,
``table1.png`` and ``report.md`` (every number beside the paper's) into ``DIR``, and
``fig_rate_tradeoff.png``, pmc's own: the measured trade-off behind the default torque-rate bound
of the ``smooth`` schedule, and ``animation.gif``: the robot running the 1 Hz cycle under the
``smooth`` schedule (:mod:`pmc.animate`). Needs matplotlib: ``pip install matplotlib``, or install pmc with its
``paper`` extra (from the checkout: ``pip install './crates/pmc-py[paper]'``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

import pmc

#: The paper's Table 1: (t_i/T, A_i, B_i/T) at 1 Hz.
TABLE1 = pmc.TABLE1
#: The paper's reported cuts at 1 Hz, same cycle time (exposed once, by the Rust core).
PAPER_ACCELERATION_CUT = pmc.PAPER_ACCELERATION_CUT
PAPER_TORQUE_CUT = pmc.PAPER_TORQUE_CUT
MOTORS = ["1L", "1R", "2L", "2R"]
#: The trade-off of ``smooth``: the Adept cycle at these frequencies (Hz), torque-rate bounds at
#: these multiples of the unscheduled cycle's peak torque rate, besides the default bound
#: (``pmc.DEFAULT_RELATIVE_TORQUE_RATE`` of them) and no bound.
TRADEOFF_FREQUENCIES = [1.0, 3.0]
TRADEOFF_MULTIPLES = [1.0, 1.5, 5.0, 20.0]
#: Units of smooth's rate bounds (``RateBound.bound``).
_RATE_UNITS = {"torque_rate": "N m/s", "jerk": "rad/s^3"}


def _plt():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise SystemExit(
            "pmc.paper needs matplotlib: pip install matplotlib "
            "(or, from the checkout, pip install './crates/pmc-py[paper]')"
        ) from e
    return plt


def _save(fig, out, name):
    path = os.path.join(out, name)
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=120, bbox_inches="tight")
    os.replace(tmp, path)
    return path


def figure1(robot, out, plt):
    """Time-step scaling function of Table 1: (a) eq. (1), (b) normalised, eq. (2)."""
    period = 1.0
    regions = [(t * period, a, b * period) for t, a, b in TABLE1]
    scaling = pmc.TimeScaling(period, regions, periodic=False)
    t = np.linspace(0.0, period, 1001)
    c = scaling.c_t(t)
    raw = c / scaling.normalisation
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.5), sharey=True)
    for a, y, title in [(ax[0], raw, "(a) original, eq. (1)"), (ax[1], c, "(b) modified, eq. (2)")]:
        a.plot(t, y, "k")
        a.axhline(1.0, color="0.5", lw=0.8)
        a.fill_between(t, 1.0, y, where=y > 1.0, color="0.3", alpha=0.4)
        a.fill_between(t, 1.0, y, where=y < 1.0, color="0.7", alpha=0.5)
        a.set_title(title)
        a.set_xlabel("t / T")
    ax[0].set_ylabel("C_t")
    fig.suptitle(
        f"Table 1's {len(TABLE1)} regions (t_i/T, A_i, B_i/T) = "
        + ", ".join(f"({t:g}, {a:g}, {b:g})" for t, a, b in TABLE1)
        + f", T = {period:g} s, not periodic",
        fontsize=8,
    )
    fig.tight_layout()
    _save(fig, out, "fig1.png")
    plt.close(fig)
    return {"integral_raw": float(np.trapezoid(raw, t)), "integral_normalised": float(np.trapezoid(c, t)), "normalisation": scaling.normalisation}


def figure3(robot, out, plt):
    """Angular acceleration of the C-drive motors at 1 Hz."""
    joint = robot.joint_trajectory(pmc.adept_cycle(1.0, samples=2001))
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for m, style in [(0, "k-"), (1, "k--"), (2, "b-"), (3, "b--")]:
        ax.plot(joint.t, joint.psi_dd[:, m], style, lw=1, label=f"psi_{MOTORS[m]}")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("motor acceleration (rad/s^2)")
    ax.set_title(f"Adept cycle at 1 Hz (quintic time law, {len(joint)} samples), robot {robot.name}, unscheduled", fontsize=9)
    ax.legend(ncol=4, fontsize=8)
    _save(fig, out, "fig3.png")
    plt.close(fig)
    return {"peak_acceleration": np.abs(joint.psi_dd).max(axis=0).tolist()}


def figure4_5(robot, out, plt, schedules):
    """Fig. 4: C_t of every method at 1 Hz against the original clock; Fig. 5: what it does to the
    worst motor's (a) acceleration and (b) torque, every method, as run at 10 kHz."""
    fig, ax = plt.subplots(figsize=(7, 3.2))
    for name, s in schedules.items():
        ax.plot(s.t_original, s.c_t, lw=1, label=name)
    ax.axhline(1.0, color="0.5", lw=0.8)
    ax.set_xlabel("original time tau (s)")
    ax.set_ylabel("C_t = dt/dtau")
    ax.set_ylim(0.0, min(3.0, 1.15 * max(float(np.max(s.c_t)) for s in schedules.values())))
    ax.set_title("Adept cycle at 1 Hz, default robot; cycle time 1 s for every method", fontsize=9)
    ax.legend(fontsize=7, ncol=3, loc="upper center")
    _save(fig, out, "fig4.png")
    plt.close(fig)

    first = next(iter(schedules.values()))
    m = int(np.argmax(first.effort_before.peak_torque))
    fig, ax = plt.subplots(2, 1, figsize=(7, 6.5), sharex=True)
    ax[0].plot(first.t_before, first.psi_dd_before[:, m], color="k", lw=1.4, label="original")
    ax[1].plot(first.t_before, first.torque_before[:, m], color="k", lw=1.4, label="original")
    for name, s in schedules.items():
        ax[0].plot(s.t_after, s.psi_dd_after[:, m], lw=0.9, label=name)
        ax[1].plot(s.t_after, s.torque_after[:, m], lw=0.9, label=name)
    ax[0].set_ylabel(f"(a) psi_dd of motor {MOTORS[m]} (rad/s^2)")
    ax[1].set_ylabel(f"(b) tau of motor {MOTORS[m]} (N m)")
    ax[1].set_xlabel("t (s), as run at 10 kHz")
    ax[0].set_title(
        f"motor {MOTORS[m]} (the hardest), Adept cycle at 1 Hz; motor peak torque {robot.motor_peak_torque:.2f} N m",
        fontsize=9,
    )
    ax[1].legend(fontsize=7, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.22))
    fig.subplots_adjust(bottom=0.18)
    _save(fig, out, "fig5.png")
    plt.close(fig)


def table1(out, plt, schedules):
    """Table 1 beside the regions pmc finds."""
    rows = [["paper Table 1", f"{t:.2f}", f"{a:.2f}", f"{b:.2f}"] for t, a, b in TABLE1]
    for name in ["auto", "optimized"]:
        for t, a, b in schedules[name].regions:
            rows.append([f"pmc {name}", f"{t:.3f}", f"{a:.3f}", f"{b:.3f}"])
    fig, ax = plt.subplots(figsize=(6, 0.3 * len(rows) + 0.8))
    ax.axis("off")
    tab = ax.table(cellText=rows, colLabels=["source", "t_i / T", "A_i", "B_i / T"], loc="center")
    tab.scale(1, 1.2)
    _save(fig, out, "table1.png")
    plt.close(fig)
    return rows


def figure8(robot, out, plt, frequencies, cycles):
    """Maximum actuator torque vs cycle frequency for PID, PID + VS, LQR, LQR + VS."""
    t0 = time.perf_counter()
    # The paper's comparison goes past the motors' peak torque: the torque is not clipped.
    points = robot.sweep(frequencies, schedule="auto", cycles=cycles, saturate=False)
    elapsed = time.perf_counter() - t0
    curves = {}
    for p in points:
        s = p.summary
        curves.setdefault(p.config, []).append((p.frequency_hz, max(s.max_torque_nm) if s else np.nan, s.tracking_error.position_max_mm if s else np.nan))
    fig, ax = plt.subplots(figsize=(7, 4))
    styles = {"PID": "k--", "PID + VS": "k:", "LQR": "b-", "LQR + VS": "b-."}
    for name, pts in curves.items():
        pts.sort()
        f, tau, _ = zip(*pts)
        ax.plot(f, tau, styles.get(name, "-"), marker="o", ms=3, label=name)
    peak, rated = robot.motor_peak_torque, robot.motor_rated_torque
    ax.axhline(peak, color="r", lw=0.9, label=f"motor peak torque {peak:.2f} N m")
    ax.axhline(rated, color="r", lw=0.9, ls=":", label=f"motor rated (RMS) torque {rated:.2f} N m")
    top = max(1.05 * max(t for pts in curves.values() for _, t, _ in pts if np.isfinite(t)), 1.1 * peak)
    ax.axhspan(peak, top, color="r", alpha=0.07, lw=0)
    ax.text(0.02, 0.97, "above the peak: not achievable\n(saturation off, as in the paper)", transform=ax.transAxes, va="top", fontsize=7.5, color="r")
    ax.set_ylim(0.0, top)
    ax.set_xlabel("cycle frequency (Hz)")
    ax.set_ylabel("max actuator torque (N m)")
    ax.set_title(f"Adept cycle, schedule auto for + VS; {cycles} cycles, 10 kHz controllers; torque not clipped", fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    _save(fig, out, "fig8.png")
    plt.close(fig)
    return curves, elapsed


def figure9(robot, out, plt, cycles):
    """Trajectory-tracking error at 4 Hz: PID, LQR, LQR with velocity scheduling."""
    # Sampled at the controller's 10 kHz, so that it runs its own samples; the scheduled cycle
    # runs its exact clock (the Schedule itself).
    cycle = pmc.adept_cycle(4.0, samples=2501)
    auto = robot.schedule(pmc.adept_cycle(4.0, samples=1001), method="auto")
    # At 4 Hz the cycle needs more than the motors' peak torque; the paper's comparison is
    # unclipped (saturated, these runs fall behind and diverge).
    runs = {
        "PID": robot.simulate(cycle, controller="pid", feed_forward=False, cycles=cycles, saturate=False),
        "PID + VS": robot.simulate(auto, controller="pid", feed_forward=False, cycles=cycles, saturate=False),
        "LQR": robot.simulate(cycle, controller="lqr", cycles=cycles, saturate=False),
        "LQR + VS": robot.simulate(auto, controller="lqr", cycles=cycles, saturate=False),
    }
    fig, ax = plt.subplots(figsize=(7, 4))
    styles = {"PID": "k--", "PID + VS": "k:", "LQR": "b-", "LQR + VS": "b-."}
    period = 0.25
    for name, r in runs.items():
        last = r.t >= (cycles - 1) * period - 1e-12
        ax.plot(r.t[last] - (cycles - 1) * period, r.position_error_mm[last], styles[name], lw=1, label=name)
    ax.set_xlabel("t (s), last cycle")
    ax.set_ylabel("gripper position error (mm)")
    ax.set_yscale("log")
    ax.set_title(f"Adept cycle at 4 Hz, VS = schedule auto; last of {cycles} cycles, 10 kHz, torque not clipped", fontsize=9)
    ax.legend(fontsize=8, ncol=4)
    _save(fig, out, "fig9.png")
    plt.close(fig)
    errors = {name: r.summary.tracking_error for name, r in runs.items()}
    # Why the LQR's error is what it is: the same runs at four times the controller rate (an
    # error set by the sampling falls fourfold), and the RMS rate of change of the feed-forward
    # torque that the zero-order hold lags behind.
    rate = 10_000.0
    fast_cycle = pmc.adept_cycle(4.0, samples=10_001)  # sampled at the fast rate, 40 kHz
    fast = {
        name: robot.simulate(traj, controller="lqr", sample_rate=4 * rate, cycles=cycles, record=False, saturate=False).summary.tracking_error.position_max_mm
        for name, traj in (("LQR", fast_cycle), ("LQR + VS", auto))
    }
    torque_rate = {}
    for name, traj in (("LQR", cycle), ("LQR + VS", auto.trajectory)):
        j = robot.joint_trajectory(traj)
        tau = robot.inverse_dynamics(j.psi, j.psi_d, j.psi_dd)
        torque_rate[name] = float(np.sqrt(np.mean(np.gradient(tau, j.t, axis=0) ** 2)))
    return {"errors": errors, "fast": fast, "fast_rate": 4 * rate, "torque_rate_rms": torque_rate}


def rate_tradeoff(robot, frequencies, cycles, reuse=None):
    """The trade-off behind the default torque-rate bound of ``smooth``: at every frequency, the
    smooth schedule under a range of bounds R (N m/s), the default one and none; of each, the
    worst motor's peak torque and its torque rate as run (10 kHz), and the closed-loop tracking
    error of the LQR (10 kHz, saturation on, the last of ``cycles`` cycles). ``reuse``: schedules
    already computed, ``{(frequency, "optimal" | "smooth"): Schedule}`` (``smooth``: the default
    bound). The schedules and runs go in parallel over the cores (the Rust core releases the GIL)."""
    reuse = dict(reuse or {})

    def run(s):
        result = {"peak_ratio": float(s.effort_after.peak_torque_ratio), "torque_rate": float(max(s.effort_after.peak_torque_rate))}
        try:
            summary = robot.simulate(s, cycles=cycles, record=False).summary
        except ValueError as e:  # a run that cannot follow (saturated, diverging): no error figure
            return dict(result, error_mm=np.nan, error_rms_mm=np.nan, violations=[f"run failed: {str(e).split(' (')[0]}"])
        return dict(
            result,
            error_mm=float(summary.tracking_error.position_max_mm),
            error_rms_mm=float(summary.tracking_error.position_rms_mm),
            violations=sorted({v.limit for v in summary.violations}),
        )

    def job(frequency, cycle, method, settings):
        t0 = time.perf_counter()
        try:
            s = reuse.get((frequency, method)) if settings is None else None
            s = s or robot.schedule(cycle, method=method, **(settings or {}))
        except ValueError as e:
            return {"failed": str(e), "seconds": time.perf_counter() - t0}, None
        result = run(s)
        result["seconds"] = time.perf_counter() - t0
        return result, s

    t0 = time.perf_counter()
    results, jobs = [], []
    for f in frequencies:
        cycle = pmc.adept_cycle(f, samples=1001)
        none = reuse.setdefault((f, "none"), robot.schedule(cycle, method="none"))
        rate = float(max(none.effort_before.peak_torque_rate))
        default = pmc.DEFAULT_RELATIVE_TORQUE_RATE * rate
        cases = [("none", None, None, None), ("optimal", None, None, None), ("smooth", default, True, None)]
        cases += [("smooth", k * rate, False, {"torque_rate_limit": k * rate}) for k in TRADEOFF_MULTIPLES]
        cases.append(("smooth", None, False, {"relative_torque_rate_limit": None}))
        results.append({"frequency": f, "unscheduled_rate": rate, "default_bound": default, "cases": cases})
        jobs += [(f, cycle, method, settings) for method, _, _, settings in cases]
    with ThreadPoolExecutor(max_workers=max(1, min(len(jobs), os.cpu_count() or 1))) as pool:
        done = iter(list(pool.map(lambda j: job(*j), jobs)))
    for r in results:
        points = []
        for method, bound, is_default, _ in r.pop("cases"):
            measured, s = next(done)
            if method == "none":
                r["unscheduled"] = measured
            elif method == "optimal":
                r["optimal"] = dict(measured, bound=s.optimal_bound if s else None)
            else:
                points.append(dict(measured, bound=bound, default=is_default, relative=None if bound is None else bound / r["unscheduled_rate"]))
        # Growing bound; no bound last.
        points.sort(key=lambda p: np.inf if p["bound"] is None else p["bound"])
        r["points"] = points
    return results, time.perf_counter() - t0


def figure_rate_tradeoff(robot, out, plt, tradeoffs, cycles):
    """Peak torque (top) and LQR tracking error (bottom) of ``smooth`` against its torque-rate
    bound R, one column per frequency; no bound drawn at the right, beyond the largest R."""
    n = len(tradeoffs)
    fig, axes = plt.subplots(2, n, figsize=(5.2 * n, 6.8), sharex="col", squeeze=False)
    multiple = pmc.DEFAULT_RELATIVE_TORQUE_RATE
    for j, tr in enumerate(tradeoffs):
        ok = [p for p in tr["points"] if "failed" not in p]
        finite = [p for p in ok if p["bound"] is not None]
        free = next((p for p in ok if p["bound"] is None), None)
        bounds = [p["bound"] for p in finite]
        x_free = 4.0 * max(bounds) if bounds else 1.0
        for row, key, scale in [(0, "peak_ratio", 100.0), (1, "error_mm", 1.0)]:
            a = axes[row][j]
            a.plot(bounds, [scale * p[key] for p in finite], "b-o", ms=4, lw=1.2, label="smooth, bound R")
            if free is not None:
                if finite:
                    a.plot([bounds[-1], x_free], [scale * finite[-1][key], scale * free[key]], "b:", lw=1)
                a.plot([x_free], [scale * free[key]], "bs", ms=6, label="smooth, no bound (drawn at right)")
                below = row == 1  # the error panel: the square sits at the top of its range
                a.annotate(
                    "no bound",
                    (x_free, scale * free[key]),
                    textcoords="offset points",
                    xytext=(0, -9 if below else 8),
                    ha="center",
                    va="top" if below else "bottom",
                    fontsize=7,
                    color="b",
                )
            for p in finite:
                if p["default"]:
                    a.plot([p["bound"]], [scale * p[key]], "r*", ms=11, zorder=5, label="smooth, default bound")
            a.axvline(tr["default_bound"], color="r", lw=0.9, ls="-.", label=f"default ({multiple:g}x unscheduled)")
            if np.isfinite(tr["unscheduled"][key]):
                a.axhline(scale * tr["unscheduled"][key], color="0.45", lw=1, ls=":", label="unscheduled")
            a.set_xscale("log")
            a.margins(y=0.1)
            a.grid(True, which="both", color="0.9", lw=0.5)
        top, bottom = axes[0][j], axes[1][j]
        if tr["optimal"].get("bound") is not None:
            top.axhline(100.0 * tr["optimal"]["bound"], color="k", lw=1, ls="--", label="optimal bound lambda*")
        rate = tr["unscheduled_rate"]
        sec = top.secondary_xaxis("top", functions=(lambda x, r=rate: x / r, lambda x, r=rate: x * r))
        ticks = sorted({p["relative"] for p in finite})
        sec.set_xticks(ticks, labels=[f"{k:g}" for k in ticks], fontsize=8)
        sec.xaxis.set_minor_locator(plt.NullLocator())
        sec.set_xlabel("R / unscheduled peak torque rate", fontsize=8)
        top.set_title(f"Adept cycle at {tr['frequency']:g} Hz (unscheduled torque rate {rate:.1f} N m/s)", fontsize=9)
        bottom.set_xlabel("torque-rate bound R (N m/s)")
        if j == 0:
            top.set_ylabel("worst motor's peak torque\n(% of motor peak)")
            bottom.set_ylabel("LQR max gripper position\nerror (mm)")
    handles, labels = {}, []
    for a in (axes[0][0], axes[1][0]):
        for h, label in zip(*a.get_legend_handles_labels()):
            if label not in handles:
                handles[label] = h
                labels.append(label)
    fig.suptitle(
        f"smooth schedule: peak torque as run (10 kHz) and LQR tracking error (10 kHz, saturation on, last of {cycles} cycles)",
        fontsize=9,
    )
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.legend([handles[label] for label in labels], labels, loc="lower center", ncol=4, fontsize=7.5, bbox_to_anchor=(0.5, 0.0))
    _save(fig, out, "fig_rate_tradeoff.png")
    plt.close(fig)


def _tradeoff_lines(tradeoffs, seconds, cycles):
    multiple = pmc.DEFAULT_RELATIVE_TORQUE_RATE
    lines = [
        "## The torque-rate bound of `smooth` (fig_rate_tradeoff.png)",
        "",
        f"pmc's own figure, not the paper's: the `smooth` schedule (same cycle time) under torque-rate bounds R, the default "
        f"(`relative_torque_rate_limit` = {multiple:g}: {multiple:g} times the unscheduled cycle's peak torque rate) and none. "
        "Peak torque and torque rate of the worst motor as run (10 kHz); LQR tracking error of the gripper at 10 kHz, "
        f"saturation on, the last of {cycles} cycles. Computed in {seconds:.1f} s.",
        "",
    ]
    for tr in tradeoffs:
        f, un, opt = tr["frequency"], tr["unscheduled"], tr["optimal"]
        lam = opt.get("bound")
        lines += [
            f"### {f:g} Hz",
            "",
            "| schedule | R (N m/s) | R / unscheduled rate | peak torque (% of motor peak) | peak / lambda* | torque rate as run (N m/s) | "
            "LQR max error (mm) | LQR RMS error (mm) | limits exceeded |",
            "|---|---|---|---|---|---|---|---|---|",
        ]

        def row(name, bound, relative, m):
            if "failed" in m:
                return f"| {name} | {bound} | {relative} | failed: {m['failed']} | | | | | |"
            ratio = f"{m['peak_ratio'] / lam:.4f}" if lam else "-"
            return (
                f"| {name} | {bound} | {relative} | {100 * m['peak_ratio']:.3f} | {ratio} | {m['torque_rate']:.1f} | "
                f"{m['error_mm']:.5f} | {m['error_rms_mm']:.5f} | {', '.join(m['violations']) or 'none'} |"
            )

        lines.append(row("unscheduled", "-", "-", un))
        for p in tr["points"]:
            if p["bound"] is None:
                lines.append(row("smooth, no bound", "none", "-", p))
            else:
                name = "**smooth, default**" if p["default"] else "smooth"
                lines.append(row(name, f"{p['bound']:.1f}", f"{p['relative']:.2f}", p))
        lines.append(row("optimal (lambda* = " + (f"{100 * lam:.3f} %)" if lam else "-)"), "-", "-", opt))
        lines.append("")
        ok = [p for p in tr["points"] if "failed" not in p]
        default = next((p for p in ok if p["default"]), None)
        free = next((p for p in ok if p["bound"] is None), None)
        if default and free:

            def removed(key):
                # Share of the no-bound schedule's excess over the unscheduled cycle that the default removes.
                excess = free[key] - un[key]
                return 100 * (free[key] - default[key]) / excess if excess > 0 else float("nan")

            tight = min((p for p in ok if p["bound"] is not None), key=lambda p: p["bound"])
            lines += [
                f"At {f:g} Hz the default bound, R = {default['bound']:.1f} N m/s, costs "
                f"{100 * (default['peak_ratio'] / free['peak_ratio'] - 1):.1f} % more peak torque than no bound "
                f"({100 * default['peak_ratio']:.3f} against {100 * free['peak_ratio']:.3f} % of the motor peak; unscheduled "
                f"{100 * un['peak_ratio']:.3f} %). It removes {removed('torque_rate'):.0f} % of the no-bound schedule's excess "
                f"torque rate over the unscheduled cycle's ({free['torque_rate']:.1f} -> {default['torque_rate']:.1f} N m/s, "
                f"unscheduled {un['torque_rate']:.1f}) and "
                + (
                    f"{removed('error_mm'):.0f} % of its excess LQR error ({free['error_mm']:.5f} -> {default['error_mm']:.5f} mm, "
                    f"unscheduled {un['error_mm']:.5f}). "
                    if np.isfinite(un["error_mm"])
                    else f"lowers the LQR's maximum error from {free['error_mm']:.5f} to {default['error_mm']:.5f} mm "
                    "(the unscheduled run cannot follow). "
                )
                + f"The tightest bound here, R = {tight['bound']:.1f} N m/s ({tight['relative']:g} x unscheduled), costs "
                f"{100 * (tight['peak_ratio'] / free['peak_ratio'] - 1):.1f} % more peak torque than no bound.",
                "",
            ]
        runs = [un] + ok + ([opt] if "failed" not in opt else [])
        common = set.intersection(*(set(m["violations"]) for m in runs))
        if common:
            lines += [
                f"Every run at {f:g} Hz, unscheduled included, exceeds the {', '.join(sorted(common))} rating: a limit none of these "
                "re-timings removes.",
                "",
            ]
    # Does the error follow the torque rate as run? Smooth schedules sorted by their rate.
    follows = []
    for tr in tradeoffs:
        ok = sorted((p for p in tr["points"] if "failed" not in p), key=lambda p: p["torque_rate"])
        follows.append(all(b["error_mm"] >= 0.99 * a["error_mm"] for a, b in zip(ok, ok[1:])))
    lines += [
        "Ordered by their torque rate as run, the smooth schedules' LQR errors "
        + (
            "grow with it at every frequency (to 1 %): with the feed-forward of eq. (17) the error follows the rate of "
            "change of the feed-forward torque (see Fig. 9), not its peak, and a tighter bound trades peak torque for "
            "tracking."
            if all(follows)
            else "do not grow with it at every frequency: "
            + ", ".join(f"{tr['frequency']:g} Hz {'yes' if y else 'no'}" for tr, y in zip(tradeoffs, follows))
            + "."
        ),
        "",
    ]
    return lines


def _agree(ok):
    return "agrees" if ok else "differs"


def report(out, robot, fig1, fig3, schedules, rows, curves, sweep_time, fig9, tradeoff_lines=()):
    lines = ["# The paper, reproduced by pmc", ""]
    lines += [
        f"Robot: `{robot.name}` (pmc's default parameters; the paper's are unpublished). "
        f"Motors: peak torque {robot.motor_peak_torque} N m, rated {robot.motor_rated_torque} N m, "
        f"max speed {robot.motor_max_speed} rad/s.",
        "",
        "## Fig. 1: time-step scaling function",
        f"Integral of C_t over the cycle: eq. (1) {fig1['integral_raw']:.4f} T, eq. (2) {fig1['integral_normalised']:.6f} T "
        f"(normalisation factor {fig1['normalisation']:.4f}). The paper: eq. (2) makes the integral equal to T. Agrees.",
        "",
        "## Fig. 3: motor accelerations at 1 Hz",
        "Peak |psi_dd| per motor (rad/s^2): " + ", ".join(f"{MOTORS[m]} {v:.0f}" for m, v in enumerate(fig3["peak_acceleration"])) + ".",
        "The paper shows its acceleration peaks at t/T = 0.15, 0.31, 0.69, 0.85 on its own (unpublished) time law; "
        "pmc's blended quintic time law puts its peaks where its segments start and end: the shape (rest-to-rest peaks, "
        "both motors of a drive alike) agrees, the peak times differ.",
        "",
        "## Table 1 and Fig. 4-5: velocity scheduling at 1 Hz, same cycle time",
        "",
        "Every figure is measured on the motion as run, uniform at 10 kHz.",
        "",
        "| method | cycle time before (s) | after (s) | peak acceleration cut | peak torque cut | peak torque rate (N m/s) | peak torque / optimum |",
        "|---|---|---|---|---|---|---|",
    ]
    opt = schedules["optimal"]
    best = max(opt.effort_after.peak_torque)
    for name, s in schedules.items():
        ratio = max(s.effort_after.peak_torque) / best
        lines.append(
            f"| {name} | {s.cycle_time:.6f} | {s.scheduled_cycle_time:.6f} | {100 * s.peak_acceleration_reduction:.1f} % | "
            f"{100 * s.peak_torque_reduction:.1f} % | {max(s.effort_after.peak_torque_rate):.1f} | {ratio:.3f} |"
        )
    lines += [
        f"| paper (its robot) | 1 | 1 | {100 * PAPER_ACCELERATION_CUT:.0f} % | {100 * PAPER_TORQUE_CUT:.0f} % | - |",
        "",
        "Regions of the Gaussian re-timings:",
        "",
        "| source | t_i / T | A_i | B_i / T |",
        "|---|---|---|---|",
        *(f"| {r[0]} | {r[1]} | {r[2]} | {r[3]} |" for r in rows),
        "",
    ]
    t1, au = schedules["table1"], schedules["auto"]
    lines += [
        f"Table 1 applied to pmc's cycle cuts the torque peak by {100 * t1.peak_torque_reduction:.1f} % "
        f"(paper: 30 % on its cycle) and the acceleration peak by {100 * t1.peak_acceleration_reduction:.1f} % (paper: 35 %): "
        f"{_agree(abs(t1.peak_torque_reduction - PAPER_TORQUE_CUT) < 0.1)} on torque, "
        f"{_agree(abs(t1.peak_acceleration_reduction - PAPER_ACCELERATION_CUT) < 0.1)} on acceleration. "
        "Table 1 was tuned to the paper's own time law; its regions do not sit on pmc's peaks. "
        f"pmc's `auto` rule (from the critical points) cuts {100 * au.peak_torque_reduction:.1f} % of the torque peak, "
        f"`optimized` {100 * schedules['optimized'].peak_torque_reduction:.1f} %, the optimal re-timing (the bound, to its grid) "
        f"{100 * opt.peak_torque_reduction:.1f} % at a torque rate of {max(opt.effort_after.peak_torque_rate):.0f} N m/s, and `smooth` "
        f"(torque rate bounded at twice the unscheduled cycle's) {100 * schedules['smooth'].peak_torque_reduction:.1f} % at "
        f"{max(schedules['smooth'].effort_after.peak_torque_rate):.1f} N m/s.",
        "",
        *(
            f"`{name}`'s {b.bound.replace('_', ' ')} bound {b.limit:.4g} {_RATE_UNITS[b.bound]} as run: "
            f"{b.as_run:.4g} {_RATE_UNITS[b.bound]} ({100 * b.ratio:.1f} % of it), "
            f"{'kept' if b.met else '**NOT kept**: the path is too coarsely sampled for it'}."
            for name, s in schedules.items()
            for b in s.rate_bounds
        ),
        "",
        "## Fig. 8: maximum actuator torque vs cycle frequency",
        f"Sweep of {sum(len(v) for v in curves.values())} closed-loop runs (full 11-body plant, RK4, 10 kHz controller) in {sweep_time:.1f} s.",
        "",
        "| f (Hz) | " + " | ".join(curves) + " |",
        "|---|" + "---|" * len(curves),
    ]
    freqs = sorted({f for pts in curves.values() for f, _, _ in pts})
    table = {name: {f: tau for f, tau, _ in pts} for name, pts in curves.items()}
    for f in freqs:
        lines.append(f"| {f:.2f} | " + " | ".join(f"{table[n].get(f, float('nan')):.3f}" for n in curves) + " |")
    top = freqs[-1]
    lqr_lt_pid = table["LQR"][top] < table["PID"][top]
    vs_helps = table["LQR + VS"][top] < table["LQR"][top] and table["PID + VS"][top] < table["PID"][top]
    lines += [
        "",
        f"At {top:.2f} Hz: PID {table['PID'][top]:.3f}, PID + VS {table['PID + VS'][top]:.3f}, LQR {table['LQR'][top]:.3f}, "
        f"LQR + VS {table['LQR + VS'][top]:.3f} N m.",
        f"- The paper: LQR needs less torque than PID at high frequency. pmc: {_agree(lqr_lt_pid)}.",
        f"- The paper: velocity scheduling lowers it further. pmc: {_agree(vs_helps)}.",
        "",
        "## Fig. 9: tracking error at 4 Hz (last of the simulated cycles)",
        "",
        "| controller | position max (mm) | position RMS (mm) | orientation max (deg) |",
        "|---|---|---|---|",
    ]
    errors = fig9["errors"]
    for name, e in errors.items():
        lines.append(f"| {name} | {e['position_max_mm']:.4f} | {e['position_rms_mm']:.4f} | {e['orientation_max_deg']:.4f} |")
    pid, pvs, lqr, lvs = (errors[k].position_max_mm for k in ["PID", "PID + VS", "LQR", "LQR + VS"])
    fast, rate = fig9["fast"], fig9["torque_rate_rms"]
    lines += [
        "",
        f"- The paper: PID's error grows fast with the rate, LQR's stays small. pmc at 4 Hz: PID {pid:.3f} mm vs LQR {lqr:.3f} mm: {_agree(lqr < pid)}.",
        f"- PID with velocity scheduling (the paper does not show it): PID + VS {pvs:.3f} mm vs PID {pid:.3f} mm"
        + (": scheduling helps the PID too." if pvs < pid else ": scheduling makes the PID (no feed-forward) worse, so Fig. 9 shows both."),
        f"- The paper: LQR with velocity scheduling is smallest. pmc: LQR + VS {lvs:.3f} mm vs LQR {lqr:.3f} mm: {_agree(lvs < lqr)}."
        + (
            ""
            if lvs < lqr
            else " With the inverse-dynamics feed-forward of eq. (17) the LQR's error is set by the sampling, not by the "
            "torque level: at four times the controller rate "
            f"({fig9['fast_rate']:.0f} Hz) it falls from {lqr:.4f} to {fast['LQR']:.4f} mm (LQR) and from {lvs:.4f} to "
            f"{fast['LQR + VS']:.4f} mm (LQR + VS), {lqr / fast['LQR']:.1f} and {lvs / fast['LQR + VS']:.1f} times, the "
            "first-order error of the zero-order hold, which lags the feed-forward torque by its rate of change. The "
            f"scheduled cycle lowers the torque peaks but raises that rate: RMS |d tau_d/dt| {rate['LQR + VS']:.0f} vs "
            f"{rate['LQR']:.0f} N m/s ({100 * (rate['LQR + VS'] / rate['LQR'] - 1):+.0f} %), so its error is larger."
        ),
        "",
        "The PID is the standard decentralised servo loop (no feed-forward, triple pole at 30 Hz); the LQR uses eq. (17) with the "
        "feed-forward and the minimum-order observer. Both are pmc's choices where the paper gives no gains.",
        "",
    ]
    lines += tradeoff_lines
    path = os.path.join(out, "report.md")
    with open(path + ".tmp", "w") as f:
        f.write("\n".join(lines) + "\n")
    os.replace(path + ".tmp", path)
    return path


def run(out, robot=None, quick=False):
    """Write every figure and the report into ``out``; return the numbers as a dict."""
    plt = _plt()
    os.makedirs(out, exist_ok=True)
    robot = robot or pmc.Robot()
    cycle = pmc.adept_cycle(1.0, samples=1001)
    methods = ["table1", "auto", "optimized", "optimal", "smooth"]
    schedules = {m: robot.schedule(cycle, method=m) for m in methods}
    fig1 = figure1(robot, out, plt)
    fig3 = figure3(robot, out, plt)
    figure4_5(robot, out, plt, schedules)
    rows = table1(out, plt, schedules)
    frequencies = [1.0, 2.0, 3.0, 4.0] if quick else [1.0 + 0.25 * k for k in range(13)]
    cycles = 2 if quick else 3
    curves, sweep_time = figure8(robot, out, plt, frequencies, cycles)
    fig9 = figure9(robot, out, plt, cycles)
    reuse = {(1.0, m): schedules[m] for m in ("optimal", "smooth")}
    tradeoffs, tradeoff_time = rate_tradeoff(robot, TRADEOFF_FREQUENCIES, cycles, reuse)
    figure_rate_tradeoff(robot, out, plt, tradeoffs, cycles)
    lines = _tradeoff_lines(tradeoffs, tradeoff_time, cycles)
    path = report(out, robot, fig1, fig3, schedules, rows, curves, sweep_time, fig9, lines)
    from . import animate

    animation = animate.animate(
        robot,
        schedules["smooth"],
        os.path.join(out, "animation.gif"),
        frames_per_cycle=12 if quick else 40,
        fps=20,
        title="Adept cycle at 1 Hz under the smooth schedule, as run",
    )
    return {
        "report": path,
        "sweep_seconds": sweep_time,
        "fig9": fig9,
        "cuts": {m: s.peak_torque_reduction for m, s in schedules.items()},
        "rate_tradeoff": tradeoffs,
        "rate_tradeoff_seconds": tradeoff_time,
        "animation": animation["path"],
    }


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m pmc.paper", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="output directory")
    ap.add_argument("--robot", help="robot parameter TOML (default: the built-in robot)")
    ap.add_argument("--quick", action="store_true", help="4 frequencies and 2 cycles instead of 13 and 3")
    args = ap.parse_args(argv)
    try:
        robot = pmc.Robot.from_toml(args.robot) if args.robot else pmc.Robot()
        result = run(args.out, robot, quick=args.quick)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    numbers = {k: v for k, v in result.items() if k != "fig9"}
    path = os.path.join(args.out, "summary.json")
    with open(path + ".tmp", "w") as f:
        json.dump(numbers, f, indent=1)
        f.write("\n")
    os.replace(path + ".tmp", path)
    print(_short_summary(args.out, numbers))
    return 0


def _short_summary(out, numbers):
    """The lines ``main`` prints: what was written, and the peak-torque cuts at 1 Hz."""
    figures = sorted(n for n in os.listdir(out) if n.endswith(".png"))
    cuts = ", ".join(f"{m} {100 * c:.1f} %" for m, c in numbers["cuts"].items() if c is not None)
    return "\n".join(
        [
            f"wrote {numbers['report']}, {len(figures)} figures, {os.path.basename(numbers['animation'])} and "
            f"summary.json (every number of the report) in {out}",
            f"peak torque cut at 1 Hz, as run: {cuts}",
        ]
    )


if __name__ == "__main__":
    sys.exit(main())
