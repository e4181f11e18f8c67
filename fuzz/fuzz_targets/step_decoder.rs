//! Fuzz target: the bulk step decoder against prost (`fuzz/checks/format.rs`).
#![no_main]

// Each target uses one of the shared checks.
#[allow(dead_code)]
#[path = "../checks/format.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::step_decoder(data));
