//! Truncated, corrupt and foreign files: each gives a typed error or a truncation report that
//! names the file, never a panic.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use common::{Rng, assert_bitwise_eq, header, step};
use grainflow_format::{
    FormatError, Recording, RecordingWriter, StepRange, StepView, WriterOptions, proto,
};

fn recording(dir: &Path, count: u64, flush_every: u64) -> (PathBuf, Vec<proto::Step>) {
    let mut rng = Rng(11);
    let steps: Vec<_> = (0..count).map(|k| step(&mut rng, k, 40, 25)).collect();
    let path = dir.join("full.mcap");
    let opts = WriterOptions {
        flush_every_steps: flush_every,
        ..WriterOptions::default()
    };
    let mut w = RecordingWriter::create(&path, &header(40), opts).unwrap();
    for s in &steps {
        w.write_step(&StepView::of(s)).unwrap();
    }
    w.finish().unwrap();
    (path, steps)
}

fn open_err(path: &Path) -> FormatError {
    Recording::open(path).expect_err("expected an error")
}

#[test]
fn truncated_files_read_up_to_their_last_complete_chunk() {
    let dir = tempfile::tempdir().unwrap();
    // A chunk every 10 steps, so a cut loses at most 10 steps.
    let (path, steps) = recording(dir.path(), 120, 10);
    let bytes = std::fs::read(&path).unwrap();
    let full = Recording::open(&path).unwrap();
    let (chunks, _, _) = full.chunk_stats();
    // One chunk with the schemas, channels and header (the scene attachment closes it), then
    // one chunk per 10 steps.
    assert_eq!(chunks, 13);
    let cut_path = dir.path().join("cut.mcap");
    // Cut at many offsets: inside the summary, inside chunks, on record boundaries.
    let len = bytes.len();
    let mut offsets: Vec<usize> = (1..40).map(|k| len * k / 40).collect();
    offsets.extend([len - 1, len - 30, len - 37]);
    offsets.sort_unstable();
    let mut truncated_seen = 0;
    let mut readable_before = 0;
    for cut in offsets {
        std::fs::write(&cut_path, &bytes[..cut]).unwrap();
        match Recording::open(&cut_path) {
            Ok(rec) => {
                let t = rec
                    .truncation()
                    .expect("a cut file is reported as truncated");
                assert_eq!(t.file_bytes, cut as u64);
                assert!(t.valid_bytes <= cut as u64);
                assert!(t.to_string().contains("not closed cleanly"), "{t}");
                let back: Vec<_> = rec.steps(StepRange::all()).map(Result::unwrap).collect();
                // Whole chunks only, never fewer steps for a longer prefix, none invented.
                assert_eq!(back.len() % 10, 0, "cut {cut}: {} steps", back.len());
                assert!(back.len() >= readable_before, "cut {cut}");
                readable_before = back.len();
                for (a, b) in steps.iter().zip(&back) {
                    assert_bitwise_eq(a, b);
                }
                if let Some(last) = rec.last_step().unwrap() {
                    assert_eq!(last.step as usize, back.len() - 1);
                }
                truncated_seen += 1;
            }
            // The first chunk (schemas, header) is cut: not yet a readable recording.
            Err(FormatError::NotGrainflow { what, .. }) => {
                assert!(cut < len / 10, "cut {cut}: {what}");
            }
            Err(e) => panic!("cut at {cut}: unexpected error {e}"),
        }
    }
    assert!(truncated_seen > 30);
    // A cut inside the summary keeps every step.
    assert_eq!(readable_before, 120);
}

/// A killed writer leaves a chunk whose length is the MCAP writer's placeholder (all ones):
/// reported as such, in a user's words, with honest bytes per step.
#[test]
fn a_chunk_the_writer_did_not_finish_is_named_as_such() {
    let dir = tempfile::tempdir().unwrap();
    let (path, _) = recording(dir.path(), 120, 10);
    let bytes = std::fs::read(&path).unwrap();
    let cut_path = dir.path().join("killed.mcap");
    // Cut half-way: the scan stops at the start of the chunk the cut runs through.
    std::fs::write(&cut_path, &bytes[..bytes.len() / 2]).unwrap();
    let t = Recording::open(&cut_path)
        .unwrap()
        .truncation()
        .cloned()
        .unwrap();
    assert!(t.reason.contains("the file ends inside the chunk"), "{t}");
    let pos = t.valid_bytes as usize;
    let mut killed = bytes[..bytes.len() / 2].to_vec();
    assert_eq!(killed[pos], 0x06, "not a chunk record at {pos}");
    killed[pos + 1..pos + 9].copy_from_slice(&u64::MAX.to_le_bytes());
    std::fs::write(&cut_path, &killed).unwrap();
    let rec = Recording::open(&cut_path).unwrap();
    let t = rec.truncation().cloned().unwrap();
    let msg = t.to_string();
    assert!(
        msg.contains("the writer stopped while writing the chunk at byte")
            && !msg.contains("18446744073709551615"),
        "{msg}"
    );
    let i = grainflow_format::Inspection::of(&rec);
    assert_eq!(i.readable_bytes(), pos as u64);
    assert_eq!(
        i.bytes_per_step(),
        pos as f64 / i.step_count as f64,
        "bytes per step must leave out the unfinished chunk"
    );
}

