//! The adaptive relaxation rule (`solver.relaxation_rule = "adaptive"`, Hageman and Young's
//! adaptive SOR) solves the step's contact problem of Gauss–Seidel, in fewer sweeps in dense
//! flow; the scene field is checked and recorded.

mod common;

use grainflow_sim::solver::RelaxationRule;
use grainflow_sim::{Scene, World};

/// N = 400, ν = 0.8, e = 0 (dense, the regime of the 105 sweeps per step of issue 13), sheared
/// 0.3 strain with the default (adaptive) solver to a steady-looking dense state.
fn dense_world() -> World {
    let scene = common::scene(
        "seed = 2\n[grains]\ncount = 400\n[flow]\npacking_fraction = 0.8\nrestitution = 0.0\n\
         [time]\ndt = 1e-3\nstrain = 1.0\n",
    );
    let mut w = World::new(&scene).unwrap();
    for _ in 0..300 {
        w.step().unwrap();
    }
    w
}

fn velocities(w: &World) -> Vec<f64> {
    let v = w.view();
    v.grains.vx.iter().chain(v.grains.vy).copied().collect()
}

#[test]
fn adaptive_relaxation_reaches_the_gauss_seidel_solution_in_fewer_sweeps() {
    let w = dense_world();
    // One step from the same state, both solved to 10⁻¹¹: the velocities after the step are the
    // unique minimiser of the step's kinetic energy under the contact constraints (the
    // impulses need not be unique, the velocities are), so the two methods agree to the
    // solve's error. The quad norm bounds the last sweep's correction relative to the
    // impulses' velocity at 10⁻¹¹; with a Gauss–Seidel rate ρ ≤ 0.99 the remaining error is
    // at most 100× that, far below the 10⁻⁷ of the assertion (relative to the rms velocity).
    let (mut gs, mut ad) = (w.clone(), w.clone());
    gs.set_solver(1e-11, 1_000_000, 1.0);
    ad.set_solver(1e-11, 1_000_000, 1.0);
    ad.set_relaxation_rule(RelaxationRule::Adaptive);
    gs.step().unwrap();
    ad.step().unwrap();
    assert!(gs.solver_stats().converged && ad.solver_stats().converged);
    let (a, b) = (velocities(&gs), velocities(&ad));
    let rms = (a.iter().map(|v| v * v).sum::<f64>() / a.len() as f64).sqrt();
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-7 * rms,
        "velocities differ by {worst:e} (rms {rms:e})"
    );
    // At the default tolerance over 100 steps from the same state: every step converges and
    // the adaptive rule needs well under the sweeps of Gauss–Seidel (measured: 0.34 × at
    // N = 1000, ν = 0.8, e = 0 over 3 strain; 0.35 × here); the bound 0.6 × fails if the rule
    // never leaves ω = 1.
    let (mut gs, mut ad) = (w.clone(), w);
    gs.set_relaxation_rule(RelaxationRule::Fixed);
    ad.set_relaxation_rule(RelaxationRule::Adaptive);
    let (mut sweeps_gs, mut sweeps_ad) = (0u64, 0u64);
    for _ in 0..100 {
        gs.step().unwrap();
        ad.step().unwrap();
        let (s, t) = (gs.solver_stats(), ad.solver_stats());
        assert!(s.converged && t.converged);
        sweeps_gs += u64::from(s.sweeps);
        sweeps_ad += u64::from(t.sweeps);
    }
    eprintln!("sweeps: Gauss–Seidel {sweeps_gs}, adaptive {sweeps_ad}");
    assert!(
        (sweeps_ad as f64) < 0.6 * sweeps_gs as f64,
        "adaptive {sweeps_ad} sweeps against Gauss–Seidel {sweeps_gs}"
    );
}

#[test]
fn the_relaxation_rule_is_checked_and_recorded() {
    let base = "[grains]\ncount = 50\n[flow]\npacking_fraction = 0.5\nrestitution = 0.5\n[time]\nstrain = 0.01\n";
    let rule = |extra: &str| {
        Scene::from_toml(&format!("{base}[solver]\n{extra}\n")).and_then(|s| s.resolve())
    };
    // The default is adaptive; a scene that gives ω gets the fixed rule, which uses it.
    assert_eq!(
        rule("").unwrap().solver.relaxation_rule,
        RelaxationRule::Adaptive
    );
    let given = rule("relaxation = 1.5").unwrap();
    assert_eq!(given.solver.relaxation_rule, RelaxationRule::Fixed);
    assert_eq!(given.solver.relaxation, 1.5);
    assert_eq!(
        rule("relaxation_rule = \"fixed\"")
            .unwrap()
            .solver
            .relaxation_rule,
        RelaxationRule::Fixed
    );
    let adaptive = rule("relaxation_rule = \"adaptive\"").unwrap();
    assert_eq!(adaptive.solver.relaxation_rule, RelaxationRule::Adaptive);
    assert_eq!(adaptive.solver.relaxation, 1.0);
    let e = rule("relaxation_rule = \"fast\"").unwrap_err().to_string();
    assert!(
        e.contains("solver.relaxation_rule") && e.contains("\"adaptive\""),
        "{e}"
    );
    let e = rule("relaxation_rule = \"adaptive\"\nrelaxation = 1.5")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("solver.relaxation") && e.contains("remove one"),
        "{e}"
    );
    // Recorded in the header (schema 2.1: the field is new), fixed runs keep 2.0 (with uniform
    // placement; the default, stratified placement, is 2.2 with either rule).
    let uniform = |mut s: grainflow_sim::ResolvedScene| {
        s.placement = grainflow_sim::scene::Placement::Uniform;
        s
    };
    let h = grainflow_sim::record::run_header(&uniform(adaptive.clone()), "");
    let solver = h.scene.as_ref().unwrap().solver.as_ref().unwrap();
    assert_eq!(
        solver.relaxation_rule(),
        grainflow_format::proto::RelaxationRule::RelaxationAdaptive
    );
    assert_eq!((h.schema_major, h.schema_minor), (2, 1));
    let fixed = rule("relaxation_rule = \"fixed\"").unwrap();
    let h = grainflow_sim::record::run_header(&uniform(fixed.clone()), "");
    assert_eq!((h.schema_major, h.schema_minor), (2, 0));
    for s in [adaptive, fixed] {
        let h = grainflow_sim::record::run_header(&s, "");
        assert_eq!((h.schema_major, h.schema_minor), (2, 2));
    }
}
