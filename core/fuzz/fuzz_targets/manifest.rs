//! Fuzzes `Manifest::parse`; every manifest it accepts must write back and re-parse to itself.
#![no_main]

use libfuzzer_sys::fuzz_target;
use ramm_core::weights::{Manifest, ManifestError, WeightsError};

fuzz_target!(|data: &[u8]| {
    let Ok(m) = Manifest::parse(data) else { return };
    let mut out = [0u8; 4096];
    match m.write(&mut out) {
        Ok(n) => assert_eq!(Manifest::parse(&out[..n]), Ok(m), "write/parse round trip"),
        // Numbers that parse to ±inf cannot be written back; a huge input may not fit.
        Err(WeightsError::Manifest(
            ManifestError::BetaRange { .. } | ManifestError::NormEps(_) | ManifestError::BufferFull { .. },
        )) => {}
        Err(e) => panic!("accepted manifest does not write back: {e}"),
    }
});
