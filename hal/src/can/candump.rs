//! candump log records (`candump -L` format): write, parse, record a link's traffic, replay.
//!
//! A record is `(SECONDS.MICROS) IFACE ID#DATA`: three hex digits for a standard identifier,
//! eight for an extended one, `R` for a remote frame, and eight digits with the error flag
//! `0x20000000` for an error frame, as can-utils writes them. Only classic frames are handled.
//! Parsing and writing are no_std; [`Recorder`] writes into any [`core::fmt::Write`].

use super::frame::CanFrame;
use super::link::{CanLink, LinkFault};
use crate::units::Instant;
use crate::vbus::Bus;
use core::fmt::{self, Write};
use embedded_can::blocking::Can;
use embedded_can::{ExtendedId, Frame, Id, StandardId};

/// The error flag of an identifier in a candump record (`CAN_ERR_FLAG`).
pub const ERR_FLAG: u32 = 0x2000_0000;
/// The extended-frame flag some tools set in 8-digit identifiers (`CAN_EFF_FLAG`).
pub const EFF_FLAG: u32 = 0x8000_0000;

/// What a record holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Content {
    /// A data or remote frame.
    Frame(CanFrame),
    /// An error frame: the error class bits of the identifier and the 8 data bytes.
    Error {
        /// Error class (identifier without the flag).
        class: u32,
        /// Error details.
        data: [u8; 8],
    },
}

/// One parsed line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Record<'a> {
    /// Timestamp in microseconds.
    pub t_us: u64,
    /// Interface name.
    pub iface: &'a str,
    /// The frame.
    pub content: Content,
}

/// Why a line did not parse.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParseError {
    /// Not `(SECONDS.MICROS)`.
    Timestamp,
    /// No interface name.
    Interface,
    /// No `#`, or a bad identifier.
    Identifier,
    /// Bad data (odd hex digits, more than 8 bytes, CAN FD `##`).
    Data,
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ParseError::Timestamp => "candump record: timestamp is not (SECONDS.MICROS)",
            ParseError::Interface => "candump record: no interface name",
            ParseError::Identifier => "candump record: no `#` or a bad identifier",
            ParseError::Data => "candump record: bad data",
        })
    }
}

impl core::error::Error for ParseError {}

fn hex(c: u8) -> Option<u8> {
    match c {
        b'0'..=b'9' => Some(c - b'0'),
        b'a'..=b'f' => Some(c - b'a' + 10),
        b'A'..=b'F' => Some(c - b'A' + 10),
        _ => None,
    }
}

/// Parses one record (a trailing direction field, `R`/`T`, is ignored).
///
/// # Errors
/// [`ParseError`].
pub fn parse_line(line: &str) -> Result<Record<'_>, ParseError> {
    let mut parts = line.split_ascii_whitespace();
    let ts = parts.next().ok_or(ParseError::Timestamp)?;
    let ts = ts.strip_prefix('(').and_then(|t| t.strip_suffix(')')).ok_or(ParseError::Timestamp)?;
    let (sec, usec) = ts.split_once('.').ok_or(ParseError::Timestamp)?;
    if usec.len() != 6 {
        return Err(ParseError::Timestamp);
    }
    let sec: u64 = sec.parse().map_err(|_| ParseError::Timestamp)?;
    let usec: u64 = usec.parse().map_err(|_| ParseError::Timestamp)?;
    let iface = parts.next().ok_or(ParseError::Interface)?;
    let body = parts.next().ok_or(ParseError::Identifier)?;
    let (id, data) = body.split_once('#').ok_or(ParseError::Identifier)?;
    if data.starts_with('#') {
        return Err(ParseError::Data);
    }
    let raw = u32::from_str_radix(id, 16).map_err(|_| ParseError::Identifier)?;
    let t_us = sec.saturating_mul(1_000_000).saturating_add(usec);
    if id.len() == 8 && raw & ERR_FLAG != 0 {
        let mut bytes = [0u8; 8];
        let n = parse_data(data, &mut bytes)?;
        if n != 8 {
            return Err(ParseError::Data);
        }
        return Ok(Record {
            t_us,
            iface,
            content: Content::Error { class: raw & !ERR_FLAG, data: bytes },
        });
    }
    let id: Id = match id.len() {
        3 => StandardId::new(raw as u16).ok_or(ParseError::Identifier)?.into(),
        8 => ExtendedId::new(raw & !EFF_FLAG).ok_or(ParseError::Identifier)?.into(),
        _ => return Err(ParseError::Identifier),
    };
    let frame = if let Some(rtr) = data.strip_prefix('R') {
        let dlc = match rtr.as_bytes() {
            [] => 0,
            [d] => hex(*d).ok_or(ParseError::Data)? as usize,
            _ => return Err(ParseError::Data),
        };
        CanFrame::new_remote(id, dlc).ok_or(ParseError::Data)?
    } else {
        let mut bytes = [0u8; 8];
        let n = parse_data(data, &mut bytes)?;
        CanFrame::new(id, bytes.get(..n).ok_or(ParseError::Data)?).ok_or(ParseError::Data)?
    };
    Ok(Record { t_us, iface, content: Content::Frame(frame) })
}

