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
    /// A run's log or an evaluation's recorded episodes.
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
    let what = || format!("{} {}", kind.name(), path.display());
    let limit = kind.limit();
    let check = |meta: std::fs::Metadata| -> anyhow::Result<u64> {
        if !meta.is_file() {
            bail!("{}: not a regular file", what());
        }
        if meta.len() > limit {
            bail!(
                "{}: {} bytes, over the {limit}-byte limit of a {}",
                what(),
                meta.len(),
                kind.name()
            );
        }
        Ok(meta.len())
    };
    // Checked before opening (opening a FIFO waits for a writer) and again on the opened file
    // (the path may have been replaced in between).
    check(std::fs::metadata(path).with_context(what)?)?;
    let file = std::fs::File::open(path).with_context(what)?;
    let len = check(file.metadata().with_context(what)?)?;
    let mut bytes = Vec::with_capacity(len as usize);
    file.take(limit + 1).read_to_end(&mut bytes).with_context(what)?;
    if bytes.len() as u64 > limit {
        bail!("{}: grew past the {limit}-byte limit of a {} while read", what(), kind.name());
    }
    Ok(bytes)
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
