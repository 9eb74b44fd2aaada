//! The MCAP trace: channels and metadata records. Every message is Protocol Buffers
//! (`message_encoding = "protobuf"`, Foxglove's native and fastest encoding; the schema a
//! `FileDescriptorSet`, `schema_encoding = "protobuf"`: [`crate::protobuf`]). Two kinds of
//! channel: the `pmc.*` channels of numbers ([`Channel`], one flat message per sample:
//! `timestamp = 1`, `t = 2`, then the channel's fields from 3 in order, all `double`; schema
//! built at run time, [`crate::protobuf::flat_descriptor_set`]; each field's meaning and unit in
//! the channel's metadata, [`channel_metadata`]), and the channels of Foxglove's well-known
//! schemas ([`Encoded`], built by [`crate::foxglove`]). Log and publish times are the message's
//! time in nanoseconds, and every message carries it as `timestamp`
//! (`google.protobuf.Timestamp`); a `pmc.*` message's `sequence` is its sample index
//! (`cycle * samples + k` when the channel repeats over cycles, with gaps in a decimated
//! channel). Built in memory, chunked and compressed as `[output] compression` says (zstd by
//! default); the caller writes the bytes with `pmc_kin::io::write_atomic` so the file is whole or
//! absent.

use std::collections::BTreeMap;
use std::io::Cursor;
use std::ops::ControlFlow;

use mcap::records::{MessageHeader, Metadata};
use mcap::{WriteOptions, Writer};
use rayon::prelude::*;
use serde::Deserialize;

use crate::channels::Channel;
use crate::error::CliError;
use crate::protobuf::{self as pb, Descriptor};

/// One metadata record: a name and string key-value pairs.
pub type MetadataRecord = (String, BTreeMap<String, String>);

/// Compression of the trace's chunks (`[output] compression`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Compression {
    /// Zstandard, level 1 (default): the smallest files, read by every MCAP reader.
    #[default]
    Zstd,
    /// LZ4: faster to write and read, larger.
    Lz4,
    /// No compression.
    None,
}

impl Compression {
    fn to_mcap(self) -> Option<mcap::Compression> {
        match self {
            Compression::Zstd => Some(mcap::Compression::Zstd),
            Compression::Lz4 => Some(mcap::Compression::Lz4),
            Compression::None => None,
        }
    }
}

/// The encoded messages of one channel with their log times (ns), in time order, in one buffer.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Messages {
    data: Vec<u8>,
    /// `(log time (ns), end of the message in data)`.
    index: Vec<(u64, usize)>,
}

impl Messages {
    /// Room for `messages` messages of `bytes` bytes in all.
    pub fn with_capacity(messages: usize, bytes: usize) -> Self {
        Messages {
            data: Vec::with_capacity(bytes),
            index: Vec::with_capacity(messages),
        }
    }

    /// Appends one message at `log_time` (ns), written by `encode`.
    pub fn push(&mut self, log_time: u64, encode: impl FnOnce(&mut Vec<u8>)) {
        encode(&mut self.data);
        self.index.push((log_time, self.data.len()));
    }

    /// Number of messages.
    pub fn len(&self) -> usize {
        self.index.len()
    }

    /// No message.
    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    /// Message `k`: its log time (ns) and bytes.
    pub fn get(&self, k: usize) -> Option<(u64, &[u8])> {
        let &(ns, end) = self.index.get(k)?;
        let start = if k == 0 { 0 } else { self.index[k - 1].1 };
        Some((ns, &self.data[start..end]))
    }

    /// Every message, `(log time (ns), bytes)`, in order.
    pub fn iter(&self) -> impl Iterator<Item = (u64, &[u8])> + '_ {
        (0..self.len()).filter_map(|k| self.get(k))
    }

    /// Bytes of all messages.
    pub fn bytes(&self) -> usize {
        self.data.len()
    }
}

/// A channel of one of Foxglove's well-known schemas, its messages already encoded (protobuf).
#[derive(Clone, Debug, PartialEq)]
pub struct Encoded {
    /// Topic, e.g. `/tf`.
    pub topic: &'static str,
    /// Its schema, e.g. [`crate::protobuf::FRAME_TRANSFORMS`].
    pub schema: Descriptor,
    /// The messages, in time order.
    pub messages: Messages,
}

/// Trajectory time `t` (s) as an MCAP time (ns).
pub fn nanoseconds(t: f64) -> Result<u64, CliError> {
    let ns = (t * 1e9).round();
    if t.is_finite() && ns >= 0.0 && ns < u64::MAX as f64 {
        Ok(ns as u64)
    } else {
        Err(CliError::Time(t))
    }
}

