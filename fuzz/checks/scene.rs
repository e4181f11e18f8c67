//! The check of the scene parser's fuzz target, shared with the test that replays its seeds
//! and regressions in the normal suite (`crates/grainflow-sim/tests/fuzz_inputs.rs`).

use grainflow_sim::Scene;

/// Parses and resolves arbitrary text: errors are fine, panics are findings. A resolved scene
/// also goes through the header copy and the disk estimate.
pub fn scene_parser(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(scene) = Scene::from_toml(text) else {
        return;
    };
    if let Ok(r) = scene.resolve() {
        let _ = grainflow_sim::record::run_header(&r, text);
        let e = grainflow_sim::budget::estimate(&r);
        assert!(e.bytes_per_step.is_finite() && e.bytes_per_step > 0.0);
    }
}
