//! `grainflow inspect` end to end: the binary on real files, clean, truncated and foreign.

mod common;

use common::grainflow;

use std::path::{Path, PathBuf};

use grainflow_format::{RecordingWriter, StepView, WriterOptions, proto};

fn write_recording(dir: &Path, steps: u64) -> PathBuf {
    let n = 10usize;
    let header = proto::RunHeader {
        schema_major: 1,
        software: grainflow_format::software_version(),
        scene_toml: "[grains]\ncount = 10\n".into(),
        scene: Some(proto::ResolvedScene {
            grain_count: n as u32,
            diameter: vec![1.0; n],
            mass: vec![0.785; n],
            box_x: 4.0,
            box_y: 4.0,
            packing_fraction: 0.49,
            restitution: 0.9,
            shear_rate: 2.0,
            dt: 0.01,
            total_steps: 100,
            warmup_steps: 10,
            size_distribution: "monodisperse".into(),
            ..Default::default()
        }),
        ..Default::default()
    };
    let path = dir.join("run.mcap");
    let opts = WriterOptions {
        flush_every_steps: 10,
        ..WriterOptions::default()
    };
    let mut w = RecordingWriter::create(&path, &header, opts).unwrap();
    let zeros = vec![0.0; n];
    for k in 0..steps {
        let view = StepView {
            step: k,
            time: k as f64 * 0.01,
            grains: grainflow_format::GrainsView {
                x: &zeros,
                y: &zeros,
                vx: &zeros,
                vy: &zeros,
            },
            ..StepView::default()
        };
        w.write_step(&view).unwrap();
    }
    w.finish().unwrap();
    path
}

#[test]
fn inspect_reports_a_clean_recording_as_json() {
    let dir = tempfile::tempdir().unwrap();
    let path = write_recording(dir.path(), 101);
    let out = grainflow(&["inspect", "--json", path.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["closed_cleanly"], true);
    assert_eq!(v["step_count"], 101);
    assert_eq!(v["complete"], true);
    assert_eq!(v["step_span"], serde_json::json!([0, 100]));
    // strain = γ̇ · n · Δt = 2 · 100 · 0.01
    assert_eq!(v["strain_span"][1], 2.0);
    assert_eq!(v["scene"]["grain_count"], 10);
    assert_eq!(v["attachments"], serde_json::json!(["scene.toml"]));
    // Summary and first chunk both declare the channels: each topic is listed once.
    let topics: Vec<&str> = v["topics"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["topic"].as_str().unwrap())
        .collect();
    assert_eq!(topics, ["/grainflow/run", "/grainflow/step"]);
}

#[test]
fn inspect_flags_a_truncated_recording() {
    let dir = tempfile::tempdir().unwrap();
    let path = write_recording(dir.path(), 101);
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.path().join("cut.mcap");
    // Inside the chunks (the summary at the end repeats the schemas and indexes, so the middle
    // of the file can already lie past the last chunk).
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 5]).unwrap();
    let out = grainflow(&["inspect", cut.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("TRUNCATED"), "{text}");
    assert!(text.contains("incomplete"), "{text}");
}

#[test]
fn inspect_names_the_file_and_problem_on_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"definitely not mcap").unwrap();
    let out = grainflow(&["inspect", junk.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("junk.mcap") && err.contains("not an MCAP file"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}
