//! The MCAP trace: channels of JSON messages (`message_encoding = "json"`), each with a JSON
//! Schema (`schema encoding = "jsonschema"`), and metadata records. Log and publish times are
//! the message's `t` in nanoseconds; a message's `sequence` is its sample index (with gaps in a
//! decimated channel). Built in memory, uncompressed; the caller writes the
//! bytes with `pmc_kin::io::write_atomic` so the file is whole or absent.

use std::collections::BTreeMap;
use std::io::Cursor;

use mcap::records::{MessageHeader, Metadata};
use mcap::{WriteOptions, Writer};
use serde::ser::{Serialize, SerializeMap, Serializer};

use crate::channels::{json_schema, Channel};
use crate::error::CliError;

/// One metadata record: a name and string key-value pairs.
pub type MetadataRecord = (String, BTreeMap<String, String>);

/// Trajectory time `t` (s) as an MCAP time (ns).
pub fn nanoseconds(t: f64) -> Result<u64, CliError> {
    let ns = (t * 1e9).round();
    if t.is_finite() && ns >= 0.0 && ns < u64::MAX as f64 {
        Ok(ns as u64)
    } else {
        Err(CliError::Time(t))
    }
}

/// One message as JSON: `{"t": .., field: value, ..}` in field order.
struct MessageJson<'a> {
    t: f64,
    names: &'a [&'a str],
    values: &'a [f64],
}

impl Serialize for MessageJson<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(Some(self.names.len() + 1))?;
        map.serialize_entry("t", &self.t)?;
        for (n, v) in self.names.iter().zip(self.values) {
            map.serialize_entry(n, v)?;
        }
        map.end()
    }
}

/// The MCAP file of `channels` and `metadata`, messages in time order across channels.
pub fn to_bytes(channels: &[Channel], metadata: &[MetadataRecord]) -> Result<Vec<u8>, CliError> {
    let options = WriteOptions::new()
        .compression(None)
        .library(format!("pmc {}", crate::VERSION));
    let mut writer = Writer::with_options(Cursor::new(Vec::new()), options)?;
    let mut ids = Vec::with_capacity(channels.len());
    for c in channels {
        let schema = serde_json::to_vec(&json_schema(c))?;
        let schema_id = writer.add_schema(c.schema_name, "jsonschema", &schema)?;
        ids.push(writer.add_channel(schema_id, c.topic, "json", &BTreeMap::new())?);
    }
    // (time, channel, sample), stably sorted by time: at equal times, channels in their order.
    let mut order = Vec::new();
    for (i, c) in channels.iter().enumerate() {
        for k in c.samples() {
            order.push((nanoseconds(c.times[k])?, i, k));
        }
    }
    order.sort_by_key(|&(ns, _, _)| ns);
    let names: Vec<Vec<&str>> = channels
        .iter()
        .map(|c| c.fields.iter().map(|f| f.name.as_str()).collect())
        .collect();
    for (ns, i, k) in order {
        let c = &channels[i];
        let values = (c.values)(k);
        let data = serde_json::to_vec(&MessageJson {
            t: c.times[k],
            names: &names[i],
            values: &values,
        })?;
        let header = MessageHeader {
            channel_id: ids[i],
            sequence: u32::try_from(k).unwrap_or(u32::MAX),
            log_time: ns,
            publish_time: ns,
        };
        writer.write_to_known_channel(&header, &data)?;
    }
    for (name, map) in metadata {
        writer.write_metadata(&Metadata {
            name: name.clone(),
            metadata: map.clone(),
        })?;
    }
    writer.finish()?;
    Ok(writer.into_inner().into_inner())
}
