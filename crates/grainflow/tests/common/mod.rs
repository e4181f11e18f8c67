//! Helpers shared by the command-line tests.
#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};

/// Runs the `grainflow` binary with `args`.
pub fn grainflow(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_grainflow"))
        .args(args)
        .output()
        .expect("running grainflow")
}

/// The names in `dir`, sorted.
pub fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// A small, fast scene (40 grains, ν = 0.5, e = 0.5, Δt·γ̇ = 10⁻³) of `strain` units of strain,
/// with extra TOML appended (e.g. a `[record]` table).
pub fn small_scene(strain: f64, extra: &str) -> String {
    format!(
        "seed = 3\n[grains]\ncount = 40\n[flow]\npacking_fraction = 0.5\nrestitution = 0.5\n\
         [time]\ndt = 1e-3\nstrain = {strain}\n{extra}"
    )
}
