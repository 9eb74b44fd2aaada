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
//! channel). Chunked and compressed as `[output] compression` says (zstd by default), and
//! written as it is built ([`write_streamed`], a chunk at a time, to a file or into memory); the
//! caller writes a file to a temporary beside its target and renames it
//! when complete (`pmc_kin::io::Staged`), so the file is whole or absent.

use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::ops::ControlFlow;

use mcap::records::{MessageHeader, Metadata};
use mcap::{WriteOptions, Writer};
use serde::Deserialize;

use crate::channels::{Channel, Sample};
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

/// The messages `samples` of one `pmc.*` channel (protobuf: `timestamp = 1`, `t = 2`, field
/// `k` as `k + 3`), with their sequence numbers.
fn encode_messages(
    c: &Channel,
    samples: impl Iterator<Item = Sample>,
) -> Result<(Messages, Vec<u32>), CliError> {
    let samples: Vec<Sample> = samples.collect();
    let n = samples.len();
    // 9 bytes per double (a one-byte key up to field 15, two beyond), 10 for the timestamp.
    let mut out = Messages::with_capacity(n, n * (20 + 10 * c.fields.len()));
    let mut sequences = Vec::with_capacity(n);
    for m in samples {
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
        let sequence = m.sequence.saturating_mul(c.sequence_step.max(1));
        sequences.push(u32::try_from(sequence).unwrap_or(u32::MAX));
    }
    Ok((out, sequences))
}

/// Channels of Foxglove's schemas generated a cycle of the reference at a time, so that a
/// trace is written holding one cycle of them, not the whole run.
pub trait CyclicChannels: Sync {
    /// The channels, their messages empty: topics and schemas, in channel order.
    fn channels(&self) -> Vec<Encoded>;
    /// Number of cycles.
    fn cycles(&self) -> usize;
    /// The messages of cycle `cycle`, per channel in the order of [`CyclicChannels::channels`].
    fn cycle(&self, cycle: usize) -> Result<Vec<Messages>, CliError>;
}

/// Where one channel's messages come from, a batch at a time.
enum Feed<'a> {
    /// A `pmc.*` channel, a cycle of its repeat per batch.
    Own(&'a Channel<'a>),
    /// Channel `part` of the cyclic channels, a cycle per batch.
    Cyclic(usize),
    /// Messages already encoded, one batch.
    Fixed(&'a Messages),
}

/// One channel's messages in the merge: the batch in hand and the position in it.
struct ChannelCursor<'a> {
    feed: Feed<'a>,
    /// The batch in hand (`Own`, `Cyclic`) and its sequence numbers (`Own`).
    batch: Messages,
    sequences: Vec<u32>,
    /// Batches loaded so far.
    loaded: usize,
    /// Position in the batch.
    pos: usize,
    /// Messages of the channel before the one at `pos` (the sequence of `Cyclic` and `Fixed`).
    before: u32,
}

/// The cycle of the cyclic channels last generated, each channel's part until taken.
struct CycleCache {
    cycle: Option<usize>,
    parts: Vec<Option<Messages>>,
}

impl<'a> ChannelCursor<'a> {
    fn new(feed: Feed<'a>) -> Self {
        ChannelCursor {
            // Fixed messages are their one batch, in hand from the start.
            loaded: usize::from(matches!(feed, Feed::Fixed(_))),
            feed,
            batch: Messages::default(),
            sequences: Vec::new(),
            pos: 0,
            before: 0,
        }
    }

    fn messages(&self) -> &Messages {
        match self.feed {
            Feed::Fixed(m) => m,
            _ => &self.batch,
        }
    }

    /// The message at the cursor: log time, bytes, sequence.
    fn head(&self) -> Option<(u64, &[u8], u32)> {
        let (ns, data) = self.messages().get(self.pos)?;
        let sequence = match self.feed {
            Feed::Own(_) => self.sequences[self.pos],
            _ => self.before,
        };
        Some((ns, data, sequence))
    }

    /// Load batches until one has a message at the cursor or none is left.
    fn fill(
        &mut self,
        cyclic: Option<&dyn CyclicChannels>,
        cache: &mut CycleCache,
    ) -> Result<(), CliError> {
        while self.pos >= self.messages().len() {
            let batches = match self.feed {
                Feed::Own(c) => c.repeat.cycles.max(1),
                Feed::Cyclic(_) => cyclic.map_or(0, |c| c.cycles()),
                Feed::Fixed(_) => 1,
            };
            if self.loaded >= batches {
                return Ok(());
            }
            let cycle = self.loaded;
            self.loaded += 1;
            self.pos = 0;
            match self.feed {
                Feed::Own(c) => {
                    (self.batch, self.sequences) = encode_messages(c, c.messages_of_cycle(cycle))?;
                }
                Feed::Cyclic(part) => {
                    let Some(source) = cyclic else {
                        return Ok(());
                    };
                    let taken = cache.parts.get_mut(part).and_then(Option::take);
                    self.batch = match taken {
                        Some(m) if cache.cycle == Some(cycle) => m,
                        _ => {
                            cache.parts = source.cycle(cycle)?.into_iter().map(Some).collect();
                            cache.cycle = Some(cycle);
                            cache
                                .parts
                                .get_mut(part)
                                .and_then(Option::take)
                                .unwrap_or_default()
                        }
                    };
                }
                Feed::Fixed(_) => {}
            }
        }
        Ok(())
    }

