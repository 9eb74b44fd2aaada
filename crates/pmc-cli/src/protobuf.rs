//! Protocol Buffers, the wire format of the trace's Foxglove channels ([`crate::foxglove`]): a
//! small encoder (varints, 64-bit doubles, length-delimited strings and submessages; proto3,
//! fields at their default value left out), the schemas as Foxglove defines them ([`Descriptor`],
//! serialized `google.protobuf.FileDescriptorSet`s generated offline by
//! `src/foxglove_descriptors/generate.py` from the `foxglove-schemas-protobuf` package) and a
//! reader of the wire format ([`fields`]), with which the tests read messages back.
//!
//! The field numbers are those of Foxglove's `.proto` files (`foxglove/FrameTransform.proto`,
//! ..); `tests/test_foxglove_trace.py` decodes every message with the checked-in descriptors
//! (`mcap-protobuf-support`) and compares the values with pmc's own.

use thiserror::Error;

/// A message's schema: its full name and its `FileDescriptorSet` (with every imported file).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Descriptor {
    /// Full message name, e.g. `foxglove.FrameTransforms`.
    pub name: &'static str,
    /// Serialized `google.protobuf.FileDescriptorSet`.
    pub data: &'static [u8],
}

/// `foxglove.FrameTransforms`.
pub const FRAME_TRANSFORMS: Descriptor = Descriptor {
    name: "foxglove.FrameTransforms",
    data: include_bytes!("foxglove_descriptors/foxglove.FrameTransforms.bin"),
};

/// `foxglove.SceneUpdate`.
pub const SCENE_UPDATE: Descriptor = Descriptor {
    name: "foxglove.SceneUpdate",
    data: include_bytes!("foxglove_descriptors/foxglove.SceneUpdate.bin"),
};

/// `foxglove.PoseInFrame`.
pub const POSE_IN_FRAME: Descriptor = Descriptor {
    name: "foxglove.PoseInFrame",
    data: include_bytes!("foxglove_descriptors/foxglove.PoseInFrame.bin"),
};

/// `foxglove.Log`.
pub const LOG: Descriptor = Descriptor {
    name: "foxglove.Log",
    data: include_bytes!("foxglove_descriptors/foxglove.Log.bin"),
};

/// Path of `google.protobuf.Timestamp`'s file, which every schema here imports.
pub const TIMESTAMP_FILE: &str = "google/protobuf/timestamp.proto";

/// The `FileDescriptorSet` of a flat message `pmc.{name}` (`name` without the package): field 1
/// `google.protobuf.Timestamp timestamp`, then one `double` per name of `doubles`, numbered 2,
/// 3, .. in order (proto3). Its file is `pmc/{name}.proto`; `google/protobuf/timestamp.proto`'s
/// own descriptor goes with it, taken from Foxglove's descriptor set of [`LOG`].
pub fn flat_descriptor_set<'a>(name: &str, doubles: impl IntoIterator<Item = &'a str>) -> Vec<u8> {
    // descriptor.proto: FieldDescriptorProto name = 1, number = 3, label = 4 (1: optional),
    // type = 5 (1: double, 11: message), type_name = 6.
    let field = |b: &mut Vec<u8>, name: &str, number: u32, ty: u64, type_name: &str| {
        message(b, 2, |b| {
            string(b, 1, name);
            uint(b, 3, u64::from(number));
            uint(b, 4, 1);
            uint(b, 5, ty);
            string(b, 6, type_name);
        })
    };
    let mut file = Vec::with_capacity(1024);
    // FileDescriptorProto: name = 1, package = 2, dependency = 3, message_type = 4, syntax = 12.
    string(&mut file, 1, &format!("pmc/{name}.proto"));
    string(&mut file, 2, "pmc");
    string(&mut file, 3, TIMESTAMP_FILE);
    message(&mut file, 4, |b| {
        // DescriptorProto: name = 1, field = 2.
        string(b, 1, name);
        field(b, "timestamp", 1, 11, ".google.protobuf.Timestamp");
        for (k, d) in doubles.into_iter().enumerate() {
            field(b, d, k as u32 + 2, 1, "");
        }
    });
    string(&mut file, 12, "proto3");
    // FileDescriptorSet: file = 1, dependencies first.
    let mut set = Vec::with_capacity(file.len() + 512);
    if let Some(ts) = timestamp_file() {
        set_bytes(&mut set, 1, ts);
    }
    set_bytes(&mut set, 1, &file);
    set
}

