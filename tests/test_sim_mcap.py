"""The MCAP trace of a closed-loop simulation (``pmc run examples/simulate.toml``) reads back with
the ``mcap`` package: every channel is protobuf, the ``pmc.*`` channels with their flat schemas
(Foxglove's channels checked in ``test_foxglove_trace.py``), messages decode with them (no unknown
field), the simulation channels
are there with consistent counts and times, and the torques add up (applied = feed-forward +
feedback without saturation)."""

from __future__ import annotations

import json
import subprocess
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from trace_decode import decoder, pmc_fields, to_dict, unknown_fields

SIM_TOPICS = ["/sim/state", "/sim/torque", "/sim/tracking", "/sim/observer"]


@pytest.fixture(scope="module")
def sim_trace(pmc_bin, repo_root, tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("sim_out")
    proc = subprocess.run(
        [str(pmc_bin), "run", "examples/simulate.toml", "--out", str(out), "--json"],
        cwd=repo_root, capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    messages: dict[str, list] = defaultdict(list)
    encodings, decoders = {}, {}
    with open(out / "simulate.mcap", "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            if channel.topic not in encodings:
                encodings[channel.topic] = (channel.message_encoding, schema.encoding, schema.name)
                if schema.name.startswith("pmc."):
                    decoders[channel.topic] = decoder(channel, schema)
                    encodings[channel.topic] += (pmc_fields(schema),)
            if not schema.name.startswith("pmc."):
                continue
            m = decoders[channel.topic](bytes(message.data))
            assert not unknown_fields(m), channel.topic
            messages[channel.topic].append((message.log_time, to_dict(m)))
    return {"messages": messages, "encodings": encodings, "summary": summary}


def test_every_channel_is_protobuf_the_pmc_ones_flat(sim_trace):
    for topic, (msg_enc, schema_enc, name, *numbered) in sim_trace["encodings"].items():
        assert msg_enc == schema_enc == "protobuf", topic
        assert name.startswith(("foxglove.", "pmc.")), topic
        if name.startswith("pmc."):
            (numbered,) = numbered
            assert numbered[0] == (2, "t") and len(numbered) > 1, topic
    assert {t for t, e in sim_trace["encodings"].items() if e[2].startswith("pmc.")} >= set(SIM_TOPICS)


def test_simulation_channels_are_present_and_consistent(sim_trace):
    msgs = sim_trace["messages"]
    for topic in SIM_TOPICS:
        assert topic in msgs, f"missing {topic}; have {sorted(msgs)}"
    counts = {t: len(msgs[t]) for t in SIM_TOPICS}
    assert len(set(counts.values())) == 1, counts
    n = counts["/sim/state"]
    assert 100 < n <= 5000, n
    times = np.array([lt for lt, _ in msgs["/sim/state"]], dtype=np.int64)
    times.sort()
    assert np.all(np.diff(times) > 0)
    # Three cycles of 0.4 s (2.5 Hz): the trace spans 1.2 s, less one (decimated) control
    # period.
    assert 1.15e9 < times[-1] - times[0] <= 1.2e9
    for topic in SIM_TOPICS:
        for _, m in msgs[topic]:
            assert all(np.isfinite(v) for v in m.values() if isinstance(v, float)), topic


def test_torques_add_up_and_errors_match_the_summary(sim_trace):
    msgs = sim_trace["messages"]
    torque = [m for _, m in msgs["/sim/torque"]]
    keys = torque[0].keys()
    for motor in ["1L", "1R", "2L", "2R"]:
        assert {f"tau_{motor}", f"ff_{motor}", f"fb_{motor}"} <= set(keys), sorted(keys)
    for m in torque[:: max(1, len(torque) // 50)]:
        for motor in ["1L", "1R", "2L", "2R"]:
            applied, ff, fb = m[f"tau_{motor}"], m[f"ff_{motor}"], m[f"fb_{motor}"]
            assert abs(applied - ff - fb) <= 1e-9 * max(1.0, abs(applied))
    track = [m for _, m in msgs["/sim/tracking"]]
    pos = np.array([m["position_error_mm"] for m in track])
    reported = sim_trace["summary"]["simulation"]["tracking_error"]["position_max_mm"]
    # The summary is over the last cycle at the full rate; the trace is decimated, all cycles.
    last = [m["position_error_mm"] for lt, m in msgs["/sim/tracking"] if lt >= 0.5e9]
    assert max(last) <= reported * (1 + 1e-9) and max(last) >= 0.5 * reported
    assert np.all(pos >= 0.0) and pos.max() < 1.0
