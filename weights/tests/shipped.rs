//! Every blob shipped in `weights/blobs/` (and `untrained/`) parses, names a known architecture
//! in its manifest, matches that manifest (length, checksum, dtype, quantisation), and loads as
//! a policy; an evaluated manifest points at a summary that exists.

use ramm_core::arch::ALL;
use ramm_core::policy::Policy;
use ramm_core::weights::{Blob, Manifest};
use std::path::Path;

fn check(path: &Path) -> Result<(), String> {
    let bytes = std::fs::read(path).map_err(|e| e.to_string())?;
    // 16-aligned copy for in-place parsing.
    let mut store = vec![0u128; bytes.len().div_ceil(16)];
    let aligned = &mut bytemuck::cast_slice_mut::<u128, u8>(&mut store)[..bytes.len()];
    aligned.copy_from_slice(&bytes);
    let blob = Blob::parse(aligned).map_err(|e| format!("blob: {e}"))?;
    let json = std::fs::read(path.with_extension("json")).map_err(|e| format!("manifest: {e}"))?;
    let m = Manifest::parse(&json).map_err(|e| format!("manifest: {e}"))?;
    let spec = ALL.iter().find(|s| s.name() == m.arch).ok_or(format!("unknown arch {}", m.arch))?;
    m.check(&blob, spec).map_err(|e| format!("manifest vs blob: {e}"))?;
    let (mut mem, mut scr) = (vec![0.0; spec.memory_len()], vec![0.0; spec.scratch_len()]);
    Policy::new(spec, &blob, &mut mem, &mut scr).map_err(|e| format!("policy: {e}"))?;
    if let Some(e) = m.evaluation {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        if !root.join(e.summary).is_file() {
            return Err(format!("evaluation summary {} missing", e.summary));
        }
    }
    Ok(())
}

#[test]
fn every_shipped_blob_matches_its_manifest_and_loads() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("blobs");
    let mut seen = 0;
    for dir in [root.clone(), root.join("untrained")] {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "rmw") {
                check(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                seen += 1;
            }
        }
    }
    assert!(seen >= 10, "only {seen} blobs found");
}
