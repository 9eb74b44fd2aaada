"""Kinematics, trajectories and the Adept cycle through the Python bindings.

The reference here is an independent numpy implementation of eq. (3), written from
``docs/theory.md``, *Kinematics* (it does not call ``pmc``):

- ``u1 = x_c``, ``u2 = y_c``;
- ``h1 = z_c - q phi / (2 pi)``, ``h2 = z_c + q phi / (2 pi)``;
- ``k1 = hypot(y_c, h1)``, ``alpha1 = atan2(h1, y_c)``, ``theta1 = alpha1 + s beta1``;
- ``k2 = hypot(x_c, h2)``, ``alpha2 = atan2(h2, x_c)``, ``theta2 = 2 pi - alpha2 - s beta2``;
- ``beta_i = arccos((r^2 - l^2 + k_i^2) / (2 r k_i))``, ``s`` the assembly mode (+1 or -1);
- ``Psi = J_C d`` with ``d = [u1, theta1, u2, theta2]`` and
  ``J_C = (1/p) [[2pi, pG, 0, 0], [-2pi, pG, 0, 0], [0, 0, 2pi, pG], [0, 0, -2pi, pG]]``.
"""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

import pmc

TWO_PI = 2.0 * math.pi


# --------------------------------------------------------------------------- reference model


class ReferenceIK:
    """Eq. (3) in numpy, for robots whose drive axes and collars sit as in eq. (3)."""

    def __init__(self, params: dict):
        g = params["geometry"]
        self.r, self.l, self.p, self.q, self.G = g["r"], g["l"], g["p"], g["q"], g["gear_ratio"]
        for limb in params["limb"]:
            # Eq. (3) has no axis heights or collar offsets; this reference model neither.
            assert limb["axis_height"] == 0.0 and limb["collar_offset"] == [0.0, 0.0]
        self.s = [1.0 if limb["assembly_mode"] == "positive" else -1.0 for limb in params["limb"]]
        p, G = self.p, self.G
        self.J_C = np.array(
            [
                [TWO_PI, p * G, 0, 0],
                [-TWO_PI, p * G, 0, 0],
                [0, 0, TWO_PI, p * G],
                [0, 0, -TWO_PI, p * G],
            ]
        ) / p

    def limbs(self, x: np.ndarray):
        """Per limb: in-plane collar (a, h), distance k, beta and arm angle vartheta."""
        x = np.atleast_2d(x)
        xc, yc, zc, phi = x.T
        c = self.q / TWO_PI
        out = []
        for i, (a, h) in enumerate([(yc, zc - c * phi), (xc, zc + c * phi)]):
            k = np.hypot(a, h)
            with np.errstate(invalid="ignore", divide="ignore"):  # NaN out of reach
                beta = np.arccos((self.r**2 - self.l**2 + k**2) / (2 * self.r * k))
            vartheta = np.arctan2(h, a) + self.s[i] * beta
            out.append(dict(a=a, h=h, k=k, beta=beta, vartheta=vartheta))
        return out

    def inverse(self, x: np.ndarray) -> np.ndarray:
        x = np.atleast_2d(x)
        l1, l2 = self.limbs(x)
        theta1 = l1["vartheta"]
        theta2 = TWO_PI - l2["vartheta"]
        d = np.stack([x[:, 0], theta1, x[:, 1], theta2], axis=1)
        return d @ self.J_C.T

    def well_inside(self, x: np.ndarray, margin: float = 0.01) -> np.ndarray:
        """Poses well inside the workspace: reachable with a margin (m), far from both
        singularities (forearm not horizontal, arm and forearm not aligned), and with the
        collar below the elbow (the branch forward kinematics picks)."""
        ok = np.ones(len(np.atleast_2d(x)), dtype=bool)
        for limb in self.limbs(x):
            k = limb["k"]
            ok &= (k > abs(self.r - self.l) + margin) & (k < self.r + self.l - margin)
            with np.errstate(invalid="ignore"):
                elbow_h = self.r * np.sin(limb["vartheta"])
                forearm_h = limb["h"] - elbow_h  # vertical component of the forearm
            ok &= forearm_h < -0.1 * self.l
            ok &= np.sin(limb["beta"]) > 0.05
        return ok


