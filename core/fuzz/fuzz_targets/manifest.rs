//! Fuzzes `Manifest::parse`; every manifest it accepts must write back and re-parse to itself
//! (`parse` refuses what `write` would: escaped strings and numbers that are not finite as
//! `f32`, so no accepted manifest is excused).
#![no_main]

use libfuzzer_sys::fuzz_target;
use ramm_core::weights::Manifest;

fuzz_target!(|data: &[u8]| {
    let Ok(m) = Manifest::parse(data) else { return };
    // Room for any accepted manifest written back: its strings are the input's, and no number
    // is written in more than 16 bytes per input byte.
    let mut out = vec![0u8; 16 * data.len() + 4096];
    let n = m.write(&mut out).unwrap_or_else(|e| panic!("accepted manifest does not write back: {e}"));
    assert_eq!(Manifest::parse(&out[..n]), Ok(m), "write/parse round trip");
});
