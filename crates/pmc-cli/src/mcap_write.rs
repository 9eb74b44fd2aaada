//! The MCAP container (format version 0, <https://mcap.dev/spec>), written by hand: the
//! records pmc's traces need, nothing more. Messages are appended to in-memory chunks of about
//! [`CHUNK_BYTES`]; [`McapWriter::finish`] compresses the chunks in parallel (rayon; zstd level 1
//! or LZ4 frames, or none) and lays out the file: magic, header, schemas and channels, each
//! chunk followed by its message indexes, metadata, data end (with the data section's CRC-32),
//! then the summary (schemas, channels, statistics, chunk and metadata indexes, summary offsets)
//! and the footer (with the summary's CRC-32).
//!
//! Why not the `mcap` crate's writer: it streams every record field by field through its
//! compressor (seven small writes per message) on one thread; on a simulation trace
//! (`examples/trace_cost.rs`) that per-message cost and the serial compression were most of the
//! trace's time. The `mcap` crate still reads the traces back in the tests.

use std::collections::BTreeMap;
use std::io::Write;

use rayon::prelude::*;

use crate::error::CliError;

/// The file's first and last eight bytes.
const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Uncompressed bytes after which a chunk is closed: several chunks per trace so that they
/// compress in parallel, large enough that per-chunk costs stay small.
pub const CHUNK_BYTES: usize = 256 * 1024;

/// zstd's level for the chunks: 1, its fastest standard level; the negative ("fast") levels
/// were no faster on pmc's traces within the machine's noise and give larger files
/// (`examples/trace_cost.rs`).
pub const ZSTD_LEVEL: i32 = 1;

/// Record opcodes (MCAP spec).
mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const MESSAGE_INDEX: u8 = 0x07;
    pub const CHUNK_INDEX: u8 = 0x08;
    pub const STATISTICS: u8 = 0x0B;
    pub const METADATA: u8 = 0x0C;
    pub const METADATA_INDEX: u8 = 0x0D;
    pub const SUMMARY_OFFSET: u8 = 0x0E;
    pub const DATA_END: u8 = 0x0F;
}

/// How chunks are compressed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ChunkCompression {
    /// Zstandard, level [`ZSTD_LEVEL`].
    Zstd,
    /// LZ4 frames, level 1, no block checksums (the chunk carries a CRC).
    Lz4,
    /// Stored as is.
    None,
}

impl ChunkCompression {
    fn name(self) -> &'static str {
        match self {
            ChunkCompression::Zstd => "zstd",
            ChunkCompression::Lz4 => "lz4",
            ChunkCompression::None => "",
        }
    }

    fn compress(self, data: &[u8]) -> Result<Vec<u8>, CliError> {
        match self {
            ChunkCompression::Zstd => {
                zstd::bulk::compress(data, ZSTD_LEVEL).map_err(CliError::Mcap)
            }
            ChunkCompression::Lz4 => {
                let mut enc = lz4::EncoderBuilder::new()
                    .level(1)
                    .block_checksum(lz4::liblz4::BlockChecksum::NoBlockChecksum)
                    .build(Vec::with_capacity(data.len() / 2))
                    .map_err(CliError::Mcap)?;
                enc.write_all(data).map_err(CliError::Mcap)?;
                let (out, result) = enc.finish();
                result.map_err(CliError::Mcap)?;
                Ok(out)
            }
            ChunkCompression::None => Ok(Vec::new()),
        }
    }
}

/// One channel as declared: topic, message encoding, schema and MCAP metadata.
#[derive(Clone, Copy, Debug)]
pub struct ChannelDecl<'a> {
    /// Topic.
    pub topic: &'a str,
    /// Message encoding, e.g. `protobuf`.
    pub message_encoding: &'a str,
    /// Schema name.
    pub schema_name: &'a str,
    /// Schema encoding, e.g. `protobuf`.
    pub schema_encoding: &'a str,
    /// The schema's bytes.
    pub schema: &'a [u8],
    /// The channel's metadata.
    pub metadata: &'a BTreeMap<String, String>,
}

/// A chunk being filled: its records (uncompressed), time bounds and message index.
#[derive(Default)]
struct OpenChunk {
    records: Vec<u8>,
    start: u64,
    end: u64,
    /// Per channel id: `(log time, offset of the message record in records)`.
    index: BTreeMap<u16, Vec<(u64, u64)>>,
}

