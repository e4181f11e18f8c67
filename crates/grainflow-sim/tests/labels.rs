//! Grain labels in space order (`packing::space_order`, from `SPACE_ORDER_MIN_GRAINS` grains):
//! the relabelled packing is still overlap-free with every grain's own diameter, and its labels
//! follow space.

mod common;

use grainflow_sim::World;
use grainflow_sim::lees_edwards::CellList;
use grainflow_sim::packing::SPACE_ORDER_MIN_GRAINS;

/// Smallest surface gap over all pairs of the world's initial state, by a cell search.
fn min_gap(w: &World) -> f64 {
    let v = w.view();
    let (x, y, d) = (v.grains.x, v.grains.y, w.diameter());
    let bx = w.lees_edwards_box();
    let dmax = d.iter().copied().fold(0.0, f64::max);
    let mut cells = CellList::default();
    cells.build(&bx, x, y, 0.0, dmax);
    let mut min = f64::INFINITY;
    cells.for_each_candidate(x.len(), 0.0, |i, j| {
        let p = bx.pair_vector(x[i], y[i], x[j], y[j], 0.0);
        let gap = (p.dx * p.dx + p.dy * p.dy).sqrt() - 0.5 * (d[i] + d[j]);
        min = min.min(gap);
    });
    min
}

/// Mean |y_{k+1} − y_k| over consecutive labels, in units of the box height (1/3 for labels
/// at random, ≈ strip / L_y for labels in strip order).
fn label_jump(w: &World) -> f64 {
    let y = w.view().grains.y;
    let ly = w.lees_edwards_box().ly;
    y.windows(2).map(|p| (p[1] - p[0]).abs()).sum::<f64>() / ((y.len() - 1) as f64 * ly)
}

#[test]
fn relabelled_packings_keep_every_diameter_overlap_free() {
    // Polydisperse (diameters i.i.d. by index, one class before the minimisation, only
    // equal diameters may trade places after it) and bidisperse (two classes), at ν = 0.8:
    // the packing guarantees every gap ≥ ¾ ε σ_min with ε = 1e-4 (packing.rs). Handing the
    // minimised positions to grains of other diameters breaks it (measured: an overlap of
    // 0.72 σ at N = 200 polydisperse before the threshold existed).
    let n = SPACE_ORDER_MIN_GRAINS;
    for grains in [
        "distribution = \"polydisperse\"\npolydispersity = 0.5",
        "distribution = \"bidisperse\"\ndiameter_ratio = 1.4\nlarge_fraction = 0.5",
    ] {
        let scene = common::scene(&format!(
            "seed = 3\n[grains]\ncount = {n}\n{grains}\n[flow]\npacking_fraction = 0.8\n\
             restitution = 0.5\n[time]\ndt = 1e-3\nstrain = 0.001\n"
        ));
        let w = World::new(&scene).unwrap();
        let dmin = w.diameter().iter().copied().fold(f64::INFINITY, f64::min);
        let gap = min_gap(&w);
        assert!(
            gap >= 0.75 * 1e-4 * dmin * (1.0 - 1e-9),
            "{grains}: smallest gap {gap:e} σ below the packing's guarantee"
        );
        // Labels follow space: consecutive labels jump by a strip or so, not by L_y / 3.
        let jump = label_jump(&w);
        assert!(jump < 0.05, "{grains}: mean label jump {jump} L_y");
    }
}
