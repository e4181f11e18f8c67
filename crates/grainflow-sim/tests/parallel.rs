//! The parallel solve changes no bit: a large dense system (above
//! `parallel::PARALLEL_MIN_ROWS` contacts, so the engine solves it with a plan) runs to the
//! same state and the same recorded steps on 1, 2 and 3 solver threads, with both relaxation
//! rules; and its steps are still Contact Dynamics (every step converged, no overlap beyond the
//! sequential engine's scale).

mod common;

use grainflow_format::bitwise_eq;
use grainflow_sim::parallel::PARALLEL_MIN_ROWS;
use grainflow_sim::solver::RelaxationRule;
use grainflow_sim::{MemorySink, OwnedStep, World, run_until};

/// N = 3600, ν = 0.8, e = 0: ≈ 4400 contacts per step, a system the engine solves with a plan.
fn scene() -> grainflow_sim::ResolvedScene {
    common::scene(
        "seed = 5\n[grains]\ncount = 3600\n[flow]\npacking_fraction = 0.8\nrestitution = 0.0\n\
         [time]\ndt = 1e-3\nstrain = 0.05\n",
    )
}

fn run(start: &World, threads: usize, rule: RelaxationRule, steps: u64) -> (World, Vec<OwnedStep>) {
    let mut w = start.clone();
    w.set_threads(threads);
    w.set_relaxation_rule(rule);
    let mut sink = MemorySink::new();
    run_until(&mut w, start.step_index() + steps, 0, &mut sink, None).unwrap();
    (w, sink.steps)
}

#[test]
fn every_thread_count_records_the_same_steps() {
    let scene = scene();
    let mut start = World::new(&scene).unwrap();
    // Into dense contact: the packing starts overlap-free and dilute in contacts.
    run_until(&mut start, 30, 0, &mut grainflow_sim::NullSink, None).unwrap();
    for rule in [RelaxationRule::Fixed, RelaxationRule::Adaptive] {
        let (one, a) = run(&start, 1, rule, 8);
        let rows = one.solver_rows().len();
        assert!(
            rows >= PARALLEL_MIN_ROWS && one.solver_plan().is_some(),
            "the scene must exercise the parallel solve: {rows} rows"
        );
        let (phases_shared, phases) = one.solver_plan().unwrap().phase_counts();
        assert!(
            phases_shared >= 3,
            "{phases_shared} of {phases} phases shared"
        );
        for s in &a {
            let solver = s.solver.unwrap_or_default();
            assert!(solver.converged, "step {} did not converge", s.step);
            assert!(solver.sweeps > 3, "a real solve: {} sweeps", solver.sweeps);
            // The sequential engine's overlap scale at this Δt (hard_cases: < 0.02σ at ν = 0.82).
            assert!(solver.max_overlap < 0.02, "overlap {}", solver.max_overlap);
        }
        for threads in [2, 3] {
            let (_, b) = run(&start, threads, rule, 8);
            assert_eq!(a.len(), b.len());
            for (x, y) in a.iter().zip(&b) {
                assert!(
                    bitwise_eq(x, y),
                    "{rule:?}: step {} differs between 1 and {threads} threads",
                    x.step
                );
            }
        }
    }
}
