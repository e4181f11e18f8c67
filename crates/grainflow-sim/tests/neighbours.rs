//! The contact search's Verlet list (crate::neighbours) across the flows it must follow:
//! dense and dilute shear, predictive activation (a margin that changes every step), adaptive
//! stepping of elastic grains, and a time step 50× the default. These tests run with debug
//! assertions, under which every step compares the list's pairs with a search from scratch
//! bit for bit and panics on a difference; here we also require that the list is kept over
//! many steps where the flow allows it (otherwise the list would be a search from scratch
//! with extra steps).

mod common;

use grainflow_sim::{MemorySink, World, run_scene};

/// Runs a scene to its end; returns (steps, searches from scratch).
fn run(text: &str) -> (u64, u64) {
    let scene = common::scene(text);
    let mut w = World::new(&scene).unwrap();
    let mut sink = MemorySink::with_stride(u64::MAX);
    run_scene(&mut w, &scene, &mut sink, None).unwrap();
    (w.step_index(), w.search_builds())
}

fn sheared(n: usize, nu: f64, e: f64, strain: f64, dt: f64, extra: &str) -> String {
    format!(
        "seed = 3\n[grains]\ncount = {n}\n[flow]\npacking_fraction = {nu}\nrestitution = {e}\n\
         [time]\ndt = {dt}\nstrain = {strain}\n{extra}"
    )
}

#[test]
fn dense_shear_keeps_the_list_over_several_steps() {
    // ν = 0.8, e = 0: fluctuating speeds ≈ 1.4 γ̇σ, so the list of skin 0.175σ lasts ≈ 10
    // steps at Δt γ̇ = 10⁻³ (measured: 8–12 in `bench sim`'s runs); at least 3 required.
    let (steps, builds) = run(&sheared(300, 0.8, 0.0, 0.6, 1e-3, ""));
    eprintln!("dense: {steps} steps, {builds} builds");
    assert!(builds * 3 <= steps, "{builds} builds in {steps} steps");
}

#[test]
fn dilute_and_predictive_and_adaptive_flows_follow_the_list() {
    for (text, what) in [
        (sheared(200, 0.5, 0.9, 1.0, 1e-3, ""), "dilute"),
        (
            sheared(
                200,
                0.8,
                0.5,
                0.5,
                1e-3,
                "[solver]\nactivation = \"predictive\"\n",
            ),
            "predictive",
        ),
        (
            sheared(200, 0.8, 1.0, 0.5, 1e-3, "stepping = \"adaptive\"\n"),
            "adaptive, e = 1",
        ),
    ] {
        let (steps, builds) = run(&text);
        eprintln!("{what}: {steps} steps, {builds} builds");
        assert!(builds < steps, "{what}: the list was never kept");
    }
}

#[test]
fn a_large_time_step_rebuilds_as_often_as_it_must() {
    // Δt γ̇ = 0.05: one step moves pairs by a good part of the skin, so the list is rebuilt
    // at most steps (the per-step check asserts that no pair is missed).
    let (steps, builds) = run(&sheared(150, 0.8, 0.5, 2.0, 0.05, ""));
    eprintln!("Δt γ̇ = 0.05: {steps} steps, {builds} builds");
    assert!(builds >= 1);
}
