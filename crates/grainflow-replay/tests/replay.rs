//! Replays of hand-built recordings saved to .rrd.

use std::path::{Path, PathBuf};

use grainflow_format::{RecordingWriter, StepView, WriterOptions, proto};
use grainflow_replay::{ReplayOptions, Target, replay};

/// Two clusters that never touch: grains {0, 1, 2} in contact pairwise, {4, 5} in contact,
/// grain 3 alone, over 12 steps.
fn two_cluster_recording(dir: &Path) -> PathBuf {
    let n = 6;
    let header = proto::RunHeader {
        schema_major: 1,
        scene: Some(proto::ResolvedScene {
            grain_count: n as u32,
            diameter: vec![1.0, 1.2, 0.8, 1.0, 1.4, 1.0],
            mass: vec![0.8; n],
            box_x: 10.0,
            box_y: 10.0,
            shear_rate: 1.0,
            dt: 0.01,
            total_steps: 11,
            ..Default::default()
        }),
        ..Default::default()
    };
    let path = dir.join("clusters.mcap");
    let mut w = RecordingWriter::create(&path, &header, WriterOptions::default()).unwrap();
    let x = [1.0, 2.0, 1.5, 5.0, 8.0, 9.2];
    let y = [1.0, 1.0, 1.9, 5.0, 0.3, 0.3];
    let zeros = [0.0; 6];
    let pairs: [(u32, u32); 3] = [(0, 1), (0, 2), (4, 5)];
    for k in 0..12u64 {
        // Step k holds one of the three contacts, so that only a window sees whole clusters.
        let (i, j) = pairs[(k % 3) as usize];
        let view = StepView {
            step: k,
            time: k as f64 * 0.01,
            strain: k as f64 * 0.01,
            grains: grainflow_format::GrainsView {
                x: &x,
                y: &y,
                vx: &zeros,
                vy: &zeros,
            },
            contacts: grainflow_format::ContactsView {
                i: &[i],
                j: &[j],
                nx: &[1.0],
                ny: &[0.0],
                gap: &[0.0],
                impulse: &[1e-3],
                normal_velocity_pre: &[-0.1],
                image_x: &[0],
                image_y: &[0],
            },
            ..StepView::default()
        };
        w.write_step(&view).unwrap();
    }
    w.finish().unwrap();
    path
}

#[test]
fn saves_every_frame_with_an_explicit_stride() {
    let dir = tempfile::tempdir().unwrap();
    let rec = grainflow_format::Recording::open(&two_cluster_recording(dir.path())).unwrap();
    let out = dir.path().join("out.rrd");
    let opts = ReplayOptions {
        stride: Some(4),
        network_window: 3,
        ..ReplayOptions::default()
    };
    let s = replay(&rec, &Target::Save(out.clone()), &opts).unwrap();
    assert_eq!((s.frames, s.stride, s.steps, s.span), (3, 4, 12, (0, 11)));
    assert!(!s.auto_stride);
    assert!(std::fs::metadata(&out).unwrap().len() > 1000);
}

#[test]
fn automatic_stride_bounds_the_frame_count() {
    let dir = tempfile::tempdir().unwrap();
    let rec = grainflow_format::Recording::open(&two_cluster_recording(dir.path())).unwrap();
    let opts = ReplayOptions {
        max_frames: 5,
        ..ReplayOptions::default()
    };
    let s = replay(&rec, &Target::Save(dir.path().join("a.rrd")), &opts).unwrap();
    // 12 steps, at most 5 frames: stride ⌈12/5⌉ = 3, frames at steps 0, 3, 6, 9.
    assert_eq!((s.stride, s.frames), (3, 4));
    assert!(s.auto_stride);
}

#[test]
fn empty_ranges_and_zero_strides_are_named_errors() {
    let dir = tempfile::tempdir().unwrap();
    let rec = grainflow_format::Recording::open(&two_cluster_recording(dir.path())).unwrap();
    let opts = ReplayOptions {
        range: grainflow_format::StepRange::new(50, 60),
        ..ReplayOptions::default()
    };
    let e = replay(&rec, &Target::Save(dir.path().join("e.rrd")), &opts)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("steps 50..60") && e.contains("steps 0..=11"),
        "{e}"
    );
    let opts = ReplayOptions {
        stride: Some(0),
        ..ReplayOptions::default()
    };
    let e = replay(&rec, &Target::Save(dir.path().join("z.rrd")), &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("--stride must be at least 1"), "{e}");
}

/// Writes the two-cluster recording and its replay (every step, network window 3) under
/// target/tmp/replay/ for the Python check `tests/replay/check_rrd.py`, which reads the .rrd
/// with rerun-sdk and checks entity paths, frame count, radii and the cluster colours.
#[test]
fn two_cluster_fixture_for_the_python_rrd_check() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("replay");
    std::fs::create_dir_all(&dir).unwrap();
    let rec = grainflow_format::Recording::open(&two_cluster_recording(&dir)).unwrap();
    let opts = ReplayOptions {
        stride: Some(1),
        network_window: 3,
        ..ReplayOptions::default()
    };
    let s = replay(&rec, &Target::Save(dir.join("clusters.rrd")), &opts).unwrap();
    assert_eq!(s.frames, 12);
}
