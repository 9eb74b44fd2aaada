"""The ``pmc`` command line: ``pmc run SCENARIO.toml [--out DIR] [--json]``.

Contract checked here: ``pmc run examples/cycle.toml --out DIR`` writes ``DIR/cycle.mcap`` with
protobuf channels ``/reference/pose``, ``/motors/angle``, ``/motors/speed``,
``/motors/acceleration`` and ``/kinematics/condition``, each with its ``FileDescriptorSet``
(flat ``pmc.*`` messages: ``timestamp = 1``, ``t = 2``, fields from 3, their meaning and unit in the
channel's metadata) and one message every ``stride``-th sample (at most ``[output] rate``, 200, a
second: every 5th of the 1 Hz cycle's 1001 samples), and a metadata record ``pmc`` holding the
scenario and the robot. A malformed scenario exits non-zero with a one-line error on
stderr and writes nothing.
"""

from __future__ import annotations

import json
import math
import tomllib
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

import pmc
from trace_decode import decode_all, pmc_fields

TOPICS = ["/reference/pose", "/motors/angle", "/motors/speed", "/motors/acceleration", "/kinematics/condition"]


# The Adept cycle at 1 Hz and its torque check, nothing else: the channels every trace has.
CYCLE_1HZ = """\
[trajectory]
kind = "adept"
frequency = 1.0
samples = 1001

[dynamics]
frequency_limit = true

[output]
dir = "out"
mcap = "cycle.mcap"
"""


@pytest.fixture(scope="module")
def scenario_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("scenario") / "cycle.toml"
    path.write_text(CYCLE_1HZ)
    return path


DEFAULT_RATE = 200.0  # [output] rate's default, messages per second (pmc_cli::channels)


@pytest.fixture(scope="module")
def scenario(scenario_file: Path) -> dict:
    """The example scenario's frequency (Hz), sample count, and the indices of the samples its
    trace writes: every ``stride``-th, the smallest stride within ``[output] rate``."""
    toml = tomllib.loads(scenario_file.read_text())
    trajectory = toml["trajectory"]
    frequency, samples = float(trajectory.get("frequency", 1.0)), int(trajectory.get("samples", 1001))
    rate = float(toml.get("output", {}).get("rate", DEFAULT_RATE))
    stride = max(1, math.ceil((samples - 1) * frequency / rate * (1 - 1e-9)))
    return {"frequency": frequency, "samples": samples, "written": np.arange(0, samples, stride)}


