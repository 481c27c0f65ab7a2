//! Mutation properties of the weights blob and manifest: a valid blob for
//! [`NAV_TEACHER_CPU`] with random f32 bit patterns round-trips bit for bit, and every
//! truncation, bit flip, overwrite or garbage input is a typed error — never a panic, never a
//! silently accepted corruption.

use proptest::prelude::*;
use ramm_core::arch::{self, NAV_TEACHER_CPU, PolicySpec};
use ramm_core::obs::NORM_EPS;
use ramm_core::risk::Distortion;
use ramm_core::weights::{
    Blob, BlobWriter, CRC_OFFSET, ENTRY_LEN, Evaluation, HEADER_LEN, Manifest, ManifestError,
    NormaliserInfo, Provenance, RiskInfo, WeightsError, crc32::crc32, f32_blob_len,
};

const SPEC: PolicySpec = NAV_TEACHER_CPU;
const LEN: usize = f32_blob_len(&SPEC);

/// A 16-aligned, heap-allocated byte buffer (`u128` is 16-aligned on x86_64 and aarch64).
struct AlignedBuf {
    words: Vec<u128>,
    len: usize,
}

impl AlignedBuf {
    fn zeroed(len: usize) -> Self {
        Self { words: vec![0; len.div_ceil(16) + 1], len }
    }
    fn from_bytes(bytes: &[u8]) -> Self {
        let mut b = Self::zeroed(bytes.len());
        b.bytes_mut().copy_from_slice(bytes);
        b
    }
    fn bytes(&self) -> &[u8] {
        &bytemuck::cast_slice::<u128, u8>(&self.words)[..self.len]
    }
    fn bytes_mut(&mut self) -> &mut [u8] {
        &mut bytemuck::cast_slice_mut::<u128, u8>(&mut self.words)[..self.len]
    }
    /// `len` bytes starting `shift` bytes past a 16-byte boundary.
    fn shifted(&mut self, shift: usize, len: usize) -> &mut [u8] {
        &mut bytemuck::cast_slice_mut::<u128, u8>(&mut self.words)[shift..shift + len]
    }
}

/// SplitMix64: random f32 bit patterns (NaNs and infinities included) from one seed.
fn values(seed: u64, n: usize) -> Vec<f32> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            f32::from_bits((z ^ (z >> 31)) as u32)
        })
        .collect()
}

/// The blob of `SPEC`'s tensors filled from `seed`, written with architecture id `arch_id`, and
/// the data of each tensor.
fn build(seed: u64, arch_id: u32) -> (AlignedBuf, Vec<Vec<f32>>) {
    let (descs, n) = SPEC.tensors();
    let mut buf = AlignedBuf::zeroed(LEN);
    let mut data = Vec::new();
    let mut w = BlobWriter::new(buf.bytes_mut(), arch_id, n).unwrap();
    for (i, d) in descs.iter().take(n).enumerate() {
        let v = values(seed ^ (i as u64) << 48, d.numel());
        w.add_tensor(d, &v).unwrap();
        data.push(v);
    }
    assert_eq!(w.finish().unwrap(), LEN);
    (buf, data)
}

fn reseal(b: &mut [u8]) {
    let (head, rest) = b.split_at(CRC_OFFSET);
    let crc = ramm_core::weights::crc32::Crc32::new().update(head).update(&rest[4..]).finish();
    b[CRC_OFFSET..CRC_OFFSET + 4].copy_from_slice(&crc.to_le_bytes());
}

