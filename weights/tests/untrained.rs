//! The committed untrained blob is exactly what the generator produces, and the shipped
//! (trained) student matches its manifest.
//!
//! Overwrite switch: `RAMM_BLESS=1 cargo test -p ramm-weights` rewrites the committed files.

use ramm_core::arch::NAV_STUDENT_CPU;
use ramm_core::weights::{Blob, Manifest, f32_blob_len};
use ramm_weights::untrained;

fn generate() -> (Vec<u8>, Vec<u8>) {
    let spec = &NAV_STUDENT_CPU;
    let mut values = vec![0.0f32; untrained::largest_tensor(spec)];
    // 16-aligned backing store for parsing.
    let len = f32_blob_len(spec);
    let mut store = vec![0u128; len.div_ceil(16)];
    let buf: &mut [u8] = bytemuck_bytes(&mut store);
    let n = untrained::write(spec, untrained::SEED, &mut values, &mut buf[..len]).expect("write");
    assert_eq!(n, len);
    let blob = Blob::parse(&buf[..n]).expect("parse");
    let mut source = String::new();
    untrained::source_line(untrained::SEED, &mut source).unwrap();
    let manifest = untrained::manifest(spec, &blob, &source).expect("manifest");
    let mut json = vec![0u8; 1024];
    let m = manifest.write(&mut json).expect("json");
    json.truncate(m);
    json.push(b'\n');
    (buf[..n].to_vec(), json)
}

fn bytemuck_bytes(store: &mut [u128]) -> &mut [u8] {
    bytemuck::cast_slice_mut(store)
}

#[test]
fn committed_untrained_blob_matches_the_generator() {
    let (blob, json) = generate();
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("blobs/untrained");
    if std::env::var("RAMM_BLESS").as_deref() == Ok("1") {
        std::fs::write(dir.join("nav-student-cpu.rmw"), &blob).unwrap();
        std::fs::write(dir.join("nav-student-cpu.json"), &json).unwrap();
    }
    assert!(
        ramm_weights::UNTRAINED_NAV_STUDENT_CPU == blob.as_slice(),
        "weights/blobs/untrained/nav-student-cpu.rmw differs from the generator; RAMM_BLESS=1 to rewrite"
    );
    assert_eq!(ramm_weights::UNTRAINED_NAV_STUDENT_CPU_MANIFEST, json.as_slice());
    let b = Blob::parse(ramm_weights::UNTRAINED_NAV_STUDENT_CPU).expect("parses");
    let m = Manifest::parse(ramm_weights::UNTRAINED_NAV_STUDENT_CPU_MANIFEST).expect("manifest");
    m.check(&b, &NAV_STUDENT_CPU).expect("manifest matches");
    assert!(!m.provenance.trained, "the untrained blob is named as untrained");
}

#[test]
fn embedded_blob_loads_and_matches_its_manifest() {
    let blob = Blob::parse(ramm_weights::NAV_STUDENT_CPU).expect("embedded blob parses");
    let manifest = Manifest::parse(ramm_weights::NAV_STUDENT_CPU_MANIFEST).expect("manifest");
    manifest.check(&blob, &NAV_STUDENT_CPU).expect("manifest matches");
    assert!(manifest.provenance.trained, "the shipped student is a trained one");
    assert_eq!(manifest.provenance.source, "ramm distill");
}