/// A length-delimited field of the given bytes (written even when empty).
fn set_bytes(buf: &mut Vec<u8>, field: u32, bytes: &[u8]) {
    key(buf, field, LEN);
    varint(buf, bytes.len() as u64);
    buf.extend_from_slice(bytes);
}

/// `google/protobuf/timestamp.proto`'s `FileDescriptorProto`, from [`LOG`]'s set.
fn timestamp_file() -> Option<&'static [u8]> {
    let files = fields(LOG.data).ok()?;
    repeated(&files, 1)
        .into_iter()
        .find(|file| fields(file).is_ok_and(|f| get_bytes(&f, 1) == TIMESTAMP_FILE.as_bytes()))
}

/// A `google.protobuf.Timestamp` (seconds = 1, nanos = 2) as field `field`.
pub fn timestamp(buf: &mut Vec<u8>, field: u32, seconds: u64, nanos: u32) {
    message(buf, field, |b| {
        uint(b, 1, seconds);
        uint(b, 2, u64::from(nanos));
    });
}

const VARINT: u32 = 0;
const FIXED64: u32 = 1;
const LEN: u32 = 2;
const FIXED32: u32 = 5;

/// Appends `v` as a base-128 varint.
#[inline]
pub fn varint(buf: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        buf.push((v as u8) | 0x80);
        v >>= 7;
    }
    buf.push(v as u8);
}

#[inline]
fn key(buf: &mut Vec<u8>, field: u32, wire: u32) {
    varint(buf, u64::from(field << 3 | wire));
}

/// A `double` field (left out at +0.0, its default).
#[inline]
pub fn double(buf: &mut Vec<u8>, field: u32, v: f64) {
    if v.to_bits() != 0 {
        key(buf, field, FIXED64);
        buf.extend_from_slice(&v.to_le_bytes());
    }
}

/// A varint field: `uint32`, `uint64`, an enum, or a non-negative `int32`/`int64` (left out at 0).
#[inline]
pub fn uint(buf: &mut Vec<u8>, field: u32, v: u64) {
    if v != 0 {
        key(buf, field, VARINT);
        varint(buf, v);
    }
}

/// A `bool` field (left out when false).
#[inline]
pub fn boolean(buf: &mut Vec<u8>, field: u32, v: bool) {
    uint(buf, field, u64::from(v));
}

/// A `fixed32` field (left out at 0).
#[inline]
pub fn fixed32(buf: &mut Vec<u8>, field: u32, v: u32) {
    if v != 0 {
        key(buf, field, FIXED32);
        buf.extend_from_slice(&v.to_le_bytes());
    }
}

/// A `string` field (left out when empty).
#[inline]
pub fn string(buf: &mut Vec<u8>, field: u32, s: &str) {
    if !s.is_empty() {
        key(buf, field, LEN);
        varint(buf, s.len() as u64);
        buf.extend_from_slice(s.as_bytes());
    }
}

/// A submessage field (always written, so that it is present), its body written by `body`.
/// The length goes first: one byte is reserved for it, and the body moved up in the rare case
/// it is 128 bytes or longer.
#[inline]
pub fn message(buf: &mut Vec<u8>, field: u32, body: impl FnOnce(&mut Vec<u8>)) {
    key(buf, field, LEN);
    let at = buf.len();
    buf.push(0);
    body(buf);
    let len = buf.len() - at - 1;
    if len < 0x80 {
        buf[at] = len as u8;
        return;
    }
    let mut head = Vec::with_capacity(10);
    varint(&mut head, len as u64);
    let end = buf.len();
    buf.resize(end + head.len() - 1, 0);
    buf.copy_within(at + 1..end, at + head.len());
    buf[at..at + head.len()].copy_from_slice(&head);
}