def random_poses(ref: ReferenceIK, rng: np.random.Generator, n: int = 4000) -> np.ndarray:
    """Random poses well inside the workspace of ``ref``'s robot."""
    x = np.column_stack(
        [
            rng.uniform(-0.3, 0.6, n),
            rng.uniform(-0.3, 0.6, n),
            rng.uniform(-0.7, -0.1, n),
            rng.uniform(-2 * math.pi, 2 * math.pi, n),
        ]
    )
    x = x[ref.well_inside(x)]
    assert len(x) >= 200, f"only {len(x)} random poses are well inside the workspace"
    return x


def modified_robot_toml(robot: pmc.Robot, **geometry: float) -> str:
    """The robot's TOML with some geometry values replaced."""
    text = robot.to_toml_str()
    for key, value in geometry.items():
        text, n = re.subn(rf"(?m)^{key} = .*$", f"{key} = {value!r}", text, count=1)
        assert n == 1, key
    return text


def assert_derivative(t: np.ndarray, value: np.ndarray, rate: np.ndarray, rtol: float = 5e-5) -> None:
    """``rate`` is the time derivative of ``value``: its trapezoidal integral gives ``value`` back
    (second-order accurate even where the rate has kinks, as the quintic's acceleration has)."""
    steps = 0.5 * (rate[1:] + rate[:-1]) * np.diff(t)[:, None]
    integral = value[0] + np.vstack([np.zeros((1, value.shape[1])), np.cumsum(steps, axis=0)])
    span = np.abs(value - value.mean(axis=0)).max(axis=0) + np.abs(rate).max(axis=0) * (t[-1] - t[0])
    err = np.abs(integral - value).max(axis=0) / span
    assert err.max() < rtol, err


@pytest.fixture(scope="module")
def ref(robot_params) -> ReferenceIK:
    return ReferenceIK(robot_params)


@pytest.fixture(scope="module")
def cycle() -> pmc.CartesianTrajectory:
    return pmc.adept_cycle(1.0)


# --------------------------------------------------------------------------- inverse kinematics


def test_inverse_kinematics_matches_reference_on_adept_cycle(robot, ref, cycle):
    for f in (1.0, 2.5, 4.0):
        x = pmc.adept_cycle(f, samples=401).x
        np.testing.assert_allclose(robot.inverse_kinematics(x), ref.inverse(x), rtol=1e-12, atol=1e-12)
    psi = robot.inverse_kinematics(cycle.x)
    assert psi.shape == (len(cycle), 4) and psi.dtype == np.float64
    np.testing.assert_allclose(psi, ref.inverse(cycle.x), rtol=1e-12, atol=1e-12)


def test_inverse_kinematics_matches_reference_on_random_poses(robot, ref, rng):
    x = random_poses(ref, rng)
    np.testing.assert_allclose(robot.inverse_kinematics(x), ref.inverse(x), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    "geometry, mode",
    [
        (dict(r=0.3, l=0.5, p=0.04, q=0.08, gear_ratio=30.0), "positive"),
        (dict(r=0.25, l=0.45), "negative"),
    ],
)
def test_inverse_kinematics_of_other_robots(robot, rng, geometry, mode):
    text = modified_robot_toml(robot, **geometry).replace('assembly_mode = "positive"', f'assembly_mode = "{mode}"')
    other = pmc.Robot.from_toml_str(text)
    ref = ReferenceIK(tomllib.loads(text))
    for key, value in geometry.items():
        assert getattr(other, key) == value
    x = random_poses(ref, rng)
    np.testing.assert_allclose(other.inverse_kinematics(x), ref.inverse(x), rtol=1e-12, atol=1e-12)


# --------------------------------------------------------------------------- forward kinematics


def test_forward_inverts_inverse(robot, ref, rng, cycle):
    for x in (cycle.x, random_poses(ref, rng)):
        back = robot.forward_kinematics(robot.inverse_kinematics(x))
        np.testing.assert_allclose(back, x, rtol=0, atol=1e-11)


def test_inverse_inverts_forward(robot, ref, rng):
    psi = robot.inverse_kinematics(random_poses(ref, rng))
    np.testing.assert_allclose(robot.inverse_kinematics(robot.forward_kinematics(psi)), psi, rtol=1e-12, atol=1e-10)


