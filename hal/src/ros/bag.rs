//! A reader of ROS 1 bag files (format 2.0, as `rosbag record` writes them): connections and
//! messages, from uncompressed chunks. Compressed chunks (`rosbag record --bz2/--lz4`) are
//! refused with a clear error.
//!
//! A bag is a sequence of records `u32 header length, header fields (u32 length + name=value),
//! u32 data length, data`; the header's `op` field says what a record is. Chunks hold
//! connection and message records; index and chunk-info records are skipped (the messages are
//! read in file order and sorted by receive time).

use super::wire::Time;
use std::collections::BTreeMap;
use std::format;
use std::string::{String, ToString};
use std::vec::Vec;

/// Why a bag could not be read.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum BagError {
    /// Not a `#ROSBAG V2.0` file.
    Magic,
    /// A record runs past the end of the file or its header is malformed.
    Record(usize),
    /// A chunk compressed with this algorithm.
    Compression(String),
    /// Reading the file failed.
    Io(String),
}

impl core::fmt::Display for BagError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            BagError::Magic => f.write_str("not a ROS bag (format 2.0)"),
            BagError::Record(at) => write!(f, "malformed bag record at byte {at}"),
            BagError::Compression(c) => {
                write!(
                    f,
                    "a {c}-compressed chunk (record without --bz2/--lz4, or `rosbag decompress`)"
                )
            }
            BagError::Io(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for BagError {}

/// A connection: a topic as one publisher's connection header describes it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Connection {
    /// The topic.
    pub topic: String,
    /// The message type.
    pub kind: String,
    /// The publishing node.
    pub callerid: String,
}

/// A recorded message.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BagMessage {
    /// Its connection's id.
    pub conn: u32,
    /// When the recorder received it.
    pub time: Time,
    /// The serialised message.
    pub data: Vec<u8>,
}

/// A bag's connections and messages (by receive time; equal times in file order).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Bag {
    /// Connections by id.
    pub connections: BTreeMap<u32, Connection>,
    /// Messages.
    pub messages: Vec<BagMessage>,
}

const MAGIC: &[u8] = b"#ROSBAG V2.0\n";

fn fields(h: &[u8], at: usize) -> Result<BTreeMap<String, Vec<u8>>, BagError> {
    let mut out = BTreeMap::new();
    let mut rest = h;
    while !rest.is_empty() {
        let (len, tail) = rest.split_at_checked(4).ok_or(BagError::Record(at))?;
        let n = u32::from_le_bytes(<[u8; 4]>::try_from(len).unwrap_or_default()) as usize;
        let (f, tail) = tail.split_at_checked(n).ok_or(BagError::Record(at))?;
        let eq = f.iter().position(|&b| b == b'=').ok_or(BagError::Record(at))?;
        let (k, v) = f.split_at(eq);
        out.insert(
            String::from_utf8_lossy(k).into_owned(),
            v.get(1..).unwrap_or_default().to_vec(),
        );
        rest = tail;
    }
    Ok(out)
}

/// A `u32` length prefix and what follows it.
fn take(r: &[u8]) -> Option<(usize, &[u8])> {
    let (len, tail) = r.split_at_checked(4)?;
    Some((u32::from_le_bytes(<[u8; 4]>::try_from(len).ok()?) as usize, tail))
}

fn u32_of(f: &BTreeMap<String, Vec<u8>>, k: &str, at: usize) -> Result<u32, BagError> {
    let v = f.get(k).ok_or(BagError::Record(at))?;
    Ok(u32::from_le_bytes(<[u8; 4]>::try_from(v.as_slice()).map_err(|_| BagError::Record(at))?))
}

impl Bag {
    /// Reads the bag at `path`.
    ///
    /// # Errors
    /// [`BagError`].
    pub fn open(path: &std::path::Path) -> Result<Bag, BagError> {
        let bytes =
            std::fs::read(path).map_err(|e| BagError::Io(format!("{}: {e}", path.display())))?;
        Self::parse(&bytes)
    }

