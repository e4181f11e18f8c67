//! Round trips: steps written through `RecordingWriter` read back bit for bit.

mod common;

use std::io::Cursor;

use common::{Rng, assert_bitwise_eq, header, step};
use grainflow_format::{Recording, RecordingWriter, StepRange, StepView, WriterOptions, proto};
use prost::Message as _;

fn write_file(
    dir: &tempfile::TempDir,
    steps: &[proto::Step],
    opts: WriterOptions,
) -> std::path::PathBuf {
    let path = dir.path().join("rec.mcap");
    let n = steps
        .first()
        .and_then(|s| s.grains.as_ref())
        .map_or(0, |g| g.x.len());
    let mut w = RecordingWriter::create(&path, &header(n as u32), opts).unwrap();
    for s in steps {
        w.write_step(&StepView::of(s)).unwrap();
    }
    w.finish().unwrap();
    path
}

#[test]
fn view_encoding_is_byte_identical_to_prost() {
    let mut rng = Rng(1);
    for (n, c) in [(0, 0), (1, 0), (3, 5), (1000, 2000)] {
        let s = step(&mut rng, 42, n, c);
        let mut buf = Vec::new();
        StepView::of(&s).encode(&mut buf).unwrap();
        // prost drops -0.0 scalars; our random top-level scalars are never ±0 in practice.
        assert_eq!(buf, s.encode_to_vec(), "n={n} c={c}");
    }
}

#[test]
fn mismatched_columns_are_rejected() {
    let mut rng = Rng(2);
    let mut s = step(&mut rng, 3, 10, 4);
    s.contacts.as_mut().unwrap().gap.pop();
    let err = StepView::of(&s)
        .encode(&mut Vec::new())
        .unwrap_err()
        .to_string();
    assert!(err.contains("gap has 3 entries, column i has 4"), "{err}");
}

#[test]
fn random_steps_round_trip_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Rng(3);
    // Small chunks so that the stream spans many chunks; varying contact counts, zero included.
    let steps: Vec<_> = (0..200)
        .map(|k| step(&mut rng, k, 50, (k % 7) as usize * 13))
        .collect();
    let opts = WriterOptions {
        chunk_size: Some(16 << 10),
        ..WriterOptions::default()
    };
    let path = write_file(&dir, &steps, opts);
    let rec = Recording::open(&path).unwrap();
    assert!(rec.truncation().is_none());
    assert_eq!(rec.header(), &header(50));
    assert_eq!(rec.step_count(), 200);
    assert!(rec.chunk_stats().0 > 10, "expected many chunks");
    let back: Vec<_> = rec.steps(StepRange::all()).map(Result::unwrap).collect();
    assert_eq!(back.len(), steps.len());
    for (a, b) in steps.iter().zip(&back) {
        assert_bitwise_eq(a, b);
    }
    // Parallel batches give the same stream.
    let par: Vec<_> = rec
        .step_batches(StepRange::all(), 4)
        .flat_map(Result::unwrap)
        .collect();
    for (a, b) in steps.iter().zip(&par) {
        assert_bitwise_eq(a, b);
    }
}

#[test]
fn edge_sizes_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Rng(4);
    for (n, c, count) in [(0, 0, 3), (1, 0, 3), (100_000, 1, 3)] {
        let steps: Vec<_> = (0..count).map(|k| step(&mut rng, k, n, c)).collect();
        let path = write_file(&dir, &steps, WriterOptions::default());
        let rec = Recording::open(&path).unwrap();
        let back: Vec<_> = rec.steps(StepRange::all()).map(Result::unwrap).collect();
        assert_eq!(back.len(), steps.len(), "n={n}");
        for (a, b) in steps.iter().zip(&back) {
            assert_bitwise_eq(a, b);
        }
    }
}

#[test]
fn uncompressed_recordings_round_trip() {
    let mut rng = Rng(5);
    let steps: Vec<_> = (0..20).map(|k| step(&mut rng, k, 30, 40)).collect();
    let mut w = RecordingWriter::new(
        Cursor::new(Vec::new()),
        &header(30),
        WriterOptions {
            compression_level: 0,
            ..WriterOptions::default()
        },
    )
    .unwrap();
    for s in &steps {
        w.write_step_message(s).unwrap();
    }
    let bytes = w.finish().unwrap().into_inner();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("raw.mcap");
    std::fs::write(&path, bytes).unwrap();
    let rec = Recording::open(&path).unwrap();
    assert_eq!(
        rec.chunk_stats().1,
        rec.chunk_stats().2,
        "uncompressed: sizes equal"
    );
    let back: Vec<_> = rec.steps(StepRange::all()).map(Result::unwrap).collect();
    for (a, b) in steps.iter().zip(&back) {
        assert_bitwise_eq(a, b);
    }
}

#[test]
fn step_ranges_select_through_the_index() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Rng(6);
    let steps: Vec<_> = (0..300).map(|k| step(&mut rng, k, 20, 10)).collect();
    let path = write_file(
        &dir,
        &steps,
        WriterOptions {
            chunk_size: Some(8 << 10),
            ..WriterOptions::default()
        },
    );
    let rec = Recording::open(&path).unwrap();
    let got: Vec<u64> = rec
        .steps(StepRange::new(117, 163))
        .map(|s| s.unwrap().step)
        .collect();
    assert_eq!(got, (117..163).collect::<Vec<_>>());
    assert_eq!(rec.read_step(250).unwrap().step, 250);
    assert_bitwise_eq(&rec.last_step().unwrap().unwrap(), &steps[299]);
    // Time ranges map to steps through dt = 1e-3: [0.1, 0.105) holds steps 100..105.
    let r = StepRange::from_time(0.1, 0.105, 1e-3);
    assert_eq!(rec.steps(r).count(), 5);
    let err = rec
        .steps_nonempty(StepRange::new(1000, 2000))
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("no steps in the requested range steps 1000..2000"),
        "{err}"
    );
    assert!(err.contains("steps 0..=299"), "{err}");
}

#[test]
fn same_input_gives_identical_bytes() {
    let mut rng = Rng(7);
    let steps: Vec<_> = (0..50).map(|k| step(&mut rng, k, 40, 30)).collect();
    let write = |threads| {
        let opts = WriterOptions {
            compression_threads: threads,
            chunk_size: Some(16 << 10),
            ..WriterOptions::default()
        };
        let mut w = RecordingWriter::new(Cursor::new(Vec::new()), &header(40), opts).unwrap();
        for s in &steps {
            w.write_step_message(s).unwrap();
        }
        w.finish().unwrap().into_inner()
    };
    assert_eq!(write(1), write(1));
    assert_eq!(
        write(1),
        write(2),
        "zstd output must not depend on the worker count"
    );
}
