//! The manifest: a small JSON document shipped next to a blob, saying what the blob is, how it
//! was made and the risk and normaliser settings it was trained with.
//!
//! ```json
//! {"format":1,"arch":"nav-student-cpu","arch_id":1234567890,
//!  "blob":{"len":667264,"crc32":3735928559},"dtype":"f32",
//!  "risk":{"distortion":"wang","beta_min":-1.0,"beta_max":1.0},
//!  "normaliser":{"eps":0.01,"samples":2000000},
//!  "provenance":{"trained":true,"source":"sim-host","run":"run-7","commit":"88a11ca",
//!                "config":"configs/nav.json","reward_env_steps":4915200}}
//! ```
//!
//! Every object denies unknown fields and every field is required, except
//! `provenance.reward_env_steps` (see [`Provenance::reward_env_steps`]) and `evaluation`: what an
//! evaluation of the policy measured (`ramm eval`), absent for weights never evaluated:
//!
//! ```json
//!  "evaluation":{"summary":"weights/eval/nav.json","episodes":800,
//!                "betas":[-1.0,-0.5,0.0,0.5,1.0],"success":[0.9,0.91,0.92,0.92,0.93],
//!                "collision":[0.05,0.04,0.04,0.03,0.03]}
//! ```
//!
//! A student trained with another camera than the authors' head camera names it, at 87×58:
//! `"camera":{"model":"xtion","fx":75.33,"fy":66.97,"cx":43.5,"cy":29.0}` ([`CameraInfo`]).
//!
//! Strings are borrowed from the document, so they must be plain: no JSON escapes (`\`) and no
//! control characters ([`ManifestError::EscapedString`]).

use serde::{Deserialize, Serialize};

use super::blob::{Blob, DType};
use super::error::{ManifestError, WeightsError};
use crate::arch::PolicySpec;
use crate::camera::Camera;
use crate::qnn::layout::{self as qtable, N_ACTIVATIONS};
use crate::risk::Distortion;

/// The manifest format version this module reads and writes.
pub const MANIFEST_FORMAT: u32 = 1;

/// A parsed manifest; strings borrow from the JSON document.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest<'a> {
    /// Manifest format, [`MANIFEST_FORMAT`].
    pub format: u32,
    /// Architecture name, [`PolicySpec::name`].
    pub arch: &'a str,
    /// Architecture id, [`PolicySpec::fingerprint`].
    pub arch_id: u32,
    /// Length and checksum of the blob.
    pub blob: BlobInfo,
    /// Element type of every tensor of the blob.
    pub dtype: DType,
    /// The risk distortion and β range the policy was trained for.
    pub risk: RiskInfo,
    /// The frozen observation normaliser.
    pub normaliser: NormaliserInfo,
    /// Where the weights come from.
    #[serde(borrow)]
    pub provenance: Provenance<'a>,
    /// What an evaluation measured, if the weights were evaluated.
    #[serde(borrow, default, skip_serializing_if = "Option::is_none")]
    pub evaluation: Option<Evaluation<'a>>,
    /// How an int8 blob was quantised (required for `dtype` i8, absent for f32).
    #[serde(borrow, default, skip_serializing_if = "Option::is_none")]
    pub quantisation: Option<Quantisation<'a>>,
    /// The depth camera a student was trained with; absent: the authors' head camera,
    /// [`Camera::HSR_HEAD`] (every student before the field existed; teachers see no depth).
    #[serde(borrow, default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<CameraInfo<'a>>,
}

/// A student's training camera at the policy's 87×58: a model name and its intrinsics in
/// pixels (the conventions of [`crate::camera`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraInfo<'a> {
    /// The sensor model (`hsr-head`, `xtion`).
    pub model: &'a str,
    /// Focal length along x.
    pub fx: f32,
    /// Focal length along y.
    pub fy: f32,
    /// Principal point, columns.
    pub cx: f32,
    /// Principal point, rows.
    pub cy: f32,
}

