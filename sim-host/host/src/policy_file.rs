//! One loader for a policy: a weights blob and its manifest (`<blob>.json` beside it), read as
//! a pair, parsed, checked against each other and against the architecture the manifest names.
//!
//! Every command that runs, evaluates, exports, quantises, deploys or distils a policy loads it
//! here, from a file ([`PolicyFile::load`]) or from bytes built into the program
//! ([`PolicyFile::shipped_nav_student`], [`PolicyFile::from_bytes`]); what it hands on is
//! checked, so its [`PolicyFile::blob`] and [`PolicyFile::manifest`] cannot fail afterwards.

use crate::blob_file::AlignedBlob;
use anyhow::{Context, Result, bail};
use ramm_core::arch::PolicySpec;
use ramm_core::obs::{Role, Task};
use ramm_core::weights::{Blob, Manifest, RiskInfo};
use ramm_sim::sensors::CameraModel;
use std::path::Path;

/// Every architecture, for looking one up by name (`'static`, as `ramm_core::policy::Policy`
/// wants).
static SPECS: [PolicySpec; 8] = ramm_core::arch::ALL;

/// The architecture called `name` ([`PolicySpec::name`]).
///
/// # Errors
/// A name no architecture of this build has; the error lists those it has.
pub fn spec_named(name: &str) -> Result<&'static PolicySpec> {
    SPECS.iter().find(|s| s.name() == name).with_context(|| {
        let names: Vec<_> = SPECS.iter().map(|s| s.name()).collect();
        format!("unknown architecture {name:?}; one of {names:?}")
    })
}

/// A policy: its blob, manifest and architecture, checked against each other.
#[derive(Debug)]
pub struct PolicyFile {
    /// Name in tables, files and legends.
    pub label: String,
    /// Where the blob came from.
    pub path: String,
    /// Architecture.
    pub spec: &'static PolicySpec,
    /// The trained distortion and β range.
    pub risk: RiskInfo,
    /// Provenance: trained, source, run, commit.
    pub provenance: [String; 4],
    /// The schedule point of the reward it was trained on (manifest), if recorded.
    pub reward_env_steps: Option<u64>,
    /// Episodes per β of the evaluation its manifest records, if any.
    pub recorded_episodes: Option<u32>,
    /// The depth sensor a student was trained with (its manifest's `camera`; the authors' head
    /// camera when absent): the simulator renders it for the student.
    pub camera: CameraModel,
    blob: AlignedBlob,
    manifest: Vec<u8>,
}

/// The sensor model a manifest names, its intrinsics checked against the model's.
///
/// # Errors
/// An unknown model name, or intrinsics that are not the model's.
pub fn camera_of(manifest: &Manifest<'_>) -> Result<CameraModel> {
    let Some(c) = manifest.camera else { return Ok(CameraModel::HsrHead) };
    let model = CameraModel::from_name(c.model)
        .with_context(|| format!("manifest camera model {:?} is not hsr-head or xtion", c.model))?;
    let want = model.camera();
    let close = |a: f32, b: f32| (a - b).abs() <= 1e-3 * b.abs().max(1.0);
    if !(close(c.fx, want.fx)
        && close(c.fy, want.fy)
        && close(c.cx, want.cx)
        && close(c.cy, want.cy))
    {
        bail!("manifest camera intrinsics {c:?} are not those of the {} model {want:?}", c.model);
    }
    Ok(model)
}

impl PolicyFile {
    /// Loads the blob at `path` and its manifest (`.json` beside it, read as one pair:
    /// [`crate::input::read_policy`]), checks them against each other and finds the
    /// architecture.
    ///
    /// # Errors
    /// Unreadable or corrupt files, a manifest of another blob, or an architecture this build
    /// does not know; the error names the path.
    pub fn load(label: &str, path: &Path) -> Result<Self> {
        let (blob, manifest) = crate::input::read_policy(path)?;
        Self::from_bytes(label, &path.display().to_string(), blob.bytes(), &manifest)
            .with_context(|| path.display().to_string())
    }

    /// A policy from its blob and manifest bytes (embedded weights); `path` names it.
    ///
    /// # Errors
    /// Corrupt bytes, a manifest of another blob, or an unknown architecture.
    pub fn from_bytes(label: &str, path: &str, blob: &[u8], manifest: &[u8]) -> Result<Self> {
        let blob = AlignedBlob::new(blob);
        let m = crate::input::parse_manifest(manifest).context("manifest")?;
        let spec = spec_named(m.arch)?;
        let parsed = Blob::parse(blob.bytes()).context("blob")?;
        m.check(&parsed, spec).context("manifest does not match the blob")?;
        let camera = camera_of(&m)?;
        let p = &m.provenance;
        Ok(Self {
            label: label.to_string(),
            path: path.to_string(),
            spec,
            risk: m.risk,
            provenance: [p.trained.to_string(), p.source.into(), p.run.into(), p.commit.into()],
            reward_env_steps: p.reward_env_steps,
            recorded_episodes: m.evaluation.map(|e| e.episodes),
            camera,
            manifest: manifest.to_vec(),
            blob,
        })
    }

