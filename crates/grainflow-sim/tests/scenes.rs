//! Every shipped scene under `scenes/` resolves, and `scenes/default.toml` is the embedded
//! default scene.

use grainflow_sim::{DEFAULT_SCENE, Scene};

#[test]
fn shipped_scenes_resolve() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            let text = std::fs::read_to_string(&p).unwrap();
            Scene::from_toml(&text)
                .and_then(|s| s.resolve())
                .unwrap_or_else(|err| panic!("{}: {err}", p.display()));
            n += 1;
        }
    }
    assert!(n >= 4);
    assert_eq!(
        std::fs::read_to_string(dir.join("default.toml")).unwrap(),
        DEFAULT_SCENE
    );
}
