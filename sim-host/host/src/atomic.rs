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
    let mut staged = stage(path.as_ref(), bytes.as_ref())?;
    staged.rename()?;
    staged.sync_dir();
    Ok(())
}

/// Writes a weights blob and its manifest so that a reader never takes a mismatched pair: both
/// are staged (written and flushed) first, then renamed into place back to back, the blob
/// first. A reader that opens the manifest first and the blob second
/// ([`crate::input::read_policy`]) then sees the old pair, the new pair, or — when its opens
/// straddle the two renames, a window of two system calls — the old manifest beside the new
/// blob, which the manifest's checksum tells apart and the reader reads again; never the new
/// manifest beside the old blob.
///
/// # Errors
/// As [`write()`]; a failure before the blob's rename leaves both old files in place.
pub fn write_pair(
    blob: impl AsRef<Path>,
    blob_bytes: impl AsRef<[u8]>,
    manifest: impl AsRef<Path>,
    manifest_bytes: impl AsRef<[u8]>,
) -> Result<()> {
    let mut blob = stage(blob.as_ref(), blob_bytes.as_ref())?;
    let mut manifest = stage(manifest.as_ref(), manifest_bytes.as_ref())?;
    blob.rename()?;
    manifest.rename()?;
    manifest.sync_dir();
    Ok(())
}

/// A file's new contents, written and flushed under a temporary name beside it; dropped
/// uncommitted, the temporary file goes.
struct Staged<'a> {
    path: &'a Path,
    dir: &'a Path,
    tmp: std::path::PathBuf,
    done: bool,
    /// The file being replaced, held open until the staged file is dropped: the file system
    /// then frees its blocks on that close instead of inside the rename, which keeps the rename
    /// — and so the gap between a pair's two renames — to a few microseconds (replacing a
    /// 0.7 MB blob takes ~0.3–0.9 ms on ext4 otherwise).
    _old: Option<std::fs::File>,
}

/// Writes `bytes` to a temporary file beside `path` and flushes it.
fn stage<'a>(path: &'a Path, bytes: &[u8]) -> Result<Staged<'a>> {
    let name = path.file_name().with_context(|| format!("{}: not a file path", path.display()))?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".tmp-{}", std::process::id()));
    let staged = Staged {
        path,
        dir,
        tmp: dir.join(tmp_name),
        done: false,
        _old: std::fs::File::open(path).ok(),
    };
    (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&staged.tmp)?;
        f.write_all(bytes)?;
        f.sync_all()
    })()
    .with_context(|| format!("writing {}", path.display()))?;
    Ok(staged)
}

impl Staged<'_> {
    /// Renames the temporary file over the target.
    fn rename(&mut self) -> Result<()> {
        std::fs::rename(&self.tmp, self.path)
            .with_context(|| format!("writing {}", self.path.display()))?;
        self.done = true;
        Ok(())
    }

    /// Flushes the directory entry, so that the rename survives a power cut (best effort: not
    /// every platform opens directories).
    fn sync_dir(&self) {
        if let Ok(d) = std::fs::File::open(self.dir) {
            let _ = d.sync_all();
        }
    }
}

impl Drop for Staged<'_> {
    fn drop(&mut self) {
        if !self.done {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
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