impl<'a> CameraInfo<'a> {
    /// `camera` (rescaled to 87×58) under the name `model`.
    pub fn new(model: &'a str, camera: &Camera) -> Self {
        let c = camera.at_policy_size();
        Self { model, fx: c.fx, fy: c.fy, cx: c.cx, cy: c.cy }
    }
    /// The camera.
    pub fn camera(&self) -> Camera {
        Camera {
            width: crate::obs::DEPTH_W as u16,
            height: crate::obs::DEPTH_H as u16,
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
        }
    }
}

/// How an int8 blob was made: the calibration data and the activation quantisation it chose
/// (the blob's `quant.scale` and `quant.zero_point`, indexed by
/// [`Tap::id`](crate::policy::Tap::id)).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Quantisation<'a> {
    /// The f32 blob it was quantised from (a repository path).
    pub source: &'a str,
    /// What the calibration observations were (episodes, seed, β).
    pub calibration: &'a str,
    /// Calibration frames (policy steps).
    pub frames: u64,
    /// Activation scales.
    pub scale: [f32; N_ACTIVATIONS],
    /// Activation zero points.
    pub zero_point: [i32; N_ACTIVATIONS],
}

/// Headline results of an evaluation on the paper's protocol: one value per β of its
/// five-point grid (Wang −1…1 or CVaR 0.05…1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Evaluation<'a> {
    /// The evaluation's full summary (`ramm eval`'s `summary.json`), a repository path.
    pub summary: &'a str,
    /// Episodes per β.
    pub episodes: u32,
    /// The β values, as requested.
    pub betas: [f32; 5],
    /// Success rate at each β (0–1).
    pub success: [f32; 5],
    /// Collision rate (environment and moving obstacle; pick: terminations) at each β (0–1).
    pub collision: [f32; 5],
}

/// The blob a manifest describes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlobInfo {
    /// Blob length in bytes.
    pub len: u32,
    /// The blob's CRC-32 (its header's `crc32`).
    pub crc32: u32,
}

/// Risk settings of training.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RiskInfo {
    /// Distortion of the return distribution.
    pub distortion: Distortion,
    /// Smallest β trained on.
    pub beta_min: f32,
    /// Largest β trained on.
    pub beta_max: f32,
}

impl RiskInfo {
    /// `(beta_min, beta_max)`: the range a control loop clamps β to.
    pub const fn beta_range(&self) -> (f32, f32) {
        (self.beta_min, self.beta_max)
    }
}

/// The frozen observation normaliser.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NormaliserInfo {
    /// ε of `(x − mean) / (std + ε)`; must be [`NORM_EPS`](crate::obs::NORM_EPS).
    pub eps: f32,
    /// Observations the statistics were accumulated over.
    pub samples: u64,
}

/// Where the weights come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance<'a> {
    /// Whether the weights were trained (`false`: random or hand-made, for tests).
    pub trained: bool,
    /// What produced them (a tool or crate name).
    pub source: &'a str,
    /// Training run id.
    pub run: &'a str,
    /// Source commit.
    pub commit: &'a str,
    /// Path of the training config saved with the run.
    pub config: &'a str,
    /// The env-steps of teacher training at which the reward schedule stood when these weights
    /// were written (a student carries its teacher's): an evaluation scores the reward in force
    /// there. Absent where it was not recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reward_env_steps: Option<u64>,
}

impl<'a> Manifest<'a> {
    /// The manifest of `blob`, written for `spec`: format, names, ids, length, checksum and
    /// dtype (i8 for a quantised blob, else the first tensor's, f32 for an empty blob) come from
    /// them; `quantisation` must then be filled in for an i8 blob.
    ///
    /// # Errors
    ///
    /// [`ManifestError::BlobLen`] if the blob is longer than `u32::MAX` (impossible for a
    /// parsed blob).
    pub fn new(
        spec: &PolicySpec,
        blob: &Blob<'_>,
        risk: RiskInfo,
        normaliser: NormaliserInfo,
        provenance: Provenance<'a>,
    ) -> Result<Self, WeightsError> {
        let len = u32::try_from(blob.total_len())
            .map_err(|_| ManifestError::BlobLen { blob: blob.total_len(), manifest: u32::MAX })?;
        Ok(Self {
            format: MANIFEST_FORMAT,
            arch: spec.name(),
            arch_id: spec.fingerprint(),
            blob: BlobInfo { len, crc32: blob.crc32() },
            dtype: if blob.is_quantised() {
                DType::I8
            } else {
                blob.iter().next().map_or(DType::F32, |t| t.dtype)
            },
            risk,
            normaliser,
            provenance,
            evaluation: None,
            quantisation: None,
            camera: None,
        })
    }

