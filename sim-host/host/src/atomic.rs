//! Writing a file so that a reader sees the old contents or the new, never a part: the bytes go
//! to a temporary file in the same directory, are flushed to the disk, and the temporary file is
//! renamed over the target (a rename within a directory is atomic on POSIX file systems); the
//! directory is then flushed so that the rename itself survives a power cut. A failure at any
//! point leaves the old file as it was and removes the temporary one.

use anyhow::{Context, Result};
use std::io::Write;
use std::path::Path;

/// Replaces `path` with `bytes` atomically (module docs).
///
/// # Errors
/// I/O, naming the file; the old contents of `path` are then intact.
pub fn write(path: impl AsRef<Path>, bytes: impl AsRef<[u8]>) -> Result<()> {
    let (path, bytes) = (path.as_ref(), bytes.as_ref());
    let name = path.file_name().with_context(|| format!("{}: not a file path", path.display()))?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".tmp-{}", std::process::id()));
    let tmp = dir.join(tmp_name);
    let result = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)?;
        // Flush the directory entry (best effort: not every platform opens directories).
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.with_context(|| format!("writing {}", path.display()))
}

/// Writes a weights blob and its manifest so that a reader never takes a mismatched pair:
/// each atomically ([`write()`]), the blob first. A reader that reads the manifest first and the
/// blob second ([`crate::input::read_policy`]) then sees the old pair, the new pair, or — while
/// the two renames are in flight — the old manifest beside the new blob, which the manifest's
/// checksum tells apart and the reader reads again; never the new manifest beside the old blob.
///
/// # Errors
/// As [`write()`]; a failed blob write leaves both old files in place.
pub fn write_pair(
    blob: impl AsRef<Path>,
    blob_bytes: impl AsRef<[u8]>,
    manifest: impl AsRef<Path>,
    manifest_bytes: impl AsRef<[u8]>,
) -> Result<()> {
    write(blob, blob_bytes)?;
    write(manifest, manifest_bytes)
}

/// `Ok` unless one of `paths` exists and `force` is off: a command that writes outputs calls
/// this before any work, so it never replaces a file (trained weights, a recorded evaluation)
/// that its user did not mean to replace.
///
/// # Errors
/// The first path that exists, with the flag that allows replacing it.
pub fn refuse_existing<P: AsRef<Path>>(paths: &[P], force: bool) -> Result<()> {
    if force {
        return Ok(());
    }
    match paths.iter().map(AsRef::as_ref).find(|p| p.exists()) {
        Some(p) => anyhow::bail!("{} exists; pass --force to replace it", p.display()),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_the_file_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("ramm-atomic-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.txt");
        write(&p, b"old").unwrap();
        write(&p, b"new").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"new");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "no temporary left");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_failed_write_keeps_the_old_file() {
        let dir = std::env::temp_dir().join(format!("ramm-atomic-fail-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.txt");
        write(&p, b"good").unwrap();
        // A directory where the target is: the rename fails, the temporary goes.
        let blocked = dir.join("sub");
        std::fs::create_dir_all(blocked.join("x")).unwrap();
        assert!(write(&blocked, b"bad").is_err());
        assert_eq!(std::fs::read(&p).unwrap(), b"good");
        let left: Vec<_> =
            std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(left.len(), 2, "{left:?}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
