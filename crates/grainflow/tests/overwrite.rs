//! A recording is never replaced silently: `simulate` and `run` refuse an existing output file
//! (clear error naming it, suggesting --resume and --overwrite) and leave it byte-identical;
//! `--overwrite` replaces it.

mod common;

use common::{grainflow, small_scene};

#[test]
fn an_existing_recording_is_refused_and_kept_byte_identical() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("s.toml");
    std::fs::write(&scene, small_scene(0.02, "")).unwrap();
    let rec = dir.path().join("keep.mcap");
    let (scene_s, rec_s) = (scene.to_str().unwrap(), rec.to_str().unwrap());
    let first = grainflow(&["simulate", scene_s, "--out", rec_s, "--quiet"]);
    assert!(first.status.success(), "{first:?}");
    // Something else than a fresh recording of the same scene, so that a rewrite would show.
    let mut before = std::fs::read(&rec).unwrap();
    before.extend_from_slice(b"user data");
    std::fs::write(&rec, &before).unwrap();
    let again = grainflow(&["simulate", scene_s, "--out", rec_s, "--quiet"]);
    assert!(!again.status.success());
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(
        err.contains("keep.mcap") && err.contains("--resume") && err.contains("--overwrite"),
        "{err}"
    );
    assert_eq!(
        std::fs::read(&rec).unwrap(),
        before,
        "the old file was touched"
    );
    // `run` into the same directory: the same refusal.
    let out = dir.path().join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("s.mcap"), b"precious").unwrap();
    let run = grainflow(&["run", scene_s, "--out", out.to_str().unwrap(), "--quiet"]);
    assert!(!run.status.success());
    assert_eq!(std::fs::read(out.join("s.mcap")).unwrap(), b"precious");
    // --overwrite replaces it with a readable recording.
    let forced = grainflow(&[
        "simulate",
        scene_s,
        "--out",
        rec_s,
        "--quiet",
        "--overwrite",
    ]);
    assert!(forced.status.success(), "{forced:?}");
    let inspect = grainflow(&["inspect", rec_s]);
    assert!(inspect.status.success(), "{inspect:?}");
    assert_ne!(std::fs::read(&rec).unwrap(), before);
}

#[test]
fn overwrite_with_a_scene_that_fails_to_start_keeps_the_old_file() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("keep.mcap");
    std::fs::write(&rec, b"an earlier recording").unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        small_scene(0.02, "").replace("packing_fraction = 0.5", "packing_fraction = 0.99"),
    )
    .unwrap();
    let out = grainflow(&[
        "simulate",
        bad.to_str().unwrap(),
        "--out",
        rec.to_str().unwrap(),
        "--quiet",
        "--overwrite",
    ]);
    assert!(!out.status.success(), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("packing_fraction"), "{err}");
    assert_eq!(std::fs::read(&rec).unwrap(), b"an earlier recording");
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
}
