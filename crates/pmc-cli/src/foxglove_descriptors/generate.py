"""Writes the protobuf schemas of the Foxglove channels of pmc's traces, once, offline.

Each ``foxglove.<Name>.bin`` here is a serialized ``google.protobuf.FileDescriptorSet`` of
Foxglove's ``foxglove/<Name>.proto`` and every file it imports (dependencies first), built from
the ``foxglove-schemas-protobuf`` package as ``mcap_protobuf.schema.build_file_descriptor_set``
builds it; ``crates/pmc-cli/src/protobuf.rs`` includes them with ``include_bytes!`` as the MCAP
schema data of the ``/tf``, ``/scene``, ``.._pose`` and ``/log`` channels.

Usage (from the repository root, in a venv with requirements-test.txt)::

    python crates/pmc-cli/src/foxglove_descriptors/generate.py

``tests/test_foxglove_trace.py::test_the_descriptors_are_foxglove_s`` checks that the checked-in
files equal what this script writes from the installed package.
"""

from __future__ import annotations

import sys
from pathlib import Path

from foxglove_schemas_protobuf import FrameTransforms_pb2, Log_pb2, PoseInFrame_pb2, SceneUpdate_pb2
from mcap_protobuf.schema import build_file_descriptor_set

#: The messages pmc writes, by schema name.
MESSAGES = {
    "foxglove.FrameTransforms": FrameTransforms_pb2.FrameTransforms,
    "foxglove.SceneUpdate": SceneUpdate_pb2.SceneUpdate,
    "foxglove.PoseInFrame": PoseInFrame_pb2.PoseInFrame,
    "foxglove.Log": Log_pb2.Log,
}


def descriptor_sets() -> dict[str, bytes]:
    """The serialized FileDescriptorSet of each schema, by file name."""
    return {f"{name}.bin": build_file_descriptor_set(cls).SerializeToString(deterministic=True)
            for name, cls in MESSAGES.items()}


def main() -> int:
    here = Path(__file__).resolve().parent
    for file, data in descriptor_sets().items():
        (here / file).write_bytes(data)
        print(f"{file}: {len(data)} bytes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