    /// Step past the message at the cursor.
    fn advance(
        &mut self,
        cyclic: Option<&dyn CyclicChannels>,
        cache: &mut CycleCache,
    ) -> Result<(), CliError> {
        self.pos += 1;
        self.before = self.before.saturating_add(1);
        self.fill(cyclic, cache)
    }
}

/// Every message of `channels` and `encoded`, in time order across channels (at equal times,
/// channels in the order of [`channel_infos`]), to `visit`, which may end the walk early
/// (`ControlFlow::Break`) or with an error. The one source of the messages of both the MCAP
/// trace and the live view.
pub fn for_each_message(
    channels: &[Channel],
    encoded: &[Encoded],
    visit: impl FnMut(Message<'_>) -> Result<ControlFlow<()>, CliError>,
) -> Result<(), CliError> {
    for_each_message_streamed(channels, None, encoded, visit)
}

/// [`for_each_message`] of `channels` (`pmc.*`), then the `cyclic` channels, then `encoded`
/// (in the order of [`channel_infos`] of the three), merged by time as they are generated:
/// each `pmc.*` channel and the cyclic ones a cycle at a time, so that the memory held is a
/// cycle of each, not the run.
pub fn for_each_message_streamed(
    channels: &[Channel],
    cyclic: Option<&dyn CyclicChannels>,
    encoded: &[Encoded],
    mut visit: impl FnMut(Message<'_>) -> Result<ControlFlow<()>, CliError>,
) -> Result<(), CliError> {
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    let parts = cyclic.map_or(0, |c| c.channels().len());
    let mut cursors: Vec<ChannelCursor> = channels
        .iter()
        .map(|c| ChannelCursor::new(Feed::Own(c)))
        .chain((0..parts).map(|p| ChannelCursor::new(Feed::Cyclic(p))))
        .chain(
            encoded
                .iter()
                .map(|e| ChannelCursor::new(Feed::Fixed(&e.messages))),
        )
        .collect();
    let mut cache = CycleCache {
        cycle: None,
        parts: Vec::new(),
    };
    // The next message of every channel, by (log time, channel).
    let mut heap = BinaryHeap::with_capacity(cursors.len());
    for (i, c) in cursors.iter_mut().enumerate() {
        c.fill(cyclic, &mut cache)?;
        if let Some((ns, _, _)) = c.head() {
            heap.push(Reverse((ns, i)));
        }
    }
    while let Some(Reverse((ns, i))) = heap.pop() {
        let cursor = &mut cursors[i];
        if let Some((log_time, data, sequence)) = cursor.head() {
            let message = Message {
                channel: i,
                log_time,
                sequence,
                data,
            };
            if visit(message)?.is_break() {
                return Ok(());
            }
        }
        debug_assert!(cursor.head().is_some_and(|(t, _, _)| t == ns));
        cursor.advance(cyclic, &mut cache)?;
        if let Some((next, _, _)) = cursor.head() {
            heap.push(Reverse((next, i)));
        }
    }
    Ok(())
}

/// Messages written between polls of [`pmc_kin::interrupt`].
const INTERRUPT_POLL_MESSAGES: usize = 4096;

/// The MCAP file of `channels` (`pmc.*`), `encoded` (Foxglove) and `metadata`, messages in time
/// order across channels (at equal times, channels in their order, `channels` first), written
/// to `out` by the `mcap` crate's [`Writer`] as it goes (a chunk, 1 MiB at most, is all it
/// holds back); `out` is given back at the end. Ctrl-C or SIGTERM stops it
/// ([`CliError::Interrupted`]).
/// The `cyclic` channels (if any) are generated a cycle at a time between `channels` and
/// `encoded` ([`for_each_message_streamed`]), so the memory is that of a cycle.
pub fn write_streamed<W: Write + Seek>(
    out: W,
    channels: &[Channel],
    cyclic: Option<&dyn CyclicChannels>,
    encoded: &[Encoded],
    metadata: &[MetadataRecord],
    compression: Compression,
) -> Result<W, CliError> {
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
    let mut writer = Writer::with_options(out, options)?;
    let mut ids = Vec::with_capacity(channels.len() + encoded.len());
    let all: Vec<Encoded> = cyclic.map(|c| c.channels()).unwrap_or_default();
    let infos = channel_infos(channels, &all)
        .into_iter()
        .chain(channel_infos(&[], encoded));
    for c in infos {
        let schema_id = writer.add_schema(c.schema_name, c.schema_encoding, &c.schema)?;
        ids.push(writer.add_channel(schema_id, c.topic, c.message_encoding, &c.metadata)?);
    }
    let mut written = 0usize;
    for_each_message_streamed(channels, cyclic, encoded, |m| {
        written += 1;
        if written.is_multiple_of(INTERRUPT_POLL_MESSAGES) && pmc_kin::interrupt::requested() {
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
    Ok(writer.into_inner())
}
