//! Export of a trained actor to the core's blob and manifest.

use super::model::blob_tensors;
use anyhow::{Context, Result};
use ramm_core::arch::PolicySpec;
use ramm_core::weights::{
    Blob, BlobWriter, Manifest, NormaliserInfo, Provenance, RiskInfo, f32_blob_len,
};
pub use ramm_host::blob_file::AlignedBlob;
use std::path::{Path, PathBuf};
use tch::Tensor;

/// Where the weights come from, for the manifest.
#[derive(Clone, Debug)]
pub struct Origin {
    /// The tool that produced the weights (`ramm train`, `ramm distill`).
    pub source: &'static str,
    /// Run id.
    pub run: String,
    /// Source commit.
    pub commit: String,
    /// Path of the saved config.
    pub config: String,
    /// Observations the normaliser saw.
    pub samples: u64,
    /// Env-steps of teacher training the reward schedule stood at (a student: its teacher's).
    pub reward_env_steps: u64,
    /// The risk settings trained for.
    pub risk: RiskInfo,
    /// A student's camera when it is not the authors' head camera (named in the manifest).
    pub camera: Option<ramm_sim::sensors::CameraModel>,
}

/// The blob bytes of the actor under `prefix` of `vars`.
///
/// # Errors
/// A variable missing or misshapen, or a writer error.
pub fn blob_bytes(
    vars: &std::collections::HashMap<String, Tensor>,
    prefix: &str,
    spec: &PolicySpec,
) -> Result<Vec<u8>> {
    let tensors = blob_tensors(vars, prefix, spec)?;
    let (table, _) = spec.tensors();
    let len = f32_blob_len(spec);
    let mut buf = vec![0u8; len];
    let mut w = BlobWriter::new(&mut buf, spec.fingerprint(), tensors.len())?;
    for ((_, t), desc) in tensors.iter().zip(table.iter()) {
        let data = Vec::<f32>::try_from(t.view([-1])).context("tensor to f32")?;
        w.add_tensor(desc, &data).context(desc.name)?;
    }
    let n = w.finish()?;
    buf.truncate(n);
    Ok(buf)
}

/// Writes `<dir>/<arch>.rmw` and `<dir>/<arch>.json` for the actor under `prefix`; returns the
/// blob's path.
///
/// # Errors
/// Export or I/O failures.
pub fn write(
    vars: &std::collections::HashMap<String, Tensor>,
    prefix: &str,
    spec: &PolicySpec,
    origin: &Origin,
    dir: &Path,
) -> Result<PathBuf> {
    let bytes = blob_bytes(vars, prefix, spec)?;
    let aligned = AlignedBlob::new(&bytes);
    let blob = Blob::parse(aligned.bytes()).context("exported blob does not parse")?;
    blob.check_spec(spec).context("exported blob")?;
    let manifest = Manifest::new(
        spec,
        &blob,
        origin.risk,
        NormaliserInfo { eps: ramm_core::obs::NORM_EPS, samples: origin.samples },
        Provenance {
            trained: true,
            source: origin.source,
            run: &origin.run,
            commit: &origin.commit,
            config: &origin.config,
            reward_env_steps: Some(origin.reward_env_steps),
        },
    )?;
    let mut manifest = manifest;
    manifest.camera =
        origin.camera.map(|c| ramm_core::weights::CameraInfo::new(c.name(), &c.camera()));
    let mut json = vec![0u8; 4096];
    let m = manifest.write(&mut json)?;
    json.truncate(m);
    json.push(b'\n');
    std::fs::create_dir_all(dir)?;
    let bp = dir.join(format!("{}.rmw", spec.name()));
    let jp = dir.join(format!("{}.json", spec.name()));
    ramm_host::atomic::write_pair(&bp, &bytes, &jp, &json)?;
    Ok(bp)
}

/// Loads a core blob of `spec` into the actor variables under `prefix` (the inverse of
/// [`blob_bytes`]; the normaliser included).
///
/// # Errors
/// A blob of another architecture, or a variable missing or misshapen.
pub fn load_blob(
    vars: &std::collections::HashMap<String, Tensor>,
    prefix: &str,
    spec: &PolicySpec,
    blob: &Blob<'_>,
) -> Result<()> {
    blob.check_spec(spec).context("teacher blob")?;
    let (table, n) = spec.tensors();
    for desc in table.iter().take(n) {
        let key = super::model::var_name(prefix, desc.name);
        let var = vars.get(&key).ok_or_else(|| anyhow::anyhow!("no variable {key}"))?;
        let data = blob.f32_tensor(desc).context(desc.name)?;
        let t = Tensor::from_slice(data).view(var.size().as_slice());
        let mut v = var.shallow_clone();
        tch::no_grad(|| v.copy_(&t));
    }
    Ok(())
}