/// Everything a user can do with a parsed blob; must not panic, and views stay in bounds.
fn exercise(bytes: &[u8]) {
    if let Ok(blob) = Blob::parse(bytes) {
        for t in &blob {
            assert_eq!(t.data.len(), t.numel() * t.dtype.size());
            let _ = (t.as_f32(), t.as_i8(), t.as_i16(), t.as_i32());
            let _ = blob.tensor(t.name).unwrap();
        }
        let _ = blob.check_spec(&SPEC);
    }
    let _ = Manifest::parse(bytes);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// (a) parse(write(x)) returns the same tensors, bit for bit, in spec order.
    #[test]
    fn round_trip_is_bit_exact(seed in any::<u64>()) {
        let (buf, data) = build(seed, SPEC.fingerprint());
        let blob = Blob::parse(buf.bytes()).unwrap();
        blob.check_spec(&SPEC).unwrap();
        let (descs, n) = SPEC.tensors();
        prop_assert_eq!(blob.iter().count(), n);
        for ((d, want), view) in descs.iter().zip(&data).zip(blob.iter()) {
            prop_assert_eq!(view.name, d.name);
            let got = blob.f32_tensor(d).unwrap();
            prop_assert!(got.iter().map(|x| x.to_bits()).eq(want.iter().map(|x| x.to_bits())));
        }
        prop_assert_eq!(blob.crc32(), u32::from_le_bytes(buf.bytes()[28..32].try_into().unwrap()));
    }

    /// (b) every truncation is `Truncated`.
    #[test]
    fn truncation_is_an_error(seed in any::<u64>(), cut in 0..LEN) {
        let (buf, _) = build(seed, SPEC.fingerprint());
        let short = AlignedBuf::from_bytes(&buf.bytes()[..cut]);
        let needed = if cut < HEADER_LEN { HEADER_LEN } else { LEN };
        prop_assert_eq!(
            Blob::parse(short.bytes()).unwrap_err(),
            WeightsError::Truncated { needed, have: cut }
        );
    }

    /// (c) any single bit flip anywhere is an error: the checksum, or a header check before it.
    #[test]
    fn bit_flip_is_an_error(seed in any::<u64>(), bit in 0..LEN * 8) {
        let (mut buf, _) = build(seed, SPEC.fingerprint());
        buf.bytes_mut()[bit / 8] ^= 1 << (bit % 8);
        prop_assert!(Blob::parse(buf.bytes()).is_err());
    }

    /// (d) random overwrites never panic, and one left unsealed is always an error (the
    /// checksum); resealed ones reach the structural checks, which may accept an overwrite of
    /// tensor values (a valid checksum over new values is a new blob, not a corruption).
    #[test]
    fn overwrites_never_panic(
        seed in any::<u64>(),
        edits in prop::collection::vec((0..HEADER_LEN + 20 * ENTRY_LEN, any::<u8>()), 1..8),
        far in prop::collection::vec((0..LEN, any::<u8>()), 0..4),
        seal in any::<bool>(),
    ) {
        let (mut buf, _) = build(seed, SPEC.fingerprint());
        let original = buf.bytes().to_vec();
        for &(at, v) in edits.iter().chain(&far) {
            buf.bytes_mut()[at] = v;
        }
        if seal {
            reseal(buf.bytes_mut());
        }
        exercise(buf.bytes());
        if !seal && buf.bytes() != original.as_slice() {
            prop_assert!(Blob::parse(buf.bytes()).is_err(), "an unsealed overwrite was accepted");
        }
    }

    /// (e) a blob written for another architecture is `WrongArchitecture`.
    #[test]
    fn other_architecture_is_refused(seed in any::<u64>(), other in 0..arch::ALL.len()) {
        let other = arch::ALL[other];
        prop_assume!(other != SPEC);
        let (buf, _) = build(seed, other.fingerprint());
        let blob = Blob::parse(buf.bytes()).unwrap();
        let want = WeightsError::WrongArchitecture {
            expected: SPEC.fingerprint(),
            found: other.fingerprint(),
        };
        prop_assert_eq!(blob.check_arch(&SPEC).unwrap_err(), want);
        prop_assert_eq!(blob.check_spec(&SPEC).unwrap_err(), want);
    }

    /// (f) a reshape with the same element count, checksum recomputed, parses but is a
    /// `ShapeMismatch` for the spec.
    #[test]
    fn reshape_is_a_shape_mismatch(seed in any::<u64>(), index in 0..SPEC.tensors().1, how in 0..3u8) {
        let (mut buf, _) = build(seed, SPEC.fingerprint());
        let d = SPEC.tensors().0[index];
        let dims = &d.shape[..d.ndim];
        let numel = d.numel() as u32;
        let new: Vec<u32> = match how {
            0 if d.ndim > 1 => vec![numel],
            1 if d.ndim < 4 => std::iter::once(1).chain(dims.iter().map(|&x| x as u32)).collect(),
            _ if d.ndim > 1 && dims[0] != dims[1] => {
                let mut v: Vec<u32> = dims.iter().map(|&x| x as u32).collect();
                v.swap(0, 1);
                v
            }
            _ => vec![numel, 1],
        };
        let e = HEADER_LEN + ENTRY_LEN * index;
        let b = buf.bytes_mut();
        b[e + 37] = new.len() as u8;
        for k in 0..4 {
            let v = new.get(k).copied().unwrap_or(0);
            b[e + 40 + 4 * k..e + 44 + 4 * k].copy_from_slice(&v.to_le_bytes());
        }
        reseal(b);
        let blob = Blob::parse(buf.bytes()).unwrap();
        let mut found = [0u32; 4];
        found[..new.len()].copy_from_slice(&new);
        let mut expected = [0u32; 4];
        for (x, &s) in expected.iter_mut().zip(dims) {
            *x = s as u32;
        }
        match blob.f32_tensor(&d) {
            Err(WeightsError::ShapeMismatch { name, expected: e, found: f }) => {
                prop_assert_eq!(name.as_str(), d.name);
                prop_assert_eq!(e, expected);
                prop_assert_eq!(f, found);
            }
            other => prop_assert!(false, "{:?}", other),
        }
        let spec_check = blob.check_spec(&SPEC);
        prop_assert!(matches!(spec_check, Err(WeightsError::ShapeMismatch { .. })), "{:?}", spec_check);
    }

    /// (g) a blob that does not start on a 16-byte boundary is `Misaligned`.
    #[test]
    fn misaligned_slice_is_refused(seed in any::<u64>(), shift in 1..16usize) {
        let (buf, _) = build(seed, SPEC.fingerprint());
        let mut shifted = AlignedBuf::zeroed(LEN + 16);
        let s = shifted.shifted(shift, LEN);
        s.copy_from_slice(buf.bytes());
        prop_assert_eq!(Blob::parse(s).unwrap_err(), WeightsError::Misaligned { offset: shift });
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1024))]

    /// (d) garbage never panics, raw or with a plausible header (magic, version, lengths, a
    /// valid checksum) so that it reaches the table checks; raw garbage is an error, and
    /// plausible garbage is refused by the parser or by the check against the architecture.
    #[test]
    fn garbage_never_panics(
        mut bytes in prop::collection::vec(any::<u8>(), 0..1024),
        plausible in any::<bool>(),
        count in 0..24u32,
    ) {
        if plausible && bytes.len() >= HEADER_LEN {
            let len = bytes.len() as u32;
            let table_end = 32 + 64 * count;
            bytes[..24].copy_from_slice(
                &[*b"RMMW", [1, 0, 32, 0], SPEC.fingerprint().to_le_bytes(), count.to_le_bytes(),
                  32u32.to_le_bytes(), (table_end.next_multiple_of(16).min(len & !15)).to_le_bytes()]
                    .concat(),
            );
            bytes[24..28].copy_from_slice(&len.to_le_bytes());
            let mut b = bytes.clone();
            b[28..32].fill(0);
            let crc = crc32(&[&b[..28], &b[32..]].concat());
            bytes[28..32].copy_from_slice(&crc.to_le_bytes());
        }
        let buf = AlignedBuf::from_bytes(&bytes);
        exercise(buf.bytes());
        let parsed = Blob::parse(buf.bytes());
        if plausible && bytes.len() >= HEADER_LEN {
            prop_assert!(parsed.is_err() || parsed.is_ok_and(|b| b.check_spec(&SPEC).is_err()));
        } else {
            prop_assert!(parsed.is_err(), "raw garbage parsed");
        }
    }

    /// Mutated manifests never panic.
    #[test]
    fn mutated_manifest_never_panics(
        edits in prop::collection::vec((0..400usize, any::<u8>()), 1..6),
        cut in 0..400usize,
    ) {
        let mut json = MANIFEST.as_bytes().to_vec();
        for (at, v) in edits {
            if let Some(b) = json.get_mut(at) {
                *b = v;
            }
        }
        json.truncate(cut.max(1));
        let _ = Manifest::parse(&json);
    }

    /// Manifest round trip over random field values.
    #[test]
    fn manifest_round_trip(
        arch_id in any::<u32>(),
        len in any::<u32>(),
        crc in any::<u32>(),
        beta in (-1.0f32..0.0, 0.0f32..1.0),
        samples in any::<u64>(),
        trained in any::<bool>(),
        evaluated in any::<bool>(),
        quantised in any::<bool>(),
        with_camera in any::<bool>(),
        focal in 1.0f32..500.0,
        scale in 1e-4f32..1.0,
        zp in -128i32..=127,
        run in "[ -~&&[^\"\\\\]]{0,40}",
        distortion in prop::sample::select(vec![Distortion::Neutral, Distortion::Wang, Distortion::Cvar]),
    ) {
        let m = Manifest {
            format: 1,
            arch: SPEC.name(),
            arch_id,
            blob: ramm_core::weights::BlobInfo { len, crc32: crc },
            dtype: ramm_core::weights::DType::F32,
            risk: RiskInfo { distortion, beta_min: beta.0, beta_max: beta.1 },
            normaliser: NormaliserInfo { eps: NORM_EPS, samples },
            provenance: Provenance {
                trained,
                source: "proptest",
                run: &run,
                commit: "abc",
                config: "",
                reward_env_steps: evaluated.then_some(4_915_200),
            },
            evaluation: evaluated.then_some(Evaluation {
                summary: "weights/eval/x.json",
                episodes: 800,
                betas: [-1.0, -0.5, 0.0, 0.5, 1.0],
                success: [beta.1, 0.5, 0.25, 1.0, 0.0],
                collision: [0.0, 0.125, beta.1, 0.5, 1.0],
            }),
            quantisation: quantised.then_some(ramm_core::weights::Quantisation {
                source: "weights/blobs/x.rmw",
                calibration: "64 episodes, seed 7",
                frames: samples,
                scale: core::array::from_fn(|i| scale * (i + 1) as f32),
                zero_point: core::array::from_fn(|i| zp.wrapping_add(i as i32).clamp(-128, 127)),
            }),
            camera: with_camera.then_some(ramm_core::weights::CameraInfo {
                model: "xtion",
                fx: focal,
                fy: focal * 0.9,
                cx: 43.5,
                cy: -scale,
            }),
        };
        let mut out = [0u8; 2048];
        let n = m.write(&mut out).unwrap();
        prop_assert_eq!(Manifest::parse(&out[..n]).unwrap(), m);
    }
}