// ---------------------------------------------------------------- reading back

/// A field's value as the wire format has it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value<'a> {
    /// Wire type 0.
    Varint(u64),
    /// Wire type 1 (a `double` as its bits).
    Fixed64(u64),
    /// Wire type 2: a string, bytes or a submessage.
    Bytes(&'a [u8]),
    /// Wire type 5.
    Fixed32(u32),
}

impl Value<'_> {
    /// The value as a `double` (a missing field is 0.0: use [`get_f64`]).
    pub fn f64(&self) -> Option<f64> {
        match self {
            Value::Fixed64(b) => Some(f64::from_bits(*b)),
            _ => None,
        }
    }
}

/// Why bytes are not a protobuf message.
#[derive(Debug, Error, PartialEq, Eq)]
pub enum WireError {
    /// The message ends inside a field.
    #[error("protobuf message truncated at byte {at}")]
    Truncated {
        /// Offset where the field started.
        at: usize,
    },
    /// A varint longer than 10 bytes.
    #[error("protobuf varint too long at byte {at}")]
    VarintTooLong {
        /// Offset of the varint.
        at: usize,
    },
    /// A wire type that is not 0, 1, 2 or 5 (groups are not used).
    #[error("protobuf wire type {wire} of field {field} at byte {at} is not supported")]
    WireType {
        /// The wire type.
        wire: u64,
        /// The field number.
        field: u64,
        /// Offset of the key.
        at: usize,
    },
}

fn read_varint(data: &[u8], pos: &mut usize) -> Result<u64, WireError> {
    let at = *pos;
    let mut v = 0u64;
    for shift in 0..10 {
        let Some(&b) = data.get(*pos) else {
            return Err(WireError::Truncated { at });
        };
        *pos += 1;
        v |= u64::from(b & 0x7f) << (7 * shift);
        if b < 0x80 {
            return Ok(v);
        }
    }
    Err(WireError::VarintTooLong { at })
}

fn take<'a>(data: &'a [u8], pos: &mut usize, n: usize, at: usize) -> Result<&'a [u8], WireError> {
    let end = pos.checked_add(n).filter(|&e| e <= data.len());
    let Some(end) = end else {
        return Err(WireError::Truncated { at });
    };
    let out = &data[*pos..end];
    *pos = end;
    Ok(out)
}

/// The fields of a message, `(field number, value)` in wire order.
pub fn fields(data: &[u8]) -> Result<Vec<(u32, Value<'_>)>, WireError> {
    let mut out = Vec::new();
    let mut pos = 0;
    while pos < data.len() {
        let at = pos;
        let k = read_varint(data, &mut pos)?;
        let (field, wire) = (k >> 3, k & 7);
        let value = match wire {
            0 => Value::Varint(read_varint(data, &mut pos)?),
            1 => {
                let b = take(data, &mut pos, 8, at)?;
                Value::Fixed64(u64::from_le_bytes(b.try_into().unwrap_or([0; 8])))
            }
            2 => {
                let n = read_varint(data, &mut pos)?;
                let n = usize::try_from(n).map_err(|_| WireError::Truncated { at })?;
                Value::Bytes(take(data, &mut pos, n, at)?)
            }
            5 => {
                let b = take(data, &mut pos, 4, at)?;
                Value::Fixed32(u32::from_le_bytes(b.try_into().unwrap_or([0; 4])))
            }
            _ => return Err(WireError::WireType { wire, field, at }),
        };
        let field = u32::try_from(field).map_err(|_| WireError::WireType { wire, field, at })?;
        out.push((field, value));
    }
    Ok(out)
}

