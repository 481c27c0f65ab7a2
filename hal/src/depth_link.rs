//! Depth frames to the controller in chunks: the wire format, the sender's encoder and the
//! controller's receive buffer ([`DepthAssembler`]). No_std, no allocation.
//!
//! **Why not the control bus.** One 87 × 58 frame of 16-bit depth at 10 Hz is 807 kbit/s of
//! payload, 1.6× all a 500 kbit/s CAN bus carries. The camera node on the robot's computer
//! (the Xtion's image reprojected into the policy's camera by
//! [`ramm_core::camera`]) sends each frame as chunks over a link of its own:
//! - **UDP over Ethernet** (the chosen path on the NUCLEO-H743ZI2, which has a 100 Mbit/s PHY):
//!   1 472-byte datagrams, 7 chunks a frame, under 1 % of the link;
//! - **CAN FD** on a second controller (for a board without Ethernet): 64-byte frames, 211 chunks
//!   a frame, about a third of a bus at 500 kbit/s arbitration and 5 Mbit/s data.
//!
//! The format is the same on both; only the chunk size differs, and the receiver reads it from
//! the chunk count.
//!
//! **A chunk** (little-endian):
//!
//! | bytes | field |
//! |---|---|
//! | 0 | magic [`MAGIC`] |
//! | 1 | format version [`VERSION`] |
//! | 2..4 | frame sequence number (wraps) |
//! | 4..6 | chunk index |
//! | 6..8 | chunk count of the frame (1 ..= [`MAX_CHUNKS`]) |
//! | 8..12 | the frame's age when this chunk was sent, µs (capture to send, the camera node's clock) |
//! | 12..16 | CRC-32 (IEEE) of the whole frame's pixels as little-endian u16 bytes |
//! | 16.. | pixels: depth in mm as u16 (0: no return, published as NaN); chunk `i` of `n` holds pixels `[i·p, i·p + p)` with `p = ⌈DEPTH_LEN / n⌉`, the last one fewer |
//!
//! **What the receiver guarantees.** A frame is published only when every chunk of one sequence
//! number has arrived and the CRC over all its pixels matches: never a frame of mixed chunks,
//! never a partial one. Chunks may come in any order and twice. A chunk of a newer frame
//! abandons the one being built, and so does [`BUILD_TIMEOUT`] (counted); a chunk of a frame
//! older than the last published or the one being built is dropped (counted), as is every
//! malformed chunk — unless nothing was published for [`RESYNC_AFTER`], when any sequence
//! number starts a frame (a restarted camera node). The frame is stamped with the earliest of its
//! chunks' arrival times less their ages — no clock is shared with the camera node — so
//! `ramm-core`'s stale-depth rule sees how old it is, and a link that stops delivering lets the
//! frame age until the controller holds the robot.

use crate::units::{Duration, Instant};
use ramm_core::obs::DEPTH_LEN;
use ramm_core::weights::crc32::Crc32;

/// First byte of every chunk.
pub const MAGIC: u8 = 0xD7;
/// The format version.
pub const VERSION: u8 = 1;
/// Bytes before the pixels.
pub const HEADER_LEN: usize = 16;
/// Most chunks a frame may have (64-byte CAN FD frames need 211).
pub const MAX_CHUNKS: usize = 256;
/// The largest chunk: one UDP datagram on a 1 500-byte Ethernet MTU.
pub const MAX_CHUNK_LEN: usize = 1472;
/// With no frame published for this long, a frame of any sequence number is taken as new, so a
/// camera node that restarts (its numbers start again) is followed within this time.
pub const RESYNC_AFTER: Duration = Duration::from_micros(1_000_000);
/// A frame not complete this long after its first chunk arrived is abandoned (two frame periods
/// of the 10 Hz camera), so that no chunk — a corrupted sequence number far ahead, say — can
/// hold the receiver for longer.
pub const BUILD_TIMEOUT: Duration = Duration::from_micros(200_000);

