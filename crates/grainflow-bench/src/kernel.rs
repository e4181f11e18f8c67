//! `grainflow bench kernel`: the solver's contact update against this machine's limits.
//!
//! The engine's own sweep function ([`grainflow_sim::solver::sweep`], not inlined, so these
//! are the same machine instructions) is timed on four row sets of equal size:
//! - **real, colour order**: the rows of a steady-state step of the dense scene (N = 1000,
//!   ν = 0.8, e = 0) exactly as the engine visits them;
//! - **real, (i, j) order**: the same rows sorted by pair, the order before colouring;
//! - **independent** (throughput limit): synthetic rows in which no two rows within N/2 share
//!   a grain, so the processor can overlap consecutive updates completely;
//! - **chained** (latency limit): every row shares grain 0, so each update waits for the last.
//!
//! Every sweep starts from the same state (rows and bodies copied back: real rows from the
//! step's converged state with the velocities perturbed by 10⁻³ of their rms, so that every
//! impulse-carrying contact corrects its impulse as in the sweeps of a solve; synthetic rows
//! from zero impulses, with the real step's fraction of separating rows clamped at zero) and
//! the copy's own time, measured alone, is subtracted. Memory bandwidth for the rows'
//! footprint and for a buffer far larger than the caches is measured with a plain summing loop.

use std::hint::black_box;
use std::time::Instant;

use anyhow::Result;
use grainflow_sim::rng::Rng;
use grainflow_sim::solver::{Body, Row, sweep};
use grainflow_sim::{NullSink, World, run_until};

use super::Ctx;
use super::report::{self, Spec, Table, sig};

/// Bytes one update moves to or from the caches: the 56-byte row read and its impulse written
/// back, two 32-byte body records read, four velocity components written.
pub const BYTES_PER_UPDATE: f64 = 56.0 + 8.0 + 2.0 * 32.0 + 4.0 * 8.0;
/// Floating-point operations of one update (5 for u, 5 for P, 1 for ΔP, 2 + 8 for the
/// velocities, 6 for the two residual sums).
pub const FLOPS_PER_UPDATE: f64 = 27.0;

/// Best (smallest) seconds of `reps` runs of `f`, each repeated until it lasts `min_secs`.
fn best_time(min_secs: f64, reps: usize, mut f: impl FnMut()) -> (f64, usize) {
    // Calibrate the inner repetition count.
    let mut inner = 1usize;
    loop {
        let t = Instant::now();
        for _ in 0..inner {
            f();
        }
        if t.elapsed().as_secs_f64() > min_secs || inner > 1 << 24 {
            break;
        }
        inner *= 2;
    }
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let t = Instant::now();
        for _ in 0..inner {
            f();
        }
        best = best.min(t.elapsed().as_secs_f64() / inner as f64);
    }
    (best, inner)
}

/// Synthetic rows: a fraction `idle` of them separating (clamped at P = 0, no store), as in
/// the real step; the others approaching, so that every sweep changes their impulse.
fn synthetic(n: usize, m: usize, chained: bool, idle: f64) -> (Vec<Row>, Vec<Body>) {
    let mut rows = Vec::with_capacity(m);
    let mut rng = Rng::new(1, 0);
    let mut rnd = || rng.uniform();
    for k in 0..m {
        let (i, j) = if chained {
            (0, 1 + k % (n - 1))
        } else {
            ((2 * k) % n, (2 * k + 1) % n)
        };
        let a = 2.0 * std::f64::consts::PI * rnd();
        rows.push(Row {
            i: i as u32,
            j: j as u32,
            nx: a.cos(),
            ny: a.sin(),
            mu: 0.5,
            inv_mu: 2.0,
            // Approaching targets raise the impulse from 0; separating ones stay clamped.
            b: if rnd() < idle { -10.0 } else { 0.5 + rnd() },
            p: 0.0,
        });
    }
    let bodies = (0..n)
        .map(|_| Body {
            vx: rnd() - 0.5,
            vy: rnd() - 0.5,
            inv_mass: 1.0,
            pad: 0.0,
        })
        .collect();
    (rows, bodies)
}

/// Seconds per sweep of `rows` over `bodies` with a reset before each sweep, minus the reset.
fn reset_sweep_time(rows0: &[Row], bodies0: &[Body]) -> f64 {
    let (mut rows, mut bodies) = (rows0.to_vec(), bodies0.to_vec());
    let (t_both, _) = best_time(0.05, 7, || {
        rows.copy_from_slice(rows0);
        bodies.copy_from_slice(bodies0);
        black_box(sweep(&mut rows, &mut bodies, 1.0));
    });
    let (t_reset, _) = best_time(0.05, 7, || {
        rows.copy_from_slice(black_box(rows0));
        bodies.copy_from_slice(black_box(bodies0));
        black_box((&rows, &bodies));
    });
    (t_both - t_reset).max(f64::MIN_POSITIVE)
}

/// Read bandwidth (bytes/s) of a summing loop over `bytes` bytes.
fn read_bandwidth(bytes: usize) -> f64 {
    let v = vec![1.0f64; bytes / 8];
    let (t, _) = best_time(0.05, 5, || {
        // Four independent accumulators: limited by loads, not by the add latency.
        let (mut a, mut b, mut c, mut d) = (0.0, 0.0, 0.0, 0.0);
        for q in black_box(&v).chunks_exact(4) {
            a += q[0];
            b += q[1];
            c += q[2];
            d += q[3];
        }
        black_box(a + b + c + d);
    });
    bytes as f64 / t
}

