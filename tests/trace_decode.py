"""Reading pmc's traces back: every channel is protobuf, Foxglove's well-known schemas and pmc's
flat ``pmc.*`` messages (``timestamp = 1``, ``t = 2``, then the channel's ``double`` fields from 3
in order; each field's meaning and unit in the channel's metadata ``field.NAME``). Decoded with
the independent ``mcap-protobuf-support`` from the schema in the file, with no field the schema
does not know."""

from __future__ import annotations

from google.protobuf.message import Message
from google.protobuf.unknown_fields import UnknownFieldSet
from mcap_protobuf.decoder import DecoderFactory


def to_dict(m: Message) -> dict:
    """A protobuf message as the JSON object of the same fields (every field, defaults included);
    ``google.protobuf.Timestamp``/``Duration`` as Foxglove's ``{"sec", "nsec"}``."""
    if m.DESCRIPTOR.full_name in ("google.protobuf.Timestamp", "google.protobuf.Duration"):
        return {"sec": m.seconds, "nsec": m.nanos}
    out = {}
    for f in m.DESCRIPTOR.fields:
        v = getattr(m, f.name)
        if isinstance(v, Message):
            out[f.name] = to_dict(v)
        elif isinstance(v, (str, bytes, bool, int, float)):
            out[f.name] = v
        else:
            out[f.name] = [to_dict(x) if isinstance(x, Message) else x for x in v]
    return out


def unknown_fields(m: Message, where: str = "") -> list[str]:
    """Where ``m`` (recursively) holds fields its schema does not know (a wrong field number or
    wire type decodes as one)."""
    out = [f"{where or m.DESCRIPTOR.full_name}: {len(UnknownFieldSet(m))} unknown"] if len(UnknownFieldSet(m)) else []
    for f, v in m.ListFields():
        items = v if f.is_repeated else [v]
        for k, x in enumerate(items):
            if isinstance(x, Message):
                out += unknown_fields(x, f"{where}.{f.name}[{k}]")
    return out


def decoder(channel, schema):
    """mcap-protobuf-support's decoder of a channel (``bytes -> Message``)."""
    assert channel.message_encoding == "protobuf" and schema.encoding == "protobuf", channel.topic
    decode = DecoderFactory().decoder_for(channel.message_encoding, schema)
    assert decode is not None, (channel.topic, schema.name)
    return decode


def decode_all(channel, schema, datas) -> list[dict]:
    """Every message of a channel as a dict (:func:`to_dict`), each checked to hold only fields
    its schema declares."""
    decode = decoder(channel, schema)
    out = []
    for k, data in enumerate(datas):
        m = decode(bytes(data))
        assert not unknown_fields(m), (channel.topic, k, unknown_fields(m))
        out.append(to_dict(m))
    return out


def pmc_fields(schema) -> list[tuple[int, str]]:
    """The ``double`` fields of a ``pmc.*`` schema, ``(number, name)`` in number order."""
    from google.protobuf import descriptor_pb2

    files = descriptor_pb2.FileDescriptorSet.FromString(schema.data).file
    short = schema.name.split(".", 1)[1]
    (message,) = [m for f in files if f.package == "pmc" for m in f.message_type if m.name == short]
    double = descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE
    return sorted((f.number, f.name) for f in message.field if f.type == double)