fn parse_data(s: &str, out: &mut [u8; 8]) -> Result<usize, ParseError> {
    let b = s.as_bytes();
    if !b.len().is_multiple_of(2) || b.len() > 16 {
        return Err(ParseError::Data);
    }
    for (i, pair) in b.chunks_exact(2).enumerate() {
        let (hi, lo) = match pair {
            [h, l] => (hex(*h).ok_or(ParseError::Data)?, hex(*l).ok_or(ParseError::Data)?),
            _ => return Err(ParseError::Data),
        };
        *out.get_mut(i).ok_or(ParseError::Data)? = hi << 4 | lo;
    }
    Ok(b.len() / 2)
}

/// Writes `frame` at `t` on `iface` as one record, without a newline.
///
/// # Errors
/// The writer's.
pub fn write_frame<W: Write, F: Frame>(
    w: &mut W,
    t: Instant,
    iface: &str,
    frame: &F,
) -> fmt::Result {
    let us = t.as_micros();
    write!(w, "({}.{:06}) {} ", us / 1_000_000, us % 1_000_000, iface)?;
    match frame.id() {
        Id::Standard(s) => write!(w, "{:03X}#", s.as_raw())?,
        Id::Extended(e) => write!(w, "{:08X}#", e.as_raw())?,
    }
    if frame.is_remote_frame() {
        write!(w, "R")?;
        if frame.dlc() > 0 {
            write!(w, "{:X}", frame.dlc())?;
        }
    } else {
        for b in frame.data() {
            write!(w, "{b:02X}")?;
        }
    }
    Ok(())
}

/// Writes an error-frame record (class without the flag, 8 data bytes).
///
/// # Errors
/// The writer's.
pub fn write_error<W: Write>(
    w: &mut W,
    t: Instant,
    iface: &str,
    class: u32,
    data: &[u8; 8],
) -> fmt::Result {
    let us = t.as_micros();
    write!(w, "({}.{:06}) {} {:08X}#", us / 1_000_000, us % 1_000_000, iface, class | ERR_FLAG)?;
    for b in data {
        write!(w, "{b:02X}")?;
    }
    Ok(())
}

/// A [`CanLink`] that writes every frame it transmits or receives as a candump record (one
/// per line) into `sink`: wrapping one node's link records the whole conversation of a
/// two-node bus. Time comes from `clock`.
#[derive(Debug)]
pub struct Recorder<L, W, C> {
    inner: L,
    sink: W,
    iface: &'static str,
    clock: C,
    errors: u64,
}

impl<L: CanLink, W: Write, C: FnMut() -> Instant> Recorder<L, W, C> {
    /// Records `inner`'s traffic on interface name `iface`.
    pub fn new(inner: L, sink: W, iface: &'static str, clock: C) -> Self {
        Self { inner, sink, iface, clock, errors: 0 }
    }
    /// The records so far.
    pub fn sink(&self) -> &W {
        &self.sink
    }
    /// The wrapped link.
    pub fn inner_mut(&mut self) -> &mut L {
        &mut self.inner
    }
    /// Records the sink failed to take (a full fixed-capacity buffer).
    pub fn sink_errors(&self) -> u64 {
        self.errors
    }
    /// Splits into the link and the records.
    pub fn into_parts(self) -> (L, W) {
        (self.inner, self.sink)
    }
    fn log(&mut self, frame: &L::Frame) {
        let t = (self.clock)();
        if write_frame(&mut self.sink, t, self.iface, frame)
            .and_then(|_| self.sink.write_char('\n'))
            .is_err()
        {
            self.errors += 1;
        }
    }
}

