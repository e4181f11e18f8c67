//! Throughput of the engine without recording:
//! `cargo run --release -p grainflow-sim --example sim_bench -- N NU E STRAIN [DT]`.
//! Prints steps/s, grain-steps/s, contact updates/s, sweeps/step, wall s per unit strain and the
//! largest overlap.
use grainflow_sim::{NullSink, Scene, World, run_until};
use std::time::Instant;

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let get = |k: usize, d: &str| a.get(k).cloned().unwrap_or_else(|| d.to_string());
    let (n, nu, e, strain, dt) = (
        get(0, "1000"),
        get(1, "0.8"),
        get(2, "0.5"),
        get(3, "1.0"),
        get(4, "1e-3"),
    );
    let text = format!(
        "[grains]\ncount = {n}\n[flow]\npacking_fraction = {nu}\nrestitution = {e}\n[time]\ndt = {dt}\nstrain = {strain}\n"
    );
    let scene = Scene::from_toml(&text).unwrap().resolve().unwrap();
    let t0 = Instant::now();
    let mut w = World::new(&scene).unwrap();
    let t_pack = t0.elapsed().as_secs_f64();
    let s = run_until(&mut w, scene.total_steps, 0, &mut NullSink, None).unwrap();
    let wall = s.wall.as_secs_f64();
    let steps = s.steps as f64;
    println!(
        "N={n} nu={nu} e={e} dt={dt}: pack {t_pack:.2} s | {:.0} steps/s | {:.3e} grain-steps/s | {:.3e} contact updates/s | {:.1} sweeps/step | {:.1} contacts/step | {:.2} s/strain | unconverged {} | max overlap {:.2e} | mean p^s {:.4}",
        steps / wall,
        steps * scene.grain_count() as f64 / wall,
        s.total_sweeps as f64 * (s.total_candidates as f64 / steps) / wall,
        s.total_sweeps as f64 / steps,
        s.total_candidates as f64 / steps,
        wall / strain.parse::<f64>().unwrap(),
        s.unconverged_steps,
        s.max_overlap,
        s.mean_static_pressure()
    );
}