    /// Parses a bag held in memory.
    ///
    /// # Errors
    /// [`BagError`].
    pub fn parse(bytes: &[u8]) -> Result<Bag, BagError> {
        let body = bytes.strip_prefix(MAGIC).ok_or(BagError::Magic)?;
        let mut bag = Bag::default();
        bag.records(body, MAGIC.len(), true)?;
        bag.messages.sort_by_key(|m| m.time);
        Ok(bag)
    }

    fn records(&mut self, mut rest: &[u8], mut at: usize, top: bool) -> Result<(), BagError> {
        while !rest.is_empty() {
            let (hn, tail) = take(rest).ok_or(BagError::Record(at))?;
            let (header, tail) = tail.split_at_checked(hn).ok_or(BagError::Record(at))?;
            let (dn, tail) = take(tail).ok_or(BagError::Record(at))?;
            let (data, tail) = tail.split_at_checked(dn).ok_or(BagError::Record(at))?;
            let f = fields(header, at)?;
            match f.get("op").and_then(|o| o.first()).copied() {
                // A chunk (top level only).
                Some(0x05) if top => {
                    let c = f.get("compression").map(|v| String::from_utf8_lossy(v).into_owned());
                    match c.as_deref() {
                        Some("none") => self.records(data, at + 8 + hn, false)?,
                        Some(other) => return Err(BagError::Compression(other.to_string())),
                        None => return Err(BagError::Record(at)),
                    }
                }
                // A connection: its topic, and type and caller from the connection header.
                Some(0x07) => {
                    let conn = u32_of(&f, "conn", at)?;
                    let topic = f.get("topic").map(|v| String::from_utf8_lossy(v).into_owned());
                    let h = fields(data, at)?;
                    let s = |k: &str| {
                        h.get(k)
                            .map(|v| String::from_utf8_lossy(v).into_owned())
                            .unwrap_or_default()
                    };
                    self.connections.insert(
                        conn,
                        Connection {
                            topic: topic.unwrap_or_else(|| s("topic")),
                            kind: s("type"),
                            callerid: s("callerid"),
                        },
                    );
                }
                // A message.
                Some(0x02) => {
                    let conn = u32_of(&f, "conn", at)?;
                    let t = f.get("time").ok_or(BagError::Record(at))?;
                    let t = <[u8; 8]>::try_from(t.as_slice()).map_err(|_| BagError::Record(at))?;
                    let [a, b, c, d, e, g, h, i] = t;
                    let time = Time {
                        sec: u32::from_le_bytes([a, b, c, d]),
                        nsec: u32::from_le_bytes([e, g, h, i]),
                    };
                    self.messages.push(BagMessage { conn, time, data: data.to_vec() });
                }
                // Bag header, index data, chunk info.
                Some(0x03 | 0x04 | 0x06) => {}
                _ => return Err(BagError::Record(at)),
            }
            at += 8 + hn + dn;
            rest = tail;
        }
        Ok(())
    }

    /// The messages on `topic` (any connection), in receive order.
    pub fn on<'a>(
        &'a self,
        topic: &'a str,
    ) -> impl Iterator<Item = (&'a Connection, &'a BagMessage)> + 'a {
        self.messages.iter().filter_map(move |m| {
            let c = self.connections.get(&m.conn)?;
            (c.topic == topic).then_some((c, m))
        })
    }
}