    /// The navigation student built into the program (`ramm_weights::NAV_STUDENT_CPU`).
    pub fn shipped_nav_student(label: &str) -> Self {
        Self::from_bytes(
            label,
            "ramm-weights",
            ramm_weights::NAV_STUDENT_CPU,
            ramm_weights::NAV_STUDENT_CPU_MANIFEST,
        )
        .expect("the built-in student's blob and manifest are checked by ramm-weights' tests")
    }

    /// This policy's task and role, or an error naming what was wanted.
    ///
    /// # Errors
    /// The policy is of another task or role.
    pub fn expect(&self, task: Task, role: Role) -> Result<&Self> {
        if (self.spec.task, self.spec.role) != (task, role) {
            bail!(
                "{}: a {} {} is wanted, this policy is {}",
                self.path,
                task.name(),
                match role {
                    Role::Teacher => "teacher",
                    Role::Student => "student",
                },
                self.spec.name()
            );
        }
        Ok(self)
    }

    /// Teacher or student.
    pub fn role(&self) -> Role {
        self.spec.role
    }

    /// β as the policy sees it: clamped to its trained range.
    pub fn applied_beta(&self, beta: f32) -> f32 {
        beta.max(self.risk.beta_min).min(self.risk.beta_max)
    }

    /// The blob's bytes.
    pub fn blob_bytes(&self) -> &[u8] {
        self.blob.bytes()
    }

    /// The parsed blob.
    pub fn blob(&self) -> Blob<'_> {
        Blob::parse(self.blob.bytes()).expect("checked at load")
    }

    /// The parsed manifest.
    pub fn manifest(&self) -> Manifest<'_> {
        Manifest::parse(&self.manifest).expect("checked at load")
    }
}

/// Heap buffers of one policy (its recurrent memory and per-step scratch), sized for `spec`:
/// the host's counterpart of `ramm_core::policy::Buffers`, whose sizes are constants so that
/// firmware can keep them in statics.
#[derive(Debug)]
pub struct PolicyBuffers {
    spec: &'static PolicySpec,
    memory: Vec<f32>,
    scratch: Vec<f32>,
}

impl PolicyBuffers {
    /// Buffers for `spec`.
    pub fn new(spec: &'static PolicySpec) -> Self {
        Self { spec, memory: vec![0.0; spec.memory_len()], scratch: vec![0.0; spec.scratch_len()] }
    }

    /// The architecture the buffers are sized for.
    pub fn spec(&self) -> &'static PolicySpec {
        self.spec
    }

    /// The policy of `blob` in these buffers (a fresh recurrent state).
    ///
    /// # Errors
    /// A blob of another architecture, or weights that do not load.
    pub fn policy<'w>(
        &mut self,
        blob: &Blob<'w>,
    ) -> Result<ramm_core::policy::Policy<'w, '_>, ramm_core::policy::PolicyError> {
        ramm_core::policy::Policy::new(self.spec, blob, &mut self.memory, &mut self.scratch)
    }
}

/// Heap buffers of a policy's 30 Hz control loop: the policy's ([`PolicyBuffers`]) and the
/// observation the loop assembles.
#[derive(Debug)]
pub struct LoopBuffers {
    policy: PolicyBuffers,
    obs: Vec<f32>,
}

impl LoopBuffers {
    /// Buffers for `spec`.
    pub fn new(spec: &'static PolicySpec) -> Self {
        Self { policy: PolicyBuffers::new(spec), obs: vec![0.0; spec.obs_len()] }
    }

    /// The architecture the buffers are sized for.
    pub fn spec(&self) -> &'static PolicySpec {
        self.policy.spec
    }

    /// The control loop running the policy of `blob` with `config`, in these buffers.
    ///
    /// # Errors
    /// A blob of another architecture, weights that do not load, or a configuration the loop
    /// refuses.
    pub fn control_loop<'w>(
        &mut self,
        blob: &Blob<'w>,
        config: ramm_core::control::ControlConfig,
    ) -> Result<ramm_core::control::ControlLoop<'w, '_>> {
        let Self { policy, obs } = self;
        let spec = policy.spec;
        let net = policy.policy(blob).with_context(|| spec.name())?;
        ramm_core::control::ControlLoop::new(net, config, obs).context("control loop")
    }
}
