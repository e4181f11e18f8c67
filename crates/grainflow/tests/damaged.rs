//! A recording with one damaged byte: `inspect --verify` names the damaged chunk and its steps
//! (exit code non-zero); `analyze`, `export` and `replay`-style readers refuse the file unless
//! told `--skip-damaged`, and then say which steps they lost; `simulate --resume
//! --skip-damaged` continues from the last step before the damage, which regenerates the
//! undamaged recording byte for byte (resume is bitwise identical to an uninterrupted run).

mod common;

use common::{grainflow, small_scene};

#[test]
fn a_damaged_chunk_is_found_named_skipped_on_request_and_salvaged_by_resume() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("s.toml");
    std::fs::write(
        &scene,
        small_scene(0.1, "[record]\nflush_every_steps = 10\n"),
    )
    .unwrap();
    let good = dir.path().join("good.mcap");
    let s = grainflow(&[
        "simulate",
        scene.to_str().unwrap(),
        "--out",
        good.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(s.status.success(), "{s:?}");
    let v = grainflow(&["inspect", good.to_str().unwrap(), "--verify"]);
    assert!(v.status.success(), "{v:?}");
    assert!(String::from_utf8_lossy(&v.stdout).contains("0 damaged; data-section CRC matches"));

    let original = std::fs::read(&good).unwrap();
    let mut bytes = original.clone();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x01;
    let bad = dir.path().join("bad.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    let bad_s = bad.to_str().unwrap();

    // Plain inspect reads no chunk; --verify finds the damage.
    let i = grainflow(&["inspect", bad_s]);
    assert!(i.status.success(), "{i:?}");
    let v = grainflow(&["inspect", bad_s, "--verify"]);
    assert!(!v.status.success(), "{v:?}");
    let out = String::from_utf8_lossy(&v.stdout);
    assert!(
        out.contains("1 damaged") && out.contains("MISMATCH"),
        "{out}"
    );
    let damaged_line = out
        .lines()
        .find(|l| l.trim_start().starts_with("damaged") && l.contains("chunk at byte"))
        .unwrap();
    assert!(damaged_line.contains("steps "), "{damaged_line}");
    let err = String::from_utf8_lossy(&v.stderr);
    assert!(err.contains("--skip-damaged"), "{err}");
    let j = grainflow(&["inspect", bad_s, "--verify", "--json"]);
    let doc: serde_json::Value = serde_json::from_slice(&j.stdout).unwrap();
    assert_eq!(doc["verify"]["ok"], false);
    let first = doc["verify"]["damaged"][0]["first_step"].as_u64().unwrap();
    let last = doc["verify"]["damaged"][0]["last_step"].as_u64().unwrap();

    // analyze: refused without the flag, a warning naming the lost steps with it.
    let out_dir = dir.path().join("a");
    let a = grainflow(&[
        "analyze",
        bad_s,
        "--out",
        out_dir.to_str().unwrap(),
        "--include-warmup",
    ]);
    assert!(!a.status.success(), "{a:?}");
    let a = grainflow(&[
        "analyze",
        bad_s,
        "--out",
        out_dir.to_str().unwrap(),
        "--include-warmup",
        "--skip-damaged",
    ]);
    assert!(a.status.success(), "{a:?}");
    let summary = std::fs::read_to_string(out_dir.join("summary.csv")).unwrap();
    assert!(
        summary.contains(&format!("steps {first}..={last} lost")),
        "{summary}"
    );
    let e = grainflow(&[
        "export",
        bad_s,
        "--parquet",
        dir.path().join("pq").to_str().unwrap(),
        "--include-warmup",
        "--skip-damaged",
    ]);
    assert!(e.status.success(), "{e:?}");
    assert!(String::from_utf8_lossy(&e.stderr).contains("lost"), "{e:?}");

    // Salvage: resume from the step before the damaged chunk; the continuation is the
    // uninterrupted run, so the file comes back byte for byte.
    let r = grainflow(&["simulate", "--resume", bad_s, "--quiet"]);
    assert!(!r.status.success(), "{r:?}");
    let r = grainflow(&["simulate", "--resume", bad_s, "--skip-damaged", "--quiet"]);
    assert!(r.status.success(), "{r:?}");
    let out = String::from_utf8_lossy(&r.stdout);
    assert!(
        out.contains(&format!("resumed from step {}", first - 1)),
        "{out}"
    );
    assert_eq!(std::fs::read(&bad).unwrap(), original);
}