/// Why a chunk was not used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ChunkError {
    /// Shorter than the header, or a wrong magic byte or version.
    Header,
    /// A chunk count of 0, above [`MAX_CHUNKS`], or too small for a frame in
    /// [`MAX_CHUNK_LEN`]-byte chunks; or an index not below it.
    Count,
    /// The payload does not hold exactly the chunk's pixels.
    Length,
    /// The same frame announced another chunk count or CRC.
    Inconsistent,
    /// A chunk of a frame older than the last published one.
    Stale,
    /// This chunk had already arrived.
    Duplicate,
}

/// Counters of a [`DepthAssembler`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DepthLinkStats {
    /// Chunks accepted.
    pub chunks: u64,
    /// Chunks refused, by reason.
    pub malformed: u64,
    /// Chunks of older frames.
    pub stale: u64,
    /// Chunks that had already arrived.
    pub duplicates: u64,
    /// Frames whose chunks disagreed (count or CRC): dropped.
    pub inconsistent: u64,
    /// Frames published.
    pub frames: u64,
    /// Frames abandoned before all their chunks arrived.
    pub incomplete: u64,
    /// Complete frames whose CRC did not match: dropped.
    pub crc_mismatch: u64,
}

/// Pixels in chunk `index` of a frame of `count` chunks: `None` when the chunk would start
/// past the frame (a count no encoder sends: 80 chunks of 64 pixels end at chunk 79).
const fn span(index: usize, count: usize) -> Option<(usize, usize)> {
    let per = DEPTH_LEN.div_ceil(count);
    let start = index * per;
    if start >= DEPTH_LEN {
        return None;
    }
    let end = if start + per < DEPTH_LEN { start + per } else { DEPTH_LEN };
    Some((start, end))
}

/// Whether `a` is a later sequence number than `b` (wrapping, half the range ahead).
const fn later(a: u16, b: u16) -> bool {
    let d = a.wrapping_sub(b);
    d != 0 && d < 0x8000
}

/// Depth in metres to the wire's mm (0: no return, for NaN, ±∞ and non-positive values; the
/// receiver gives NaN back, which is how `ramm_core::camera` and the control loop mark it).
fn to_mm(d: f32) -> u16 {
    if d.is_finite() && d > 0.0 { libm::roundf((d * 1000.0).min(65_535.0)) as u16 } else { 0 }
}

fn u16_at(b: &[u8], at: usize) -> u16 {
    match b.get(at..at + 2) {
        Some(&[x, y]) => u16::from_le_bytes([x, y]),
        _ => 0,
    }
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    match b.get(at..at + 4) {
        Some(&[a, c, d, e]) => u32::from_le_bytes([a, c, d, e]),
        _ => 0,
    }
}

/// The fewest chunks a frame can have: in [`MAX_CHUNK_LEN`]-byte chunks (7).
const MIN_CHUNKS: usize = match chunks_for(MAX_CHUNK_LEN) {
    Ok(n) => n,
    Err(_) => MAX_CHUNKS,
};

/// Chunks needed for one frame in chunks of at most `chunk_len` bytes.
///
/// # Errors
/// [`ChunkError::Count`] when `chunk_len` is above [`MAX_CHUNK_LEN`] or too small for a frame
/// in [`MAX_CHUNKS`] chunks.
pub const fn chunks_for(chunk_len: usize) -> Result<usize, ChunkError> {
    if chunk_len > MAX_CHUNK_LEN || chunk_len < HEADER_LEN + 2 {
        return Err(ChunkError::Count);
    }
    let n = DEPTH_LEN.div_ceil((chunk_len - HEADER_LEN) / 2);
    if n > MAX_CHUNKS { Err(ChunkError::Count) } else { Ok(n) }
}

