//! Isolated binary collisions: Newton's law u⁺ = −e u⁻ along the contact normal, momentum
//! conservation, frictionless (tangential velocity unchanged), against an exact event-driven
//! reference; and the same collision across the Lees–Edwards boundary.

#![allow(clippy::needless_range_loop)] // struct-of-arrays indexing reads better by index

mod common;

use grainflow_format::StepView;

use grainflow_sim::{MemorySink, World, emit_current, run_until};

const L_DT: f64 = 1e-3;

/// Two monodisperse grains in a 12.5σ box (ν = 2·π/4/12.5² ≈ 0.01).
fn two_grain_scene(e: f64, shear_rate: f64) -> grainflow_sim::ResolvedScene {
    let nu = 2.0 * std::f64::consts::PI / 4.0 / (12.5f64 * 12.5);
    let time = if shear_rate > 0.0 {
        "strain = 1.0"
    } else {
        "duration = 1.0"
    };
    common::scene(&format!(
        "[grains]\ncount = 2\ndistribution = \"monodisperse\"\nareal_density = 2.5\n\
         [flow]\npacking_fraction = {nu}\nrestitution = {e}\nshear_rate = {shear_rate}\n\
         [time]\ndt = {L_DT}\n{time}\n"
    ))
}

/// Exact post-collision velocities of two equal disks (diameter 1) colliding with restitution e.
fn exact_collision(
    r0: [f64; 2],
    r1: [f64; 2],
    v0: [f64; 2],
    v1: [f64; 2],
    e: f64,
) -> ([f64; 2], [f64; 2]) {
    // Contact time: |dr + du t| = 1.
    let (dx, dy) = (r1[0] - r0[0], r1[1] - r0[1]);
    let (ux, uy) = (v1[0] - v0[0], v1[1] - v0[1]);
    let a = ux * ux + uy * uy;
    let b = 2.0 * (dx * ux + dy * uy);
    let c = dx * dx + dy * dy - 1.0;
    let t = (-b - (b * b - 4.0 * a * c).sqrt()) / (2.0 * a);
    let (nx, ny) = (dx + ux * t, dy + uy * t);
    let un = ux * nx + uy * ny;
    // Equal masses: each grain receives half of the change (1 + e) u_n.
    let k = 0.5 * (1.0 + e) * un;
    (
        [v0[0] + k * nx, v0[1] + k * ny],
        [v1[0] - k * nx, v1[1] - k * ny],
    )
}

struct Outcome {
    /// u⁻ and u⁺ along the recorded normal of the (single) impulse step.
    u_pre: f64,
    u_post: f64,
    /// Velocities after the run.
    v0: [f64; 2],
    v1: [f64; 2],
    impulse_steps: usize,
    image_y: i32,
    momentum_before: [f64; 2],
    momentum_after: [f64; 2],
}

fn collide(
    e: f64,
    shear_rate: f64,
    r0: [f64; 2],
    r1: [f64; 2],
    v0: [f64; 2],
    v1: [f64; 2],
    steps: u64,
) -> Outcome {
    let scene = two_grain_scene(e, shear_rate);
    let mut w = World::from_state(
        &scene,
        0,
        0.0,
        vec![r0[0], r1[0]],
        vec![r0[1], r1[1]],
        vec![v0[0], v1[0]],
        vec![v0[1], v1[1]],
        &[],
    )
    .unwrap();
    let mut sink = MemorySink::new();
    emit_current(&w, &mut sink).unwrap();
    run_until(&mut w, steps, 0, &mut sink, None).unwrap();
    let m = scene.mass[0];
    let u_img = shear_rate * scene.box_y;
    let mut first = None;
    let mut impulse_steps = 0;
    for k in 1..sink.steps.len() {
        let s = StepView::of(&sink.steps[k]);
        if !s.contacts.impulse.is_empty() {
            impulse_steps += 1;
            if first.is_none() {
                first = Some(k);
            }
        }
    }
    let k = first.expect("the grains never collided");
    let s = StepView::of(&sink.steps[k]);
    let (nx, ny, iy) = (s.contacts.nx[0], s.contacts.ny[0], s.contacts.image_y[0]);
    let shift = f64::from(iy) * u_img;
    let u_post =
        (s.grains.vx[1] + shift - s.grains.vx[0]) * nx + (s.grains.vy[1] - s.grains.vy[0]) * ny;
    let last = StepView::of(sink.steps.last().unwrap());
    Outcome {
        u_pre: s.contacts.normal_velocity_pre[0],
        u_post,
        v0: [last.grains.vx[0], last.grains.vy[0]],
        v1: [last.grains.vx[1], last.grains.vy[1]],
        impulse_steps,
        image_y: iy,
        momentum_before: [m * (v0[0] + v1[0]), m * (v0[1] + v1[1])],
        momentum_after: [
            m * (s.grains.vx[0] + s.grains.vx[1]),
            m * (s.grains.vy[0] + s.grains.vy[1]),
        ],
    }
}