#[test]
fn a_file_without_summary_reads_all_its_steps() {
    let dir = tempfile::tempdir().unwrap();
    let (path, steps) = recording(dir.path(), 50, 10);
    let bytes = std::fs::read(&path).unwrap();
    // Cut exactly after the last complete chunk and its message indexes: the DataEnd is gone.
    for cut in (bytes.len() / 2..bytes.len()).rev() {
        std::fs::write(dir.path().join("c.mcap"), &bytes[..cut]).unwrap();
        let r = Recording::open(&dir.path().join("c.mcap")).unwrap();
        if r.step_count() == 50 {
            let back: Vec<_> = r.steps(StepRange::all()).map(Result::unwrap).collect();
            assert_eq!(back.len(), 50);
            assert_bitwise_eq(&back[49], &steps[49]);
            assert!(r.truncation().is_some());
            return;
        }
    }
    panic!("no cut kept all 50 steps");
}

#[test]
fn empty_and_foreign_files_are_named_errors() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    let e = open_err(&empty);
    assert!(matches!(e, FormatError::Empty { .. }), "{e}");
    assert!(e.to_string().contains("empty.mcap"));

    let text = dir.path().join("notes.txt");
    std::fs::write(&text, b"hello, this is not an mcap file").unwrap();
    let e = open_err(&text);
    assert!(matches!(e, FormatError::NotMcap { .. }), "{e}");
    assert!(e.to_string().contains("notes.txt"));

    let missing = dir.path().join("missing.mcap");
    assert!(matches!(open_err(&missing), FormatError::Io { .. }));
}

#[test]
fn an_mcap_without_our_schemas_is_not_a_grainflow_recording() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("other.mcap");
    {
        let mut w = mcap::Writer::new(std::io::BufWriter::new(
            std::fs::File::create(&path).unwrap(),
        ))
        .unwrap();
        let schema = w.add_schema("foo.Bar", "jsonschema", b"{}").unwrap();
        let ch = w
            .add_channel(schema, "/camera", "json", &BTreeMap::new())
            .unwrap();
        let hdr = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: 0,
            log_time: 0,
            publish_time: 0,
        };
        w.write_to_known_channel(&hdr, b"{}").unwrap();
        w.finish().unwrap();
    }
    let e = open_err(&path);
    let msg = e.to_string();
    assert!(matches!(e, FormatError::NotGrainflow { .. }), "{msg}");
    assert!(msg.contains("/camera (foo.Bar)"), "{msg}");
    assert!(msg.contains("other.mcap"), "{msg}");
}

#[test]
fn a_newer_major_version_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    // 2 is the compact encoding, read since it exists; a reader of major 1 refused it with
    // this error (this test wrote major 2 then).
    let path = dir.path().join("v3.mcap");
    let mut h = header(1);
    h.schema_major = 3;
    h.schema_minor = 0;
    let w = RecordingWriter::create(&path, &h, WriterOptions::default()).unwrap();
    w.finish().unwrap();
    let e = open_err(&path);
    assert!(matches!(e, FormatError::UnsupportedVersion { .. }), "{e}");
    assert!(e.to_string().contains("schema 3.0"), "{e}");
    assert!(e.to_string().contains("1 (full) and 2 (compact)"), "{e}");
}

#[test]
fn a_corrupt_chunk_is_a_named_error_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let (path, _) = recording(dir.path(), 60, 10);
    let mut bytes = std::fs::read(&path).unwrap();
    // Flip bytes in the middle of the data section (inside some chunk's compressed records).
    let mid = bytes.len() / 2;
    for b in &mut bytes[mid..mid + 16] {
        *b ^= 0x5A;
    }
    let bad = dir.path().join("bad.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    let rec = Recording::open(&bad).unwrap();
    let err = rec
        .steps(StepRange::all())
        .find_map(Result::err)
        .expect("corruption is detected");
    let msg = err.to_string();
    assert!(matches!(err, FormatError::Corrupt { .. }), "{msg}");
    assert!(
        msg.contains("bad.mcap") && msg.contains("corrupt data at byte"),
        "{msg}"
    );
}