# --------------------------------------------------------------------------- Jacobian


def test_jacobian_matches_central_differences(robot, ref, rng, cycle):
    x = np.vstack([cycle.x[::50], random_poses(ref, rng)[:100]])
    J = robot.jacobian(x)
    assert J.shape == (len(x), 4, 4)
    h = 1e-6
    numeric = np.empty_like(J)
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        numeric[:, :, j] = (ref.inverse(x + e) - ref.inverse(x - e)) / (2 * h)
    scale = np.abs(J).max(axis=(1, 2), keepdims=True)
    assert np.abs(J - numeric).max() / scale.min() < 1e-7
    np.testing.assert_allclose(J, numeric, rtol=1e-6, atol=1e-7 * scale.max())


def test_jacobian_maps_pose_rates_to_motor_speeds(robot, cycle):
    joint = robot.joint_trajectory(cycle)
    J = robot.jacobian(cycle.x)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", J, cycle.xd), joint.psi_d, rtol=1e-10, atol=1e-9)


def test_condition_number(robot, cycle):
    c = robot.condition_number(cycle.x)
    assert c.shape == (len(cycle),)
    np.testing.assert_allclose(c, np.linalg.cond(robot.jacobian(cycle.x)), rtol=1e-9)
    assert np.all(c >= 1.0)
    single = robot.condition_number(cycle.x[0])
    assert isinstance(single, float) and single == c[0]


# --------------------------------------------------------------------------- shapes and inputs


def test_single_row_and_batch_agree(robot, ref, rng):
    x = random_poses(ref, rng)[:20]
    psi = robot.inverse_kinematics(x)
    J = robot.jacobian(x)
    back = robot.forward_kinematics(psi)
    for k in range(len(x)):
        one = robot.inverse_kinematics(x[k])
        assert one.shape == (4,)
        np.testing.assert_array_equal(one, psi[k])
        assert robot.jacobian(x[k]).shape == (4, 4)
        np.testing.assert_array_equal(robot.jacobian(x[k]), J[k])
        np.testing.assert_array_equal(robot.forward_kinematics(psi[k]), back[k])
    # A batch of one stays a batch.
    assert robot.inverse_kinematics(x[:1]).shape == (1, 4)
    assert robot.jacobian(x[:1]).shape == (1, 4, 4)
    assert robot.condition_number(x[:1]).shape == (1,)


def test_array_likes_are_accepted(robot, cycle):
    x = cycle.x[::100]
    expected = robot.inverse_kinematics(x)
    np.testing.assert_array_equal(robot.inverse_kinematics(x.tolist()), expected)
    np.testing.assert_array_equal(robot.inverse_kinematics(tuple(map(tuple, x))), expected)
    np.testing.assert_array_equal(robot.inverse_kinematics(np.asfortranarray(x)), expected)
    np.testing.assert_array_equal(robot.inverse_kinematics(np.repeat(x, 2, axis=0)[::2]), expected)  # strided
    np.testing.assert_allclose(robot.inverse_kinematics(x.astype(np.float32)), expected, rtol=1e-5, atol=1e-5)
    # Integer arrays are converted to float.
    psi_int = np.round(robot.inverse_kinematics(x[0])).astype(np.int64)
    np.testing.assert_array_equal(robot.forward_kinematics(psi_int), robot.forward_kinematics(psi_int.astype(float)))
    # Inputs are not modified and outputs are fresh, writeable arrays.
    x_copy = x.copy()
    out = robot.inverse_kinematics(x)
    np.testing.assert_array_equal(x, x_copy)
    out[0, 0] = 0.0
    assert robot.inverse_kinematics(x)[0, 0] != 0.0


@pytest.mark.parametrize("method", ["inverse_kinematics", "forward_kinematics", "jacobian", "condition_number"])
@pytest.mark.parametrize(
    "bad",
    [np.zeros(3), np.zeros((2, 5)), np.zeros((2, 4, 1)), np.zeros((4, 4, 4)), np.float64(1.0), [[1, 2], [3, 4]]],
    ids=["(3,)", "(2,5)", "(2,4,1)", "(4,4,4)", "scalar", "(2,2)"],
)
def test_wrong_shape_is_value_error_naming_expected_shape(robot, method, bad):
    with pytest.raises(ValueError, match=re.escape("(N, 4) or (4,)")) as info:
        getattr(robot, method)(bad)
    assert "got" in str(info.value)