/// An MCAP file being written in memory: [`McapWriter::new`], [`McapWriter::message`] for every
/// message in log-time order, [`McapWriter::finish`].
pub struct McapWriter<'a> {
    library: String,
    channels: Vec<ChannelDecl<'a>>,
    /// Schema id (1, 2, ..) of each channel, equal schemas shared.
    schema_of: Vec<u16>,
    chunks: Vec<OpenChunk>,
    open: OpenChunk,
    counts: Vec<u64>,
}

impl<'a> McapWriter<'a> {
    /// A file of `channels` (channel id = index), written by `library`.
    pub fn new(library: String, channels: Vec<ChannelDecl<'a>>) -> Result<Self, CliError> {
        if channels.len() > usize::from(u16::MAX) {
            return Err(too_large("more than 65535 channels"));
        }
        let mut schema_of = Vec::with_capacity(channels.len());
        let mut seen: Vec<(&str, &str, &[u8])> = Vec::new();
        for c in &channels {
            let key = (c.schema_name, c.schema_encoding, c.schema);
            let id = match seen.iter().position(|s| *s == key) {
                Some(i) => i,
                None => {
                    seen.push(key);
                    seen.len() - 1
                }
            };
            schema_of.push(id as u16 + 1);
        }
        let counts = vec![0; channels.len()];
        Ok(McapWriter {
            library,
            channels,
            schema_of,
            chunks: Vec::new(),
            open: OpenChunk::default(),
            counts,
        })
    }

    /// Appends one message of channel `channel` (an index of the channels given to `new`).
    pub fn message(&mut self, channel: u16, sequence: u32, log_time: u64, data: &[u8]) {
        let c = &mut self.open;
        if c.records.is_empty() {
            c.records.reserve(CHUNK_BYTES + 4096);
            (c.start, c.end) = (log_time, log_time);
        }
        c.start = c.start.min(log_time);
        c.end = c.end.max(log_time);
        let offset = c.records.len() as u64;
        c.index.entry(channel).or_default().push((log_time, offset));
        let r = &mut c.records;
        r.push(op::MESSAGE);
        r.extend_from_slice(&(22 + data.len() as u64).to_le_bytes());
        r.extend_from_slice(&channel.to_le_bytes());
        r.extend_from_slice(&sequence.to_le_bytes());
        r.extend_from_slice(&log_time.to_le_bytes());
        r.extend_from_slice(&log_time.to_le_bytes());
        r.extend_from_slice(data);
        if let Some(n) = self.counts.get_mut(usize::from(channel)) {
            *n += 1;
        }
        if c.records.len() >= CHUNK_BYTES {
            self.chunks.push(std::mem::take(&mut self.open));
        }
    }

    /// The whole file, with `metadata` records, its chunks compressed with `compression`.
    pub fn finish(
        mut self,
        metadata: &[(String, BTreeMap<String, String>)],
        compression: ChunkCompression,
    ) -> Result<Vec<u8>, CliError> {
        if !self.open.records.is_empty() {
            self.chunks.push(std::mem::take(&mut self.open));
        }
        let compressed: Vec<Vec<u8>> = self
            .chunks
            .par_iter()
            .map(|c| compression.compress(&c.records))
            .collect::<Result<_, _>>()?;
        let size = match compression {
            ChunkCompression::None => self.chunks.iter().map(|c| c.records.len()).sum(),
            _ => compressed.iter().map(Vec::len).sum::<usize>(),
        } + 64 * 1024;
        let mut f = Vec::with_capacity(size);
        f.extend_from_slice(MAGIC);
        let mut body = Vec::new();
        put_str(&mut body, "")?;
        put_str(&mut body, &self.library)?;
        record(&mut f, op::HEADER, &body);
        self.schemas(&mut f)?;
        self.channels(&mut f)?;
        let mut chunk_indexes = Vec::with_capacity(self.chunks.len());
        for (c, data) in self.chunks.iter().zip(&compressed) {
            // Stored chunks are their records as they are (not copied first).
            let data = match compression {
                ChunkCompression::None => &c.records,
                _ => data,
            };
            chunk_indexes.push(write_chunk(&mut f, c, data, compression)?);
        }
        let mut metadata_indexes = Vec::with_capacity(metadata.len());
        for (name, map) in metadata {
            let at = f.len() as u64;
            let mut body = Vec::new();
            put_str(&mut body, name)?;
            put_map(&mut body, map)?;
            record(&mut f, op::METADATA, &body);
            metadata_indexes.push((at, f.len() as u64 - at, name.as_str()));
        }
        let crc = crc32fast::hash(&f);
        record(&mut f, op::DATA_END, &crc.to_le_bytes());
        self.summary(&mut f, &chunk_indexes, &metadata_indexes, metadata.len())?;
        Ok(f)
    }