/// The last value of field `n` (proto3: the last one wins), if present.
pub fn get<'a>(fields: &[(u32, Value<'a>)], n: u32) -> Option<Value<'a>> {
    fields.iter().rev().find(|(f, _)| *f == n).map(|(_, v)| *v)
}

/// Field `n` as a `double`: 0.0 when absent (its default).
pub fn get_f64(fields: &[(u32, Value<'_>)], n: u32) -> f64 {
    get(fields, n).and_then(|v| v.f64()).unwrap_or(0.0)
}

/// Field `n` as a string or bytes: empty when absent.
pub fn get_bytes<'a>(fields: &[(u32, Value<'a>)], n: u32) -> &'a [u8] {
    match get(fields, n) {
        Some(Value::Bytes(b)) => b,
        _ => &[],
    }
}

/// Field `n` as a varint: 0 when absent.
pub fn get_uint(fields: &[(u32, Value<'_>)], n: u32) -> u64 {
    match get(fields, n) {
        Some(Value::Varint(v)) => v,
        _ => 0,
    }
}

/// Every value of the repeated field `n`, as bytes (submessages), in order.
pub fn repeated<'a>(fields: &[(u32, Value<'a>)], n: u32) -> Vec<&'a [u8]> {
    fields
        .iter()
        .filter(|(f, _)| *f == n)
        .filter_map(|(_, v)| match v {
            Value::Bytes(b) => Some(*b),
            _ => None,
        })
        .collect()
}

/// The `double` fields of the message a [`flat_descriptor_set`] declares (its last file's
/// messages), `(number, name)` in order.
pub fn flat_fields(set: &[u8]) -> Result<Vec<(u32, String)>, WireError> {
    let files = fields(set)?;
    let Some(file) = repeated(&files, 1).last().copied() else {
        return Ok(Vec::new());
    };
    let mut out = Vec::new();
    for m in repeated(&fields(file)?, 4) {
        for f in repeated(&fields(m)?, 2) {
            let f = fields(f)?;
            if get_uint(&f, 5) == 1 {
                let name = String::from_utf8_lossy(get_bytes(&f, 1)).into_owned();
                out.push((get_uint(&f, 3) as u32, name));
            }
        }
    }
    Ok(out)
}

/// A flat message read back: its doubles by name, and its timestamp `(seconds, nanos)`.
pub type FlatMessage = (std::collections::BTreeMap<String, f64>, (u64, u64));

