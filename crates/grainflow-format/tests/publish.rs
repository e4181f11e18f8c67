//! A file recording appears under its final name only once its first chunk is complete
//! (`Publish::FirstChunk`) or at the end (`Publish::AtFinish`); a run that fails before that
//! leaves an existing file byte-identical and no temporary file behind.

mod common;

use std::path::Path;

use common::{Rng, header, step};
use grainflow_format::{
    Publish, Recording, RecordingWriter, StepView, WriterOptions, partial_path, proto,
};

fn opts(flush_every_steps: u64) -> WriterOptions {
    WriterOptions {
        flush_every_steps,
        ..WriterOptions::default()
    }
}

fn steps(count: u64) -> Vec<proto::Step> {
    let mut rng = Rng(5);
    (0..count).map(|k| step(&mut rng, k, 30, 10)).collect()
}

fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn a_recording_is_published_at_its_first_complete_chunk() {
    let dir = tempfile::tempdir().unwrap();
    let dest = dir.path().join("run.mcap");
    let s = steps(12);
    let mut w = RecordingWriter::create(&dest, &header(30), opts(5)).unwrap();
    for s in &s[..4] {
        w.write_step(&StepView::of(s)).unwrap();
    }
    // Four steps, no chunk finished yet: only the hidden temporary file exists.
    assert_eq!(entries(dir.path()), [".run.partial.mcap"]);
    w.write_step(&StepView::of(&s[4])).unwrap();
    // The fifth step finished the first chunk: published, readable as a truncated prefix.
    assert_eq!(entries(dir.path()), ["run.mcap"]);
    let prefix = Recording::open(&dest).unwrap();
    assert!(prefix.truncation().is_some());
    assert_eq!(prefix.last_step().unwrap().unwrap().step, 4);
    drop(prefix);
    for s in &s[5..] {
        w.write_step(&StepView::of(s)).unwrap();
    }
    w.finish().unwrap();
    let done = Recording::open(&dest).unwrap();
    assert!(done.truncation().is_none());
    assert_eq!(done.last_step().unwrap().unwrap().step, 11);
}

#[test]
fn a_failure_before_the_first_chunk_keeps_the_old_file() {
    let dir = tempfile::tempdir().unwrap();
    let dest = dir.path().join("keep.mcap");
    std::fs::write(&dest, b"an earlier recording").unwrap();
    let s = steps(3);
    let mut w = RecordingWriter::create(&dest, &header(30), opts(100)).unwrap();
    for s in &s {
        w.write_step(&StepView::of(s)).unwrap();
    }
    assert!(!w.finish_failed().unwrap(), "reported as published");
    assert_eq!(std::fs::read(&dest).unwrap(), b"an earlier recording");
    assert_eq!(entries(dir.path()), ["keep.mcap"]);
    // Dropped without finishing (a writer error): the same.
    let mut w = RecordingWriter::create(&dest, &header(30), opts(100)).unwrap();
    w.write_step(&StepView::of(&s[0])).unwrap();
    drop(w);
    assert_eq!(std::fs::read(&dest).unwrap(), b"an earlier recording");
    assert_eq!(entries(dir.path()), ["keep.mcap"]);
}

#[test]
fn a_failed_fresh_run_is_still_recorded_up_to_the_failure() {
    // Nothing to protect at the destination: the steps up to the failure are kept.
    let dir = tempfile::tempdir().unwrap();
    let dest = dir.path().join("blowup.mcap");
    let s = steps(3);
    let mut w = RecordingWriter::create(&dest, &header(30), opts(100)).unwrap();
    for s in &s {
        w.write_step(&StepView::of(s)).unwrap();
    }
    assert!(w.finish_failed().unwrap());
    assert_eq!(entries(dir.path()), ["blowup.mcap"]);
    let r = Recording::open(&dest).unwrap();
    assert_eq!(r.last_step().unwrap().unwrap().step, 2);
}

