//! `ramm export`: write a weights blob and its manifest.

use anyhow::{Context, Result, bail};
use ramm_core::arch::{self, PolicySpec};
use ramm_core::weights::{Blob, f32_blob_len};
use ramm_weights::untrained;
use std::path::PathBuf;

/// Arguments of `ramm export`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Write the deterministic untrained weights (the only source until training exists).
    #[arg(long)]
    untrained: bool,
    /// Architecture name, e.g. `nav-student-cpu` (see `ramm_core::arch::ALL`).
    #[arg(long, default_value = "nav-student-cpu")]
    arch: String,
    /// Generator seed for `--untrained`.
    #[arg(long, default_value_t = untrained::SEED)]
    seed: u64,
    /// Output directory; writes `<arch>.rmw` and `<arch>.json`.
    #[arg(long, default_value = ".")]
    out: PathBuf,
}

fn find(name: &str) -> Result<&'static PolicySpec> {
    arch::ALL.iter().find(|s| s.name() == name).with_context(|| {
        let names: Vec<_> = arch::ALL.iter().map(|s| s.name()).collect();
        format!("unknown architecture {name:?}; one of {names:?}")
    })
}

/// Runs `ramm export`.
pub fn main(args: &Args) -> Result<()> {
    if !args.untrained {
        bail!("only --untrained export exists until training lands");
    }
    let spec = find(&args.arch)?;
    let mut values = vec![0.0f32; untrained::largest_tensor(spec)];
    let len = f32_blob_len(spec);
    let mut store = vec![0u128; len.div_ceil(16)];
    let bytes: &mut [u8] = &mut as_bytes(&mut store)[..len];
    let n = untrained::write(spec, args.seed, &mut values, bytes)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let blob = Blob::parse(&bytes[..n]).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut source = String::new();
    untrained::source_line(args.seed, &mut source)?;
    let manifest = untrained::manifest(spec, &blob, &source).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut json = vec![0u8; 4096];
    let m = manifest.write(&mut json).map_err(|e| anyhow::anyhow!("{e}"))?;
    json.truncate(m);
    json.push(b'\n');
    std::fs::create_dir_all(&args.out)?;
    let (bp, jp) = (
        args.out.join(format!("{}.rmw", spec.name())),
        args.out.join(format!("{}.json", spec.name())),
    );
    std::fs::write(&bp, &bytes[..n]).with_context(|| bp.display().to_string())?;
    std::fs::write(&jp, &json).with_context(|| jp.display().to_string())?;
    println!("wrote {} ({n} bytes, crc32 {:08x}) and {}", bp.display(), blob.crc32(), jp.display());
    Ok(())
}

fn as_bytes(store: &mut [u128]) -> &mut [u8] {
    bytemuck::cast_slice_mut(store)
}