    /// The camera the policy was trained with at 87×58 ([`Manifest::camera`], else
    /// [`Camera::HSR_HEAD`]).
    pub fn trained_camera(&self) -> Camera {
        self.camera.map_or(Camera::HSR_HEAD, |c| c.camera())
    }

    /// Parses a manifest from `json`, borrowing its strings. Does not check it against a blob;
    /// see [`Manifest::check`].
    ///
    /// # Errors
    ///
    /// [`ManifestError::Json`] for malformed JSON, unknown or missing fields, wrong types and
    /// unknown enum names; [`ManifestError::EscapedString`] for strings with escapes;
    /// [`ManifestError::BetaRange`], [`ManifestError::NormEps`], [`ManifestError::Evaluation`]
    /// or [`ManifestError::Quantisation`] for a number that is not finite as an `f32` (`1e39`
    /// parses to +∞). So what parses also writes ([`Manifest::write`] refuses the same).
    pub fn parse(json: &'a [u8]) -> Result<Self, WeightsError> {
        let (m, _) = serde_json_core::from_slice::<Manifest<'a>>(json).map_err(json_error)?;
        m.check_strings()?;
        m.check_numbers()?;
        Ok(m)
    }

    /// Writes the manifest as compact JSON into `buf`; returns the bytes written.
    ///
    /// # Errors
    ///
    /// [`ManifestError::EscapedString`], [`ManifestError::BetaRange`] or
    /// [`ManifestError::NormEps`] for what [`Manifest::parse`] could not read back (escapes,
    /// non-finite numbers); [`ManifestError::BufferFull`].
    pub fn write(&self, buf: &mut [u8]) -> Result<usize, WeightsError> {
        self.check_strings()?;
        self.check_numbers()?;
        let have = buf.len();
        serde_json_core::to_slice(self, buf)
            .map_err(|_| WeightsError::Manifest(ManifestError::BufferFull { have }))
    }

    /// Checks the manifest against `blob` and `spec`: format 1, `arch` and `arch_id` of `spec`
    /// (and the blob's `arch_id`), the blob's length and checksum, every tensor of `dtype`, a
    /// finite, non-empty β range and ε equal to [`NORM_EPS`](crate::obs::NORM_EPS).
    ///
    /// # Errors
    ///
    /// The first mismatch: [`WeightsError::WrongArchitecture`] for ids, otherwise
    /// [`WeightsError::Manifest`].
    pub fn check(&self, blob: &Blob<'_>, spec: &PolicySpec) -> Result<(), WeightsError> {
        if self.format != MANIFEST_FORMAT {
            return Err(ManifestError::UnsupportedFormat(self.format).into());
        }
        if self.arch != spec.name() {
            return Err(ManifestError::ArchName { expected: spec.name() }.into());
        }
        let expected = spec.fingerprint();
        if self.arch_id != expected {
            return Err(WeightsError::WrongArchitecture { expected, found: self.arch_id });
        }
        blob.check_arch(spec)?;
        self.check_blob(blob)?;
        match (self.dtype, &self.quantisation) {
            (DType::F32, None) => {
                if let Some(t) = blob.iter().find(|t| t.dtype != self.dtype) {
                    return Err(
                        ManifestError::DType { manifest: self.dtype, found: t.dtype }.into()
                    );
                }
            }
            (DType::I8, Some(q)) => {
                let (table, n) = qtable::tensors(spec);
                for d in table.iter().take(n) {
                    blob.checked_tensor(d.name, d.dtype, &d.shape, d.ndim)?;
                }
                if blob.tensor_count() != n {
                    return Err(WeightsError::WrongTensorCount {
                        expected: n,
                        found: blob.tensor_count(),
                    });
                }
                let scale = blob.tensor("quant.scale")?.as_f32()?;
                let zp = blob.tensor("quant.zero_point")?.as_i32()?;
                let same = scale.iter().zip(&q.scale).all(|(a, b)| a.to_bits() == b.to_bits())
                    && zp == q.zero_point.as_slice();
                if !same {
                    return Err(ManifestError::Quantisation.into());
                }
            }
            (dtype, _) => {
                let found = blob.iter().next().map_or(DType::F32, |t| t.dtype);
                return Err(ManifestError::DType { manifest: dtype, found }.into());
            }
        }
        // A single-point range is a policy trained at one β (PPO, neutral DPPO): the control loop
        // then clamps every requested β to it.
        let (min, max) = self.risk.beta_range();
        if !(min.is_finite() && max.is_finite() && min <= max) {
            return Err(ManifestError::BetaRange { min, max }.into());
        }
        // ε is part of the forward pass: bit-exact equality is the contract.
        if self.normaliser.eps.to_bits() != crate::obs::NORM_EPS.to_bits() {
            return Err(ManifestError::NormEps(self.normaliser.eps).into());
        }
        Ok(())
    }