#[test]
fn publish_at_finish_keeps_the_old_file_until_the_end() {
    let dir = tempfile::tempdir().unwrap();
    let dest = dir.path().join("resumed.mcap");
    std::fs::write(&dest, b"old").unwrap();
    let s = steps(12);
    let mut w =
        RecordingWriter::create_with(&dest, &header(30), opts(2), Publish::AtFinish).unwrap();
    for s in &s {
        w.write_step(&StepView::of(s)).unwrap();
    }
    // Six chunks flushed, still unpublished.
    assert_eq!(std::fs::read(&dest).unwrap(), b"old");
    assert!(partial_path(&dest).exists());
    w.finish().unwrap();
    assert_eq!(entries(dir.path()), ["resumed.mcap"]);
    assert_eq!(
        Recording::open(&dest)
            .unwrap()
            .last_step()
            .unwrap()
            .unwrap()
            .step,
        11
    );
}

#[test]
fn a_publish_gate_publishes_at_the_first_flush_past_its_step_count() {
    let dir = tempfile::tempdir().unwrap();
    let dest = dir.path().join("resumed.mcap");
    std::fs::write(&dest, b"old").unwrap();
    let s = steps(12);
    let mut w =
        RecordingWriter::create_with(&dest, &header(30), opts(2), Publish::AtFinish).unwrap();
    let gate = w.publish_gate().unwrap();
    // Six "copied" steps: three flushes, still unpublished.
    for s in &s[..6] {
        w.write_step(&StepView::of(s)).unwrap();
    }
    assert_eq!(std::fs::read(&dest).unwrap(), b"old");
    // Publish once a seventh step is in a complete chunk.
    gate.after_steps(7);
    w.write_step(&StepView::of(&s[6])).unwrap();
    assert_eq!(std::fs::read(&dest).unwrap(), b"old", "no flush yet");
    w.write_step(&StepView::of(&s[7])).unwrap();
    assert_eq!(entries(dir.path()), ["resumed.mcap"]);
    let r = Recording::open(&dest).unwrap();
    assert_eq!(r.last_step().unwrap().unwrap().step, 7);
    drop(r);
    for s in &s[8..] {
        w.write_step(&StepView::of(s)).unwrap();
    }
    w.finish().unwrap();
    let r = Recording::open(&dest).unwrap();
    assert!(r.truncation().is_none());
    assert_eq!(r.last_step().unwrap().unwrap().step, 11);
}

/// A chunk closed by its size bound (not by the step bound) reaches the operating system at
/// once: a reader of the live file sees every step of every closed chunk, so a kill loses at
/// most the open chunk (the tail of a size-closed chunk used to wait in the write buffer until
/// the next chunk closed, leaving that chunk unreadable).
#[test]
fn a_chunk_closed_by_size_is_readable_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let dest = dir.path().join("run.mcap");
    let s = steps(400);
    let o = WriterOptions {
        chunk_size: Some(64 << 10),
        flush_every_steps: 1_000_000,
        ..WriterOptions::default()
    };
    let smallest = s.iter().map(prost::Message::encoded_len).min().unwrap() as u64;
    let per_chunk = (64 << 10) / smallest + 1;
    let mut w = RecordingWriter::create(&dest, &header(30), o).unwrap();
    let mut seen_growth = 0;
    let mut last_readable = None;
    for (k, st) in s.iter().enumerate() {
        w.write_step(&StepView::of(st)).unwrap();
        if k % 10 != 9 || !dest.exists() {
            continue;
        }
        let live = Recording::open(&dest).unwrap();
        let readable = live.last_step().unwrap().map(|l| l.step);
        // The open chunk holds at most 64 KiB of steps, plus the one that overflowed it.
        let behind = k as u64 - readable.unwrap_or(0);
        assert!(
            behind <= per_chunk + 1,
            "after step {k} only steps up to {readable:?} are readable"
        );
        if readable != last_readable {
            seen_growth += 1;
            last_readable = readable;
        }
    }
    assert!(seen_growth >= 5, "chunks closed {seen_growth} times");
    w.finish().unwrap();
}
