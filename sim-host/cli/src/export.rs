//! `ramm export untrained|int8|onnx`: write a weights blob and its manifest — the deterministic
//! untrained weights, or the int8 quantisation of a trained f32 student (calibrated on recorded
//! episodes) — or an f32 policy as an ONNX model.

use anyhow::Result;

use ramm_core::weights::{Blob, f32_blob_len};
use ramm_weights::untrained;
use std::path::PathBuf;

/// Arguments of `ramm export`: what to write.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

/// What `ramm export` writes.
#[derive(Debug, clap::Subcommand)]
enum What {
    /// The deterministic untrained weights of an architecture.
    Untrained(UntrainedArgs),
    /// The int8 quantisation of a trained f32 navigation student.
    ///
    /// Calibrates on `--episodes` recorded episodes, measures the error on `--check-episodes`
    /// others, writes `<out>/<name>-int8.rmw`, its manifest and `<name>-int8-report.json`.
    Int8(Int8Args),
    /// An f32 policy as an ONNX model (opset 13).
    ///
    /// Writes `<out>/<name>.onnx`, and `<name>.onnx-check.json` with an input sequence and
    /// `ramm-core`'s outputs on it, which `scripts/onnx-check.sh` replays in ONNX Runtime.
    Onnx(OnnxArgs),
}

/// Where the files go.
#[derive(Debug, clap::Args)]
pub(crate) struct Output {
    /// Output directory.
    #[arg(long, default_value = ".")]
    pub(crate) out: PathBuf,
    /// Replace output files that exist (without it they are refused before any work).
    #[arg(long)]
    pub(crate) force: bool,
}

/// Arguments of `ramm export untrained`.
#[derive(Debug, clap::Args)]
struct UntrainedArgs {
    /// Architecture name, e.g. `nav-student-cpu` (see `ramm_core::arch::ALL`); writes
    /// `<arch>.rmw` and `<arch>.json`.
    #[arg(long, default_value = "nav-student-cpu")]
    arch: String,
    /// Generator seed.
    #[arg(long, default_value_t = untrained::SEED)]
    seed: u64,
    #[command(flatten)]
    output: Output,
}

/// Arguments of `ramm export int8`.
#[derive(Debug, clap::Args)]
pub(crate) struct Int8Args {
    /// The f32 blob to quantise (its manifest `.json` beside it).
    #[arg(long)]
    pub(crate) weights: PathBuf,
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
    #[command(flatten)]
    pub(crate) output: Output,
}

/// Arguments of `ramm export onnx`.
#[derive(Debug, clap::Args)]
struct OnnxArgs {
    /// The f32 blob to convert (its manifest `.json` beside it).
    #[arg(long)]
    weights: PathBuf,
    #[command(flatten)]
    output: Output,
}

/// Runs `ramm export`.
pub fn main(args: &Args) -> Result<()> {
    match &args.what {
        What::Untrained(a) => untrained(a),
        What::Int8(a) => crate::quantize_cmd::main(a),
        What::Onnx(a) => onnx(a),
    }
}

/// `ramm export untrained`.
fn untrained(args: &UntrainedArgs) -> Result<()> {
    let spec = ramm_host::policy_file::spec_named(&args.arch)?;
    let (bp, jp) = (
        args.output.out.join(format!("{}.rmw", spec.name())),
        args.output.out.join(format!("{}.json", spec.name())),
    );
    ramm_host::atomic::refuse_existing(&[&bp, &jp], args.output.force)?;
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
    std::fs::create_dir_all(&args.output.out)?;
    ramm_host::atomic::write_pair(&bp, &bytes[..n], &jp, &json)?;
    println!("wrote {} ({n} bytes, crc32 {:08x}) and {}", bp.display(), blob.crc32(), jp.display());
    Ok(())
}

fn as_bytes(store: &mut [u128]) -> &mut [u8] {
    bytemuck::cast_slice_mut(store)
}

/// `ramm export onnx`.
fn onnx(args: &OnnxArgs) -> Result<()> {
    use ramm_host::onnx;
    let policy = ramm_host::policy_file::PolicyFile::load("onnx", &args.weights)?;
    let spec = policy.spec;
    let (mp, cp) = (
        args.output.out.join(format!("{}.onnx", spec.name())),
        args.output.out.join(format!("{}.onnx-check.json", spec.name())),
    );
    ramm_host::atomic::refuse_existing(&[&mp, &cp], args.output.force)?;
    let blob = policy.blob();
    let model = onnx::export(spec, &blob)?;
    let check = onnx::check_data(spec, &blob, 8)?;
    std::fs::create_dir_all(&args.output.out)?;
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