@pytest.mark.parametrize(
    "bad",
    [
        np.array([1, 2, 3, 4], dtype=complex),
        np.array(["a", "b", "c", "d"]),
        np.array([True, False, True, False]),
        np.array([0.1, None, 0.2, 0.3], dtype=object),
        [[0.1, 0.2, 0.3, 0.4], [0.1, 0.2]],
        "0.1 0.2 0.3 0.4",
        {"x": 1},
    ],
    ids=["complex", "str", "bool", "object", "ragged", "string", "dict"],
)
def test_wrong_dtype_is_value_error(robot, bad):
    with pytest.raises(ValueError, match=re.escape("(N, 4) or (4,)")):
        robot.inverse_kinematics(bad)


@pytest.mark.parametrize("method", ["inverse_kinematics", "forward_kinematics", "jacobian", "condition_number"])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_input_is_value_error(robot, cycle, method, value):
    row = robot.inverse_kinematics(cycle.x[0]) if method == "forward_kinematics" else cycle.x[0].copy()
    row[2] = value
    with pytest.raises(ValueError, match="not finite"):
        getattr(robot, method)(row)
    batch = np.vstack([row, row, row])
    batch[[0, 2]] = robot.inverse_kinematics(cycle.x[0]) if method == "forward_kinematics" else cycle.x[0]
    with pytest.raises(ValueError, match=re.escape("[1]: ")):
        getattr(robot, method)(batch)


def test_unreachable_pose_is_value_error(robot, robot_params, cycle):
    far = np.array([0.3, 2.0, -0.4, 0.0])
    with pytest.raises(ValueError, match=r"limb 1: .*unreachable: k = .* is outside \(0\.2\d*, 0\.7\d*\) m"):
        robot.inverse_kinematics(far)
    batch = np.vstack([cycle.x[:3], far])
    with pytest.raises(ValueError, match=re.escape("x[3]: limb 1")):
        robot.inverse_kinematics(batch)
    with pytest.raises(ValueError, match="unreachable"):
        robot.jacobian(far)
    with pytest.raises(ValueError, match="unreachable"):
        robot.condition_number(far)
    # At the boundary itself (arm and forearm aligned): singular.
    g = robot_params["geometry"]
    edge = np.array([0.4, g["r"] + g["l"] - 1e-13, 0.0, 0.0])
    with pytest.raises(ValueError, match="limb 1: .*(singular|unreachable)"):
        robot.inverse_kinematics(edge)


def test_unassemblable_motor_angles_are_value_error(robot):
    with pytest.raises(ValueError, match="cannot be assembled"):
        robot.forward_kinematics([1000.0, -1000.0, 0.0, 0.0])


# --------------------------------------------------------------------------- robot parameters


def test_default_robot_properties(robot, robot_params):
    g, m = robot_params["geometry"], robot_params["motor"]
    assert (robot.r, robot.l, robot.p, robot.q, robot.gear_ratio) == (g["r"], g["l"], g["p"], g["q"], g["gear_ratio"])
    assert robot.motor_peak_torque == m["peak_torque"]
    assert robot.motor_rated_torque == m["rated_torque"]
    assert robot.motor_max_speed == m["max_speed"]
    assert robot.motor_peak_torque >= robot.motor_rated_torque > 0
    assert isinstance(robot.name, str) and robot.name
    with pytest.raises(AttributeError):
        robot.r = 1.0


def test_default_robot_is_the_shipped_file(robot, repo_root):
    shipped = pmc.Robot.from_toml(repo_root / "robots" / "pmc.toml")
    assert shipped.to_toml_str() == robot.to_toml_str()