#[test]
fn head_on_and_oblique_collisions_obey_newton() {
    for e in [0.0, 0.3, 0.7, 0.92, 1.0] {
        for (label, r1) in [("head-on", [6.5, 6.0]), ("oblique", [6.5, 6.55])] {
            let (r0, v0, v1) = ([5.0, 6.0], [1.0, 0.0], [-1.0, 0.0]);
            let o = collide(e, 0.0, r0, r1, v0, v1, 500);
            assert!(o.u_pre < -0.5, "{label} e={e}: u⁻ = {}", o.u_pre);
            // The single-contact local problem is solved exactly by one Gauss–Seidel update:
            // u⁺ = −e u⁻ to rounding (relative 1e-12 of |u⁻| ~ 1 is ~10⁴ ulps of slack).
            assert!(
                (o.u_post + e * o.u_pre).abs() < 1e-12,
                "{label} e={e}: u⁺ = {}, −e u⁻ = {}",
                o.u_post,
                -e * o.u_pre
            );
            // Impulses are equal and opposite: momentum conserved to rounding.
            for c in 0..2 {
                assert!(
                    (o.momentum_after[c] - o.momentum_before[c]).abs() < 1e-13,
                    "{label} e={e}"
                );
            }
            // One impulse step for a binary collision (the pair separates or stays at rest).
            assert_eq!(o.impulse_steps, 1, "{label} e={e}");
            // Against the exact event-driven collision: CD resolves the collision at the
            // mid-step configuration, overlapped by at most Δt·|u| = 2e-3σ, which tilts the
            // normal by O(Δt|u|/σ) for the oblique case; velocities agree to 5·Δt·|u|² = 1e-2.
            let (x0, x1) = exact_collision(r0, r1, v0, v1, e);
            let tol = if label == "head-on" {
                1e-12
            } else {
                5.0 * L_DT * 4.0
            };
            for c in 0..2 {
                assert!(
                    (o.v0[c] - x0[c]).abs() < tol,
                    "{label} e={e}: v0 {:?} vs exact {x0:?}",
                    o.v0
                );
                assert!(
                    (o.v1[c] - x1[c]).abs() < tol,
                    "{label} e={e}: v1 {:?} vs exact {x1:?}",
                    o.v1
                );
            }
        }
    }
}

#[test]
fn collision_across_the_lees_edwards_boundary() {
    // Grain 0 near the bottom moving down, grain 1 near the top moving up, both on the affine
    // profile in x; they meet through the sheared boundary, where 1's image moves with
    // −γ̇ L_y relative to it. x₁ is chosen so that the image arrives under grain 0.
    let g = 1.0;
    for e in [0.0, 0.5, 1.0] {
        let scene = two_grain_scene(e, g);
        let (ly, lx) = (scene.box_y, scene.box_x);
        let (y0, y1) = (0.6, ly - 0.6);
        let v0 = [g * (y0 - ly / 2.0), -1.0];
        let v1 = [g * (y1 - ly / 2.0), 1.0];
        let v_img = v1[0] - g * ly;
        let tc = 0.1;
        let x0 = 5.0;
        let x1 = (x0 + (v0[0] - v_img) * tc + 0.3).rem_euclid(lx);
        let o = collide(e, g, [x0, y0], [x1, y1], v0, v1, 300);
        assert_eq!(o.image_y, -1, "j's image is below the box");
        assert!(o.u_pre < -1.0);
        assert!(
            (o.u_post + e * o.u_pre).abs() < 1e-12,
            "e={e}: u⁺ {} vs −e u⁻ {}",
            o.u_post,
            -e * o.u_pre
        );
        for c in 0..2 {
            assert!(
                (o.momentum_after[c] - o.momentum_before[c]).abs() < 1e-12,
                "e={e}"
            );
        }
        assert_eq!(o.impulse_steps, 1);
        // Reference: the same collision in the co-moving frame of grain 0 with the image placed
        // explicitly, computed exactly (tolerance as for the oblique case above).
        let (xa, xb) = exact_collision([x0, y0], [x1 - 0.0, y1 - ly], v0, [v_img, v1[1]], e);
        let _ = xa;
        let dvx = o.v1[0] - g * ly - xb[0];
        // Grain 1 did not cross the boundary, so its lab velocity is the image's plus γ̇ L_y.
        assert!(
            dvx.abs() < 2e-2 && (o.v1[1] - xb[1]).abs() < 2e-2,
            "e={e}: {:?} vs {xb:?}",
            o.v1
        );
    }
}

