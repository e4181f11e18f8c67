//! The checks of the format's fuzz targets, shared with the test that replays their seeds and
//! regressions in the normal suite (`crates/grainflow-format/tests/fuzz_inputs.rs`).

use std::io::Write as _;
use std::path::Path;

use grainflow_format::{Inspection, Recording, StepRange, bitwise_eq, decode_step_message, proto};
use prost::Message as _;

/// The bulk step decoder against prost on arbitrary bytes: never a panic, and the same answer
/// (both errors, or the same message bit for bit).
pub fn step_decoder(data: &[u8]) {
    let bulk = decode_step_message(data);
    match proto::Step::decode(data) {
        Ok(want) => {
            let got = bulk.unwrap_or_else(|e| panic!("prost decodes, the bulk decoder fails: {e}"));
            assert!(bitwise_eq(&got, &want), "bulk and prost decodings differ");
        }
        Err(_) => assert!(bulk.is_err(), "prost fails, the bulk decoder accepts"),
    }
}

/// The recording reader on an arbitrary file, written to `path`: open (summary or truncated
/// scan), read every step (plain, then skipping damaged chunks), verify, last step, inspect.
/// Errors are fine; a panic, a hang or an allocation beyond the reader's bound (1 GiB per
/// decoded chunk) is a finding.
pub fn mcap_reader(data: &[u8], path: &Path) {
    {
        let mut f = std::fs::File::create(path).unwrap();
        f.write_all(data).unwrap();
    }
    let Ok(mut rec) = Recording::open(path) else {
        return;
    };
    for s in rec.steps(StepRange::all()) {
        if s.is_err() {
            break;
        }
    }
    let _ = rec.verify();
    let _ = rec.last_step();
    rec.skip_damaged(true);
    for s in rec.steps(StepRange::all()) {
        let _ = s;
    }
    let _ = rec.skipped();
    let _ = Inspection::of(&rec);
}
