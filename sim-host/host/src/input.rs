//! Reading the files a command is given, with a size cap per kind and regular files only.
//!
//! `std::fs::read` on a FIFO waits for a writer that may never come, on `/dev/zero` or
//! `/dev/urandom` it fills memory until the process is killed, and a mistyped path to a
//! multi-gigabyte file does the same more slowly. Every input file of `ramm` is read through
//! [`read`] or [`read_to_string`] instead: the opened file must be a regular file no larger
//! than its kind's [`Kind::limit`], or the command stops with an error naming the path, what
//! it was read as and why.

use anyhow::{Context, bail};
use ramm_core::weights::{Manifest, ManifestError, WeightsError};
use std::io::Read;
use std::path::Path;

/// Times [`read_policy`] reads a pair while its manifest does not describe its blob.
const PAIR_READS: u32 = 10;

/// A weights blob and its manifest (`<blob>.json` beside it), read as one pair: the manifest
/// opened first, then the blob — the reverse of the order [`crate::atomic::write_pair`] renames
/// them — and only then both read, from the opened files, so that a writer replacing the pair
/// while they are read changes nothing. While the manifest's length and checksum do not match
/// the blob's (the two opens fell between a writer's two renames), both are opened and read
/// again, up to ten times 10 ms apart. A pair that still does not match (a writer replacing the
/// policy without pause, or a mismatched pair on disk) or does not parse is returned as read,
/// for the caller's [`Manifest::check`] to refuse with the exact reason: a mismatched pair is
/// never used.
///
/// # Errors
/// Either file cannot be read (see [`read`]).
pub fn read_policy(blob: &Path) -> anyhow::Result<(crate::blob_file::AlignedBlob, Vec<u8>)> {
    // The blob's path checked first, so that a wrong one is named as the weights it was given as
    // (not as the missing manifest beside it).
    let what = || format!("{} {}", Kind::Weights.name(), blob.display());
    check(blob, Kind::Weights, std::fs::metadata(blob).with_context(what)?)?;
    let mpath = blob.with_extension("json");
    let mut reads = 0;
    loop {
        let manifest = Opened::open(&mpath, Kind::Manifest)?;
        let bytes = Opened::open(blob, Kind::Weights)?;
        let manifest = manifest.read()?;
        let bytes = crate::blob_file::AlignedBlob::new(&bytes.read()?);
        reads += 1;
        if reads == PAIR_READS || pair_matches(&manifest, bytes.bytes()) != Some(false) {
            return Ok((bytes, manifest));
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

/// Whether the manifest names the blob's length and checksum; `None` when either does not
/// parse (nothing a second read would mend).
fn pair_matches(manifest: &[u8], blob: &[u8]) -> Option<bool> {
    let m = Manifest::parse(manifest).ok()?;
    let b = ramm_core::weights::Blob::parse(blob).ok()?;
    Some(m.check_blob(&b).is_ok())
}

/// What a file is read as, which decides its size cap.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A TOML configuration (run, task or evaluation config).
    Config,
    /// A policy manifest (JSON).
    Manifest,
    /// A weights blob.
    Weights,
    /// A training checkpoint.
    Checkpoint,
    /// A run's log, or an evaluation's recorded episodes or summary.
    Log,
}

impl Kind {
    /// The largest file accepted, in bytes: two to three orders of magnitude above what the
    /// project writes (configs ~3 KB, manifests < 1 KB, `cpu` blobs ~0.7 MB and checkpoints
    /// ~5 MB; the `paper` profile's are ~20× larger), so that only a wrong file hits it.
    pub const fn limit(self) -> u64 {
        match self {
            Kind::Config | Kind::Manifest => 1 << 20,
            Kind::Weights => 256 << 20,
            Kind::Checkpoint | Kind::Log => 1 << 30,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Kind::Config => "config",
            Kind::Manifest => "manifest",
            Kind::Weights => "weights blob",
            Kind::Checkpoint => "checkpoint",
            Kind::Log => "log",
        }
    }
}

/// The bytes of `path`, read as a `kind`.
///
/// # Errors
/// The file cannot be opened or read, is not a regular file (a directory, FIFO, socket or
/// device), or is larger than [`Kind::limit`] (checked on the opened file before reading and
/// again while reading, in case it grows).
pub fn read(path: &Path, kind: Kind) -> anyhow::Result<Vec<u8>> {
    Opened::open(path, kind)?.read()
}

/// A file opened for [`read`], checked to be a regular file within its kind's cap.
struct Opened<'a> {
    path: &'a Path,
    kind: Kind,
    file: std::fs::File,
    len: u64,
}

impl<'a> Opened<'a> {
    fn open(path: &'a Path, kind: Kind) -> anyhow::Result<Self> {
        let what = || format!("{} {}", kind.name(), path.display());
        // Checked before opening (opening a FIFO waits for a writer) and again on the opened
        // file (the path may have been replaced in between).
        check(path, kind, std::fs::metadata(path).with_context(what)?)?;
        let file = std::fs::File::open(path).with_context(what)?;
        let len = check(path, kind, file.metadata().with_context(what)?)?;
        Ok(Self { path, kind, file, len })
    }

    fn read(self) -> anyhow::Result<Vec<u8>> {
        let Self { path, kind, file, len } = self;
        let what = || format!("{} {}", kind.name(), path.display());
        let limit = kind.limit();
        let mut bytes = Vec::with_capacity(len as usize);
        file.take(limit + 1).read_to_end(&mut bytes).with_context(what)?;
        if bytes.len() as u64 > limit {
            bail!("{}: grew past the {limit}-byte limit of a {} while read", what(), kind.name());
        }
        Ok(bytes)
    }
}

/// The length of `path` from its metadata `meta`, if it is a regular file within `kind`'s cap.
fn check(path: &Path, kind: Kind, meta: std::fs::Metadata) -> anyhow::Result<u64> {
    let what = || format!("{} {}", kind.name(), path.display());
    if !meta.is_file() {
        bail!("{}: not a regular file", what());
    }
    let limit = kind.limit();
    if meta.len() > limit {
        bail!("{}: {} bytes, over the {limit}-byte limit of a {}", what(), meta.len(), kind.name());
    }
    Ok(meta.len())
}

/// [`read`] as UTF-8 text.
///
/// # Errors
/// Those of [`read`], and text that is not UTF-8.
pub fn read_to_string(path: &Path, kind: Kind) -> anyhow::Result<String> {
    let bytes = read(path, kind)?;
    String::from_utf8(bytes)
        .with_context(|| format!("{} {}: not UTF-8", kind.name(), path.display()))
}

/// [`Manifest::parse`] with the failing field named. serde-json-core's errors say only what
/// kind of mismatch it found ("unknown field, missing field or unknown enum name"); on such an
/// error the same bytes are parsed again by serde_json into the same type, whose message names
/// the field, the variant or the type and the line and column.
///
/// # Errors
/// The core's error, followed by serde_json's reading of it when that has one.
pub fn parse_manifest(bytes: &[u8]) -> anyhow::Result<Manifest<'_>> {
    Manifest::parse(bytes).map_err(|e| {
        let detail = match e {
            WeightsError::Manifest(ManifestError::Json(_)) => {
                serde_json::from_slice::<Manifest<'_>>(bytes).err()
            }
            _ => None,
        };
        match detail {
            Some(d) => anyhow::anyhow!("{e}: {d}"),
            None => anyhow::anyhow!("{e}"),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tempdir(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("ramm-input-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// A writer replaces a policy over and over with one of two pairs (a few milliseconds
    /// apart, as exports that follow each other) while a reader loads it: every pair the reader
    /// gets is one the writer wrote (the manifest describes the blob), although the reader
    /// often lands between the writer's two renames.
    #[test]
    fn a_policy_read_while_it_is_being_replaced_is_always_a_matching_pair() {
        let dir = tempdir("pair");
        let (bp, jp) = (dir.join("p.rmw"), dir.join("p.json"));
        let pairs = [
            (ramm_weights::NAV_STUDENT_CPU, ramm_weights::NAV_STUDENT_CPU_MANIFEST),
            (ramm_weights::NAV_STUDENT_CPU_INT8, ramm_weights::NAV_STUDENT_CPU_INT8_MANIFEST),
        ];
        crate::atomic::write_pair(&bp, pairs[0].0, &jp, pairs[0].1).unwrap();
        let done = std::sync::atomic::AtomicBool::new(false);
        std::thread::scope(|s| {
            s.spawn(|| {
                for k in 0..400 {
                    let (b, m) = pairs[(k + 1) % 2];
                    crate::atomic::write_pair(&bp, b, &jp, m).unwrap();
                    std::thread::sleep(std::time::Duration::from_millis(3));
                    if done.load(std::sync::atomic::Ordering::Relaxed) {
                        break;
                    }
                }
                done.store(true, std::sync::atomic::Ordering::Relaxed);
            });
            let mut reads = 0;
            while !done.load(std::sync::atomic::Ordering::Relaxed) && reads < 200 {
                let (blob, manifest) = read_policy(&bp).unwrap();
                assert_eq!(
                    pair_matches(&manifest, blob.bytes()),
                    Some(true),
                    "read {reads}: the manifest does not describe the blob"
                );
                reads += 1;
            }
            done.store(true, std::sync::atomic::Ordering::Relaxed);
            assert!(reads > 10, "only {reads} reads while the writer ran");
        });
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn regular_files_within_the_cap_are_read() {
        let dir = tempdir("ok");
        let p = dir.join("a.toml");
        std::fs::write(&p, "x = 1\n").unwrap();
        assert_eq!(read_to_string(&p, Kind::Config).unwrap(), "x = 1\n");
    }

    #[test]
    fn directories_devices_and_oversized_files_are_refused_with_the_reason() {
        let dir = tempdir("refused");
        let e = read(&dir, Kind::Weights).unwrap_err().to_string();
        assert!(e.contains("not a regular file"), "{e}");
        let e = read(Path::new("/dev/zero"), Kind::Weights).unwrap_err().to_string();
        assert!(e.contains("not a regular file"), "{e}");
        let p = dir.join("big.toml");
        let f = std::fs::File::create(&p).unwrap();
        f.set_len(Kind::Config.limit() + 1).unwrap();
        let e = read(&p, Kind::Config).unwrap_err().to_string();
        assert!(e.contains("over the 1048576-byte limit of a config"), "{e}");
        let e = read(&dir.join("missing"), Kind::Manifest).unwrap_err();
        assert!(format!("{e:#}").contains("manifest"), "{e:#}");
    }

    #[test]
    fn manifest_schema_errors_name_the_field() {
        let good = ramm_weights::NAV_STUDENT_CPU_MANIFEST;
        assert!(parse_manifest(good).is_ok());
        let text = std::str::from_utf8(good).unwrap();
        let cases = [
            (text.replacen("{", "{\"colour\":1,", 1), "unknown field `colour`"),
            (text.replacen("\"format\"", "\"formatt\"", 1), "formatt"),
        ];
        for (bad, says) in cases {
            let e = parse_manifest(bad.as_bytes()).unwrap_err().to_string();
            assert!(e.contains("does not match the schema") && e.contains(says), "{e}");
            assert!(e.contains("line 1 column"), "{e}");
        }
    }

    #[cfg(unix)]
    #[test]
    fn a_fifo_is_refused_without_waiting_for_a_writer() {
        let dir = tempdir("fifo");
        let p = dir.join("fifo");
        let status = std::process::Command::new("mkfifo").arg(&p).status().unwrap();
        assert!(status.success());
        // Opening a FIFO for reading would block until a writer comes: the refusal must come
        // first (a hang here fails the test by its timeout).
        let e = read(&p, Kind::Config).unwrap_err().to_string();
        assert!(e.contains("not a regular file"), "{e}");
    }
}
