//! Fuzz target: the recording reader on arbitrary files (`fuzz/checks/format.rs`).
#![no_main]

// Each target uses one of the shared checks.
#[allow(dead_code)]
#[path = "../checks/format.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let path = std::env::temp_dir().join(format!("grainflow-fuzz-{}.mcap", std::process::id()));
    checks::mcap_reader(data, &path);
});
