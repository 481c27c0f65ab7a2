//! Fuzzes `Blob::parse` and every accessor of a parsed blob, twice per input: as given, and
//! "resealed" (the header's crc32 replaced by the input's checksum) so that inputs get past the
//! checksum into the structural checks. Also feeds the input to `Manifest::parse`.
#![no_main]

use libfuzzer_sys::fuzz_target;
use ramm_core::arch;
use ramm_core::weights::{Blob, CRC_OFFSET, Manifest};

fuzz_target!(|data: &[u8]| {
    // A 16-aligned copy (`u128` is 16-aligned on x86_64), so `Misaligned` does not mask the rest.
    let mut words = vec![0u128; data.len().div_ceil(16)];
    let buf = &mut bytemuck::cast_slice_mut::<u128, u8>(&mut words)[..data.len()];
    buf.copy_from_slice(data);
    exercise(buf);

    if buf.len() >= 32 {
        let crc = ramm_core::weights::crc32::Crc32::new()
            .update(&buf[..CRC_OFFSET])
            .update(&buf[CRC_OFFSET + 4..])
            .finish();
        buf[CRC_OFFSET..CRC_OFFSET + 4].copy_from_slice(&crc.to_le_bytes());
        exercise(buf);
    }

    // Misaligned by one: must be refused without reading further.
    if data.len() >= 32 {
        let mut shifted = vec![0u128; data.len().div_ceil(16) + 1];
        let s = &mut bytemuck::cast_slice_mut::<u128, u8>(&mut shifted)[1..data.len() + 1];
        s.copy_from_slice(data);
        assert!(matches!(
            Blob::parse(s),
            Err(ramm_core::weights::WeightsError::Misaligned { offset: 1 })
        ));
    }

    let _ = Manifest::parse(data);
});

fn exercise(bytes: &[u8]) {
    let Ok(blob) = Blob::parse(bytes) else { return };
    assert_eq!(blob.total_len(), bytes.len());
    let mut n = 0;
    for t in &blob {
        n += 1;
        assert_eq!(t.data.len(), t.numel() * t.dtype.size());
        assert!(t.dims().iter().all(|&d| d > 0));
        let typed_ok = [t.as_f32().is_ok(), t.as_i8().is_ok(), t.as_i16().is_ok(), t.as_i32().is_ok()];
        assert_eq!(typed_ok.iter().filter(|&&ok| ok).count(), 1, "exactly the tensor's dtype views");
        let again = blob.tensor(t.name).expect("names from iter are found");
        assert_eq!(again, t);
    }
    assert_eq!(n, blob.tensor_count());
    for spec in &arch::ALL {
        let _ = blob.check_arch(spec);
        let _ = blob.check_spec(spec);
        let (descs, count) = spec.tensors();
        for d in descs.iter().take(count) {
            if let Ok(v) = blob.f32_tensor(d) {
                assert_eq!(v.len(), d.numel());
            }
        }
    }
}