/// A time (ns) as seconds and nanoseconds (`google.protobuf.Timestamp`, Foxglove's `time`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Timestamp {
    /// Whole seconds.
    pub sec: u64,
    /// Nanoseconds, `0..1e9`.
    pub nsec: u32,
}

impl Timestamp {
    /// The time `ns` nanoseconds after zero.
    pub fn from_ns(ns: u64) -> Self {
        Timestamp {
            sec: ns / 1_000_000_000,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// One channel of a trace as advertised: topic, encodings, schema name and schema (bytes).
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelInfo {
    /// Topic, e.g. `/tf`.
    pub topic: &'static str,
    /// Message encoding: `protobuf`.
    pub message_encoding: &'static str,
    /// Schema encoding: `protobuf`.
    pub schema_encoding: &'static str,
    /// Schema name, e.g. `foxglove.FrameTransforms` or `pmc.MotorTorque`.
    pub schema_name: &'static str,
    /// The schema: a serialized `FileDescriptorSet`.
    pub schema: Vec<u8>,
    /// The channel's MCAP metadata: for a `pmc.*` channel, [`channel_metadata`].
    pub metadata: BTreeMap<String, String>,
}

/// What a `pmc.*` channel's messages mean, as its MCAP channel metadata: `description` (one
/// message), and `field.NAME` = `NUMBER: meaning (unit)` for `t` and every field (the protobuf
/// schema carries names and numbers, not meanings).
pub fn channel_metadata(c: &Channel) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    out.insert("description".into(), c.description.clone());
    out.insert("field.t".into(), "2: time (s)".into());
    for (k, f) in c.fields.iter().enumerate() {
        out.insert(
            format!("field.{}", f.name),
            format!("{}: {}", k + 3, f.description),
        );
    }
    out
}

/// A `pmc.*` channel's schema: [`pb::flat_descriptor_set`] of its fields after `t`.
fn schema(c: &Channel) -> Vec<u8> {
    let short = c.schema_name.strip_prefix("pmc.").unwrap_or(c.schema_name);
    let names = std::iter::once("t").chain(c.fields.iter().map(|f| f.name.as_str()));
    pb::flat_descriptor_set(short, names)
}

/// The channels of a trace, `channels` (`pmc.*`) then `encoded` (Foxglove): the index of a
/// channel here is [`Message::channel`].
pub fn channel_infos(channels: &[Channel], encoded: &[Encoded]) -> Vec<ChannelInfo> {
    let mut out = Vec::with_capacity(channels.len() + encoded.len());
    for c in channels {
        out.push(ChannelInfo {
            topic: c.topic,
            message_encoding: "protobuf",
            schema_encoding: "protobuf",
            schema_name: c.schema_name,
            schema: schema(c),
            metadata: channel_metadata(c),
        });
    }
    for e in encoded {
        out.push(ChannelInfo {
            topic: e.topic,
            message_encoding: "protobuf",
            schema_encoding: "protobuf",
            schema_name: e.schema.name,
            schema: e.schema.data.to_vec(),
            metadata: BTreeMap::new(),
        });
    }
    out
}

/// One message of a trace, as written to the MCAP file and streamed by the live view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Message<'a> {
    /// Index of its channel in [`channel_infos`].
    pub channel: usize,
    /// Log (and publish) time (ns).
    pub log_time: u64,
    /// Sequence number within its channel.
    pub sequence: u32,
    /// The message (protobuf).
    pub data: &'a [u8],
}

/// The messages of one `pmc.*` channel (protobuf: `timestamp = 1`, `t = 2`, field `k` as
/// `k + 3`), over every cycle of its repeat, with their sequence numbers.
fn encode_messages(c: &Channel) -> Result<(Messages, Vec<u32>), CliError> {
    // 9 bytes per double (a one-byte key up to field 15, two beyond), 10 for the timestamp.
    let n = c.messages().count();
    let mut out = Messages::with_capacity(n, n * (20 + 10 * c.fields.len()));
    let mut sequences = Vec::with_capacity(n);
    for (i, m) in c.messages().enumerate() {
        // Ctrl-C: a large trace stops within milliseconds.
        if i % 4096 == 4095 && pmc_kin::interrupt::requested() {
            return Err(CliError::Interrupted);
        }
        let ns = nanoseconds(m.time)?;
        let values = (c.values)(m.k);
        let ts = Timestamp::from_ns(ns);
        out.push(ns, |b| {
            pb::timestamp(b, 1, ts.sec, ts.nsec);
            pb::double(b, 2, m.time);
            for (k, v) in values.iter().enumerate() {
                pb::double(b, k as u32 + 3, *v);
            }
        });
        sequences.push(u32::try_from(m.sequence).unwrap_or(u32::MAX));
    }
    Ok((out, sequences))
}

/// Every message of `channels` and `encoded`, in time order across channels (at equal times,
/// channels in the order of [`channel_infos`]), to `visit`, which may end the walk early
/// (`ControlFlow::Break`) or with an error. The one source of the messages of both the MCAP
/// trace and the live view. The `pmc.*` channels are encoded first, in parallel (rayon), then
/// merged by time.
pub fn for_each_message(
    channels: &[Channel],
    encoded: &[Encoded],
    mut visit: impl FnMut(Message<'_>) -> Result<ControlFlow<()>, CliError>,
) -> Result<(), CliError> {
    let own: Vec<(Messages, Vec<u32>)> = channels
        .par_iter()
        .map(encode_messages)
        .collect::<Result<_, _>>()?;
    // (time, channel, message index), stably sorted by (time, channel).
    let mut order = Vec::with_capacity(
        own.iter().map(|(m, _)| m.len()).sum::<usize>()
            + encoded.iter().map(|e| e.messages.len()).sum::<usize>(),
    );
    let all = own
        .iter()
        .map(|(m, _)| m)
        .chain(encoded.iter().map(|e| &e.messages));
    for (i, messages) in all.enumerate() {
        for (k, (ns, _)) in messages.iter().enumerate() {
            order.push((ns, i as u32, k as u32));
        }
    }
    order.sort_unstable();
    for (ns, i, k) in order {
        let (i, k) = (i as usize, k as usize);
        let (messages, sequence) = match own.get(i) {
            Some((m, sequences)) => (m, sequences[k]),
            None => (&encoded[i - own.len()].messages, k as u32),
        };
        let data = messages.get(k).map_or(&[][..], |(_, d)| d);
        let message = Message {
            channel: i,
            log_time: ns,
            sequence,
            data,
        };
        if visit(message)?.is_break() {
            break;
        }
    }
    Ok(())
}

/// The MCAP file of `channels` (`pmc.*`), `encoded` (Foxglove) and `metadata`, messages in time
/// order across channels (at equal times, channels in their order, `channels` first), written by
/// the `mcap` crate's [`Writer`].
pub fn to_bytes(
    channels: &[Channel],
    encoded: &[Encoded],
    metadata: &[MetadataRecord],
    compression: Compression,
) -> Result<Vec<u8>, CliError> {
    let options = WriteOptions::new()
        .compression(compression.to_mcap())
        // zstd level 1: on pmc's traces faster than the default (3) and no larger
        // (`examples/trace_cost.rs` prints both); the crate gives lz4 the same level, its fast mode.
        .compression_level(1)
        // zstd on the calling thread: a trace is a few 1 MiB chunks, too few for the crate's
        // default of one zstd worker per physical core to gain from its threads, and the hand-off
        // costs more than it saves (`examples/trace_cost.rs` times the trace).
        .compression_threads(0)
        .library(format!("pmc {}", crate::VERSION));
    let mut writer = Writer::with_options(Cursor::new(Vec::new()), options)?;
    let mut ids = Vec::with_capacity(channels.len() + encoded.len());
    for c in channel_infos(channels, encoded) {
        let schema_id = writer.add_schema(c.schema_name, c.schema_encoding, &c.schema)?;
        ids.push(writer.add_channel(schema_id, c.topic, c.message_encoding, &c.metadata)?);
    }
    let mut written = 0_usize;
    for_each_message(channels, encoded, |m| {
        // Ctrl-C: a large trace stops within milliseconds (nothing is written then).
        written += 1;
        if written.is_multiple_of(4096) && pmc_kin::interrupt::requested() {
            return Err(CliError::Interrupted);
        }
        let header = MessageHeader {
            channel_id: ids[m.channel],
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.log_time,
        };
        writer.write_to_known_channel(&header, m.data)?;
        Ok(ControlFlow::Continue(()))
    })?;
    for (name, map) in metadata {
        writer.write_metadata(&Metadata {
            name: name.clone(),
            metadata: map.clone(),
        })?;
    }
    writer.finish()?;
    Ok(writer.into_inner().into_inner())
}