/// Sends `depth` (metres, [`DEPTH_LEN`] pixels) as frame `seq` in chunks of at most
/// `chunk_len` bytes: `send` gets each chunk in order. `age` is the frame's age now.
///
/// # Errors
/// A `chunk_len` [`chunks_for`] refuses, or `depth` not [`DEPTH_LEN`] long ([`ChunkError::Length`]).
pub fn encode(
    seq: u16,
    age: Duration,
    depth: &[f32],
    chunk_len: usize,
    mut send: impl FnMut(&[u8]),
) -> Result<usize, ChunkError> {
    let count = chunks_for(chunk_len)?;
    if depth.len() != DEPTH_LEN {
        return Err(ChunkError::Length);
    }
    let mut crc = Crc32::new();
    for &d in depth {
        crc.update(&to_mm(d).to_le_bytes());
    }
    let crc = crc.finish();
    let age = u32::try_from(age.as_micros()).unwrap_or(u32::MAX);
    let mut buf = [0u8; MAX_CHUNK_LEN];
    for i in 0..count {
        let (start, end) = span(i, count).ok_or(ChunkError::Count)?;
        let [s0, s1] = seq.to_le_bytes();
        let [i0, i1] = (i as u16).to_le_bytes();
        let [n0, n1] = (count as u16).to_le_bytes();
        let [a0, a1, a2, a3] = age.to_le_bytes();
        let [c0, c1, c2, c3] = crc.to_le_bytes();
        let header = [MAGIC, VERSION, s0, s1, i0, i1, n0, n1, a0, a1, a2, a3, c0, c1, c2, c3];
        buf.get_mut(..HEADER_LEN).ok_or(ChunkError::Length)?.copy_from_slice(&header);
        let len = HEADER_LEN + 2 * (end - start);
        let pixels = buf.get_mut(HEADER_LEN..len).ok_or(ChunkError::Length)?;
        for (out, &d) in pixels.chunks_exact_mut(2).zip(depth.get(start..end).unwrap_or(&[])) {
            out.copy_from_slice(&to_mm(d).to_le_bytes());
        }
        send(buf.get(..len).ok_or(ChunkError::Length)?);
    }
    Ok(count)
}

/// The frame being built.
#[derive(Clone, Copy, Debug)]
struct Building {
    seq: u16,
    count: u16,
    crc: u32,
    have: [u32; MAX_CHUNKS / 32],
    got: u16,
    stamp: Instant,
    /// When its first chunk arrived.
    started: Instant,
}

/// The controller's receive buffer: chunks in, whole checked frames out (see the module docs).
/// About 30 kB: the frame being built (u16) and the last published one (f32 metres).
#[derive(Clone, Debug)]
pub struct DepthAssembler {
    pixels: [u16; DEPTH_LEN],
    building: Option<Building>,
    frame: [f32; DEPTH_LEN],
    /// Sequence number and stamp of the published frame.
    published: Option<(u16, Instant)>,
    /// When it was published.
    published_at: Option<Instant>,
    stats: DepthLinkStats,
}

impl Default for DepthAssembler {
    fn default() -> Self {
        Self::new()
    }
}

impl DepthAssembler {
    /// Nothing received.
    pub const fn new() -> Self {
        Self {
            pixels: [0; DEPTH_LEN],
            building: None,
            frame: [0.0; DEPTH_LEN],
            published: None,
            published_at: None,
            stats: DepthLinkStats {
                chunks: 0,
                malformed: 0,
                stale: 0,
                duplicates: 0,
                inconsistent: 0,
                frames: 0,
                incomplete: 0,
                crc_mismatch: 0,
            },
        }
    }

    /// Counters.
    pub const fn stats(&self) -> &DepthLinkStats {
        &self.stats
    }

    /// The last published frame (metres) and its stamp; `None` before the first.
    pub fn latest(&self) -> Option<(Instant, &[f32; DEPTH_LEN])> {
        self.published.map(|(_, stamp)| (stamp, &self.frame))
    }

    /// Copies the last published frame into `out` when its stamp differs from `*held` (the stamp
    /// of the frame `out` holds), and updates `*held`; `true` when it copied. The controller's
    /// copy-out: one short critical section a tick, the frame read only when it is new.
    pub fn copy_if_new(&self, out: &mut [f32; DEPTH_LEN], held: &mut Instant) -> bool {
        match self.latest() {
            Some((stamp, frame)) if stamp != *held => {
                out.copy_from_slice(frame);
                *held = stamp;
                true
            }
            _ => false,
        }
    }

    /// The stamp of the last published frame.
    pub fn latest_stamp(&self) -> Option<Instant> {
        self.published.map(|(_, stamp)| stamp)
    }

