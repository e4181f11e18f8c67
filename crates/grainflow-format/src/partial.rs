//! How every grainflow output appears on disk: written under a temporary name next to its
//! destination and renamed onto it once complete, so that a reader never finds a half-written
//! file under its final name and a failed command leaves nothing that looks valid.
//!
//! The temporary name of `dir/name.ext` is `dir/.name.partial.ext` ([`partial_path`]): in the
//! same directory (a rename within one file system is atomic on POSIX), hidden, marked
//! `partial`, and keeping the extension for writers that choose the format by it (plotters'
//! PNG backend). A command killed before it publishes leaves only that hidden file; the next
//! run of the same command replaces it.
//!
//! Recordings use the same primitive with one difference ([`crate::RecordingWriter`]): a
//! recording is published after its first complete chunk, then keeps growing under its final
//! name, so that a long run killed half-way is a readable, resumable prefix.

use std::fs::File;
use std::io;
use std::path::{Path, PathBuf};

/// The temporary name of `dest` while it is being written: `.<stem>.partial.<ext>` in the same
/// directory (`.<name>.partial` without an extension).
pub fn partial_path(dest: &Path) -> PathBuf {
    let stem = dest
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name = match dest.extension() {
        Some(ext) => format!(".{stem}.partial.{}", ext.to_string_lossy()),
        None => format!(".{stem}.partial"),
    };
    dest.with_file_name(name)
}

/// A file being written under its temporary name ([`partial_path`]) until
/// [`publish`](Self::publish) renames it onto its destination. Dropped unpublished (an error
/// path), the temporary file is removed and the destination is left as it was.
#[derive(Debug)]
pub struct PartialFile {
    dest: PathBuf,
    tmp: PathBuf,
    published: bool,
    removed: bool,
}

impl PartialFile {
    /// A partial file for `dest` (nothing is created yet: write to [`path`](Self::path), or
    /// open it with [`create`](Self::create)).
    pub fn new(dest: impl Into<PathBuf>) -> PartialFile {
        let dest = dest.into();
        let tmp = partial_path(&dest);
        PartialFile {
            dest,
            tmp,
            published: false,
            removed: false,
        }
    }

    /// Where to write: the temporary name.
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// The final name.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// Whether the file was renamed onto its destination.
    pub fn is_published(&self) -> bool {
        self.published
    }

    /// Creates (or truncates) the temporary file.
    pub fn create(&self) -> io::Result<File> {
        File::create(&self.tmp)
    }

    /// Makes the bytes written so far durable and renames the temporary file onto the
    /// destination (replacing it). The caller must have flushed its own buffers. Publishing
    /// twice is a no-op.
    pub fn publish_now(&mut self) -> io::Result<()> {
        if self.published {
            return Ok(());
        }
        File::open(&self.tmp)?.sync_data()?;
        std::fs::rename(&self.tmp, &self.dest)?;
        self.published = true;
        Ok(())
    }

    /// [`publish_now`](Self::publish_now), consuming the partial file.
    pub fn publish(mut self) -> io::Result<()> {
        self.publish_now()
    }

    /// Removes the temporary file (if it is still unpublished) and leaves the destination as
    /// it was.
    pub fn discard(mut self) {
        self.remove();
    }

    fn remove(&mut self) {
        if !self.published && !self.removed {
            let _ = std::fs::remove_file(&self.tmp);
            self.removed = true;
        }
    }
}

impl Drop for PartialFile {
    fn drop(&mut self) {
        self.remove();
    }
}

/// Writes `dest` atomically with `write`, which receives the open temporary file; on any
/// error the temporary file is removed and `dest` is left as it was. `io_error` turns a file
/// system error into the caller's error, with the file it concerns (the temporary file while
/// creating it, `dest` while publishing).
pub fn write_atomically<E>(
    dest: &Path,
    write: impl FnOnce(&mut File) -> Result<(), E>,
    io_error: impl Fn(&Path, io::Error) -> E,
) -> Result<(), E> {
    let p = PartialFile::new(dest);
    let mut f = p.create().map_err(|e| io_error(p.path(), e))?;
    write(&mut f)?;
    drop(f);
    p.publish().map_err(|e| io_error(dest, e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write as _;

    #[test]
    fn temporary_name_keeps_directory_and_extension() {
        assert_eq!(
            partial_path(Path::new("out/run/fig1.png")),
            PathBuf::from("out/run/.fig1.partial.png")
        );
        assert_eq!(
            partial_path(Path::new("noext")),
            PathBuf::from(".noext.partial")
        );
    }

    #[test]
    fn publish_replaces_and_failure_keeps_the_old_file() {
        let dir = tempfile::tempdir().unwrap();
        let dest = dir.path().join("a.csv");
        std::fs::write(&dest, b"old").unwrap();
        // A failing writer: the old file stays, no temporary file is left.
        let r: Result<(), io::Error> = write_atomically(
            &dest,
            |f| {
                f.write_all(b"half")?;
                Err(io::Error::other("boom"))
            },
            |_, e| e,
        );
        assert!(r.is_err());
        assert_eq!(std::fs::read(&dest).unwrap(), b"old");
        assert!(!partial_path(&dest).exists());
        // While unpublished the destination is untouched; publish replaces it.
        let p = PartialFile::new(&dest);
        p.create().unwrap().write_all(b"new").unwrap();
        assert_eq!(std::fs::read(&dest).unwrap(), b"old");
        p.publish().unwrap();
        assert_eq!(std::fs::read(&dest).unwrap(), b"new");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
