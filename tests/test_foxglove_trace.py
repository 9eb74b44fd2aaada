"""The traces as Foxglove reads them: every channel protobuf, Foxglove's well-known
schemas and pmc's flat channels of numbers (``pmc.*``).

Checked with independent readers, the ``mcap`` package with ``mcap-protobuf-support``:

- every message of every example's trace decodes with its schema (Foxglove's own
  FileDescriptorSet, the one ``foxglove-schemas-protobuf`` builds; for ``pmc.*``, the set in the
  file, ``google/protobuf/timestamp.proto`` and the flat message of ``double`` fields) with no
  field the schema does not know, and carries a ``timestamp`` equal to its log time;
- the frame transforms of ``/tf``, composed from ``world`` to ``gripper``, reproduce pmc's forward
  kinematics of ``/motors/angle`` to 1e-9 at every sample, and those of ``/sim/tf`` (``sim/``
  frames) the forward kinematics of the simulated angles of ``/sim/state``; between the samples
  of ``/tf`` (200 a second), its frames interpolated as Foxglove's 3D panel does (translation
  linearly, rotation by slerp) put the gripper within 1 mm of ``/reference/gripper_pose``;
- ``/scene`` has one entity per body and its geometry follows the robot's parameters (a longer
  forearm ``l`` gives a longer forearm); every nut lies on its screws as drawn;
- in a simulation trace the reference and simulated channels cover the same span;
- zstd-, lz4- and un-compressed traces read back equal.
"""

from __future__ import annotations

import importlib.util
import json
import math
import subprocess
import tomllib
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

import pmc
from trace_decode import decoder as channel_decoder
from trace_decode import to_dict, unknown_fields

BODIES = ["screw_1L", "screw_1R", "screw_2L", "screw_2R", "nut_1", "nut_2", "arm_1", "arm_2",
          "forearm_1", "forearm_2", "peppermill"]
CHAIN = ["base", "nut_1", "arm_1", "forearm_1", "collar_1", "peppermill", "gripper"]
FOXGLOVE = {"/tf": "foxglove.FrameTransforms", "/scene": "foxglove.SceneUpdate",
            "/reference/gripper_pose": "foxglove.PoseInFrame", "/log": "foxglove.Log"}