    /// The schema records, each once.
    fn schemas(&self, f: &mut Vec<u8>) -> Result<(), CliError> {
        let mut written = Vec::new();
        for (c, &id) in self.channels.iter().zip(&self.schema_of) {
            if written.contains(&id) {
                continue;
            }
            written.push(id);
            let mut body = Vec::with_capacity(c.schema.len() + 64);
            body.extend_from_slice(&id.to_le_bytes());
            put_str(&mut body, c.schema_name)?;
            put_str(&mut body, c.schema_encoding)?;
            put_bytes(&mut body, c.schema)?;
            record(f, op::SCHEMA, &body);
        }
        Ok(())
    }

    /// The channel records.
    fn channels(&self, f: &mut Vec<u8>) -> Result<(), CliError> {
        for (id, (c, schema)) in self.channels.iter().zip(&self.schema_of).enumerate() {
            let mut body = Vec::with_capacity(128);
            body.extend_from_slice(&(id as u16).to_le_bytes());
            body.extend_from_slice(&schema.to_le_bytes());
            put_str(&mut body, c.topic)?;
            put_str(&mut body, c.message_encoding)?;
            put_map(&mut body, c.metadata)?;
            record(f, op::CHANNEL, &body);
        }
        Ok(())
    }

    /// The summary section (schemas, channels, statistics, chunk and metadata indexes), its
    /// summary offsets, the footer and the closing magic.
    fn summary(
        &self,
        f: &mut Vec<u8>,
        chunk_indexes: &[Vec<u8>],
        metadata_indexes: &[(u64, u64, &str)],
        metadata_count: usize,
    ) -> Result<(), CliError> {
        let summary_start = f.len() as u64;
        let mut groups = Vec::new();
        let at = f.len();
        self.schemas(f)?;
        groups.push((op::SCHEMA, at, f.len()));
        let at = f.len();
        self.channels(f)?;
        groups.push((op::CHANNEL, at, f.len()));
        let at = f.len();
        record(f, op::STATISTICS, &self.statistics(metadata_count)?);
        groups.push((op::STATISTICS, at, f.len()));
        let at = f.len();
        for body in chunk_indexes {
            record(f, op::CHUNK_INDEX, body);
        }
        groups.push((op::CHUNK_INDEX, at, f.len()));
        let at = f.len();
        for (offset, length, name) in metadata_indexes {
            let mut body = Vec::new();
            body.extend_from_slice(&offset.to_le_bytes());
            body.extend_from_slice(&length.to_le_bytes());
            put_str(&mut body, name)?;
            record(f, op::METADATA_INDEX, &body);
        }
        groups.push((op::METADATA_INDEX, at, f.len()));
        let offsets_start = f.len() as u64;
        for (opcode, start, end) in groups.into_iter().filter(|(_, s, e)| e > s) {
            let mut body = vec![opcode];
            body.extend_from_slice(&(start as u64).to_le_bytes());
            body.extend_from_slice(&((end - start) as u64).to_le_bytes());
            record(f, op::SUMMARY_OFFSET, &body);
        }
        f.push(op::FOOTER);
        f.extend_from_slice(&20u64.to_le_bytes());
        f.extend_from_slice(&summary_start.to_le_bytes());
        f.extend_from_slice(&offsets_start.to_le_bytes());
        let crc = crc32fast::hash(&f[summary_start as usize..]);
        f.extend_from_slice(&crc.to_le_bytes());
        f.extend_from_slice(MAGIC);
        Ok(())
    }