/// Final surface gap of a head-on pair (grains 0 and 1 at x = 5 and 5 + 1 + g0, velocities ±1)
/// after `steps` steps of Δt = L_DT, simulated with `activation`, and the exact event-driven
/// gap at the same time.
fn head_on_final_gap(e: f64, g0: f64, steps: u64, activation: &str) -> (f64, f64) {
    let nu = 2.0 * std::f64::consts::PI / 4.0 / (12.5f64 * 12.5);
    let scene = common::scene(&format!(
        "[grains]\ncount = 2\ndistribution = \"monodisperse\"\n\
         [flow]\npacking_fraction = {nu}\nrestitution = {e}\nshear_rate = 0.0\n\
         [time]\ndt = {L_DT}\nduration = 1.0\n[solver]\nactivation = \"{activation}\"\n"
    ));
    let (x0, x1) = (5.0, 6.0 + g0);
    let mut w = World::from_state(
        &scene,
        0,
        0.0,
        vec![x0, x1],
        vec![6.0, 6.0],
        vec![1.0, -1.0],
        vec![0.0, 0.0],
        &[],
    )
    .unwrap();
    run_until(&mut w, steps, 0, &mut grainflow_sim::NullSink, None).unwrap();
    let v = w.view();
    let gap = v.grains.x[1] - v.grains.x[0] - 1.0;
    // Exact: approach at 2 until contact at t_c = g0/2, then separate at 2e.
    let t = steps as f64 * L_DT;
    let exact = 2.0 * e * (t - 0.5 * g0);
    (gap, exact)
}

#[test]
fn predictive_activation_times_collisions_without_bias() {
    // The time step places every collision at a mid-step; the position error after a
    // collision is (1 + e)|u⁻| (t_c − t_m) (exact event-driven reference). With the overlap
    // law the collision waits for the first mid-step after contact, a delay of Δt/2 on
    // average; with predictive activation it goes to the mid-step nearest to the contact
    // time, so over contact times spread uniformly across a step the mean error vanishes and
    // no error exceeds half a step's worth. 64 phases of the initial gap over one step of
    // approach (2Δt), e = 0.5, |u⁻| = 2: one step's worth is (1 + e)|u⁻|Δt = 3·10⁻³ σ.
    let e = 0.5;
    let scale = (1.0 + e) * 2.0 * L_DT;
    let stats = |activation: &str| {
        let (mut sum, mut max) = (0.0, 0.0f64);
        let phases = 64u32;
        for k in 0..phases {
            let g0 = 0.1 + 2.0 * L_DT * (f64::from(k) + 0.5) / f64::from(phases);
            let (gap, exact) = head_on_final_gap(e, g0, 200, activation);
            sum += gap - exact;
            max = max.max((gap - exact).abs());
        }
        (sum / f64::from(phases) / scale, max / scale)
    };
    let (mean_p, max_p) = stats("predictive");
    let (mean_o, max_o) = stats("overlap");
    eprintln!(
        "error / ((1+e)|u|Δt): predictive mean {mean_p:.4} max {max_p:.4}; overlap mean {mean_o:.4} max {max_o:.4}"
    );
    // Uniform phases: the mean is 0 up to the discreteness of 64 phases (≤ 1/64) and the
    // largest error is half a step's worth (+ 1/64).
    assert!(
        mean_p.abs() < 0.02,
        "predictive: mean error {mean_p} step's worth"
    );
    assert!(max_p < 0.5 + 0.02, "predictive: largest error {max_p}");
    // The overlap law's delay (what predictive activation removes): mean −1/2.
    assert!((mean_o + 0.5).abs() < 0.02, "overlap: mean error {mean_o}");
}

/// Velocities after grain 0 (speed `v` along x) strikes grain 1, behind which grain 2 sits at
/// angle θ from the x axis and surface gap `gap12` (diameter 1; a negative gap is an overlap),
/// in a scene with the given solver keys; `steps` steps of Δt = L_DT from a gap of 3·10⁻⁴ σ
/// between grains 0 and 1 (their impact is in step 1).
fn touching_pair_impact(
    e: f64,
    theta: f64,
    gap12: f64,
    v: f64,
    solver: &str,
    steps: u64,
) -> [[f64; 2]; 3] {
    let nu = 3.0 * std::f64::consts::PI / 4.0 / (12.5f64 * 12.5);
    let scene = common::scene(&format!(
        "[grains]\ncount = 3\ndistribution = \"monodisperse\"\nareal_density = 2.5\n\
         [flow]\npacking_fraction = {nu}\nrestitution = {e}\nshear_rate = 0.0\n\
         [time]\ndt = {L_DT}\nduration = 1.0\n[solver]\n{solver}\n"
    ));
    let (x1, y1) = (5.0 + 1.0 + 3e-4, 6.0);
    let d12 = 1.0 + gap12;
    let (x2, y2) = (x1 + d12 * theta.cos(), y1 + d12 * theta.sin());
    let mut w = World::from_state(
        &scene,
        0,
        0.0,
        vec![5.0, x1, x2],
        vec![6.0, y1, y2],
        vec![v, 0.0, 0.0],
        vec![0.0; 3],
        &[],
    )
    .unwrap();
    run_until(&mut w, steps, 0, &mut grainflow_sim::NullSink, None).unwrap();
    let g = w.view().grains;
    [[g.vx[0], g.vy[0]], [g.vx[1], g.vy[1]], [g.vx[2], g.vy[2]]]
}