/// Runs the micro-benchmark and writes `kernel.md`.
pub fn run(ctx: &Ctx) -> Result<()> {
    let n = if ctx.quick { 300 } else { 1000 };
    let spec = Spec::sheared(n, 0.8, 0.0, 1e-3, if ctx.quick { 0.05 } else { 0.3 });
    let scene = spec.resolve()?;
    let mut world = World::new(&scene)?;
    run_until(&mut world, scene.total_steps, 0, &mut NullSink, None)?;
    let real: Vec<Row> = world.solver_rows().to_vec();
    let m = real.len();
    let v = world.view();
    let bodies: Vec<Body> = (0..n)
        .map(|k| Body {
            vx: v.grains.vx[k],
            vy: v.grains.vy[k],
            inv_mass: 1.0 / world.mass()[k],
            pad: 0.0,
        })
        .collect();
    // The converged state, velocities perturbed by 10⁻³ of their rms: every contact that
    // carries an impulse corrects it (as in the sweeps of a solve), separating ones stay
    // clamped at zero. The synthetic sets get the same fraction of clamped rows.
    let idle = real.iter().filter(|r| r.p == 0.0).count() as f64 / m as f64;
    let rms = (bodies
        .iter()
        .map(|b| b.vx * b.vx + b.vy * b.vy)
        .sum::<f64>()
        / n as f64)
        .sqrt();
    let mut rng = Rng::new(2, 0);
    let bodies: Vec<Body> = bodies
        .iter()
        .map(|b| Body {
            vx: b.vx + (rng.uniform() - 0.5) * 2e-3 * rms,
            vy: b.vy + (rng.uniform() - 0.5) * 2e-3 * rms,
            ..*b
        })
        .collect();
    let t_colour = reset_sweep_time(&real, &bodies);
    let mut by_pair = real.clone();
    by_pair.sort_by_key(|r| (r.i, r.j));
    let t_pair = reset_sweep_time(&by_pair, &bodies);
    let (ri, bi) = synthetic(n, m, false, idle);
    let t_indep = reset_sweep_time(&ri, &bi);
    let (rc, bc) = synthetic(n, m, true, idle);
    let t_chain = reset_sweep_time(&rc, &bc);
    let footprint = m * std::mem::size_of::<Row>() + n * std::mem::size_of::<Body>();
    let bw_cache = read_bandwidth(footprint.next_power_of_two());
    let bw_dram = read_bandwidth(if ctx.quick { 64 << 20 } else { 512 << 20 });

    let ups = |t: f64| m as f64 / t;
    let mut t = Table::new(&["row set", "ns / update", "updates / s", "× independent"]);
    for (name, secs) in [
        ("real, colour order (the engine)", t_colour),
        ("real, (i, j) order", t_pair),
        ("independent (throughput limit)", t_indep),
        ("chained (latency limit)", t_chain),
    ] {
        t.row(vec![
            name.into(),
            sig(1e9 * secs / m as f64, 3),
            sig(ups(secs), 3),
            sig(ups(secs) / ups(t_indep), 3),
        ]);
    }
    let mut md = report::header(
        "Contact-update micro-benchmark",
        &format!(
            "grainflow bench kernel{}",
            if ctx.quick { " --quick" } else { "" }
        ),
        ctx.quick,
    );
    md.push_str(&format!(
        "Rows: {m} contacts of a steady-state step (N = {n}, ν = 0.8, e = 0, Δt·γ̇ = 10⁻³, after \
         strain {}), {:.0} % of them separating (clamped at P = 0); footprint {} KiB (rows {} B \
         each, bodies {} B each), which fits in L2.\n\n",
        spec.length,
        100.0 * idle,
        footprint / 1024,
        std::mem::size_of::<Row>(),
        std::mem::size_of::<Body>()
    ));
    md.push_str(&t.markdown());
    let achieved = ups(t_colour);
    md.push_str(&format!(
        "\nOne update moves {BYTES_PER_UPDATE} bytes to or from the caches and does \
         {FLOPS_PER_UPDATE} floating-point operations. At the engine's rate that is {} GB/s and \
         {} GFlop/s; the summing loop reads {} GB/s from a {} KiB buffer (cache) and {} GB/s \
         from a {} MiB buffer (memory).\n\n\
         **The engine's sweep runs at {:.0} % of the throughput limit of its own update** (the \
         independent row set, same instructions), and {:.1} × faster than the fully dependent \
         chain. Memory bandwidth is not the limit: the rows and bodies live in L2 and the engine \
         uses {:.0} % of the cache read bandwidth measured here; the update is bound by \
         instruction throughput (loads, bounds checks, the ΔP ≠ 0 branch, ≈ 40 instructions).\n",
        sig(achieved * BYTES_PER_UPDATE / 1e9, 3),
        sig(achieved * FLOPS_PER_UPDATE / 1e9, 3),
        sig(bw_cache / 1e9, 3),
        footprint.next_power_of_two() / 1024,
        sig(bw_dram / 1e9, 3),
        if ctx.quick { 64 } else { 512 },
        100.0 * achieved / ups(t_indep),
        achieved / ups(t_chain),
        100.0 * achieved * BYTES_PER_UPDATE / bw_cache,
    ));
    report::write(&ctx.out, "kernel.md", &md)?;
    Ok(())
}
