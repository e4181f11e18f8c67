//! Determinism and resumption: two runs are bitwise equal, and a run restarted from what a
//! recorded step holds (positions, velocities, active contacts' impulses) continues bitwise
//! like the uninterrupted run.

#![allow(clippy::needless_range_loop)] // struct-of-arrays indexing reads better by index

mod common;

use grainflow_format::{StepView, bitwise_eq};
use grainflow_sim::{MemorySink, OwnedStep, World, emit_current, run_until};

fn full_run(scene: &grainflow_sim::ResolvedScene, steps: u64) -> Vec<OwnedStep> {
    let mut w = World::new(scene).unwrap();
    let mut sink = MemorySink::new();
    emit_current(&w, &mut sink).unwrap();
    run_until(&mut w, steps, 0, &mut sink, None).unwrap();
    sink.steps
}

#[test]
fn two_runs_are_bitwise_equal_and_resume_reproduces_the_uninterrupted_run() {
    // Dense e = 0 shear: persistent contacts, so the warm start matters for the bits.
    check_determinism_and_resume(&common::sheared(150, 0.8, 0.0, 0.3, 1e-3, 21));
}

#[test]
fn predictive_activation_is_deterministic_and_resumes_bit_for_bit() {
    // Predictive rows (positive gap: Newton for free-flight contacts, the end-of-step gap
    // condition for pushed pairs) carry impulses too; the recorded active contacts are still
    // the whole warm start.
    let text = "seed = 22\n[grains]\ncount = 150\n[flow]\npacking_fraction = 0.8\n\
                restitution = 0.0\n[time]\ndt = 1e-3\nstrain = 0.3\n[solver]\n\
                tolerance = 1e-6\nmax_sweeps = 20000\nactivation = \"predictive\"\n";
    let scene = common::scene(text);
    let a = full_run(&scene, scene.total_steps);
    let positive = a
        .iter()
        .map(|s| {
            let c = StepView::of(s).contacts;
            c.gap.iter().filter(|&&g| g > 0.0).count()
        })
        .sum::<usize>();
    assert!(
        positive > 100,
        "predictive contacts with gap > 0: {positive}"
    );
    check_determinism_and_resume(&scene);
}

fn check_determinism_and_resume(scene: &grainflow_sim::ResolvedScene) {
    let scene = scene.clone();
    let n = scene.total_steps;
    let a = full_run(&scene, n);
    let b = full_run(&scene, n);
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!(bitwise_eq(x, y), "step {} differs between two runs", x.step);
    }
    let persistent = a
        .iter()
        .filter(|s| StepView::of(s).contacts.impulse.len() > 50)
        .count();
    assert!(
        persistent > 100,
        "the test needs many contacts ({persistent} steps with > 50)"
    );
    for k in [1u64, 137, 200] {
        // Rebuild the world from step k's record only.
        let mut w = common::world_from_record(&scene, &a[k as usize]);
        let mut sink = MemorySink::new();
        run_until(&mut w, n, 0, &mut sink, None).unwrap();
        assert_eq!(sink.steps.len() as u64, n - k);
        for r in &sink.steps {
            assert!(
                bitwise_eq(r, &a[r.step as usize]),
                "resumed at {k}: step {} differs",
                r.step
            );
        }
    }
    // Without the warm start the continuation differs (so the test above is not vacuous), at
    // a step whose successor carries many contacts.
    let k = (100..n as usize - 1)
        .find(|&k| StepView::of(&a[k + 1]).contacts.impulse.len() > 50)
        .expect("a step with > 50 contacts after step 100");
    let s = StepView::of(&a[k]);
    let mut w = World::from_state(
        &scene,
        k as u64,
        s.time,
        s.grains.x.to_vec(),
        s.grains.y.to_vec(),
        s.grains.vx.to_vec(),
        s.grains.vy.to_vec(),
        &[],
    )
    .unwrap();
    w.step().unwrap();
    let mut sink = MemorySink::new();
    emit_current(&w, &mut sink).unwrap();
    assert!(!bitwise_eq(&sink.steps[0], &a[k + 1]));
}
