//! Files are written whole or not at all: to a temporary file beside the target, then renamed.
//! A set of files ([`write_all_or_nothing`]) is written as a set: every file to its temporary
//! first, and only when all have been written are they renamed over their targets.

use std::io::Write;
use std::path::{Path, PathBuf};

/// A temporary file beside its target, removed when dropped unless [`Staged::commit`]ted (so an
/// error, a panic or an interrupt leaves no temporary file behind).
#[derive(Debug)]
pub struct Staged {
    tmp: PathBuf,
    target: PathBuf,
    done: bool,
}

impl Staged {
    /// Write `bytes` to a temporary file in `path`'s directory and sync it.
    pub fn write(path: &Path, bytes: &[u8]) -> std::io::Result<Staged> {
        let (staged, mut f) = Staged::create(path)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        Ok(staged)
    }

    /// A new, empty temporary file in `path`'s directory, for the caller to write (and sync)
    /// before [`Staged::commit`]; dropped uncommitted, it is removed.
    pub fn create(path: &Path) -> std::io::Result<(Staged, std::fs::File)> {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "out".into());
        static COUNTER: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let staged = Staged {
            tmp: dir.join(format!(".{name}.tmp{}-{n}", std::process::id())),
            target: path.to_path_buf(),
            done: false,
        };
        let f = std::fs::File::create(&staged.tmp)?;
        Ok((staged, f))
    }

    /// The file this one will replace.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Rename the temporary file over the target.
    pub fn commit(mut self) -> std::io::Result<()> {
        std::fs::rename(&self.tmp, &self.target)?;
        self.done = true;
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.done {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Write `bytes` to `path` atomically (a temporary file in the same directory, synced, then
/// renamed over the target). On failure the target is untouched and the temporary file removed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    Staged::write(path, bytes)?.commit()
}

/// Write a set of files as a set: each to a temporary file first; if any fails, every
/// temporary file is removed and no target is touched. Then they are renamed, each over its
/// target. `on_error` names the file of a failure. Before the renames `interrupted` is asked
/// once more, so that a run interrupted while writing leaves the folder as it was.
pub fn write_all_or_nothing<E>(
    files: &[(PathBuf, Vec<u8>)],
    on_error: impl Fn(&Path, std::io::Error) -> E,
    interrupted: impl Fn() -> Option<E>,
) -> Result<(), E> {
    commit_all_or_nothing(Vec::new(), files, on_error, interrupted)
}

/// [`write_all_or_nothing`] of `files` together with files already `staged` (written by the
/// caller, e.g. streamed): all are renamed over their targets, or none.
pub fn commit_all_or_nothing<E>(
    staged: Vec<Staged>,
    files: &[(PathBuf, Vec<u8>)],
    on_error: impl Fn(&Path, std::io::Error) -> E,
    interrupted: impl Fn() -> Option<E>,
) -> Result<(), E> {
    // A target that is a directory would fail its rename after others have been renamed.
    let targets = staged
        .iter()
        .map(|s| s.target.as_path())
        .chain(files.iter().map(|(p, _)| p.as_path()));
    for path in targets {
        if path.is_dir() {
            let e = std::io::Error::new(
                std::io::ErrorKind::IsADirectory,
                "is a directory, not a file",
            );
            return Err(on_error(path, e));
        }
    }
    let mut staged = staged;
    staged.reserve(files.len());
    for (path, bytes) in files {
        staged.push(Staged::write(path, bytes).map_err(|e| on_error(path, e))?);
    }
    if let Some(e) = interrupted() {
        return Err(e);
    }
    for s in staged {
        let target = s.target.clone();
        s.commit().map_err(|e| on_error(&target, e))?;
    }
    Ok(())
}