    /// The statistics record's body.
    fn statistics(&self, metadata_count: usize) -> Result<Vec<u8>, CliError> {
        let all = self.chunks.iter().filter(|c| !c.records.is_empty());
        let start = all.clone().map(|c| c.start).min().unwrap_or(0);
        let end = all.map(|c| c.end).max().unwrap_or(0);
        let schemas = self.schema_of.iter().max().copied().unwrap_or(0);
        let mut b = Vec::with_capacity(64 + 10 * self.counts.len());
        b.extend_from_slice(&self.counts.iter().sum::<u64>().to_le_bytes());
        b.extend_from_slice(&schemas.to_le_bytes());
        b.extend_from_slice(&(self.channels.len() as u32).to_le_bytes());
        b.extend_from_slice(&0u32.to_le_bytes()); // attachments
        b.extend_from_slice(&len32(metadata_count)?.to_le_bytes());
        b.extend_from_slice(&len32(self.chunks.len())?.to_le_bytes());
        b.extend_from_slice(&start.to_le_bytes());
        b.extend_from_slice(&end.to_le_bytes());
        let counts: Vec<(u16, u64)> = (0..self.counts.len())
            .filter(|&i| self.counts[i] > 0)
            .map(|i| (i as u16, self.counts[i]))
            .collect();
        b.extend_from_slice(&len32(10 * counts.len())?.to_le_bytes());
        for (id, n) in counts {
            b.extend_from_slice(&id.to_le_bytes());
            b.extend_from_slice(&n.to_le_bytes());
        }
        Ok(b)
    }
}

/// Writes one chunk record (`data`: its records compressed) and its message indexes; returns
/// the body of its chunk index record.
fn write_chunk(
    f: &mut Vec<u8>,
    c: &OpenChunk,
    data: &[u8],
    compression: ChunkCompression,
) -> Result<Vec<u8>, CliError> {
    let chunk_start = f.len() as u64;
    let mut head = Vec::with_capacity(64);
    head.extend_from_slice(&c.start.to_le_bytes());
    head.extend_from_slice(&c.end.to_le_bytes());
    head.extend_from_slice(&(c.records.len() as u64).to_le_bytes());
    head.extend_from_slice(&crc32fast::hash(&c.records).to_le_bytes());
    put_str(&mut head, compression.name())?;
    head.extend_from_slice(&(data.len() as u64).to_le_bytes());
    f.push(op::CHUNK);
    f.extend_from_slice(&((head.len() + data.len()) as u64).to_le_bytes());
    f.extend_from_slice(&head);
    f.extend_from_slice(data);
    let chunk_length = f.len() as u64 - chunk_start;
    let index_start = f.len() as u64;
    let mut offsets = Vec::with_capacity(10 * c.index.len());
    for (channel, entries) in &c.index {
        offsets.extend_from_slice(&channel.to_le_bytes());
        offsets.extend_from_slice(&(f.len() as u64).to_le_bytes());
        let mut body = Vec::with_capacity(6 + 16 * entries.len());
        body.extend_from_slice(&channel.to_le_bytes());
        body.extend_from_slice(&len32(16 * entries.len())?.to_le_bytes());
        for (t, offset) in entries {
            body.extend_from_slice(&t.to_le_bytes());
            body.extend_from_slice(&offset.to_le_bytes());
        }
        record(f, op::MESSAGE_INDEX, &body);
    }
    let mut b = Vec::with_capacity(96 + offsets.len());
    b.extend_from_slice(&c.start.to_le_bytes());
    b.extend_from_slice(&c.end.to_le_bytes());
    b.extend_from_slice(&chunk_start.to_le_bytes());
    b.extend_from_slice(&chunk_length.to_le_bytes());
    b.extend_from_slice(&len32(offsets.len())?.to_le_bytes());
    b.extend_from_slice(&offsets);
    b.extend_from_slice(&(f.len() as u64 - index_start).to_le_bytes());
    put_str(&mut b, compression.name())?;
    b.extend_from_slice(&(data.len() as u64).to_le_bytes());
    b.extend_from_slice(&(c.records.len() as u64).to_le_bytes());
    Ok(b)
}

/// One record: opcode, length (u64) and body.
fn record(f: &mut Vec<u8>, opcode: u8, body: &[u8]) {
    f.push(opcode);
    f.extend_from_slice(&(body.len() as u64).to_le_bytes());
    f.extend_from_slice(body);
}

fn too_large(what: &str) -> CliError {
    CliError::Mcap(std::io::Error::other(format!("{what}: too large for MCAP")))
}