def run_scenario(run_pmc, scenario: Path, out: Path, cwd: Path) -> subprocess.CompletedProcess:
    proc = run_pmc("run", scenario, "--out", out, cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    return proc


def read(path: Path) -> dict:
    """Schemas, channels, messages ``(log_time, data)`` per topic, metadata and summary."""
    messages: dict[str, list] = defaultdict(list)
    channels, schemas = {}, {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for channel in summary.channels.values():
            channels[channel.topic] = channel
            schemas[channel.topic] = summary.schemas[channel.schema_id]
        for _, channel, message in reader.iter_messages(log_time_order=True):
            messages[channel.topic].append((message.log_time, bytes(message.data)))
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return dict(channels=channels, schemas=schemas, messages=messages, metadata=metadata, summary=summary)


@pytest.fixture(scope="module")
def traces(run_pmc, repo_root, tmp_path_factory) -> dict[str, dict]:
    """Every example's trace, by example name."""
    out = {}
    for scenario in sorted((repo_root / "examples").glob("*.toml")):
        d = tmp_path_factory.mktemp(f"fox_{scenario.stem}")
        run_scenario(run_pmc, scenario.relative_to(repo_root), d, repo_root)
        files = list(d.glob("*.mcap"))
        assert len(files) == 1, files
        out[scenario.stem] = read(files[0])
    return out


@pytest.fixture(scope="module")
def dense_traces(run_pmc, repo_root, tmp_path_factory) -> dict[str, dict]:
    """The traces of ``cycle.toml`` and ``simulate.toml`` with ``[output] rate = 1000`` (the
    numeric channels and the gripper poses at 1000 a second, ``/tf`` still at most 200)."""
    out = {}
    for name in ["cycle", "simulate"]:
        d = tmp_path_factory.mktemp(f"dense_{name}")
        text = (repo_root / "examples" / f"{name}.toml").read_text()
        assert "\n[output]\n" in text, name
        scenario = d / f"{name}.toml"
        scenario.write_text(text.replace("\n[output]\n", "\n[output]\nrate = 1000.0\n", 1))
        run_scenario(run_pmc, scenario, d, repo_root)
        files = list(d.glob("*.mcap"))
        assert len(files) == 1, files
        out[name] = read(files[0])
    return out


def decoder(trace: dict, topic: str):
    """mcap-protobuf-support's decoder of a channel, from the schema in the file."""
    return channel_decoder(trace["channels"][topic], trace["schemas"][topic])


def decoded(trace: dict, topic: str) -> list[tuple[int, dict]]:
    cache = trace.setdefault("decoded", {})
    if topic not in cache:
        decode = decoder(trace, topic)
        cache[topic] = [(t, to_dict(decode(data))) for t, data in trace["messages"][topic]]
    return cache[topic]


def ns(stamp: dict) -> int:
    return stamp["sec"] * 1_000_000_000 + stamp["nsec"]


# --------------------------------------------------------------------------- schemas


def generator():
    """``crates/pmc-cli/src/foxglove_descriptors/generate.py``, imported."""
    path = Path(__file__).resolve().parent.parent / "crates/pmc-cli/src/foxglove_descriptors/generate.py"
    spec = importlib.util.spec_from_file_location("generate_descriptors", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module, path.parent


def test_the_descriptors_are_foxglove_s():
    """The checked-in FileDescriptorSets are those of ``foxglove-schemas-protobuf``, as
    ``mcap_protobuf.schema.build_file_descriptor_set`` builds them."""
    module, here = generator()
    sets = module.descriptor_sets()
    assert sorted(sets) == sorted(f"{n}.bin" for n in set(FOXGLOVE.values()))
    for file, data in sets.items():
        assert (here / file).read_bytes() == data, file


def test_every_message_decodes_with_its_schema(traces):
    module, here = generator()
    for name, trace in traces.items():
        assert set(FOXGLOVE) <= set(trace["channels"]), (name, sorted(trace["channels"]))
        for topic, schema_name in FOXGLOVE.items():
            assert trace["schemas"][topic].name == schema_name, (name, topic)
        for topic, msgs in trace["messages"].items():
            channel, schema = trace["channels"][topic], trace["schemas"][topic]
            assert channel.message_encoding == schema.encoding == "protobuf", (name, topic)
            if schema.name.startswith("foxglove."):
                # Foxglove's schema, as foxglove-schemas-protobuf builds it.
                assert schema.data == (here / f"{schema.name}.bin").read_bytes(), (name, topic)
            else:
                assert schema.name.startswith("pmc."), (name, topic)
            decode = decoder(trace, topic)
            for k, (_, data) in enumerate(msgs):
                m = decode(data)
                assert m.DESCRIPTOR.full_name == schema.name
                assert not unknown_fields(m), f"{name} {topic}[{k}]: {unknown_fields(m)}"
                # Nothing but what the fields say: it serializes back to as many bytes.
                assert len(m.SerializeToString()) == len(data), f"{name} {topic}[{k}]"


def test_every_message_has_a_timestamp_equal_to_its_log_time(traces):
    for name, trace in traces.items():
        for topic in trace["messages"]:
            schema_name = trace["schemas"][topic].name
            for log_time, m in decoded(trace, topic):
                if schema_name == "foxglove.FrameTransforms":
                    stamps = [tr["timestamp"] for tr in m["transforms"]]
                elif schema_name == "foxglove.SceneUpdate":
                    stamps = [e["timestamp"] for e in m["entities"]]
                else:
                    stamps = [m["timestamp"]]
                assert stamps and all(ns(s) == log_time for s in stamps), (name, topic, log_time)
                if "t" in m:
                    assert abs(m["t"] * 1e9 - log_time) <= 1.0, (name, topic)


# --------------------------------------------------------------------------- frames


def quat_matrix(q: dict) -> np.ndarray:
    x, y, z, w = q["x"], q["y"], q["z"], q["w"]
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def compose(transforms: list[dict], chain: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """World pose (rotation, origin) of the last frame of ``chain``, each a child of the previous."""
    by_child = {tr["child_frame_id"]: tr for tr in transforms}
    rot, origin, parent = np.eye(3), np.zeros(3), "world"
    for frame in chain:
        tr = by_child[frame]
        assert tr["parent_frame_id"] == parent, (frame, tr["parent_frame_id"], parent)
        t = tr["translation"]
        origin = origin + rot @ np.array([t["x"], t["y"], t["z"]])
        rot = rot @ quat_matrix(tr["rotation"])
        parent = frame
    return rot, origin


def wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


@pytest.mark.parametrize("example", ["cycle", "simulate"])
def test_frames_compose_to_forward_kinematics(traces, example):
    trace = traces[example]
    robot = pmc.Robot.from_toml_str(trace["metadata"]["pmc"]["robot"])
    angles = {t: m for t, m in decoded(trace, "/motors/angle")}
    tf = decoded(trace, "/tf")
    assert len(tf) > 100 and all(t in angles for t, _ in tf)
    parents = {tr["child_frame_id"]: tr["parent_frame_id"] for tr in tf[0][1]["transforms"]}
    assert set(parents) >= set(BODIES) | {"base", "collar_1", "collar_2", "gripper"}
    worst = 0.0
    for t, m in tf:
        a = angles[t]
        x = robot.forward_kinematics([a["psi_1L"], a["psi_1R"], a["psi_2L"], a["psi_2R"]])
        rot, origin = compose(m["transforms"], CHAIN)
        phi = math.atan2(rot[1, 0], rot[0, 0])
        worst = max(worst, float(np.max(np.abs(origin - x[:3]))), abs(wrap(phi - x[3])),
                    abs(rot[2, 2] - 1.0), float(np.max(np.abs(rot[:2, 2]))))
    assert worst <= 1e-9, worst


def test_sim_frames_compose_to_forward_kinematics_of_the_simulated_angles(traces):
    """``/sim/tf`` draws the simulated robot: its ``sim/`` frames, composed from ``world`` to
    ``sim/gripper``, are the forward kinematics of ``/sim/state``'s motor angles to 1e-9."""
    trace = traces["simulate"]
    robot = pmc.Robot.from_toml_str(trace["metadata"]["pmc"]["robot"])
    state = dict(decoded(trace, "/sim/state"))
    tf = decoded(trace, "/sim/tf")
    # At most 200 a second, on instants of /sim/state (at the default rate, 200 a second: all).
    assert 100 < len(tf) <= len(state) and all(t in state for t, _ in tf)
    names = {tr["child_frame_id"] for tr in tf[0][1]["transforms"]}
    assert names == {"sim/" + f for f in BODIES} | {"sim/base", "sim/collar_1", "sim/collar_2", "sim/gripper"}
    worst, apart = 0.0, 0.0
    reference = {t: m for t, m in decoded(trace, "/reference/pose")}
    for t, m in tf:
        s = state[t]
        x = robot.forward_kinematics([s["psi_1L"], s["psi_1R"], s["psi_2L"], s["psi_2R"]])
        rot, origin = compose(m["transforms"], ["sim/" + f for f in CHAIN])
        phi = math.atan2(rot[1, 0], rot[0, 0])
        worst = max(worst, float(np.max(np.abs(origin - x[:3]))), abs(wrap(phi - x[3])))
        if t in reference:
            r = reference[t]
            apart = max(apart, float(np.max(np.abs(x[:3] - [r["x"], r["y"], r["z"]]))))
    assert worst <= 1e-9, worst
    # The simulated robot is its own: it tracks the reference, but not exactly.
    assert 0.0 < apart < 1e-2, apart
    scene = decoded(trace, "/sim/scene")
    first = {e["id"]: e for e in scene[0][1]["entities"]}
    assert {"sim/" + b for b in BODIES} <= set(first)
    assert all(e["frame_id"].startswith("sim/") for e in first.values())


def slerp(a: dict, b: dict, f: float) -> dict:
    """Spherical interpolation of unit quaternions ``a`` to ``b`` at fraction ``f``."""
    qa, qb = (np.array([q["x"], q["y"], q["z"], q["w"]]) for q in (a, b))
    if qa @ qb < 0:
        qb = -qb
    angle = math.acos(min(1.0, float(qa @ qb)))
    if angle < 1e-12:
        q = qa
    else:
        q = (math.sin((1 - f) * angle) * qa + math.sin(f * angle) * qb) / math.sin(angle)
    return dict(zip("xyzw", q / np.linalg.norm(q)))


def interpolated(lower: list[dict], upper: list[dict], f: float) -> list[dict]:
    """Every transform between two ``/tf`` messages at fraction ``f``, as Foxglove's 3D panel
    interpolates a frame's history (``CoordinateFrame.Interpolate``: translation linearly,
    rotation by slerp)."""
    by_child = {tr["child_frame_id"]: tr for tr in upper}
    out = []
    for a in lower:
        b = by_child[a["child_frame_id"]]
        t = {k: (1 - f) * a["translation"][k] + f * b["translation"][k] for k in "xyz"}
        out.append({**a, "translation": t, "rotation": slerp(a["rotation"], b["rotation"], f)})
    return out


@pytest.mark.parametrize("example", ["cycle", "simulate"])
def test_frames_interpolate_to_the_gripper_pose_between_samples(dense_traces, example):
    """``/tf`` goes out at most 200 times a second; with ``[output] rate = 1000`` the gripper
    pose goes out 5 times as often (at the default rate, 200, on the instants of ``/tf``
    alone). Between two ``/tf`` messages, the frames interpolated as Foxglove draws them put
    the gripper within 1 mm of the reference pose (the cost of drawing from fewer frames: about
    a pixel of a 0.6 m robot drawn 600 pixels wide)."""
    trace = dense_traces[example]
    tf = decoded(trace, "/tf")
    poses = decoded(trace, "/reference/gripper_pose")
    assert len(poses) > len(tf) > 100
    times = [t for t, _ in tf]
    worst, between = 0.0, 0
    for t, pose in poses:
        j = int(np.searchsorted(times, t, side="right")) - 1
        if j < 0 or j + 1 >= len(tf):
            continue
        f = (t - times[j]) / (times[j + 1] - times[j])
        between += 0.0 < f < 1.0
        frames = interpolated(tf[j][1]["transforms"], tf[j + 1][1]["transforms"], f)
        _, origin = compose(frames, CHAIN)
        p = pose["pose"]["position"]
        worst = max(worst, float(np.linalg.norm(origin - np.array([p["x"], p["y"], p["z"]]))))
    assert between > len(tf), between
    assert worst < 1e-3, worst


@pytest.mark.parametrize("example", ["cycle", "simulate"])
def test_the_default_rate_keeps_the_peaks_the_summary_reports(traces, pmc_json, repo_root, example):
    """At the default ``[output] rate`` (200 a second: 50 points over the 4 Hz cycle of
    ``cycle.toml``, 80 over the 2.5 Hz one of ``simulate.toml``), the plotted peaks of the trace
    are close to the figures of the summary, which are of every sample, and never above them:
    the reference torque (``/motors/torque``) within 0.5 %; the applied torque (``/sim/torque``)
    within 2.5 % and the tracking error (``/sim/tracking``) within 10 %, whose sharpest features
    under ``smooth`` fall between the plotted instants (measured: 1.9 % and 7.5 % at most)."""
    trace = traces[example]
    summary = pmc_json("run", f"examples/{example}.toml", "--no-trace", cwd=repo_root)
    motors = ["1L", "1R", "2L", "2R"]
    plotted = {
        topic: [max(abs(m[field]) for _, m in decoded(trace, topic)) for field in fields]
        for topic, fields in [
            ("/motors/torque", [f"tau_{m}" for m in motors]),
            ("/sim/torque", [f"tau_{m}" for m in motors]),
            ("/sim/tracking", ["position_error_mm"]),
        ]
    }
    full = {
        "/motors/torque": summary["dynamics"]["peak_torque_nm"],
        "/sim/torque": summary["simulation"]["max_torque_nm"],
        "/sim/tracking": [summary["simulation"]["tracking_error"]["position_max_mm"]],
    }
    for topic, tolerance in [("/motors/torque", 0.005), ("/sim/torque", 0.025), ("/sim/tracking", 0.10)]:
        for got, want in zip(plotted[topic], full[topic], strict=True):
            print(f"{example} {topic}: plotted {got:.6g}, summary {want:.6g} ({100 * (1 - got / want):.2f} % below)")
            assert want * (1 - tolerance) <= got <= want * (1 + 1e-9), (topic, got, want)


def test_poses_in_frame_are_the_reference_and_the_simulated_gripper(traces):
    trace = traces["simulate"]
    ref = dict(decoded(trace, "/reference/pose"))
    poses = decoded(trace, "/reference/gripper_pose")
    # At every sample of the reference; /tf (at most 200 a second) on instants of it (at the
    # default rate, 200 a second: all of them).
    assert [t for t, _ in poses] == list(ref)
    assert {t for t, _ in decoded(trace, "/tf")} <= set(ref)
    for t, p in poses:
        r = ref[t]
        pos, q = p["pose"]["position"], p["pose"]["orientation"]
        assert p["frame_id"] == "world"
        assert max(abs(pos["x"] - r["x"]), abs(pos["y"] - r["y"]), abs(pos["z"] - r["z"])) <= 1e-12
        assert abs(wrap(2 * math.atan2(q["z"], q["w"]) - r["phi"])) <= 1e-12
    robot = pmc.Robot.from_toml_str(trace["metadata"]["pmc"]["robot"])
    state = dict(decoded(trace, "/sim/state"))
    sim = decoded(trace, "/sim/gripper_pose")
    assert len(sim) == len(state)
    for t, p in sim[:: max(1, len(sim) // 200)]:
        s = state[t]
        x = robot.forward_kinematics([s["psi_1L"], s["psi_1R"], s["psi_2L"], s["psi_2R"]])
        pos, q = p["pose"]["position"], p["pose"]["orientation"]
        assert np.allclose([pos["x"], pos["y"], pos["z"]], x[:3], atol=1e-9)
        assert abs(wrap(2 * math.atan2(q["z"], q["w"]) - x[3])) <= 1e-9


# --------------------------------------------------------------------------- the scene


def entities(trace: dict) -> dict[str, dict]:
    first = decoded(trace, "/scene")[0][1]["entities"]
    ids = [e["id"] for e in first]
    assert len(ids) == len(set(ids)), ids
    return {e["id"]: e for e in first}


def test_scene_has_one_entity_per_body(traces):
    for name, trace in traces.items():
        scene = entities(trace)
        assert set(BODIES) <= set(scene), (name, sorted(scene))
        for body in BODIES:
            assert scene[body]["frame_id"] == body and scene[body]["frame_locked"], (name, body)
        assert {"gripper", "collar_1", "collar_2", "path", "workspace"} <= set(scene)
        # Every later update recolours the four screws only.
        for _, m in decoded(trace, "/scene")[1:50]:
            assert sorted(e["id"] for e in m["entities"]) == sorted(BODIES[:4])


def test_screws_are_coloured_by_torque_against_the_peak(traces):
    trace = traces["cycle"]
    robot = pmc.Robot.from_toml_str(trace["metadata"]["pmc"]["robot"])
    torques = dict(decoded(trace, "/motors/torque"))
    for t, m in decoded(trace, "/scene")[::37]:
        for e in m["entities"]:
            if e["id"] not in BODIES[:4]:
                continue
            ratio = abs(torques[t]["tau_" + e["id"][6:]]) / robot.motor_peak_torque
            c = e["cylinders"][0]["color"]
            assert math.isclose(c["r"], min(1.0, 2 * ratio), abs_tol=1e-12), (t, e["id"])
            assert math.isclose(c["g"], min(1.0, 2 * (1 - ratio)), abs_tol=1e-12), (t, e["id"])


def test_scene_geometry_follows_the_parameters(run_pmc, repo_root, traces, tmp_path):
    default = entities(traces["cycle"])
    robot = pmc.Robot()
    assert default["forearm_1"]["cubes"][0]["size"]["y"] == pytest.approx(robot.l)
    assert default["arm_2"]["cubes"][0]["size"]["y"] == pytest.approx(robot.r)
    text = robot.to_toml_str()
    assert "\nl = 0.45" in text
    (tmp_path / "long.toml").write_text(text.replace("\nl = 0.45", "\nl = 0.5", 1))
    scenario = (repo_root / "examples" / "cycle.toml").read_text()
    assert "\n[robot]\n" in scenario
    (tmp_path / "long_cycle.toml").write_text(scenario.replace("\n[robot]\n", '\n[robot]\nfile = "long.toml"\n', 1))
    run_scenario(run_pmc, tmp_path / "long_cycle.toml", tmp_path / "out", repo_root)
    trace = read(next((tmp_path / "out").glob("*.mcap")))
    scene = entities(trace)
    for i in (1, 2):
        cube = scene[f"forearm_{i}"]["cubes"][0]
        assert cube["size"]["y"] == pytest.approx(0.5)
        assert cube["pose"]["position"]["y"] == pytest.approx(0.25)
    # The collar frame sits at the forearm's length from the elbow, at every sample.
    for _, m in decoded(trace, "/tf")[::50]:
        collar = next(tr for tr in m["transforms"] if tr["child_frame_id"] == "collar_1")
        t = collar["translation"]
        assert math.hypot(t["x"], t["y"], t["z"]) == pytest.approx(0.5, abs=1e-12)


def vec(v: dict) -> np.ndarray:
    return np.array([v["x"], v["y"], v["z"]])


@pytest.mark.parametrize("example,prefix", [("cycle", ""), ("simulate", ""), ("simulate", "sim/")])
def test_every_nut_lies_on_its_screws_as_drawn(traces, example, prefix):
    """The screws are drawn over the span their nut travels (plus 0.05 m either side): every nut
    position of ``/tf`` (``/sim/tf``) lies on its two screws as the scene draws them."""
    trace = traces[example]
    tf_topic, scene_topic = ("/sim/tf", "/sim/scene") if prefix else ("/tf", "/scene")
    scene = {e["id"]: e for e in decoded(trace, scene_topic)[0][1]["entities"]}
    tf = decoded(trace, tf_topic)
    clearance = math.inf
    for screw in BODIES[:4]:
        nut = f"{prefix}nut_{screw[6]}"
        cylinder = scene[prefix + screw]["cylinders"][0]
        assert scene[prefix + screw]["frame_id"] == prefix + screw
        centre, half = vec(cylinder["pose"]["position"]), 0.5 * cylinder["size"]["z"]
        axis = quat_matrix(cylinder["pose"]["orientation"])[:, 2]
        assert half > 0.05
        for _, m in tf:
            by_child = {tr["child_frame_id"]: tr for tr in m["transforms"]}
            s, n = by_child[prefix + screw], by_child[nut]
            assert s["parent_frame_id"] == n["parent_frame_id"] == prefix + "base"
            # The nut's origin in the screw's frame, along the screw as drawn.
            local = quat_matrix(s["rotation"]).T @ (vec(n["translation"]) - vec(s["translation"]))
            along = float((local - centre) @ axis)
            clearance = min(clearance, half - abs(along))
    # Inside, and by the margin exactly: the span is the nut's travel plus the margin.
    assert clearance == pytest.approx(0.05, abs=1e-9), clearance


# --------------------------------------------------------------------------- timeline, compression


def test_reference_and_simulation_cover_the_same_span(traces):
    trace = traces["simulate"]
    sim = [t for t, _ in trace["messages"]["/sim/state"]]
    dt = (sim[-1] - sim[0]) / (len(sim) - 1)
    for topic, msgs in trace["messages"].items():
        if topic == "/log":
            continue
        times = [t for t, _ in msgs]
        assert times == sorted(times) and len(set(times)) == len(times), topic
        assert times[0] == sim[0] == 0, topic
        step = max(dt, (times[-1] - times[0]) / max(1, len(times) - 1))
        assert abs(times[-1] - sim[-1]) <= 1.01 * step, (topic, times[-1], sim[-1])
    # Three cycles of the reference, the shared instants at the cycles' ends written once.
    samples = len(trace["messages"]["/schedule/c_t"]) // 3 + 1
    assert len(trace["messages"]["/reference/pose"]) == 3 * (samples - 1) + 1
    c_t = decoded(trace, "/schedule/c_t")
    period = 1.0 / tomllib.loads(trace["metadata"]["pmc"]["scenario"])["trajectory"]["frequency"]
    assert c_t[samples - 1][1]["t"] == pytest.approx(period) and c_t[samples][1]["t_new"] == c_t[1][1]["t_new"]


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_compressed_traces_read_back_equal_to_uncompressed(run_pmc, repo_root, tmp_path, compression):
    scenario = (repo_root / "examples" / "cycle.toml").read_text()
    assert "\n[output]\n" in scenario
    got = {}
    for c in ["none", compression]:
        path = tmp_path / f"{c}.toml"
        path.write_text(scenario.replace("\n[output]\n", f'\n[output]\ncompression = "{c}"\n', 1))
        run_scenario(run_pmc, path, tmp_path / c, repo_root)
        mcap_file = next((tmp_path / c).glob("*.mcap"))
        got[c] = read(mcap_file)
        chunks = {ci.compression for ci in got[c]["summary"].chunk_indexes}
        assert chunks == {"" if c == "none" else c}, chunks
        got[c]["size"] = mcap_file.stat().st_size
    assert got["none"]["messages"] == got[compression]["messages"]
    # The metadata differ only in the scenario's compression and output directory.
    meta = {c: dict(got[c]["metadata"]["pmc"]) for c in got}
    for c in meta:
        lines = meta[c]["scenario"].splitlines()
        meta[c]["scenario"] = [x for x in lines if not x.startswith(("compression = ", "dir = "))]
    assert meta["none"] == meta[compression]
    # Compressed by a third at least (binary doubles compress less than JSON's digits did).
    assert got[compression]["size"] < 0.67 * got["none"]["size"]


def test_the_default_compression_is_zstd(traces):
    for name, trace in traces.items():
        assert {ci.compression for ci in trace["summary"].chunk_indexes} == {"zstd"}, name


# --------------------------------------------------------------------------- the layout


def test_the_layout_names_only_what_the_traces_have(repo_root, traces):
    layout = json.loads((repo_root / "foxglove" / "pmc-layout.json").read_text())
    panels = layout["configById"]

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(panels)
    assert any(p.startswith("3D!") for p in panels)
    # The 3D panel shows both robots: every channel it can draw, the reference's and /sim/*.
    drawn = {t for t, sc in traces["simulate"]["schemas"].items()
             if sc.name in ("foxglove.FrameTransforms", "foxglove.SceneUpdate", "foxglove.PoseInFrame")}
    assert {"/tf", "/scene", "/sim/tf", "/sim/scene", "/sim/gripper_pose"} <= drawn
    three_d = [c for p, c in panels.items() if p.startswith("3D!")]
    for panel in three_d:
        shown = {t for t, v in panel["topics"].items() if v.get("visible")}
        assert drawn <= shown, sorted(drawn - shown)
    topics = {**traces["schedule"]["messages"], **traces["simulate"]["messages"]}
    fields = {t: decoded(traces["simulate"] if t in traces["simulate"]["messages"] else traces["schedule"], t)[0][1]
              for t in topics}
    paths = [p["value"] for c in panels.values() for p in c.get("paths", [])]
    assert paths
    for path in paths:
        topic, field = path.split(".", 1)
        assert topic in fields and field in fields[topic], path
    for panel in panels.values():
        for topic in panel.get("topics", {}):
            assert topic in topics, topic
        if "topicPath" in panel:
            assert panel["topicPath"] in traces["simulate"]["channels"]
