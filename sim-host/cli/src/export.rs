//! `ramm export`: write a weights blob and its manifest — the deterministic untrained weights,
//! or the int8 quantisation of a trained f32 student (calibrated on recorded episodes).

use anyhow::{Context, Result, bail};

use ramm_core::weights::{Blob, f32_blob_len};
use ramm_weights::untrained;
use std::path::PathBuf;

/// Arguments of `ramm export`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Write the deterministic untrained weights.
    #[arg(long, conflicts_with = "int8")]
    pub(crate) untrained: bool,
    /// Write the f32 policy `--weights` as an ONNX model (opset 13): `<out>/<name>.onnx`, and
    /// `<name>.onnx-check.json` with an input sequence and `ramm-core`'s outputs on it, which
    /// `scripts/onnx-check.sh` replays in ONNX Runtime.
    #[arg(long, requires = "weights", conflicts_with_all = ["untrained", "int8"])]
    pub(crate) onnx: bool,
    /// Quantise the f32 student `--weights` to int8: calibrate on `--episodes` recorded
    /// episodes, measure the error on `--check-episodes` others, write
    /// `<out>/<name>-int8.rmw`, its manifest and `<name>-int8-report.json`.
    #[arg(long, requires = "weights")]
    pub(crate) int8: bool,
    /// The f32 blob to quantise (its manifest `.json` beside it).
    #[arg(long)]
    pub(crate) weights: Option<PathBuf>,
    /// Calibration episodes (β spread over the policy's range).
    #[arg(long, default_value_t = 64)]
    pub(crate) episodes: u64,
    /// Episodes on which the int8 policy is compared with f32 (another seed).
    #[arg(long, default_value_t = 16)]
    pub(crate) check_episodes: u64,
    /// Seed of the calibration episodes; the check episodes use the next one. Keep both away
    /// from the evaluation's (1000).
    #[arg(long, default_value_t = 7)]
    pub(crate) calibration_seed: u64,
    /// Architecture name, e.g. `nav-student-cpu` (see `ramm_core::arch::ALL`).
    #[arg(long, default_value = "nav-student-cpu")]
    pub(crate) arch: String,
    /// Generator seed for `--untrained`.
    #[arg(long, default_value_t = untrained::SEED)]
    pub(crate) seed: u64,
    /// Output directory; writes `<arch>.rmw` and `<arch>.json`.
    #[arg(long, default_value = ".")]
    pub(crate) out: PathBuf,
    /// Replace output files that exist (without it they are refused before any work).
    #[arg(long)]
    pub(crate) force: bool,
}

/// Runs `ramm export`.
pub fn main(args: &Args) -> Result<()> {
    if args.int8 {
        return crate::quantize_cmd::main(args);
    }
    if args.onnx {
        return onnx(args);
    }
    if !args.untrained {
        bail!(
            "say what to export: --untrained, --int8 --weights <f32 blob> or --onnx --weights <f32 blob>"
        );
    }
    let spec = ramm_host::policy_file::spec_named(&args.arch)?;
    let (bp, jp) = (
        args.out.join(format!("{}.rmw", spec.name())),
        args.out.join(format!("{}.json", spec.name())),
    );
    ramm_host::atomic::refuse_existing(&[&bp, &jp], args.force)?;
    let mut values = vec![0.0f32; untrained::largest_tensor(spec)];
    let len = f32_blob_len(spec);
    let mut store = vec![0u128; len.div_ceil(16)];
    let bytes: &mut [u8] = &mut as_bytes(&mut store)[..len];
    let n = untrained::write(spec, args.seed, &mut values, bytes)?;
    let blob = Blob::parse(&bytes[..n])?;
    let mut source = String::new();
    untrained::source_line(args.seed, &mut source)?;
    let manifest = untrained::manifest(spec, &blob, &source)?;
    let mut json = vec![0u8; 4096];
    let m = manifest.write(&mut json)?;
    json.truncate(m);
    json.push(b'\n');
    std::fs::create_dir_all(&args.out)?;
    ramm_host::atomic::write_pair(&bp, &bytes[..n], &jp, &json)?;
    println!("wrote {} ({n} bytes, crc32 {:08x}) and {}", bp.display(), blob.crc32(), jp.display());
    Ok(())
}

fn as_bytes(store: &mut [u128]) -> &mut [u8] {
    bytemuck::cast_slice_mut(store)
}

/// `ramm export --onnx`.
fn onnx(args: &Args) -> Result<()> {
    use ramm_host::onnx;
    let path = args.weights.as_ref().context("--onnx needs --weights")?;
    let policy = ramm_host::policy_file::PolicyFile::load("onnx", path)?;
    let spec = policy.spec;
    let (mp, cp) = (
        args.out.join(format!("{}.onnx", spec.name())),
        args.out.join(format!("{}.onnx-check.json", spec.name())),
    );
    ramm_host::atomic::refuse_existing(&[&mp, &cp], args.force)?;
    let blob = policy.blob();
    let model = onnx::export(spec, &blob)?;
    let check = onnx::check_data(spec, &blob, 8)?;
    std::fs::create_dir_all(&args.out)?;
    ramm_host::atomic::write(&mp, &model)?;
    ramm_host::atomic::write(&cp, serde_json::to_string(&check)? + "\n")?;
    println!(
        "wrote {} ({} bytes, opset {}) and {}",
        mp.display(),
        model.len(),
        onnx::OPSET,
        cp.display()
    );
    Ok(())
}