def test_toml_round_trip_through_files(robot, tmp_path, cycle):
    path = tmp_path / "robot.toml"
    robot.to_toml(path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["robot.toml"]  # no temporary left behind
    back = pmc.Robot.from_toml(path)
    assert back.to_toml_str() == robot.to_toml_str()
    assert tomllib.loads(path.read_text()) == tomllib.loads(robot.to_toml_str())
    np.testing.assert_array_equal(back.inverse_kinematics(cycle.x), robot.inverse_kinematics(cycle.x))
    # str paths work too, and a modified robot keeps its values.
    other = pmc.Robot.from_toml_str(modified_robot_toml(robot, r=0.3, l=0.5, gear_ratio=30.0))
    other.to_toml(str(path))
    again = pmc.Robot.from_toml(str(path))
    assert (again.r, again.l, again.gear_ratio) == (0.3, 0.5, 30.0)
    assert again.to_toml_str() == other.to_toml_str()
    assert not np.allclose(again.inverse_kinematics(cycle.x), robot.inverse_kinematics(cycle.x))


def test_toml_errors_are_value_errors(robot, tmp_path):
    missing = tmp_path / "missing.toml"
    with pytest.raises(ValueError, match=re.escape(str(missing))):
        pmc.Robot.from_toml(missing)
    with pytest.raises(ValueError, match="robot parameters"):
        pmc.Robot.from_toml_str("this is [ not toml")
    with pytest.raises(ValueError, match=r"geometry\.r = -0\.25 must be positive"):
        pmc.Robot.from_toml_str(modified_robot_toml(robot, r=-0.25))
    with pytest.raises(ValueError, match="nonsense"):
        pmc.Robot.from_toml_str(robot.to_toml_str().replace("[geometry]\n", "[geometry]\nnonsense = 1\n"))
    bad_file = tmp_path / "bad.toml"
    bad_file.write_text(robot.to_toml_str().replace("gear_ratio = 24.0", 'gear_ratio = "24"'))
    with pytest.raises(ValueError, match="bad.toml"):
        pmc.Robot.from_toml(bad_file)
    # Writing into a missing directory fails cleanly and leaves nothing behind.
    with pytest.raises(ValueError, match="no_such_dir"):
        robot.to_toml(tmp_path / "no_such_dir" / "robot.toml")
    assert not (tmp_path / "no_such_dir").exists()


# --------------------------------------------------------------------------- the Adept cycle


@pytest.mark.parametrize("frequency", [1.0, 3.0])
def test_adept_cycle_geometry(frequency):
    n = 1001
    c = pmc.adept_cycle(frequency, samples=n)
    T = 1.0 / frequency
    t, x, xd, xdd = c.t, c.x, c.xd, c.xdd
    assert t.shape == (n,) and x.shape == xd.shape == xdd.shape == (n, 4) and len(c) == n
    # Time: 0 to T inclusive, evenly spaced.
    assert t[0] == 0.0 and t[-1] == T and c.duration == T
    np.testing.assert_allclose(np.diff(t), T / (n - 1), rtol=1e-9)
    mid = (n - 1) // 2
    assert t[mid] == pytest.approx(T / 2, abs=1e-15)
    pick, place = x[0], x[mid]
    # 25 mm up and down, the pick and place at the same (lowest) height.
    assert x[:, 2].max() - x[:, 2].min() == pytest.approx(0.025, abs=1e-12)
    assert pick[2] == pytest.approx(x[:, 2].min(), abs=1e-12)
    assert place[2] == pytest.approx(pick[2], abs=1e-12)
    # 300 mm horizontal move along a straight line.
    assert math.hypot(*(place[:2] - pick[:2])) == pytest.approx(0.300, abs=1e-12)
    d = (place[:2] - pick[:2]) / 0.300
    offsets = x[:, :2] - pick[:2]
    np.testing.assert_allclose(offsets[:, 0] * d[1] - offsets[:, 1] * d[0], 0.0, atol=1e-12)
    along = offsets @ d
    assert along.min() > -1e-12 and along.max() < 0.300 + 1e-12
    # 180 degrees clockwise seen from above (negative about +Z).
    assert place[3] - pick[3] == pytest.approx(-math.pi, abs=1e-12)
    # At rest at pick and place.
    for k in (0, mid, n - 1):
        np.testing.assert_allclose(xd[k], 0.0, atol=1e-12)
        np.testing.assert_allclose(xdd[k], 0.0, atol=1e-9)
    # Periodic, and the way back is the way out reversed in time.
    np.testing.assert_allclose(x[-1], x[0], atol=1e-12)
    np.testing.assert_allclose(x[::-1], x, atol=1e-12)
    np.testing.assert_allclose(xd[::-1], -xd, atol=1e-9)
    # The derivatives are those of the positions.
    assert_derivative(t, x, xd)
    assert_derivative(t, xd, xdd)


def test_adept_cycle_scales_with_frequency():
    one, two = pmc.adept_cycle(1.0, samples=201), pmc.adept_cycle(2.0, samples=201)
    np.testing.assert_allclose(two.t, one.t / 2, rtol=1e-15)
    np.testing.assert_allclose(two.x, one.x, atol=1e-12)
    np.testing.assert_allclose(two.xd, 2 * one.xd, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(two.xdd, 4 * one.xdd, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize(
    "args, message",
    [((0.0,), "frequency"), ((-1.0,), "frequency"), ((math.nan,), "frequency"), ((1.0, 1), "samples = 1 must be in 2"), ((1.0, -5), "samples = -5 must be in 2")],
)
def test_adept_cycle_errors(args, message):
    with pytest.raises(ValueError, match=message):
        pmc.adept_cycle(*args)


def test_trajectory_arrays_are_read_only(cycle):
    for name in ("t", "x", "xd", "xdd"):
        arr = getattr(cycle, name)
        assert arr.dtype == np.float64 and not arr.flags.writeable
        with pytest.raises(ValueError):
            arr[0] = 1.0


# --------------------------------------------------------------------------- trajectories


def test_cartesian_trajectory_from_positions_uses_a_spline(cycle):
    spline = pmc.CartesianTrajectory(cycle.t, cycle.x)  # closed path: periodic spline
    np.testing.assert_array_equal(spline.t, cycle.t)
    np.testing.assert_array_equal(spline.x, cycle.x)
    for mine, exact, tol in ((spline.xd, cycle.xd, 1e-5), (spline.xdd, cycle.xdd, 2e-3)):
        err = np.abs(mine - exact).max(axis=0) / np.abs(exact).max(axis=0)
        assert err.max() < tol, err
    # An open move (half a cycle) starts and ends at rest.
    half = pmc.CartesianTrajectory(cycle.t[:501], cycle.x[:501])
    np.testing.assert_allclose(half.xd[[0, -1]], 0.0, atol=1e-12)


def test_cartesian_trajectory_with_derivatives_keeps_them(cycle):
    copy = pmc.CartesianTrajectory(cycle.t, cycle.x, cycle.xd, cycle.xdd)
    for name in ("t", "x", "xd", "xdd"):
        np.testing.assert_array_equal(getattr(copy, name), getattr(cycle, name))
    as_lists = pmc.CartesianTrajectory(cycle.t.tolist(), cycle.x.tolist(), xd=cycle.xd.tolist(), xdd=cycle.xdd.tolist())
    np.testing.assert_array_equal(as_lists.xdd, cycle.xdd)


def test_cartesian_trajectory_errors(cycle):
    t, x = cycle.t, cycle.x
    with pytest.raises(ValueError, match=re.escape("x: expected shape (N, 4), got (1001, 3)")):
        pmc.CartesianTrajectory(t, x[:, :3])
    with pytest.raises(ValueError, match=re.escape("x: expected shape (N, 4), got (4,)")):
        pmc.CartesianTrajectory(t[:1], x[0])
    with pytest.raises(ValueError, match=re.escape("t: expected shape (N,)")):
        pmc.CartesianTrajectory(x, x)
    with pytest.raises(ValueError, match="x has 1000 samples but t has 1001"):
        pmc.CartesianTrajectory(t, x[:-1])
    with pytest.raises(ValueError, match="both xd and xdd"):
        pmc.CartesianTrajectory(t, x, xd=cycle.xd)
    with pytest.raises(ValueError, match="xdd: expected shape"):
        pmc.CartesianTrajectory(t, x, cycle.xd, cycle.xdd[:, :2])
    with pytest.raises(ValueError, match="not strictly increasing at sample 2"):
        pmc.CartesianTrajectory([0.0, 0.1, 0.1], x[:3])
    with pytest.raises(ValueError, match="at least 2 samples"):
        pmc.CartesianTrajectory(t[:1], x[:1])
    bad = x.copy()
    bad[7, 1] = math.nan
    with pytest.raises(ValueError, match="not finite"):
        pmc.CartesianTrajectory(t, bad)
    with pytest.raises(ValueError, match="xd at sample 7 is not finite"):
        pmc.CartesianTrajectory(t, x, bad, cycle.xdd)


def test_csv_round_trip(cycle, tmp_path):
    path = tmp_path / "cycle.csv"
    cycle.to_csv(path)
    back = pmc.CartesianTrajectory.from_csv(path)
    for name in ("t", "x", "xd", "xdd"):
        np.testing.assert_array_equal(getattr(back, name), getattr(cycle, name))
    # A positions-only CSV gives the same spline as the constructor.
    positions = tmp_path / "positions.csv"
    rows = np.column_stack([cycle.t, cycle.x])
    np.savetxt(positions, rows, delimiter=",", header="t,x,y,z,phi", comments="", fmt="%.17g")
    from_file = pmc.CartesianTrajectory.from_csv(str(positions))
    direct = pmc.CartesianTrajectory(cycle.t, cycle.x)
    np.testing.assert_array_equal(from_file.xd, direct.xd)
    np.testing.assert_array_equal(from_file.xdd, direct.xdd)


def test_csv_errors(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x,y,z,phi\n0,0,0,0,0\n0.1,0,0,oops,0\n")
    with pytest.raises(ValueError, match=r"bad\.csv: line 3: .*oops"):
        pmc.CartesianTrajectory.from_csv(bad)
    with pytest.raises(ValueError, match="missing.csv"):
        pmc.CartesianTrajectory.from_csv(tmp_path / "missing.csv")


def test_joint_trajectory(robot, ref, cycle):
    joint = robot.joint_trajectory(cycle)
    assert isinstance(joint, pmc.JointTrajectory) and len(joint) == len(cycle)
    np.testing.assert_array_equal(joint.t, cycle.t)
    np.testing.assert_array_equal(joint.psi, robot.inverse_kinematics(cycle.x))
    np.testing.assert_allclose(joint.psi, ref.inverse(cycle.x), rtol=1e-12, atol=1e-12)
    # Periodic, and the derivatives are those of the angles.
    np.testing.assert_allclose(joint.psi[-1], joint.psi[0], atol=1e-10)
    assert_derivative(joint.t, joint.psi, joint.psi_d)
    assert_derivative(joint.t, joint.psi_d, joint.psi_dd)
    for name in ("t", "psi", "psi_d", "psi_dd"):
        assert not getattr(joint, name).flags.writeable
    rebuilt = pmc.JointTrajectory(joint.t, joint.psi, joint.psi_d, joint.psi_dd)
    np.testing.assert_array_equal(rebuilt.psi_dd, joint.psi_dd)


def test_joint_trajectory_of_unreachable_motion_names_the_sample(robot, cycle):
    x = cycle.x.copy()
    x[10:, 1] += 1.0
    moved = pmc.CartesianTrajectory(cycle.t, x, cycle.xd, cycle.xdd)
    with pytest.raises(ValueError, match=r"trajectory sample 10 \(t = 0\.01 s\): limb 1: .*unreachable"):
        robot.joint_trajectory(moved)
    with pytest.raises(TypeError):
        robot.joint_trajectory(cycle.x)


def test_package_surface():
    assert pmc.__version__
    for name in ("Robot", "CartesianTrajectory", "JointTrajectory", "adept_cycle"):
        obj = getattr(pmc, name)
        assert obj.__doc__ and len(obj.__doc__) > 80, name
    for method in ("inverse_kinematics", "forward_kinematics", "jacobian", "condition_number", "joint_trajectory"):
        doc = getattr(pmc.Robot, method).__doc__
        assert "Parameters" in doc and "Returns" in doc and "Raises" in doc, method
    stub = Path(pmc.__file__).with_name("_pmc.pyi")
    assert stub.exists() and Path(pmc.__file__).with_name("py.typed").exists()
