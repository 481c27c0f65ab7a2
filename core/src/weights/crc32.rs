//! CRC-32/IEEE (the zlib / PNG / Ethernet CRC): reflected polynomial `0xEDB8_8320`, initial value
//! and final XOR `0xFFFF_FFFF`. The check value of `b"123456789"` is `0xCBF4_3926`.
//!
//! Table-driven, one byte per step; the table is built at compile time.

/// The reflected CRC-32/IEEE polynomial.
pub const POLY: u32 = 0xEDB8_8320;

const TABLE: [u32; 256] = build_table();

const fn build_table() -> [u32; 256] {
    let mut t = [0u32; 256];
    let mut rest: &mut [u32] = &mut t;
    let mut i = 0u32;
    while let [slot, tail @ ..] = rest {
        let mut c = i;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 { (c >> 1) ^ POLY } else { c >> 1 };
            k += 1;
        }
        *slot = c;
        rest = tail;
        i += 1;
    }
    t
}

/// An incremental CRC-32/IEEE: feed bytes with [`Crc32::update`], read the value with
/// [`Crc32::finish`].
#[derive(Clone, Copy, Debug)]
pub struct Crc32 {
    state: u32,
}

impl Crc32 {
    /// A CRC over no bytes yet.
    pub const fn new() -> Self {
        Self { state: 0xFFFF_FFFF }
    }

    /// Feeds `bytes`.
    pub fn update(&mut self, bytes: &[u8]) -> &mut Self {
        let mut c = self.state;
        for &b in bytes {
            let idx = usize::from((c as u8) ^ b);
            // `idx < 256` always holds; `get` keeps the crate free of indexing panics.
            c = TABLE.get(idx).copied().unwrap_or(0) ^ (c >> 8);
        }
        self.state = c;
        self
    }

    /// The CRC of every byte fed so far.
    pub const fn finish(&self) -> u32 {
        !self.state
    }
}

impl Default for Crc32 {
    fn default() -> Self {
        Self::new()
    }
}

/// The CRC-32/IEEE of `bytes`.
pub fn crc32(bytes: &[u8]) -> u32 {
    Crc32::new().update(bytes).finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_value() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    }

    #[test]
    fn empty_is_zero() {
        assert_eq!(crc32(b""), 0);
    }

    /// Bit-by-bit reference, no table.
    fn reference(bytes: &[u8]) -> u32 {
        let mut c = 0xFFFF_FFFFu32;
        for &b in bytes {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 != 0 { (c >> 1) ^ POLY } else { c >> 1 };
            }
        }
        !c
    }

    #[test]
    fn table_matches_bitwise_reference_and_is_incremental() {
        let data: [u8; 300] = core::array::from_fn(|i| (i * 7 + 3) as u8);
        for split in [0, 1, 17, 150, 299, 300] {
            let (a, b) = data.split_at(split);
            assert_eq!(Crc32::new().update(a).update(b).finish(), reference(&data));
        }
    }
}