/// A bag of `messages` (`(topic, type, callerid, time, bytes)`), one uncompressed chunk — what
/// `rosbag record` writes, without the index (for tests of the reader).
pub fn write_bag(messages: &[(&str, &str, &str, Time, Vec<u8>)]) -> Vec<u8> {
    fn record(out: &mut Vec<u8>, header: &[(&str, &[u8])], data: &[u8]) {
        let mut h = Vec::new();
        for (k, v) in header {
            h.extend_from_slice(&((k.len() + 1 + v.len()) as u32).to_le_bytes());
            h.extend_from_slice(k.as_bytes());
            h.push(b'=');
            h.extend_from_slice(v);
        }
        out.extend_from_slice(&(h.len() as u32).to_le_bytes());
        out.extend_from_slice(&h);
        out.extend_from_slice(&(data.len() as u32).to_le_bytes());
        out.extend_from_slice(data);
    }
    let mut chunk = Vec::new();
    let mut conns: Vec<&str> = Vec::new();
    for (topic, kind, caller, time, data) in messages {
        let id = match conns.iter().position(|t| t == topic) {
            Some(i) => i as u32,
            None => {
                conns.push(topic);
                let id = (conns.len() - 1) as u32;
                let mut ch = Vec::new();
                record(
                    &mut ch,
                    &[
                        ("topic", topic.as_bytes()),
                        ("type", kind.as_bytes()),
                        ("callerid", caller.as_bytes()),
                    ],
                    &[],
                );
                // The connection header is the data of the record, without its own length.
                let ch = ch.get(4..ch.len() - 4).unwrap_or_default().to_vec();
                record(
                    &mut chunk,
                    &[("op", &[0x07]), ("conn", &id.to_le_bytes()), ("topic", topic.as_bytes())],
                    &ch,
                );
                id
            }
        };
        let mut t = time.sec.to_le_bytes().to_vec();
        t.extend_from_slice(&time.nsec.to_le_bytes());
        record(&mut chunk, &[("op", &[0x02]), ("conn", &id.to_le_bytes()), ("time", &t)], data);
    }
    let mut out = MAGIC.to_vec();
    record(
        &mut out,
        &[
            ("op", &[0x03]),
            ("index_pos", &[0; 8]),
            ("conn_count", &[0; 4]),
            ("chunk_count", &[1, 0, 0, 0]),
        ],
        &[b' '; 16],
    );
    record(
        &mut out,
        &[("op", &[0x05]), ("compression", b"none"), ("size", &(chunk.len() as u32).to_le_bytes())],
        &chunk,
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec;

    #[test]
    fn a_written_bag_reads_back_and_damage_is_an_error() {
        let t = |s| Time { sec: s, nsec: 5 };
        let msgs = [
            ("/a", "std_msgs/Bool", "/n", t(2), vec![1u8]),
            ("/b", "std_msgs/Float64", "/m", t(1), vec![0u8; 8]),
            ("/a", "std_msgs/Bool", "/n", t(3), vec![0u8]),
        ];
        let bytes = write_bag(&msgs);
        let bag = Bag::parse(&bytes).unwrap();
        assert_eq!(bag.connections.len(), 2);
        assert_eq!(
            bag.connections[&0],
            Connection { topic: "/a".into(), kind: "std_msgs/Bool".into(), callerid: "/n".into() }
        );
        let times: Vec<u32> = bag.messages.iter().map(|m| m.time.sec).collect();
        assert_eq!(times, [1, 2, 3], "sorted by receive time");
        let a: Vec<&[u8]> = bag.on("/a").map(|(_, m)| m.data.as_slice()).collect();
        assert_eq!(a, [&[1u8][..], &[0u8][..]]);
        assert_eq!(Bag::parse(b"#ROSBAG V1.2\n"), Err(BagError::Magic));
        for n in [MAGIC.len() + 3, bytes.len() - 1] {
            assert!(matches!(Bag::parse(&bytes[..n]), Err(BagError::Record(_))), "{n}");
        }
        let at = bytes.windows(16).position(|w| w == b"compression=none").unwrap();
        let mut bz = bytes.clone();
        bz[at + 12..at + 16].copy_from_slice(b"bz2x");
        assert_eq!(Bag::parse(&bz), Err(BagError::Compression("bz2x".into())));
    }
}