@pytest.fixture(scope="module")
def trace(run_pmc, repo_root, scenario_file, tmp_path_factory) -> dict:
    """Run the example scenario once and read its MCAP back: schemas, channels, messages
    (decoded) per topic with their log times, and metadata records by name."""
    out = tmp_path_factory.mktemp("cycle_out")
    proc = run_pmc("run", scenario_file, "--out", out, cwd=repo_root)
    assert proc.returncode == 0, f"pmc run failed ({proc.returncode}):\n{proc.stderr}"
    path = out / "cycle.mcap"
    assert path.is_file(), f"pmc run wrote no {path}; it wrote {sorted(p.name for p in out.iterdir())}"
    messages: dict[str, list] = defaultdict(list)
    channels, schemas = {}, {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            channels[channel.topic] = channel
            schemas[channel.topic] = schema
            messages[channel.topic].append((message.log_time, message.data))
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        summary = reader.get_summary()
    return dict(channels=channels, schemas=schemas, messages=messages, metadata=metadata, summary=summary, stdout=proc.stdout)


def decoded(trace: dict, topic: str) -> list[dict]:
    """A channel's messages as dicts, each checked against its schema (no unknown field)."""
    cache = trace.setdefault("decoded", {})
    if topic not in cache:
        datas = [data for _, data in trace["messages"][topic]]
        cache[topic] = decode_all(trace["channels"][topic], trace["schemas"][topic], datas)
    return cache[topic]


def fields(trace: dict, topic: str) -> list[str]:
    """A ``pmc.*`` channel's fields after ``t``, in order."""
    return [name for _, name in pmc_fields(trace["schemas"][topic]) if name != "t"]


# --------------------------------------------------------------------------- the trace


def test_every_channel_is_protobuf_with_its_fields_described(trace):
    assert set(TOPICS) <= set(trace["channels"]), f"missing topics: {set(TOPICS) - set(trace['channels'])}"
    for topic in TOPICS:
        channel, schema = trace["channels"][topic], trace["schemas"][topic]
        assert channel.message_encoding == "protobuf", topic
        assert schema is not None and schema.encoding == "protobuf" and schema.name.startswith("pmc."), topic
        numbered = pmc_fields(schema)
        assert numbered[0] == (2, "t"), topic
        # Numbered 2, 3, .. in order, every one described with its unit in the channel metadata.
        assert [n for n, _ in numbered] == list(range(2, 2 + len(numbered))), topic
        for n, name in numbered:
            text = channel.metadata[f"field.{name}"]
            assert text.startswith(f"{n}: ") and text.endswith(")"), (topic, name, text)
        assert channel.metadata["description"], topic


def test_message_counts_equal_written_sample_count(trace, scenario):
    n = len(scenario["written"])
    assert n < scenario["samples"]  # the default rate thins the 1 Hz cycle's 1000 samples a second
    for topic in TOPICS:
        assert len(trace["messages"][topic]) == n, topic
    stats = trace["summary"].statistics if trace["summary"] else None
    if stats is not None:
        by_id = {c.id: c.topic for c in trace["channels"].values()}
        for channel_id, count in stats.channel_message_counts.items():
            if by_id.get(channel_id) in TOPICS:
                assert count == n, by_id[channel_id]


def test_messages_decode_with_their_schema(trace):
    """Every message decodes with its channel's schema, holds nothing else, and is finite."""
    for topic in TOPICS:
        names = fields(trace, topic)
        for k, m in enumerate(decoded(trace, topic)):
            assert set(m) == {"timestamp", "t", *names}, (topic, k)
            assert all(math.isfinite(m[f]) for f in ["t", *names]), (topic, k, m)


def test_log_times_increase_and_span_the_cycle(trace, scenario):
    period_ns = 1e9 / scenario["frequency"]
    for topic in TOPICS:
        times = np.array([t for t, _ in trace["messages"][topic]], dtype=np.int64)
        assert np.all(np.diff(times) > 0), f"{topic}: log times do not increase"
        assert abs((times[-1] - times[0]) - period_ns) <= 1e3, f"{topic}: spans {times[-1] - times[0]} ns, not {period_ns}"
        # Where a message carries its trajectory time `t`, it matches the log time.
        t = [m.get("t") for m in decoded(trace, topic)]
        if all(isinstance(v, (int, float)) for v in t):
            np.testing.assert_allclose(np.array(t) - t[0], (times - times[0]) * 1e-9, atol=1e-6)


def test_metadata_has_scenario_and_robot(trace, scenario, robot):
    assert "pmc" in trace["metadata"], f"metadata records: {sorted(trace['metadata'])}"
    meta = trace["metadata"]["pmc"]
    assert meta.get("scenario", "").strip(), "metadata pmc has no scenario"
    assert meta.get("robot", "").strip(), "metadata pmc has no robot"
    recorded = pmc.Robot.from_toml_str(meta["robot"])
    assert recorded.to_toml_str() == robot.to_toml_str()
    recorded_scenario = tomllib.loads(meta["scenario"])
    assert float(recorded_scenario["trajectory"]["frequency"]) == scenario["frequency"]


def test_trace_agrees_with_the_python_bindings(trace, scenario, robot):
    """The CLI and the bindings call the same Rust code: the same cycle, angles and condition."""
    cycle = pmc.adept_cycle(scenario["frequency"], scenario["samples"])
    k = scenario["written"]
    pose = decoded(trace, "/reference/pose")
    x = np.array([[m["x"], m["y"], m["z"], m["phi"]] for m in pose])
    np.testing.assert_allclose(x, cycle.x[k], rtol=0, atol=1e-12)
    np.testing.assert_allclose([m["t"] for m in pose], cycle.t[k], rtol=0, atol=1e-12)
    joint = robot.joint_trajectory(cycle)
    for topic, expected in (("/motors/angle", joint.psi), ("/motors/speed", joint.psi_d), ("/motors/acceleration", joint.psi_dd)):
        names = fields(trace, topic)
        assert len(names) == 4, f"{topic}: {names}"
        got = np.array([[m[f] for f in names] for m in decoded(trace, topic)])
        np.testing.assert_allclose(got, expected[k], rtol=1e-12, atol=1e-9, err_msg=topic)
    condition = decoded(trace, "/kinematics/condition")
    (field,) = fields(trace, "/kinematics/condition")
    np.testing.assert_allclose([m[field] for m in condition], robot.condition_number(cycle.x)[k], rtol=1e-9)


def test_json_summary(run_pmc, repo_root, scenario_file, tmp_path):
    proc = run_pmc("run", scenario_file, "--out", tmp_path, "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert isinstance(summary, dict) and summary
    assert summary["version"] == pmc.__version__
    assert summary["robot"] and isinstance(summary["limits_ok"], bool)
    assert (tmp_path / "cycle.mcap").is_file()


# --------------------------------------------------------------------------- malformed scenarios


def _malformed(example: str) -> dict[str, str | None]:
    return {
        "toml-syntax": example.replace("[trajectory]", "[trajectory", 1),
        "unknown-key": example.replace("[trajectory]", "[trajectory]\nbogus_key = 1", 1),
        "wrong-type": example.replace("frequency = 1.0", 'frequency = "fast"', 1),
        "negative-frequency": example.replace("frequency = 1.0", "frequency = -2.0", 1),
        "missing-file": None,
    }


@pytest.mark.parametrize("case", ["toml-syntax", "unknown-key", "wrong-type", "negative-frequency", "missing-file"])
def test_malformed_scenario_fails_with_one_line(run_pmc, scenario_file, tmp_path, case):
    example = scenario_file.read_text()
    text = _malformed(example)[case]
    path = tmp_path / f"{case}.toml"
    if text is not None:
        assert text != example, f"the {case} edit did not change the example scenario"
        path.write_text(text)
    out = tmp_path / "out"
    proc = run_pmc("run", path, "--out", out, cwd=tmp_path)
    assert proc.returncode != 0, f"{case}: pmc run succeeded:\n{proc.stdout}"
    err = proc.stderr.strip()
    assert err, f"{case}: nothing on stderr"
    assert len(err.splitlines()) == 1, f"{case}: stderr is not one line:\n{proc.stderr}"
    assert "panicked" not in err and "RUST_BACKTRACE" not in err, err
    assert path.name in err, f"{case}: the error does not name the scenario file: {err}"
    assert not out.exists(), f"{case}: something was written: {sorted(out.iterdir())}"
