"""The robot's body frames (``Robot.body_frames``) and the animation of a cycle (``pmc.animate``)."""

import numpy as np
import pytest

import pmc
from pmc import animate as anim

matplotlib = pytest.importorskip("matplotlib")
PIL = pytest.importorskip("PIL.Image")


@pytest.fixture(scope="module")
def robot():
    return pmc.Robot()


@pytest.fixture(scope="module")
def cycle():
    return pmc.adept_cycle(1.0, samples=201)


def test_body_frames_follow_the_kinematics(robot, cycle):
    """Links have the robot's lengths at every pose, the screws turn by their motor angle, and
    the peppermill frame carries the gripper pose (position and phi)."""
    frames = robot.body_frames(cycle.x)
    assert frames.shape == (len(cycle), len(pmc.FRAME_NAMES), 4, 4)
    idx = {n: k for k, n in enumerate(pmc.FRAME_NAMES)}
    psi = robot.inverse_kinematics(cycle.x)
    for k in range(0, len(cycle), 20):
        f = frames[k]
        for i in (1, 2):
            arm, fore, collar = (f[idx[f"{b}_{i}"]] for b in ("arm", "forearm", "collar"))
            # The forearm starts at the arm's end, along the arm frame's second axis.
            np.testing.assert_allclose(fore[:3, 3], arm[:3, 3] + robot.r * arm[:3, 1], atol=1e-9)
            np.testing.assert_allclose(np.linalg.norm(collar[:3, 3] - fore[:3, 3]), robot.l, atol=1e-9)
        for j, m in enumerate(["1L", "1R", "2L", "2R"]):
            rot = f[idx[f"screw_{m}"]][:3, :3]
            np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-12)
            # Rotation about the drive axis by psi: the angle of the rotation is |psi| mod 2 pi.
            angle = np.arccos(np.clip(0.5 * (np.trace(rot) - 1.0), -1.0, 1.0))
            wrapped = np.abs((psi[k, j] + np.pi) % (2 * np.pi) - np.pi)
            assert angle == pytest.approx(wrapped, abs=1e-7)
        pm = f[idx["peppermill"]]
        assert np.arctan2(pm[1, 0], pm[0, 0]) == pytest.approx((cycle.x[k, 3] + np.pi) % (2 * np.pi) - np.pi, abs=1e-9)
    single = robot.body_frames(cycle.x[0])
    np.testing.assert_array_equal(single, frames[0])


def test_body_frames_reject_bad_poses(robot):
    with pytest.raises(pmc.PmcError):
        robot.body_frames([10.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="x"):
        robot.body_frames(np.zeros((3, 5)))


def test_frame_samples_are_the_nearest():
    t = np.linspace(0.0, 1.0, 11)
    np.testing.assert_array_equal(anim.frame_samples(t, 3), [0, 3, 7])
    np.testing.assert_array_equal(anim.frame_samples(t, 2, cycles=2), [0, 5, 0, 5])


def test_torque_colours():
    c = anim.torque_colors([0.0, 0.5, 1.0, 1.5])
    np.testing.assert_allclose(c, [[0, 1, 0], [0.5, 0.5, 0], [1, 0, 0], [1, 0, 1]])


def test_animation_is_written_whole(robot, cycle, tmp_path):
    """A GIF with one frame per requested instant, frames that differ (the robot moves), the
    torque ratios of the drawn samples no higher than over the whole trajectory."""
    out = tmp_path / "cycle.gif"
    result = anim.animate(robot, cycle, out, frames_per_cycle=8, fps=10, dpi=40)
    assert result["frames"] == 8
    with PIL.open(out) as gif:
        assert gif.n_frames == 8
        first = np.asarray(gif.convert("RGB")).copy()
        gif.seek(4)
        middle = np.asarray(gif.convert("RGB"))
    assert np.abs(first.astype(int) - middle.astype(int)).sum() > 0
    assert all(d <= w + 1e-12 for d, w in zip(result["peak_torque_ratio_drawn"], result["peak_torque_ratio"]))
    tau = robot.inverse_dynamics(*(getattr(robot.joint_trajectory(cycle), k) for k in ("psi", "psi_d", "psi_dd")))
    np.testing.assert_allclose(result["peak_torque_ratio"], np.abs(tau).max(axis=0) / robot.motor_peak_torque)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cycle.gif"]


def test_animation_of_a_schedule_draws_it_as_run(robot, cycle, tmp_path):
    s = robot.schedule(cycle, method="auto")
    result = anim.animate(robot, s, tmp_path / "auto.gif", frames_per_cycle=3, dpi=30)
    assert result["frames"] == 3


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"frames_per_cycle": 0}, "frames_per_cycle"),
        ({"cycles": 1.5}, "cycles"),
        ({"fps": float("nan")}, "fps"),
        ({"path_suffix": ".png"}, "gif or .mp4"),
    ],
)
def test_animation_bad_settings(robot, cycle, tmp_path, kwargs, match):
    path = tmp_path / ("out" + kwargs.pop("path_suffix", ".gif"))
    with pytest.raises(pmc.InvalidSettingError, match=match):
        anim.animate(robot, cycle, path, **kwargs)
    assert not any(tmp_path.iterdir())


def test_cli(tmp_path, capsys):
    out = tmp_path / "a.gif"
    assert anim.main(["--out", str(out), "--frames", "3", "--frequency", "2"]) == 0
    assert out.exists()
    assert anim.main(["--out", str(tmp_path / "a.txt")]) == 1
    assert "gif or .mp4" in capsys.readouterr().err
