//! Fuzz target: scene files (`fuzz/checks/scene.rs`).
#![no_main]

#[path = "../checks/scene.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::scene_parser(data));
