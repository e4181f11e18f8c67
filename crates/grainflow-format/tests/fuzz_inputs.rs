//! Replays the fuzz targets' seeds and the inputs of past findings (`fuzz/seeds/`,
//! `fuzz/regressions/`) through the same checks as the fuzz targets, so that every finding
//! stays fixed without nightly or a fuzzing run.

use std::path::{Path, PathBuf};

#[path = "../../../fuzz/checks/format.rs"]
mod checks;

fn inputs(target: &str) -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz");
    let mut v = Vec::new();
    for dir in ["seeds", "regressions"] {
        if let Ok(entries) = std::fs::read_dir(root.join(dir).join(target)) {
            v.extend(entries.map(|e| e.unwrap().path()).filter(|p| p.is_file()));
        }
    }
    v.sort();
    v
}

#[test]
fn step_decoder_inputs_decode_as_prost_does() {
    let files = inputs("step_decoder");
    assert!(!files.is_empty());
    for f in files {
        checks::step_decoder(&std::fs::read(&f).unwrap());
    }
}

#[test]
fn mcap_reader_inputs_are_read_without_panic() {
    let files = inputs("mcap_reader");
    assert!(!files.is_empty());
    let dir = tempfile::tempdir().unwrap();
    for f in files {
        checks::mcap_reader(&std::fs::read(&f).unwrap(), &dir.path().join("input.mcap"));
    }
}