#[test]
fn an_impact_on_a_touching_pair_obeys_moreaus_simultaneous_law() {
    // Contact Dynamics resolves the impact on both contacts at once: impulses P ≥ 0 with
    // Newton's law u⁺ = −e u⁻ on the struck contact (0, 1) and u⁺ ≥ 0 on the held one (1, 2),
    // u⁻ = 0 there. For equal masses m, normals n_a = x̂ and n_b = (cos θ, sin θ), both contacts
    // pushed: W P = ((1 + e) v, 0) with W = (1/m) [[2, −c], [−c, 2]], c = cos θ, so
    // P_a = 2 m (1 + e) v / (4 − c²), P_b = c m (1 + e) v / (4 − c²). This is the outcome that
    // soft contacts do not reach at any stiffness (docs/bench/multi_impact): the reference of
    // the comparison there. Event-driven (one binary collision at a time) gives other
    // velocities: at θ = 0, e = 0.5 it leaves grain 0 at +0.203 v instead of 0 (below).
    let v = 1.0;
    for theta_deg in [0.0f64, 30.0, 60.0] {
        for e in [0.01, 0.5, 0.9] {
            let theta = theta_deg.to_radians();
            let c = theta.cos();
            let pa = 2.0 * (1.0 + e) * v / (4.0 - c * c); // per unit mass
            let pb = c * (1.0 + e) * v / (4.0 - c * c);
            let exact = [
                [v - pa, 0.0],
                [pa - pb * c, -pb * theta.sin()],
                [pb * c, pb * theta.sin()],
            ];
            let got = touching_pair_impact(e, theta, -1e-9, v, "tolerance = 1e-12", 5);
            // The solver stops at a relative tolerance of 10⁻¹² (`solver.tolerance`, the quad
            // norm); 1e-9 leaves three decades of slack and is far below the 0.08–0.2 v by which
            // one sweep (checked: grain 0 at 0.246 v instead of 0.327 v at θ = 0, e = 0.01) or
            // the sequential outcome differ.
            for k in 0..3 {
                for a in 0..2 {
                    assert!(
                        (got[k][a] - exact[k][a]).abs() < 1e-9,
                        "θ = {theta_deg}°, e = {e}: grain {k} {:?} against Moreau's {:?}",
                        got[k],
                        exact[k]
                    );
                }
            }
        }
    }
}

#[test]
fn an_impact_on_a_pair_a_gap_apart_is_a_sequence_of_binary_collisions() {
    // With grains 1 and 2 a gap of 10⁻² σ apart (ten steps' travel at v), no step holds both
    // contacts: 0 strikes 1, 1 strikes 2, then 0 catches up with 1 (for e < 1), each a head-on
    // binary collision with Newton's law, exact in one Gauss–Seidel update. The event-driven
    // reference for equal masses: (v₀, v₁) → ((1 − e) v₀ + (1 + e) v₁, (1 + e) v₀ + (1 − e) v₁) / 2
    // when v₀ > v₁. This is the limit both codes reach when the gap is not zero (Δt → 0 here,
    // t_c → 0 in LAMMPS; docs/bench/multi_impact), and it differs from the simultaneous law
    // above by 0.2 v in grain 0's velocity at e = 0.5.
    fn collide(a: f64, b: f64, e: f64) -> (f64, f64) {
        (
            0.5 * ((1.0 - e) * a + (1.0 + e) * b),
            0.5 * ((1.0 + e) * a + (1.0 - e) * b),
        )
    }
    let v = 1.0;
    for (e, steps) in [(0.5, 400), (0.9, 6000)] {
        let (v0, v1) = collide(v, 0.0, e);
        let (v1, v2) = collide(v1, 0.0, e);
        let (v0, v1) = collide(v0, v1, e);
        assert!(v0 <= v1 && v1 <= v2, "e = {e}: no fourth collision");
        let got = touching_pair_impact(e, 0.0, 1e-2, v, "tolerance = 1e-12", steps);
        for (k, want) in [v0, v1, v2].into_iter().enumerate() {
            assert!(
                (got[k][0] - want).abs() < 1e-12 && got[k][1] == 0.0,
                "e = {e}: grain {k} {:?} against the sequential {want}",
                got[k]
            );
        }
    }
}