    /// Whether this manifest describes `blob`: its length and checksum (part of
    /// [`Manifest::check`], which also checks the architecture, dtypes, β range and ε).
    ///
    /// # Errors
    /// [`ManifestError::BlobLen`] or [`ManifestError::BlobCrc`].
    pub fn check_blob(&self, blob: &Blob<'_>) -> Result<(), WeightsError> {
        if usize::try_from(self.blob.len).ok() != Some(blob.total_len()) {
            return Err(
                ManifestError::BlobLen { blob: blob.total_len(), manifest: self.blob.len }.into()
            );
        }
        if self.blob.crc32 != blob.crc32() {
            return Err(
                ManifestError::BlobCrc { blob: blob.crc32(), manifest: self.blob.crc32 }.into()
            );
        }
        Ok(())
    }

    /// Every number finite: JSON has no ±∞ or NaN, so a non-finite one cannot be written, and
    /// one that overflowed `f32` on parsing is refused there.
    fn check_numbers(&self) -> Result<(), WeightsError> {
        let (min, max) = self.risk.beta_range();
        if !min.is_finite() || !max.is_finite() {
            return Err(ManifestError::BetaRange { min, max }.into());
        }
        if !self.normaliser.eps.is_finite() {
            return Err(ManifestError::NormEps(self.normaliser.eps).into());
        }
        if let Some(e) = &self.evaluation
            && !e.betas.iter().chain(&e.success).chain(&e.collision).all(|v| v.is_finite())
        {
            return Err(ManifestError::Evaluation.into());
        }
        if let Some(q) = &self.quantisation
            && !q.scale.iter().all(|v| v.is_finite())
        {
            return Err(ManifestError::Quantisation.into());
        }
        if let Some(c) = &self.camera
            && !(c.fx.is_finite()
                && c.fy.is_finite()
                && c.fx > 0.0
                && c.fy > 0.0
                && c.cx.is_finite()
                && c.cy.is_finite())
        {
            return Err(ManifestError::Camera.into());
        }
        Ok(())
    }

    fn check_strings(&self) -> Result<(), WeightsError> {
        let p = &self.provenance;
        let plain = |s: &str| !s.bytes().any(|b| b == b'\\' || b < 0x20 || b == b'"');
        let summary = self.evaluation.map_or("", |e| e.summary);
        let (qs, qc) = self.quantisation.map_or(("", ""), |q| (q.source, q.calibration));
        let model = self.camera.map_or("", |c| c.model);
        if [self.arch, p.source, p.run, p.commit, p.config, summary, qs, qc, model]
            .into_iter()
            .all(plain)
        {
            Ok(())
        } else {
            Err(ManifestError::EscapedString.into())
        }
    }
}