impl<L: CanLink, W: Write, C: FnMut() -> Instant> Can for Recorder<L, W, C> {
    type Frame = L::Frame;
    type Error = L::Error;
    fn transmit(&mut self, frame: &L::Frame) -> Result<(), L::Error> {
        self.inner.transmit(frame)?;
        self.log(frame);
        Ok(())
    }
    fn receive(&mut self) -> Result<L::Frame, L::Error> {
        let f = self.inner.receive()?;
        self.log(&f);
        Ok(f)
    }
}

impl<L: CanLink, W: Write, C: FnMut() -> Instant> CanLink for Recorder<L, W, C> {
    fn classify(error: &L::Error) -> LinkFault {
        L::classify(error)
    }
}

/// Counters of a [`Replay`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReplayStats {
    /// Frames put on the bus.
    pub frames: u64,
    /// Error frames signalled.
    pub error_frames: u64,
    /// Records skipped: other interfaces, unparsable lines.
    pub skipped: u64,
}

/// Replays a candump log onto a [`Bus`] in bus time: the first record is played at `start`,
/// each later one at `start + (t − t_first)`.
#[derive(Debug)]
pub struct Replay<'a> {
    lines: core::str::Lines<'a>,
    iface: Option<&'a str>,
    start: Instant,
    t0: Option<u64>,
    next: Option<Record<'a>>,
    stats: ReplayStats,
}

impl<'a> Replay<'a> {
    /// Replays the records of `log` (all interfaces, or only `iface`) from `start` on.
    pub fn new(log: &'a str, iface: Option<&'a str>, start: Instant) -> Self {
        Self {
            lines: log.lines(),
            iface,
            start,
            t0: None,
            next: None,
            stats: ReplayStats::default(),
        }
    }

    /// Counters.
    pub fn stats(&self) -> &ReplayStats {
        &self.stats
    }

    fn peek(&mut self) -> Option<Record<'a>> {
        while self.next.is_none() {
            let line = self.lines.next()?;
            if line.trim().is_empty() {
                continue;
            }
            match parse_line(line) {
                Ok(r) if self.iface.is_none_or(|i| i == r.iface) => self.next = Some(r),
                _ => self.stats.skipped += 1,
            }
        }
        self.next
    }

    /// Whether records remain.
    pub fn is_done(&mut self) -> bool {
        self.peek().is_none()
    }

    /// Plays every record due at bus time `now` as if port `from` sent it; returns how many.
    pub fn pump(&mut self, bus: &Bus, from: usize, now: Instant) -> usize {
        let mut n = 0;
        while let Some(r) = self.peek() {
            let t0 = *self.t0.get_or_insert(r.t_us);
            let at = self.start + crate::units::Duration::from_micros(r.t_us.saturating_sub(t0));
            if at > now {
                break;
            }
            self.next = None;
            match r.content {
                Content::Frame(f) => {
                    if bus.inject_frame(from, f).is_ok() {
                        self.stats.frames += 1;
                    }
                }
                Content::Error { .. } => {
                    bus.inject_error_frame(embedded_can::ErrorKind::Other);
                    self.stats.error_frames += 1;
                }
            }
            n += 1;
        }
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_writes_back_identically() {
        let lines = [
            "(1700000000.000100) can0 101#FA009CFF",
            "(1700000000.033433) vcan0 100#",
            "(1469439874.299654) can1 104#R",
            "(1735279048.349278) can1 110#R4",
            "(1785099856.242430) can1 1BADCAFE#000C000000000000",
        ];
        for l in lines {
            let r = parse_line(l).unwrap();
            let Content::Frame(f) = r.content else { panic!("{l}") };
            let mut s = heapless::String::<64>::new();
            write_frame(&mut s, Instant::from_micros(r.t_us), r.iface, &f).unwrap();
            assert_eq!(s.as_str(), l);
        }
    }

    #[test]
    fn error_frames_and_bad_lines() {
        let r = parse_line("(1.000000) can0 20000040#0000000000000000").unwrap();
        assert!(matches!(r.content, Content::Error { class: 0x40, .. }));
        assert_eq!(parse_line("1.0 can0 100#00"), Err(ParseError::Timestamp));
        assert_eq!(parse_line("(1.000000) can0 100#0"), Err(ParseError::Data));
        assert_eq!(parse_line("(1.000000) can0 100##100"), Err(ParseError::Data));
        assert_eq!(parse_line("(1.000000) can0 1000#00"), Err(ParseError::Identifier));
        assert_eq!(parse_line("(1.000000) can0 100#001122334455667788"), Err(ParseError::Data));
    }
}
