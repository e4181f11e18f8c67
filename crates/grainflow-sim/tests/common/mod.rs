//! Shared helpers of the integration tests.
#![allow(dead_code)]

use grainflow_sim::{ResolvedScene, Scene};

/// Resolves a scene from TOML text, panicking with the message on error.
pub fn scene(text: &str) -> ResolvedScene {
    Scene::from_toml(text)
        .and_then(|s| s.resolve())
        .unwrap_or_else(|e| panic!("{e}"))
}

/// A sheared bidisperse scene.
pub fn sheared(n: usize, nu: f64, e: f64, strain: f64, dt: f64, seed: u64) -> ResolvedScene {
    scene(&format!(
        "seed = {seed}\n[grains]\ncount = {n}\n[flow]\npacking_fraction = {nu}\nrestitution = {e}\n\
         [time]\ndt = {dt}\nstrain = {strain}\n[solver]\ntolerance = 1e-6\nmax_sweeps = 20000\n"
    ))
}

/// Linear least squares slope and intercept of y(x).
pub fn fit_line(x: &[f64], y: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    let slope = sxy / sxx;
    (slope, my - slope * mx)
}
