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

/// The world rebuilt from one recorded step alone (positions, velocities, time and the
/// impulses of its contacts as the warm start): what a resume does.
pub fn world_from_record(
    scene: &ResolvedScene,
    step: &grainflow_sim::OwnedStep,
) -> grainflow_sim::World {
    let s = grainflow_sim::StepView::of(step);
    let warm: Vec<(u32, u32, f64)> = (0..s.contacts.i.len())
        .map(|c| (s.contacts.i[c], s.contacts.j[c], s.contacts.impulse[c]))
        .collect();
    grainflow_sim::World::from_state(
        scene,
        s.step,
        s.time,
        s.grains.x.to_vec(),
        s.grains.y.to_vec(),
        s.grains.vx.to_vec(),
        s.grains.vy.to_vec(),
        &warm,
    )
    .unwrap()
}