/// A length as MCAP's u32 prefix.
fn len32(n: usize) -> Result<u32, CliError> {
    u32::try_from(n).map_err(|_| too_large("a string, map or array over 4 GiB"))
}

/// A string: u32 length and UTF-8 bytes.
fn put_str(b: &mut Vec<u8>, s: &str) -> Result<(), CliError> {
    put_bytes(b, s.as_bytes())
}

/// Bytes with a u32 length prefix.
fn put_bytes(b: &mut Vec<u8>, bytes: &[u8]) -> Result<(), CliError> {
    b.extend_from_slice(&len32(bytes.len())?.to_le_bytes());
    b.extend_from_slice(bytes);
    Ok(())
}

/// A string map: u32 byte length, then key and value strings.
fn put_map(b: &mut Vec<u8>, map: &BTreeMap<String, String>) -> Result<(), CliError> {
    let mut m = Vec::new();
    for (k, v) in map {
        put_str(&mut m, k)?;
        put_str(&mut m, v)?;
    }
    put_bytes(b, &m)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two channels (one schema shared), enough messages for several chunks, read back by the
    /// `mcap` crate (which checks the chunks' CRCs) with every compression.
    #[test]
    fn files_read_back_with_the_mcap_crate() {
        let meta = BTreeMap::from([("k".to_string(), "v".to_string())]);
        let none = BTreeMap::new();
        let decl = |topic| ChannelDecl {
            topic,
            message_encoding: "protobuf",
            schema_name: "pmc.Example",
            schema_encoding: "protobuf",
            schema: b"\x0a\x00",
            metadata: &meta,
        };
        let n = 40_000u64;
        let mut files = Vec::new();
        for compression in [
            ChunkCompression::Zstd,
            ChunkCompression::Lz4,
            ChunkCompression::None,
        ] {
            let mut w = McapWriter::new("test".into(), vec![decl("/a"), decl("/b")]).unwrap();
            for k in 0..n {
                let data = k.to_le_bytes();
                w.message(
                    (k % 2) as u16,
                    k as u32,
                    1000 * k,
                    &data[..1 + (k % 8) as usize],
                );
            }
            let bytes = w
                .finish(&[("pmc".into(), none.clone())], compression)
                .unwrap();
            let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
            let stats = summary.stats.as_ref().unwrap();
            assert_eq!(stats.message_count, n);
            assert_eq!((stats.schema_count, stats.channel_count), (1, 2));
            assert_eq!(stats.message_end_time, 1000 * (n - 1));
            assert!(summary.chunk_indexes.len() > 1, "several chunks");
            assert_eq!(summary.channels[&1].metadata["k"], "v");
            assert_eq!(summary.metadata_indexes[0].name, "pmc");
            let mut k = 0u64;
            for m in mcap::MessageStream::new(&bytes).unwrap() {
                let m = m.unwrap();
                assert_eq!((m.channel.id, m.sequence), ((k % 2) as u16, k as u32));
                assert_eq!((m.log_time, m.publish_time), (1000 * k, 1000 * k));
                assert_eq!(&m.data[..], &k.to_le_bytes()[..1 + (k % 8) as usize]);
                k += 1;
            }
            assert_eq!(k, n);
            // Indexed reading: every message has an index entry; each channel's last message
            // in every chunk is found through its entry.
            let mut indexed = 0;
            for chunk in &summary.chunk_indexes {
                let index = summary.read_message_indexes(&bytes, chunk).unwrap();
                for (channel, entries) in &index {
                    indexed += entries.len() as u64;
                    let e = entries.last().unwrap();
                    let m = summary.seek_message(&bytes, chunk, e).unwrap();
                    assert_eq!((m.channel.id, m.log_time), (channel.id, e.log_time));
                }
            }
            assert_eq!(indexed, n);
            files.push(bytes);
        }
        assert!(files[0].len() < files[2].len() && files[1].len() < files[2].len());
    }

    #[test]
    fn an_empty_file_reads_back() {
        let bytes = McapWriter::new("test".into(), Vec::new())
            .unwrap()
            .finish(&[], ChunkCompression::Zstd)
            .unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert_eq!(summary.stats.unwrap().message_count, 0);
        assert_eq!(mcap::MessageStream::new(&bytes).unwrap().count(), 0);
    }
}
