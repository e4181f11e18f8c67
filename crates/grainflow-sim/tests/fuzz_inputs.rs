//! Replays the scene parser fuzz target's seeds and the inputs of past findings
//! (`fuzz/seeds/scene_parser`, `fuzz/regressions/scene_parser`) through its check.

use std::path::Path;

#[path = "../../../fuzz/checks/scene.rs"]
mod checks;

#[test]
fn scene_parser_inputs_parse_without_panic() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz");
    let mut n = 0;
    for dir in ["seeds", "regressions"] {
        if let Ok(entries) = std::fs::read_dir(root.join(dir).join("scene_parser")) {
            for e in entries {
                let p = e.unwrap().path();
                if p.is_file() {
                    checks::scene_parser(&std::fs::read(&p).unwrap());
                    n += 1;
                }
            }
        }
    }
    assert!(n >= 5, "only {n} inputs");
}