/// A short description of a serde-json-core error (its custom messages are discarded).
fn json_error(e: serde_json_core::de::Error) -> WeightsError {
    use serde_json_core::de::Error as E;
    let what = match e {
        E::EofWhileParsingList
        | E::EofWhileParsingObject
        | E::EofWhileParsingString
        | E::EofWhileParsingNumber
        | E::EofWhileParsingValue => "unexpected end of input",
        E::ExpectedColon => "expected ':'",
        E::ExpectedListCommaOrEnd => "expected ',' or ']'",
        E::ExpectedObjectCommaOrEnd => "expected ',' or '}'",
        E::ExpectedSomeIdent => "expected true, false or null",
        E::ExpectedSomeValue => "expected a value",
        E::InvalidNumber => "invalid or out-of-range number",
        E::InvalidType => "wrong type for a field",
        E::InvalidUnicodeCodePoint => "invalid unicode code point",
        E::InvalidEscapeSequence => "invalid escape sequence",
        E::KeyMustBeAString => "object key is not a string",
        E::TrailingCharacters => "trailing characters after the document",
        E::TrailingComma => "trailing comma",
        E::CustomError => "unknown field, missing field or unknown enum name",
        _ => "invalid JSON",
    };
    WeightsError::Manifest(ManifestError::Json(what))
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)]
mod tests {
    use super::super::{Aligned, BlobWriter};
    use super::*;
    use crate::arch::{NAV_STUDENT_CPU, NAV_TEACHER_CPU};

    const SPEC: PolicySpec = NAV_TEACHER_CPU;

    /// A blob that claims to be `SPEC` (one tensor; `check` does not look at shapes).
    fn blob_bytes() -> (Aligned<[u8; 128]>, usize) {
        let mut buf = Aligned([0u8; 128]);
        let mut w = BlobWriter::new(&mut buf.0, SPEC.fingerprint(), 1).unwrap();
        w.add_f32("x", &[2], &[1.0, 2.0]).unwrap();
        let len = w.finish().unwrap();
        (buf, len)
    }

