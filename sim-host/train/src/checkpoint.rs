//! The checkpoint file of training and distillation runs.
//!
//! Layout: `RAMMCKPT`, u32 format version, u32 CRC-32 and u64 length of the payload, then the
//! payload: libtorch's named-tensor archive of the run's tensors plus `state.toml`, the run's
//! scalar state serialised as TOML in a byte tensor. The file is written to a temporary name,
//! synced and renamed, so a run killed at any moment leaves the previous checkpoint or the new
//! one, never a torn file; a truncated or altered file is refused with the reason.

use anyhow::{Result, bail, ensure};
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::collections::HashMap;
use std::path::Path;
use tch::{Kind, Tensor};

const MAGIC: &[u8; 8] = b"RAMMCKPT";
const VERSION: u32 = 1;
const STATE: &str = "state.toml";

/// Writes `tensors` and `state` to `path` atomically.
///
/// # Errors
/// Serialisation or I/O.
pub fn write(
    path: &Path,
    mut tensors: Vec<(String, Tensor)>,
    state: &impl Serialize,
) -> Result<()> {
    let text = toml::to_string(state)?;
    tensors.push((STATE.into(), Tensor::from_slice(text.as_bytes())));
    tensors.sort_by(|a, b| a.0.cmp(&b.0));
    let mut payload = Vec::new();
    Tensor::save_multi_to_stream(&tensors, &mut payload)?;
    let mut bytes = Vec::with_capacity(payload.len() + 24);
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&VERSION.to_le_bytes());
    bytes.extend_from_slice(&ramm_core::weights::crc32::crc32(&payload).to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&payload);
    ramm_host::atomic::write(path, &bytes)
}

/// Reads and verifies a checkpoint: its named tensors and its state.
///
/// # Errors
/// I/O, or a "corrupt" error naming what is wrong (magic, length, CRC, archive, state).
pub fn read<S: DeserializeOwned>(path: &Path) -> Result<(HashMap<String, Tensor>, S)> {
    let bytes = ramm_host::input::read(path, ramm_host::input::Kind::Checkpoint)?;
    let bad = |why: String| anyhow::anyhow!("checkpoint {} is corrupt: {why}", path.display());
    if bytes.len() < 24 || &bytes[..8] != MAGIC {
        return Err(bad("not a ramm checkpoint (bad magic or too short)".into()));
    }
    let word = |o: usize| u32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
    let version = word(8);
    if version != VERSION {
        bail!("checkpoint {} has format {version}; this build reads {VERSION}", path.display());
    }
    let crc = word(12);
    let mut len8 = [0u8; 8];
    len8.copy_from_slice(&bytes[16..24]);
    let len = u64::from_le_bytes(len8) as usize;
    let payload = &bytes[24..];
    if payload.len() != len {
        return Err(bad(format!(
            "payload is {} bytes, the header says {len} (truncated?)",
            payload.len()
        )));
    }
    let got = ramm_core::weights::crc32::crc32(payload);
    if got != crc {
        return Err(bad(format!("CRC-32 {got:08x}, the header says {crc:08x}")));
    }
    let named = Tensor::load_multi_from_stream(std::io::Cursor::new(payload))
        .map_err(|e| bad(e.to_string()))?;
    let mut map: HashMap<String, Tensor> = named.into_iter().collect();
    let st = map.remove(STATE).ok_or_else(|| bad("no run state".into()))?;
    let text = String::from_utf8(Vec::<u8>::try_from(st.to_kind(Kind::Uint8))?)
        .map_err(|e| bad(e.to_string()))?;
    let state: S = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
    Ok((map, state))
}

/// Copies every variable of `vs` from `map` (same names and shapes).
///
/// # Errors
/// A variable missing from the checkpoint or of another shape.
pub fn restore(vs: &tch::nn::VarStore, map: &HashMap<String, Tensor>, path: &Path) -> Result<()> {
    for (name, var) in vs.variables() {
        let t = map
            .get(&name)
            .ok_or_else(|| anyhow::anyhow!("checkpoint {} lacks {name}", path.display()))?;
        ensure!(
            t.size() == var.size(),
            "checkpoint {name}: shape {:?}, the run has {:?}",
            t.size(),
            var.size()
        );
        let mut v = var.shallow_clone();
        tch::no_grad(|| v.copy_(t));
    }
    Ok(())
}