/// A flipped byte inside one chunk: opening still works (it reads no chunk), `verify` names
/// the chunk with its steps and the data-section CRC mismatch, and a reader that skips damaged
/// chunks reads every other step and says which it lost. A flipped byte in the DataEnd CRC
/// itself is caught by `verify` too.
#[test]
fn verify_names_the_damaged_chunk_and_skipping_loses_only_its_steps() {
    let dir = tempfile::tempdir().unwrap();
    let (path, steps) = recording(dir.path(), 60, 10);
    let clean = Recording::open(&path).unwrap().verify().unwrap();
    assert!(clean.is_ok(), "{clean:?}");
    assert_eq!(clean.data_crc, grainflow_format::DataCrc::Matches);
    let mut bytes = std::fs::read(&path).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x01;
    let bad = dir.path().join("bad.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    let mut rec = Recording::open(&bad).unwrap();
    assert!(rec.truncation().is_none());
    let v = rec.verify().unwrap();
    assert!(!v.is_ok());
    assert_eq!(v.damaged.len(), 1, "{v:?}");
    let d = &v.damaged[0];
    assert!(d.offset < mid as u64 && d.steps.1 - d.steps.0 == 9, "{d}");
    assert!(
        matches!(v.data_crc, grainflow_format::DataCrc::Mismatch { .. }),
        "{v:?}"
    );
    // Without skipping: an error. With it: every step outside the damaged chunk, in order.
    assert!(rec.steps(StepRange::all()).any(|s| s.is_err()));
    rec.skip_damaged(true);
    let read: Vec<_> = rec.steps(StepRange::all()).map(Result::unwrap).collect();
    let lost = d.steps.0..=d.steps.1;
    let expected: Vec<_> = steps.iter().filter(|s| !lost.contains(&s.step)).collect();
    assert_eq!(read.len(), expected.len());
    for (a, b) in expected.iter().zip(&read) {
        assert_bitwise_eq(a, b);
    }
    assert_eq!(rec.skipped(), vec![d.clone()]);

    // The stored data-section CRC flipped: no chunk is damaged, the CRC check says so.
    let mut bytes = std::fs::read(&path).unwrap();
    let summary_start = {
        let f = &bytes[bytes.len() - 8 - 20..];
        u64::from_le_bytes(f[..8].try_into().unwrap()) as usize
    };
    let data_end = summary_start - 13;
    assert_eq!(bytes[data_end], 0x0F, "DataEnd opcode");
    bytes[data_end + 9] ^= 0x80;
    std::fs::write(&bad, &bytes).unwrap();
    let v = Recording::open(&bad).unwrap().verify().unwrap();
    assert!(v.damaged.is_empty());
    assert!(
        matches!(v.data_crc, grainflow_format::DataCrc::Mismatch { .. }),
        "{v:?}"
    );
}

/// Found by the fuzz target mcap_reader: an attachment whose name declares ~1.95 GB inside a
/// record of a few bytes made the `mcap` crate reserve the declared length (an out-of-memory
/// abort under a 1.2 GB allocation limit). Now every length field is checked against its record
/// first: a named error, no allocation.
#[test]
fn a_string_length_past_its_record_is_an_error_not_an_allocation() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/regressions/mcap_reader/oom-attachment-name-length.mcap");
    let err = Recording::open(&path).unwrap_err().to_string();
    assert!(
        err.contains("a length field runs past the end of the record"),
        "{err}"
    );
    // The same crafted by hand: an attachment record whose name length is u32::MAX − 1.
    let dir = tempfile::tempdir().unwrap();
    let (good, _) = recording(dir.path(), 10, 5);
    let bytes = std::fs::read(&good).unwrap();
    let mut body = Vec::new();
    body.extend_from_slice(&0u64.to_le_bytes()); // log_time
    body.extend_from_slice(&0u64.to_le_bytes()); // create_time
    body.extend_from_slice(&(u32::MAX - 1).to_le_bytes()); // name length
    body.extend_from_slice(b"x");
    let mut crafted = bytes[..8].to_vec(); // magic
    crafted.push(0x09); // attachment
    crafted.extend_from_slice(&(body.len() as u64).to_le_bytes());
    crafted.extend_from_slice(&body);
    let p = dir.path().join("crafted.mcap");
    std::fs::write(&p, &crafted).unwrap();
    let err = Recording::open(&p).unwrap_err().to_string();
    assert!(
        err.contains("a length field runs past the end of the record"),
        "{err}"
    );
    // The second finding: an attachment record too short for its data and CRC made the mcap
    // crate slice out of bounds (a panic on opening).
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/regressions/mcap_reader/panic-attachment-too-short.mcap");
    let err = Recording::open(&path).unwrap_err().to_string();
    assert!(
        err.contains("a length field runs past the end of the record"),
        "{err}"
    );
    // The third: a chunk record in the summary section whose compression name declares
    // ~1.7 GB.
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/regressions/mcap_reader/oom-summary-chunk-compression-length.mcap");
    let err = Recording::open(&path).unwrap_err().to_string();
    assert!(
        err.contains("a length field runs past the end of the record"),
        "{err}"
    );
}

#[test]
fn huge_length_fields_do_not_allocate() {
    let dir = tempfile::tempdir().unwrap();
    let (path, _) = recording(dir.path(), 20, 10);
    let mut bytes = std::fs::read(&path).unwrap();
    // Drop the footer so the file is scanned, then claim a 2^62-byte record after the magic.
    bytes.truncate(bytes.len() - 37);
    bytes[9..17].copy_from_slice(&(1u64 << 62).to_le_bytes());
    let bad = dir.path().join("huge.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    match Recording::open(&bad) {
        Err(FormatError::NotGrainflow { what, .. }) => {
            assert!(what.contains("no complete chunk"), "{what}");
        }
        other => panic!("expected NotGrainflow, got {other:?}"),
    }
}
