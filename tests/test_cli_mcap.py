"""The ``pmc`` command line: ``pmc run SCENARIO.toml [--out DIR] [--json]``.

Contract checked here: ``pmc run examples/cycle.toml --out DIR`` writes ``DIR/cycle.mcap`` with
JSON-encoded channels ``/reference/pose``, ``/motors/angle``, ``/motors/speed``,
``/motors/acceleration`` and ``/kinematics/condition``, each with a JSON Schema
(``schema.encoding == "jsonschema"``) and one message per sample, and a metadata record ``pmc``
holding the scenario and the robot. A malformed scenario exits non-zero with a one-line error on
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

TOPICS = ["/reference/pose", "/motors/angle", "/motors/speed", "/motors/acceleration", "/kinematics/condition"]


@pytest.fixture(scope="module")
def scenario_file(repo_root: Path) -> Path:
    path = repo_root / "examples" / "cycle.toml"
    assert path.exists(), f"{path} is missing"
    return path


@pytest.fixture(scope="module")
def scenario(scenario_file: Path) -> dict:
    """The example scenario's frequency (Hz) and sample count."""
    trajectory = tomllib.loads(scenario_file.read_text())["trajectory"]
    return {"frequency": float(trajectory.get("frequency", 1.0)), "samples": int(trajectory.get("samples", 1001))}


@pytest.fixture(scope="module")
def trace(run_pmc, repo_root, scenario_file, tmp_path_factory) -> dict:
    """Run the example scenario once and read its MCAP back: schemas, channels, messages
    (decoded) per topic with their log times, and metadata records by name."""
    out = tmp_path_factory.mktemp("cycle_out")
    proc = run_pmc("run", scenario_file.relative_to(repo_root), "--out", out, cwd=repo_root)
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


def validate(instance, schema: dict, where: str) -> None:
    """A small JSON Schema check: ``type``, ``required`` and ``properties`` (recursively)."""
    kind = schema.get("type")
    checks = {
        "object": lambda v: isinstance(v, dict),
        "array": lambda v: isinstance(v, list),
        "string": lambda v: isinstance(v, str),
        "boolean": lambda v: isinstance(v, bool),
        "integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
        "number": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
        "null": lambda v: v is None,
    }
    if kind is not None:
        kinds = kind if isinstance(kind, list) else [kind]
        assert any(checks[k](instance) for k in kinds), f"{where}: {instance!r} is not of type {kind}"
        if "number" in kinds and isinstance(instance, float):
            assert math.isfinite(instance), f"{where}: {instance!r} is not finite"
    if isinstance(instance, dict):
        missing = [k for k in schema.get("required", []) if k not in instance]
        assert not missing, f"{where}: required fields {missing} are missing from {sorted(instance)}"
        for key, sub in schema.get("properties", {}).items():
            if key in instance:
                validate(instance[key], sub, f"{where}.{key}")
    if isinstance(instance, list) and isinstance(schema.get("items"), dict):
        for k, item in enumerate(instance):
            validate(item, schema["items"], f"{where}[{k}]")


def decoded(trace: dict, topic: str) -> list[dict]:
    return [json.loads(data) for _, data in trace["messages"][topic]]


# --------------------------------------------------------------------------- the trace


def test_every_channel_has_a_json_schema(trace):
    assert set(TOPICS) <= set(trace["channels"]), f"missing topics: {set(TOPICS) - set(trace['channels'])}"
    for topic in TOPICS:
        channel, schema = trace["channels"][topic], trace["schemas"][topic]
        assert channel.message_encoding == "json", topic
        assert schema is not None and schema.encoding == "jsonschema", topic
        body = json.loads(schema.data)
        assert body.get("type") == "object", topic
        assert body.get("required"), f"{topic}: the schema names no required fields"
        assert set(body["required"]) <= set(body.get("properties", {})), topic


def test_message_counts_equal_sample_count(trace, scenario):
    for topic in TOPICS:
        assert len(trace["messages"][topic]) == scenario["samples"], topic
    stats = trace["summary"].statistics if trace["summary"] else None
    if stats is not None:
        by_id = {c.id: c.topic for c in trace["channels"].values()}
        for channel_id, count in stats.channel_message_counts.items():
            if by_id.get(channel_id) in TOPICS:
                assert count == scenario["samples"], by_id[channel_id]


def test_messages_are_json_valid_against_their_schema(trace):
    for topic in TOPICS:
        schema = json.loads(trace["schemas"][topic].data)
        for k, (_, data) in enumerate(trace["messages"][topic]):
            message = json.loads(data)
            validate(message, schema, f"{topic}[{k}]")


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
    pose = decoded(trace, "/reference/pose")
    x = np.array([[m["x"], m["y"], m["z"], m["phi"]] for m in pose])
    np.testing.assert_allclose(x, cycle.x, rtol=0, atol=1e-12)
    joint = robot.joint_trajectory(cycle)
    for topic, expected in (("/motors/angle", joint.psi), ("/motors/speed", joint.psi_d), ("/motors/acceleration", joint.psi_dd)):
        fields = [f for f in json.loads(trace["schemas"][topic].data)["required"] if f not in ("t", "timestamp")]
        assert len(fields) == 4, f"{topic}: {fields}"
        got = np.array([[m[f] for f in fields] for m in decoded(trace, topic)])
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-9, err_msg=topic)
    condition = decoded(trace, "/kinematics/condition")
    field = [f for f in json.loads(trace["schemas"]["/kinematics/condition"].data)["required"] if f not in ("t", "timestamp")][0]
    np.testing.assert_allclose([m[field] for m in condition], robot.condition_number(cycle.x), rtol=1e-9)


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
