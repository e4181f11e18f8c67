//! `simulate --set KEY=VALUE` runs a template scene with fields overridden (what a sweep over
//! (ν, e) needs); the recording stores the scene as run, so `--resume` needs no `--set`; a bad
//! override is a clear error and leaves no file.

mod common;

use common::{grainflow, small_scene};
use grainflow_format::Recording;

#[test]
fn set_overrides_the_scene_and_the_recording_keeps_it() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("template.toml");
    std::fs::write(&scene, small_scene(0.02, "")).unwrap();
    let rec = dir.path().join("e092.mcap");
    let (scene_s, rec_s) = (scene.to_str().unwrap(), rec.to_str().unwrap());
    let o = grainflow(&[
        "simulate",
        scene_s,
        "--out",
        rec_s,
        "--quiet",
        "--set",
        "flow.restitution=0.92",
        "--set",
        "seed=11",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = Recording::open(&rec).unwrap();
    let h = r.header();
    let sc = h.scene.as_ref().unwrap();
    assert_eq!(sc.restitution, 0.92);
    assert_eq!(sc.seed, 11);
    // The stored scene text is the overridden one: it resolves to the same scene.
    let stored = grainflow_sim::Scene::from_toml(&h.scene_toml)
        .unwrap()
        .resolve()
        .unwrap();
    assert_eq!(stored.restitution, 0.92);
    // A bad override: named, non-zero exit, no recording written.
    let bad = dir.path().join("bad.mcap");
    for (set, needle) in [
        ("flow.restitution", "KEY=VALUE"),
        ("flow.restitution=2", "flow.restitution"),
        ("flow.restitutio=0.5", "restitutio"),
    ] {
        let o = grainflow(&[
            "simulate",
            scene_s,
            "--out",
            bad.to_str().unwrap(),
            "--quiet",
            "--set",
            set,
        ]);
        assert!(!o.status.success(), "{set}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{set}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(!bad.exists(), "{set}: a file was left");
    }
}
