//! Replays of hand-built recordings saved to .rrd.

use std::path::{Path, PathBuf};

use grainflow_format::{Recording, RecordingWriter, StepRange, StepView, WriterOptions, proto};
use grainflow_replay::{ReplayError, ReplayOptions, Target, replay};

/// Two clusters that never touch: grains {0, 1, 2} in contact pairwise, {4, 5} in contact,
/// grain 3 alone, over 12 steps.
fn two_cluster_recording(dir: &Path) -> PathBuf {
    two_cluster_recording_with(dir, WriterOptions::default())
}

fn two_cluster_recording_with(dir: &Path, writer: WriterOptions) -> PathBuf {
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
    let mut w = RecordingWriter::create(&path, &header, writer).unwrap();
    // Contact pairs 0.1–0.2 σ apart at the recorded positions: every impulse is an episode
    // that ends with its step, so the networks are exactly the window's contacts.
    let x = [1.0, 2.2, 1.5, 5.0, 8.0, 9.4];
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
    let rec = Recording::open(&two_cluster_recording(dir.path())).unwrap();
    let out = dir.path().join("out.rrd");
    let opts = ReplayOptions {
        stride: Some(4),
        network_window: 0.03,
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
    let rec = Recording::open(&two_cluster_recording(dir.path())).unwrap();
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
    let rec = Recording::open(&two_cluster_recording(dir.path())).unwrap();
    let opts = ReplayOptions {
        range: StepRange::new(50, 60),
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
    let rec = Recording::open(&two_cluster_recording(&dir)).unwrap();
    let opts = ReplayOptions {
        stride: Some(1),
        network_window: 0.03,
        ..ReplayOptions::default()
    };
    let s = replay(&rec, &Target::Save(dir.join("clusters.rrd")), &opts).unwrap();
    assert_eq!(s.frames, 12);
}

#[test]
fn a_truncated_recording_replays_up_to_the_cut_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    // A chunk every 3 steps, so that a cut keeps whole chunks of 3.
    let writer = WriterOptions {
        flush_every_steps: 3,
        ..WriterOptions::default()
    };
    let path = two_cluster_recording_with(dir.path(), writer);
    let bytes = std::fs::read(&path).unwrap();
    // The longest prefix that loses steps but keeps some (the summary is a large part of
    // such a small file).
    let cut = dir.path().join("cut.mcap");
    let rec = (1..40)
        .rev()
        .find_map(|k| {
            std::fs::write(&cut, &bytes[..bytes.len() * k / 40]).unwrap();
            let rec = Recording::open(&cut).ok()?;
            let (_, last) = rec.step_span()?;
            (last < 11).then_some(rec)
        })
        .expect("a prefix that keeps some steps but not all");
    let (_, last) = rec.step_span().unwrap();
    let opts = ReplayOptions {
        stride: Some(1),
        network_window: 0.03,
        ..ReplayOptions::default()
    };
    let out = dir.path().join("cut.rrd");
    let s = replay(&rec, &Target::Save(out.clone()), &opts).unwrap();
    let why = s.truncated.expect("the summary flags the truncation");
    assert!(why.contains("not closed cleanly"), "{why}");
    assert_eq!(s.span, (0, last));
    assert_eq!((s.frames, s.steps), (last + 1, last + 1));
    assert_eq!(s.series.step, (0..=last as i64).collect::<Vec<_>>());
    assert!(std::fs::metadata(&out).unwrap().len() > 1000);
    // A clean recording is not flagged.
    let clean_dir = dir.path().join("clean");
    std::fs::create_dir(&clean_dir).unwrap();
    let clean = Recording::open(&two_cluster_recording(&clean_dir)).unwrap();
    let s = replay(&clean, &Target::Save(dir.path().join("c.rrd")), &opts).unwrap();
    assert!(s.truncated.is_none());
}

#[test]
fn a_range_reaching_past_the_end_is_clipped_not_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let rec = Recording::open(&two_cluster_recording(dir.path())).unwrap();
    let opts = ReplayOptions {
        range: StepRange::new(5, 100),
        stride: Some(2),
        ..ReplayOptions::default()
    };
    let s = replay(&rec, &Target::Save(dir.path().join("r.rrd")), &opts).unwrap();
    // Steps 5..=11, frames at 5, 7, 9, 11.
    assert_eq!((s.span, s.steps, s.frames), ((5, 11), 7, 4));
    // The empty end of a range is an error naming the range too.
    let opts = ReplayOptions {
        range: StepRange::new(7, 7),
        ..ReplayOptions::default()
    };
    let e = replay(&rec, &Target::Save(dir.path().join("e.rrd")), &opts).unwrap_err();
    assert!(matches!(e, ReplayError::EmptyRange { .. }), "{e}");
    assert!(e.to_string().contains("steps 7..7"), "{e}");
}

/// Set in the child process of [`spawning_without_a_viewer_on_path_suggests_save`].
const NO_VIEWER_CHILD: &str = "GRAINFLOW_REPLAY_TEST_NO_VIEWER";

/// Asking for a viewer with no `rerun` on PATH is a clear error that suggests `--save`. PATH
/// is emptied in a child process running this same test (a test may not change its own
/// environment), which does the replay and checks the error.
#[test]
fn spawning_without_a_viewer_on_path_suggests_save() {
    if std::env::var_os(NO_VIEWER_CHILD).is_some() {
        let dir = tempfile::tempdir().unwrap();
        let rec = Recording::open(&two_cluster_recording(dir.path())).unwrap();
        let e = replay(&rec, &Target::Spawn, &ReplayOptions::default()).unwrap_err();
        assert!(matches!(e, ReplayError::NoViewer), "{e}");
        let msg = e.to_string();
        assert!(
            msg.contains("no `rerun` viewer found on PATH") && msg.contains("--save OUT.rrd"),
            "{msg}"
        );
        return;
    }
    let empty_bin = tempfile::tempdir().unwrap();
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "spawning_without_a_viewer_on_path_suggests_save",
            "--nocapture",
        ])
        .env(NO_VIEWER_CHILD, "1")
        .env("PATH", empty_bin.path())
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "child failed:\n{text}");
    // The child ran the test (libtest prints the count; 0 would mean a filter mismatch).
    assert!(
        text.contains("1 passed"),
        "child did not run the test:\n{text}"
    );
}

/// Replays the committed sample recording (N = 200, 301 steps, stride 10) to
/// target/tmp/replay/sample.rrd for the Python check `tests/replay/check_rrd.py`: entity paths,
/// 31 frames, 301 points per series, radii equal to the bidisperse recording's D/2.
#[test]
fn sample_recording_fixture_for_the_python_rrd_check() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("replay");
    std::fs::create_dir_all(&dir).unwrap();
    let sample =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../recordings/sample-nu080-e050.mcap");
    let rec = Recording::open(&sample).unwrap();
    let opts = ReplayOptions {
        stride: Some(10),
        ..ReplayOptions::default()
    };
    let s = replay(&rec, &Target::Save(dir.join("sample.rrd")), &opts).unwrap();
    assert_eq!((s.frames, s.steps, s.span), (31, 301, (0, 300)));
    assert!(s.truncated.is_none());
}