const MANIFEST: &str = r#"{"format":1,"arch":"nav-teacher-cpu","arch_id":1,"blob":{"len":2,"crc32":3},"dtype":"f32","risk":{"distortion":"wang","beta_min":-1.0,"beta_max":1.0},"normaliser":{"eps":0.01,"samples":4},"provenance":{"trained":false,"source":"s","run":"r","commit":"c","config":"k"}}"#;

/// A manifest written for the blob it describes passes `check`; an unknown field, a checksum
/// mismatch and garbage are refused.
#[test]
fn manifest_against_a_real_blob() {
    let (buf, _) = build(7, SPEC.fingerprint());
    let blob = Blob::parse(buf.bytes()).unwrap();
    let m = Manifest::new(
        &SPEC,
        &blob,
        RiskInfo { distortion: Distortion::Wang, beta_min: -1.0, beta_max: 1.0 },
        NormaliserInfo { eps: NORM_EPS, samples: 1 },
        Provenance {
            trained: false,
            source: "test",
            run: "r",
            commit: "c",
            config: "k",
            reward_env_steps: None,
        },
    )
    .unwrap();
    let mut out = [0u8; 1024];
    let n = m.write(&mut out).unwrap();
    let text = std::str::from_utf8(&out[..n]).unwrap();
    Manifest::parse(text.as_bytes()).unwrap().check(&blob, &SPEC).unwrap();

    let unknown = text.replacen("\"dtype\"", "\"quant\":null,\"dtype\"", 1);
    assert!(matches!(
        Manifest::parse(unknown.as_bytes()),
        Err(WeightsError::Manifest(ManifestError::Json(_)))
    ));

    let crc = format!("\"crc32\":{}", blob.crc32());
    let bad_crc = text.replacen(&crc, &format!("\"crc32\":{}", blob.crc32().wrapping_add(1)), 1);
    assert_ne!(bad_crc, text);
    assert!(matches!(
        Manifest::parse(bad_crc.as_bytes()).unwrap().check(&blob, &SPEC),
        Err(WeightsError::Manifest(ManifestError::BlobCrc { .. }))
    ));

    for garbage in ["", "{", "{\"format\":1", "[]", "\"x\"", "{\"format\":1e999}", "\u{0}\u{1}"] {
        assert!(Manifest::parse(garbage.as_bytes()).is_err(), "{garbage:?}");
    }
}
