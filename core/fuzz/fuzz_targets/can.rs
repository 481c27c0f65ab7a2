//! Fuzzes the CAN side of the HAL: the protocol decoder (`decode`, `decode_indexed`), the
//! sequence-checking receiver over a stream of frames, and the candump log parser. Each input
//! is read as a stream of 14-byte frame records (flags, 4 id bytes, dlc, 8 data bytes) and,
//! separately, as candump text.
#![no_main]

use embedded_can::{ExtendedId, Frame, Id, StandardId};
use libfuzzer_sys::fuzz_target;
use ramm_hal::can::{CanFrame, candump};
use ramm_hal::protocol::codec::{Receiver, decode, decode_indexed, encode};

fn frame(rec: &[u8]) -> Option<CanFrame> {
    let flags = rec[0];
    let raw = u32::from_le_bytes([rec[1], rec[2], rec[3], rec[4]]);
    let id: Id = if flags & 1 == 0 {
        StandardId::new((raw & 0x7ff) as u16)?.into()
    } else {
        ExtendedId::new(raw & 0x1fff_ffff)?.into()
    };
    let dlc = usize::from(rec[5] % 9);
    if flags & 2 != 0 {
        CanFrame::new_remote(id, dlc)
    } else {
        CanFrame::new(id, &rec[6..6 + dlc])
    }
}

fuzz_target!(|data: &[u8]| {
    let mut rx = Receiver::new();
    for rec in data.chunks_exact(14) {
        let Some(f) = frame(rec) else { continue };
        if let Ok(p) = decode(&f) {
            // Whatever decodes is a packet the encoder takes back (its values are in range),
            // and encodes to a frame that decodes to the same packet.
            let g = encode::<CanFrame>(&p).expect("a decoded packet encodes");
            assert_eq!(decode(&g), Ok(p), "decode(encode(p)) == p");
        }
        let _ = decode_indexed(&f);
        let _ = rx.accept(&f);
    }
    let s = rx.stats();
    assert!(s.accepted <= data.len() as u64);
    for line in String::from_utf8_lossy(data).lines() {
        let _ = candump::parse_line(line);
    }
});