    fn manifest<'a>(blob: &Blob<'_>) -> Manifest<'a> {
        Manifest::new(
            &SPEC,
            blob,
            RiskInfo { distortion: Distortion::Wang, beta_min: -1.0, beta_max: 1.0 },
            NormaliserInfo { eps: crate::obs::NORM_EPS, samples: 123_456_789_012 },
            Provenance {
                trained: false,
                source: "ramm-core tests",
                run: "run-1",
                commit: "88a11ca",
                config: "configs/nav.json",
                reward_env_steps: Some(12_345_678),
            },
        )
        .unwrap()
    }

    #[test]
    fn round_trip_and_check() {
        let (buf, len) = blob_bytes();
        let blob = Blob::parse(&buf.0[..len]).unwrap();
        let m = manifest(&blob);
        let mut out = [0u8; 512];
        let n = m.write(&mut out).unwrap();
        let text = core::str::from_utf8(&out[..n]).unwrap();
        assert!(text.starts_with(r#"{"format":1,"arch":"nav-teacher-cpu","arch_id":"#), "{text}");
        assert!(text.contains(r#""dtype":"f32","risk":{"distortion":"wang","beta_min":-1.0"#));
        assert!(text.contains(r#""normaliser":{"eps":0.01,"samples":123456789012}"#));
        let back = Manifest::parse(&out[..n]).unwrap();
        assert_eq!(back, m);
        back.check(&blob, &SPEC).unwrap();
    }

    #[test]
    fn parses_the_documented_example_with_whitespace() {
        let json = br#"
            {"format": 1, "arch": "nav-student-cpu", "arch_id": 1234567890,
             "blob": {"len": 667264, "crc32": 3735928559}, "dtype": "f32",
             "risk": {"distortion": "cvar", "beta_min": 0.1, "beta_max": 1.0},
             "normaliser": {"eps": 0.01, "samples": 2000000},
             "provenance": {"trained": true, "source": "sim-host", "run": "run-7",
                            "commit": "88a11ca", "config": "configs/nav.json"}}
        "#;
        let m = Manifest::parse(json).unwrap();
        assert_eq!(m.arch, "nav-student-cpu");
        assert_eq!(m.blob.crc32, 0xDEAD_BEEF);
        assert_eq!(m.risk.distortion, Distortion::Cvar);
        assert!(m.provenance.trained);
        assert_eq!(m.evaluation, None, "a manifest without an evaluation");
    }

    #[test]
    fn an_evaluation_round_trips_and_must_be_finite() {
        let (buf, len) = blob_bytes();
        let blob = Blob::parse(&buf.0[..len]).unwrap();
        let mut m = manifest(&blob);
        let e = Evaluation {
            summary: "weights/eval/nav.json",
            episodes: 800,
            betas: [-1.0, -0.5, 0.0, 0.5, 1.0],
            success: [0.9, 0.91, 0.92, 0.92, 0.93],
            collision: [0.05, 0.04, 0.04, 0.03, 0.03],
        };
        m.evaluation = Some(e);
        let mut out = [0u8; 1024];
        let n = m.write(&mut out).unwrap();
        assert_eq!(Manifest::parse(&out[..n]).unwrap(), m);
        m.evaluation = Some(Evaluation { success: [f32::NAN; 5], ..e });
        assert_eq!(m.write(&mut out), Err(ManifestError::Evaluation.into()));
        m.evaluation = Some(Evaluation { summary: "a\\b", ..e });
        assert_eq!(m.write(&mut out), Err(ManifestError::EscapedString.into()));
    }

    #[test]
    fn a_training_camera_round_trips_must_be_valid_and_defaults_to_the_head_camera() {
        let (buf, len) = blob_bytes();
        let blob = Blob::parse(&buf.0[..len]).unwrap();
        let mut m = manifest(&blob);
        assert_eq!(m.trained_camera(), Camera::HSR_HEAD, "no entry: the authors' camera");
        let c = CameraInfo::new("xtion", &Camera::XTION);
        m.camera = Some(c);
        let mut out = [0u8; 1024];
        let n = m.write(&mut out).unwrap();
        let text = core::str::from_utf8(&out[..n]).unwrap();
        assert!(text.contains(r#""camera":{"model":"xtion","fx":"#), "{text}");
        let back = Manifest::parse(&out[..n]).unwrap();
        assert_eq!(back, m);
        assert_eq!(back.trained_camera(), Camera::XTION.at_policy_size());
        for bad in [0.0, -1.0, f32::INFINITY, f32::NAN] {
            m.camera = Some(CameraInfo { fx: bad, ..c });
            assert_eq!(m.write(&mut out), Err(ManifestError::Camera.into()), "fx {bad}");
        }
        m.camera = Some(CameraInfo { cy: f32::NAN, ..c });
        assert_eq!(m.write(&mut out), Err(ManifestError::Camera.into()));
        m.camera = Some(CameraInfo { model: "x\\y", ..c });
        assert_eq!(m.write(&mut out), Err(ManifestError::EscapedString.into()));
    }

    /// A number that overflows `f32` (`1e39` parses to +∞) is refused by `parse`, in every
    /// section, so that whatever parses writes back (the fuzz target's round-trip property).
    #[test]
    fn numbers_that_overflow_f32_are_refused_on_parsing() {
        let (buf, len) = blob_bytes();
        let blob = Blob::parse(&buf.0[..len]).unwrap();
        let mut m = manifest(&blob);
        m.evaluation = Some(Evaluation {
            summary: "s",
            episodes: 1,
            betas: [-1.0, -0.5, 0.0, 0.5, 1.0],
            success: [0.5; 5],
            collision: [0.25; 5],
        });
        m.quantisation = Some(Quantisation {
            source: "s",
            calibration: "c",
            frames: 1,
            scale: [0.5; N_ACTIVATIONS],
            zero_point: [-3; N_ACTIVATIONS],
        });
        m.camera = Some(CameraInfo { model: "m", fx: 36.0, fy: 36.0, cx: 43.5, cy: 29.0 });
        let mut out = [0u8; 1024];
        let n = m.write(&mut out).unwrap();
        let text = core::str::from_utf8(&out[..n]).unwrap();
        assert_eq!(Manifest::parse(text.as_bytes()).unwrap(), m, "the finite one round-trips");
        let cases: [(&str, &str, ManifestError); 6] = [
            (
                r#""beta_max":1.0"#,
                r#""beta_max":1e39"#,
                ManifestError::BetaRange { min: -1.0, max: f32::INFINITY },
            ),
            (r#""eps":0.01"#, r#""eps":-1e39"#, ManifestError::NormEps(f32::NEG_INFINITY)),
            (r#""success":[0.5"#, r#""success":[1e39"#, ManifestError::Evaluation),
            (r#""collision":[0.25"#, r#""collision":[-1e39"#, ManifestError::Evaluation),
            (r#""scale":[0.5"#, r#""scale":[1e39"#, ManifestError::Quantisation),
            (r#""cx":43.5"#, r#""cx":1e39"#, ManifestError::Camera),
        ];
        for (from, to, want) in cases {
            let edited = replace(text, from, to);
            assert_eq!(Manifest::parse(edited.as_bytes()), Err(want.into()), "{to}");
        }
    }

    fn write_then(edit: impl FnOnce(&str) -> heapless::String<1024>) -> Result<(), WeightsError> {
        let (buf, len) = blob_bytes();
        let blob = Blob::parse(&buf.0[..len]).unwrap();
        let mut out = [0u8; 1024];
        let n = manifest(&blob).write(&mut out).unwrap();
        let edited = edit(core::str::from_utf8(&out[..n]).unwrap());
        Manifest::parse(edited.as_bytes())?.check(&blob, &SPEC)
    }

    fn replace(s: &str, from: &str, to: &str) -> heapless::String<1024> {
        let (a, b) = s.split_once(from).expect("pattern present");
        let mut r = heapless::String::new();
        r.push_str(a).unwrap();
        r.push_str(to).unwrap();
        r.push_str(b).unwrap();
        r
    }

    #[test]
    fn schema_faults_are_json_errors() {
        let json_err = |r: Result<(), WeightsError>| {
            matches!(r, Err(WeightsError::Manifest(ManifestError::Json(_))))
        };
        // Unknown field, at top level and nested.
        assert!(json_err(write_then(|s| replace(s, r#""format":1"#, r#""format":1,"extra":2"#))));
        assert!(json_err(write_then(|s| replace(
            s,
            r#""trained":false"#,
            r#""trained":false,"x":"y""#
        ))));
        // Missing field.
        assert!(json_err(write_then(|s| replace(s, r#""dtype":"f32","#, ""))));
        // Unknown enum names.
        assert!(json_err(write_then(|s| replace(s, r#""wang""#, r#""gauss""#))));
        assert!(json_err(write_then(|s| replace(s, r#""dtype":"f32""#, r#""dtype":"f64""#))));
        // Wrong types, out-of-range numbers.
        assert!(json_err(write_then(|s| replace(s, r#""format":1"#, r#""format":"1""#))));
        assert!(json_err(write_then(|s| replace(s, r#""format":1"#, r#""format":-1"#))));
        assert!(json_err(write_then(|s| replace(s, r#""format":1"#, r#""format":4294967296"#))));
        // Trailing garbage.
        assert!(json_err(write_then(|s| replace(s, "}}", "}}x"))));
    }

    #[test]
    fn escaped_strings_are_refused() {
        assert_eq!(
            write_then(|s| replace(s, "run-1", r"run\u00201")),
            Err(ManifestError::EscapedString.into())
        );
        assert_eq!(
            write_then(|s| replace(s, "run-1", "run\t1")),
            Err(ManifestError::EscapedString.into())
        );
        let (buf, len) = blob_bytes();
        let blob = Blob::parse(&buf.0[..len]).unwrap();
        let mut m = manifest(&blob);
        m.provenance.run = "a\"b";
        assert_eq!(m.write(&mut [0u8; 1024]), Err(ManifestError::EscapedString.into()));
    }

    #[test]
    fn check_faults() {
        let m = |r: Result<(), WeightsError>| match r {
            Err(WeightsError::Manifest(e)) => e,
            other => panic!("{other:?}"),
        };
        let (buf, len) = blob_bytes();
        let blob = Blob::parse(&buf.0[..len]).unwrap();
        let crc = blob.crc32();
        assert_eq!(
            m(write_then(|s| replace(s, r#""format":1"#, r#""format":2"#))),
            ManifestError::UnsupportedFormat(2)
        );
        assert_eq!(
            m(write_then(|s| replace(s, "nav-teacher-cpu", "nav-student-cpu"))),
            ManifestError::ArchName { expected: "nav-teacher-cpu" }
        );
        let mut other_crc = heapless::String::<16>::new();
        core::fmt::write(&mut other_crc, format_args!("{}", crc ^ 1)).unwrap();
        let mut this_crc = heapless::String::<32>::new();
        core::fmt::write(&mut this_crc, format_args!(r#""crc32":{crc}"#)).unwrap();
        let mut to = heapless::String::<32>::new();
        core::fmt::write(&mut to, format_args!(r#""crc32":{other_crc}"#)).unwrap();
        assert_eq!(
            m(write_then(|s| replace(s, &this_crc, &to))),
            ManifestError::BlobCrc { blob: crc, manifest: crc ^ 1 }
        );
        assert!(matches!(
            m(write_then(|s| replace(s, r#""len":112"#, r#""len":113"#))),
            ManifestError::BlobLen { blob: 112, manifest: 113 }
        ));
        assert!(matches!(
            m(write_then(|s| replace(s, r#""beta_max":1.0"#, r#""beta_max":-2.0"#))),
            ManifestError::BetaRange { .. }
        ));
        assert!(matches!(
            m(write_then(|s| replace(s, r#""beta_max":1.0"#, r#""beta_max":1e99"#))),
            ManifestError::BetaRange { .. }
        ));
        // A policy trained at one β (PPO, neutral DPPO) has a single-point range.
        let point = write_then(|s| {
            let s = replace(s, r#""beta_min":-1.0"#, r#""beta_min":0.0"#);
            replace(&s, r#""beta_max":1.0"#, r#""beta_max":0.0"#)
        });
        assert!(point.is_ok(), "{point:?}");
        assert!(matches!(
            m(write_then(|s| replace(s, r#""eps":0.01"#, r#""eps":0.001"#))),
            ManifestError::NormEps(_)
        ));
        assert!(matches!(
            m(write_then(|s| replace(s, r#""dtype":"f32""#, r#""dtype":"i8""#))),
            ManifestError::DType { manifest: DType::I8, found: DType::F32 }
        ));
    }

    #[test]
    fn arch_id_mismatch_is_wrong_architecture() {
        let (buf, len) = blob_bytes();
        let blob = Blob::parse(&buf.0[..len]).unwrap();
        let mut m = manifest(&blob);
        m.arch_id = NAV_STUDENT_CPU.fingerprint();
        assert_eq!(
            m.check(&blob, &SPEC),
            Err(WeightsError::WrongArchitecture {
                expected: SPEC.fingerprint(),
                found: NAV_STUDENT_CPU.fingerprint()
            })
        );
    }

    #[test]
    fn small_buffer_is_buffer_full() {
        let (buf, len) = blob_bytes();
        let blob = Blob::parse(&buf.0[..len]).unwrap();
        assert_eq!(
            manifest(&blob).write(&mut [0u8; 40]),
            Err(ManifestError::BufferFull { have: 40 }.into())
        );
    }

    #[test]
    fn garbage_is_an_error() {
        for g in [&b""[..], b"{", b"null", b"[1,2]", b"{\"format\":", b"\xff\xfe", b"{}}"] {
            assert!(Manifest::parse(g).is_err(), "{g:?}");
        }
    }
}