    /// Takes one chunk that arrived at `now`. `Ok(true)`: it completed a frame, now
    /// [`latest`](Self::latest).
    ///
    /// # Errors
    /// Why the chunk was not used (each counted).
    pub fn push(&mut self, now: Instant, chunk: &[u8]) -> Result<bool, ChunkError> {
        let r = self.accept(now, chunk);
        match r {
            Ok(_) => self.stats.chunks += 1,
            Err(ChunkError::Stale) => self.stats.stale += 1,
            Err(ChunkError::Duplicate) => self.stats.duplicates += 1,
            Err(ChunkError::Inconsistent) => self.stats.inconsistent += 1,
            Err(_) => self.stats.malformed += 1,
        }
        r
    }

    fn accept(&mut self, now: Instant, chunk: &[u8]) -> Result<bool, ChunkError> {
        if chunk.len() < HEADER_LEN
            || chunk.first() != Some(&MAGIC)
            || chunk.get(1) != Some(&VERSION)
        {
            return Err(ChunkError::Header);
        }
        let (seq, index, count) = (u16_at(chunk, 2), u16_at(chunk, 4), u16_at(chunk, 6));
        let (age, crc) = (u32_at(chunk, 8), u32_at(chunk, 12));
        let (i, n) = (usize::from(index), usize::from(count));
        if !(MIN_CHUNKS..=MAX_CHUNKS).contains(&n) || i >= n {
            return Err(ChunkError::Count);
        }
        let (start, end) = span(i, n).ok_or(ChunkError::Count)?;
        if chunk.len() != HEADER_LEN + 2 * (end - start) {
            return Err(ChunkError::Length);
        }
        if let Some((last, _)) = self.published
            && !later(seq, last)
            && self.published_at.is_some_and(|at| now.saturating_since(at) <= RESYNC_AFTER)
        {
            return Err(ChunkError::Stale);
        }
        let stamp = now.saturating_sub(Duration::from_micros(u64::from(age)));
        if self.building.is_some_and(|b| now.saturating_since(b.started) > BUILD_TIMEOUT) {
            self.building = None;
            self.stats.incomplete += 1;
        }
        let b = match &mut self.building {
            Some(b) if b.seq == seq => {
                if b.count != count || b.crc != crc {
                    self.building = None;
                    return Err(ChunkError::Inconsistent);
                }
                b
            }
            Some(b) if !later(seq, b.seq) => return Err(ChunkError::Stale),
            slot => {
                if slot.is_some() {
                    self.stats.incomplete += 1;
                }
                let have = [0; MAX_CHUNKS / 32];
                slot.insert(Building { seq, count, crc, have, got: 0, stamp, started: now })
            }
        };
        let (word, bit) = (i / 32, 1u32 << (i % 32));
        let have = b.have.get_mut(word).ok_or(ChunkError::Count)?;
        if *have & bit != 0 {
            return Err(ChunkError::Duplicate);
        }
        *have |= bit;
        b.got += 1;
        b.stamp = b.stamp.min(stamp);
        let payload = chunk.get(HEADER_LEN..).unwrap_or(&[]);
        let pixels = self.pixels.get_mut(start..end).unwrap_or(&mut []);
        for (px, b) in pixels.iter_mut().zip(payload.chunks_exact(2)) {
            if let [lo, hi] = *b {
                *px = u16::from_le_bytes([lo, hi]);
            }
        }
        if b.got < b.count {
            return Ok(false);
        }
        let done = *b;
        self.building = None;
        let mut sum = Crc32::new();
        for px in &self.pixels {
            sum.update(&px.to_le_bytes());
        }
        if sum.finish() != done.crc {
            self.stats.crc_mismatch += 1;
            return Ok(false);
        }
        for (m, &mm) in self.frame.iter_mut().zip(&self.pixels) {
            *m = if mm == 0 { f32::NAN } else { f32::from(mm) * 1e-3 };
        }
        self.published = Some((done.seq, done.stamp));
        self.published_at = Some(now);
        self.stats.frames += 1;
        Ok(true)
    }
}