/// A flat message (schema: `flat`, from [`flat_fields`]) read back: its doubles by name (0.0
/// where left out, proto3's default) and its timestamp `(seconds, nanos)`.
pub fn decode_flat(flat: &[(u32, String)], data: &[u8]) -> Result<FlatMessage, WireError> {
    let f = fields(data)?;
    let ts = fields(get_bytes(&f, 1))?;
    let values = flat
        .iter()
        .map(|(n, name)| (name.clone(), get_f64(&f, *n)))
        .collect();
    Ok((values, (get_uint(&ts, 1), get_uint(&ts, 2))))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn varints_are_base_128_little_endian() {
        for (v, want) in [
            (0u64, vec![0u8]),
            (1, vec![1]),
            (127, vec![0x7f]),
            (128, vec![0x80, 0x01]),
            (300, vec![0xac, 0x02]),
            (
                u64::MAX,
                vec![0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x01],
            ),
        ] {
            let mut b = Vec::new();
            varint(&mut b, v);
            assert_eq!(b, want, "{v}");
            assert_eq!(read_varint(&b, &mut 0), Ok(v));
        }
    }

    #[test]
    fn fields_read_back_with_long_submessages() {
        // A submessage of every length around the one-byte boundary of its length prefix.
        for n in [0usize, 1, 127, 128, 129, 300, 20_000] {
            let mut b = Vec::new();
            double(&mut b, 1, 1.5);
            message(&mut b, 2, |b| {
                for i in 0..n {
                    b.push(i as u8);
                }
            });
            string(&mut b, 3, "frame");
            uint(&mut b, 4, 7);
            fixed32(&mut b, 5, 9);
            double(&mut b, 6, 0.0);
            let f = fields(&b).unwrap();
            assert_eq!(f.len(), 5, "the 0.0 double is left out");
            assert_eq!(get_f64(&f, 1), 1.5);
            let body = get_bytes(&f, 2);
            assert_eq!(body.len(), n);
            assert!(body.iter().enumerate().all(|(i, &x)| x == i as u8));
            assert_eq!(get_bytes(&f, 3), b"frame");
            assert_eq!(get_uint(&f, 4), 7);
            assert_eq!(get(&f, 5), Some(Value::Fixed32(9)));
            assert_eq!(get_f64(&f, 6), 0.0);
        }
    }

    #[test]
    fn bad_bytes_are_errors() {
        assert_eq!(fields(&[0x0a, 5, 1]), Err(WireError::Truncated { at: 0 }));
        assert_eq!(fields(&[0x09, 1, 2]), Err(WireError::Truncated { at: 0 }));
        assert_eq!(fields(&[0x80]), Err(WireError::Truncated { at: 0 }));
        assert_eq!(
            fields(&[0x0b]),
            Err(WireError::WireType {
                wire: 3,
                field: 1,
                at: 0
            })
        );
        assert_eq!(
            fields(
                &[0x08; 1]
                    .iter()
                    .chain([0xff; 11].iter())
                    .copied()
                    .collect::<Vec<_>>()
            ),
            Err(WireError::VarintTooLong { at: 1 })
        );
    }

    #[test]
    fn a_flat_message_reads_back_by_its_descriptor() {
        let set = flat_descriptor_set("Example", ["t", "tau_1L", "tau_2R"]);
        let flat = flat_fields(&set).unwrap();
        let names: Vec<(u32, &str)> = flat.iter().map(|(n, s)| (*n, s.as_str())).collect();
        assert_eq!(names, [(2, "t"), (3, "tau_1L"), (4, "tau_2R")]);
        // The set holds timestamp.proto, then pmc/Example.proto importing it.
        let files = fields(&set).unwrap();
        let files = repeated(&files, 1);
        assert_eq!(files.len(), 2);
        assert_eq!(
            get_bytes(&fields(files[0]).unwrap(), 1),
            TIMESTAMP_FILE.as_bytes()
        );
        let own = fields(files[1]).unwrap();
        assert_eq!(get_bytes(&own, 3), TIMESTAMP_FILE.as_bytes());
        assert_eq!(get_bytes(&own, 12), b"proto3");
        let mut b = Vec::new();
        timestamp(&mut b, 1, 2, 500);
        double(&mut b, 2, 2.0000005);
        double(&mut b, 4, -1.25);
        let (v, ts) = decode_flat(&flat, &b).unwrap();
        assert_eq!(ts, (2, 500));
        assert_eq!((v["t"], v["tau_1L"], v["tau_2R"]), (2.0000005, 0.0, -1.25));
    }

    #[test]
    fn the_descriptors_name_their_message() {
        for d in [FRAME_TRANSFORMS, SCENE_UPDATE, POSE_IN_FRAME, LOG] {
            // FileDescriptorSet: repeated FileDescriptorProto file = 1; each names its package
            // (2) and declares its messages (4, DescriptorProto, name = 1).
            let files = fields(d.data).unwrap();
            let (package, short) = d.name.split_once('.').unwrap();
            let declared = repeated(&files, 1).into_iter().any(|file| {
                let f = fields(file).unwrap();
                get_bytes(&f, 2) == package.as_bytes()
                    && repeated(&f, 4)
                        .into_iter()
                        .any(|m| get_bytes(&fields(m).unwrap(), 1) == short.as_bytes())
            });
            assert!(declared, "{}", d.name);
        }
    }
}
