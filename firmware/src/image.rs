//! The weights image as the controller loads it from flash: the blob and its JSON manifest, the
//! manifest checked against the blob before anything runs, and the control configuration's β
//! range taken from the manifest (a CVaR student is trained on β ∈ [0.05, 1], a Wang one on
//! [−1, 1]; a hard-coded range would clamp a CVaR student's β wrongly).
//!
//! A refused image never reaches [`ControlLoop`](ramm_core::control::ControlLoop): the firmware
//! reports the reason and stops (under QEMU it exits non-zero; `image-check` is the negative
//! control that shows it).

use ramm_core::arch::{NAV_STUDENT_CPU, PolicySpec};
use ramm_core::control::{ControlConfig, ControlLoop};
use ramm_core::policy::{Policy, PolicyError};
use ramm_core::weights::{Blob, Manifest, WeightsError};

/// `base` with the β range of the manifest `manifest` (JSON), after checking that the manifest
/// describes `blob` as a policy of `spec`: format, architecture name and fingerprint, blob
/// length and CRC-32, dtypes (and for int8 the quantisation table), a finite β range and the
/// normaliser's ε ([`Manifest::check`]).
///
/// # Errors
/// The manifest does not parse, or the first mismatch between it and the blob.
pub fn checked_config(
    spec: &'static PolicySpec,
    blob: &Blob<'_>,
    manifest: &[u8],
    base: ControlConfig,
) -> Result<ControlConfig, WeightsError> {
    let m = Manifest::parse(manifest)?;
    m.check(blob, spec)?;
    let (lo, hi) = m.risk.beta_range();
    Ok(ControlConfig { beta_range: (lo, hi), beta_default: 0.0f32.clamp(lo, hi), ..base })
}

/// The shipped f32 navigation student's control loop over the given buffers, its image checked
/// first ([`checked_config`] on the reference configuration).
///
/// # Errors
/// The blob does not parse, its manifest does not describe it, or a buffer is too small.
pub fn nav_student(
    memory: &'static mut [f32],
    scratch: &'static mut [f32],
    obs: &'static mut [f32],
) -> Result<ControlLoop<'static, 'static>, PolicyError> {
    let blob = Blob::parse(ramm_weights::NAV_STUDENT_CPU)?;
    let config = checked_config(
        &NAV_STUDENT_CPU,
        &blob,
        ramm_weights::NAV_STUDENT_CPU_MANIFEST,
        ramm_weights::reference::CONFIG,
    )?;
    let policy = Policy::new(&NAV_STUDENT_CPU, &blob, memory, scratch)?;
    ControlLoop::new(policy, config, obs)
}
