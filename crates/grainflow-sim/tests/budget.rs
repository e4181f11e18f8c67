//! The recording size estimated before a run is within a factor of 1.5 of the real file, on
//! every shipped example scene (`scenes/*.toml`), shortened to at most 1500 steps so that the
//! suite stays fast and writes at most ~75 MB at a time (each file is removed before the next
//! run; worst ratio measured 1.07). The full-length comparison is the table in
//! docs/simulator.md ("Disk space").

use grainflow_sim::budget;
use grainflow_sim::record::record_to_file;
use grainflow_sim::{Scene, scene::Stepping};

/// The longest run the test records, in steps.
const MAX_STEPS: f64 = 1500.0;

/// The allowed ratio between the estimate and the file (the bound).
const FACTOR: f64 = 1.5;

#[test]
fn the_size_estimate_is_within_a_factor_1_5_of_the_file_on_the_example_scenes() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let tmp = tempfile::tempdir().unwrap();
    let mut names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    names.sort();
    let mut checked = 0;
    let mut worst: f64 = 1.0;
    let mut failed = Vec::new();
    for path in names {
        let text = std::fs::read_to_string(&path).unwrap();
        let mut scene = Scene::from_toml(&text).unwrap();
        // Shorten: scale the run length and the warm-up by the same factor.
        let full = scene.clone().resolve().unwrap();
        assert_eq!(full.stepping, Stepping::Fixed, "{}", path.display());
        let k = (MAX_STEPS / full.total_steps as f64).min(1.0);
        let t = &mut scene.time;
        for v in [
            &mut t.strain,
            &mut t.duration,
            &mut t.warmup_strain,
            &mut t.warmup_time,
        ]
        .into_iter()
        .flatten()
        {
            *v *= k;
        }
        let resolved = scene.resolve().unwrap();
        let est = budget::estimate(&resolved);
        let out = tmp.path().join("run.mcap");
        record_to_file(&resolved, &text, &out, None).unwrap();
        let real = std::fs::metadata(&out).unwrap().len() as f64;
        std::fs::remove_file(&out).unwrap();
        let ratio = est.total_bytes() / real;
        eprintln!(
            "{:<28} N = {:>5} ν = {:.2} e = {:.2} steps {:>6}: estimate {:>10.0} B, file {:>10.0} B, ratio {ratio:.3} ({:.3} contacts/grain assumed)",
            path.file_name().unwrap().to_string_lossy(),
            resolved.grain_count(),
            resolved.packing_fraction,
            resolved.restitution,
            est.steps,
            est.total_bytes(),
            real,
            est.contacts_per_grain,
        );
        if !(1.0 / FACTOR..=FACTOR).contains(&ratio) {
            failed.push(format!(
                "{}: estimate {:.0} B vs file {real:.0} B (ratio {ratio:.3})",
                path.display(),
                est.total_bytes()
            ));
        }
        worst = worst.max(ratio.max(1.0 / ratio));
        checked += 1;
    }
    assert!(checked >= 5, "only {checked} example scenes found");
    eprintln!("worst ratio {worst:.3}");
    assert!(failed.is_empty(), "{}", failed.join("\n"));
}
