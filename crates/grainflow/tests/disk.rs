//! Disk space: a run whose estimated recording does not fit is refused before it starts, and a
//! run that fills the disk anyway (`--force`) fails without destroying the recording it was
//! to replace or leaving a file that looks valid. Needs a tiny file system: a 1 MiB tmpfs,
//! mounted when the test runs as root (skipped with a message otherwise).

mod common;

use common::{entries, grainflow};

use std::path::PathBuf;
use std::process::Command;

/// A mounted tmpfs, unmounted on drop.
struct Tmpfs {
    dir: PathBuf,
    _parent: tempfile::TempDir,
}

impl Tmpfs {
    /// Mounts a tmpfs of `size` (mount's syntax) or says why it cannot.
    fn mount(size: &str) -> Result<Tmpfs, String> {
        let uid = Command::new("id")
            .arg("-u")
            .output()
            .map_err(|e| format!("cannot run id: {e}"))?;
        if String::from_utf8_lossy(&uid.stdout).trim() != "0" {
            return Err("not running as root".into());
        }
        let parent = tempfile::tempdir().map_err(|e| e.to_string())?;
        let dir = parent.path().join("tiny");
        std::fs::create_dir(&dir).map_err(|e| e.to_string())?;
        let out = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(&dir)
            .output()
            .map_err(|e| format!("cannot run mount: {e}"))?;
        if !out.status.success() {
            return Err(format!(
                "mount failed: {}",
                String::from_utf8_lossy(&out.stderr).trim()
            ));
        }
        Ok(Tmpfs {
            dir,
            _parent: parent,
        })
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.dir).status();
    }
}

#[test]
fn a_recording_that_cannot_fit_is_refused_up_front_and_a_full_disk_keeps_the_old_file() {
    let fs = match Tmpfs::mount("1m") {
        Ok(fs) => fs,
        Err(why) => {
            eprintln!("skipped: needs a 1 MiB tmpfs ({why})");
            return;
        }
    };
    // The default scene: 3001 steps of 500 grains, ~17 MB compact (~60 MB full).
    let rec = fs.dir.join("big.mcap");
    let out = grainflow(&["simulate", "--out", rec.to_str().unwrap(), "--quiet"]);
    assert!(!out.status.success(), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("big.mcap") && err.contains("would not fit") && err.contains("--force"),
        "{err}"
    );
    assert!(entries(&fs.dir).is_empty(), "{:?}", entries(&fs.dir));

    // --force over an existing recording: the disk fills during the first chunk (2000 grains:
    // a compact chunk of 100 steps is ≈ 2 MB, more than the 1 MiB disk); the old file stays
    // byte-identical and no temporary file is left behind.
    let keep = fs.dir.join("keep.mcap");
    std::fs::write(&keep, b"an earlier recording").unwrap();
    let out = grainflow(&[
        "simulate",
        "--out",
        keep.to_str().unwrap(),
        "--quiet",
        "--overwrite",
        "--force",
        "--set",
        "grains.count=2000",
    ]);
    assert!(!out.status.success(), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("keep.mcap") && err.contains("left unchanged"),
        "{err}"
    );
    assert_eq!(std::fs::read(&keep).unwrap(), b"an earlier recording");
    assert_eq!(entries(&fs.dir), ["keep.mcap"]);
}
