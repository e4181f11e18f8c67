//! `grainflow bench parallel`: the colour-parallel solve ([`grainflow_sim::parallel`]) on one
//! and two threads, its parallel fraction, Amdahl's bound for more threads, and how the recorder shares the
//! cores.
//!
//! Each scene is warmed up on one thread, then the same block of steps is run from that state
//! on 1 and 2 solver threads, alternately, `REPS` times each; the report takes each count's
//! best block (the machine's other jobs only ever slow a block down). Every block's end state
//! is compared bit for bit with the one-thread block's. The world's own clock of the sweeps
//! ([`World::solve_time`]) splits a step into the solve, which the threads share, and the
//! rest (contact detection, system build, colouring, integration), which runs on one thread.

use std::time::Instant;

use anyhow::{Result, bail};
use grainflow_sim::parallel;
use grainflow_sim::record::writer_options;
use grainflow_sim::solver::{self, Controller};
use grainflow_sim::{FnSink, NullSink, StepView, World, run_until};
use serde::Serialize;

use super::Ctx;
use super::recorded::{TempPath, paired_overhead};
use super::report::{self, Spec, Table, sig};
use super::sched::steal_s;

/// Blocks per thread count.
const REPS: usize = 3;

/// One thread count's best block.
#[derive(Clone, Copy, Debug, Default, Serialize)]
struct Block {
    threads: usize,
    /// Wall seconds per step.
    step_s: f64,
    /// Of which in the sweeps.
    solve_s: f64,
}

/// One scene's measurement.
#[derive(Clone, Debug, Serialize)]
struct Point {
    n: usize,
    nu: f64,
    e: f64,
    steps: u64,
    /// Mean rows (contacts in the system) per step, and mean sweeps.
    rows: f64,
    sweeps: f64,
    /// Phases of the last step's plan: shared, all; fraction of rows in shared phases.
    parallel_phases: usize,
    phases: usize,
    parallel_rows: f64,
    one: Block,
    two: Block,
    /// Steal of all CPUs over every block on one and on two threads, as a share of the
    /// blocks' wall time (1 = one CPU's worth; [`crate::sched::steal_s`]): what the hypervisor
    /// took while the run wanted the cores.
    steal: [f64; 2],
    /// Throughput of two one-thread copies of the block run at once on two threads, over one
    /// copy alone: what the machine's second core gives to this very work when nothing is
    /// shared (the ceiling of any division of one run).
    two_copies: f64,
    /// Seconds per row update of the solve alone: sequential sweep, plan on 1 and 2 threads,
    /// two copies of the sequential sweep at once (per update of either), the twin system
    /// ([`parallel::Plan::twin`]) on 1 and 2 threads (per update of the real rows).
    kernel: [f64; 6],
}

impl Point {
    /// Barrier passes per step (one per phase per sweep).
    fn barriers(&self) -> f64 {
        self.phases as f64 * self.sweeps
    }
    /// The solve's share of a one-thread step: the parallel fraction of the step.
    fn solve_fraction(&self) -> f64 {
        self.one.solve_s / self.one.step_s
    }
    /// What dividing costs per phase on two threads: the two-thread solve's time beyond an
    /// ideal division (shared rows halved, serial phases as on one thread), per barrier pass.
    fn loss_per_phase_s(&self) -> f64 {
        let w = self.one.solve_s;
        let shared = w * self.parallel_rows;
        (self.two.solve_s - shared / 2.0 - (w - shared)) / self.barriers()
    }
    /// Amdahl's speed-up of a step on `p` threads with the solve divided ideally (no cost of
    /// dividing): the rest of the step and the serial phases as on one thread.
    fn amdahl(&self, p: f64) -> f64 {
        let f = self.solve_fraction() * self.parallel_rows;
        1.0 / ((1.0 - f) + f / p)
    }
}

/// The state bits that must not depend on the thread count.
fn state_bits(w: &World) -> Vec<u64> {
    let v = w.view();
    let g = v.grains;
    g.x.iter()
        .chain(g.y)
        .chain(g.vx)
        .chain(g.vy)
        .chain(v.contacts.impulse)
        .map(|a| a.to_bits())
        .chain([v.solver.residual.to_bits(), u64::from(v.solver.sweeps)])
        .collect()
}

/// The scene's measurement; `Err(rows)` if its system is below the parallel solve's threshold
/// (it solves sequentially, whatever the threads).
fn measure(ctx: &Ctx, n: usize, nu: f64, e: f64) -> Result<std::result::Result<Point, usize>> {
    let (warm, steps) = if ctx.quick {
        (0.03, 20)
    } else if n > 8000 {
        (0.1, 40)
    } else {
        (0.1, 100)
    };
    let spec = Spec::sheared(n, nu, e, 1e-3, warm);
    let scene = spec.resolve()?;
    let mut start = World::new(&scene)?;
    start.set_threads(1);
    run_until(&mut start, scene.total_steps, 0, &mut NullSink, None)?;
    // The plan of the step after the warm-up, as the engine builds it.
    let mut last = start.clone();
    run_until(&mut last, start.step_index() + 1, 0, &mut NullSink, None)?;
    let rows_last = last.solver_rows().len();
    let Some(plan) = last.solver_plan() else {
        return Ok(Err(rows_last));
    };
    let (parallel_phases, phases) = plan.phase_counts();
    let parallel_rows = plan.parallel_rows() as f64 / rows_last as f64;
    let kernel = solve_alone(&last);
    let until = start.step_index() + steps;
    let mut best = [Block::default(); 2];
    let (mut rows, mut sweeps) = (0u64, 0u64);
    let (mut steal, mut walls) = ([0.0; 2], [0.0; 2]);
    let mut reference: Option<Vec<u64>> = None;
    for rep in 0..REPS {
        for (k, threads) in [1usize, 2].into_iter().enumerate() {
            let mut w = start.clone();
            w.set_threads(threads);
            let solve0 = w.solve_time();
            let (mut r, mut s) = (0u64, 0u64);
            let mut sink = FnSink(|v: &StepView<'_>| {
                r += u64::from(v.solver.candidates);
                s += u64::from(v.solver.sweeps);
            });
            let steal0 = steal_s();
            let t0 = Instant::now();
            run_until(&mut w, until, 0, &mut sink, None)?;
            let wall = t0.elapsed().as_secs_f64();
            steal[k] += steal_s() - steal0;
            walls[k] += wall;
            let solve = (w.solve_time() - solve0).as_secs_f64();
            let b = Block {
                threads,
                step_s: wall / steps as f64,
                solve_s: solve / steps as f64,
            };
            if rep == 0 && k == 0 {
                (rows, sweeps) = (r, s);
            }
            if best[k].step_s == 0.0 || b.step_s < best[k].step_s {
                best[k] = b;
            }
            let bits = state_bits(&w);
            match &reference {
                None => reference = Some(bits),
                Some(r) if *r != bits => {
                    bail!("N = {n}, ν = {nu}, e = {e}: {threads} threads changed the state bits")
                }
                Some(_) => {}
            }
        }
    }
    // The machine's ceiling: two independent copies at once against one alone (best of REPS).
    let (mut alone, mut pair) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..REPS {
        let mut w = start.clone();
        let t0 = Instant::now();
        run_until(&mut w, until, 0, &mut NullSink, None)?;
        alone = alone.min(t0.elapsed().as_secs_f64());
        let mut copies = [start.clone(), start.clone()];
        let t0 = Instant::now();
        std::thread::scope(|s| {
            for w in &mut copies {
                s.spawn(move || run_until(w, until, 0, &mut NullSink, None).map(|_| ()));
            }
        });
        pair = pair.min(t0.elapsed().as_secs_f64());
    }
    Ok(Ok(Point {
        n,
        nu,
        e,
        steps,
        rows: rows as f64 / steps as f64,
        sweeps: sweeps as f64 / steps as f64,
        parallel_phases,
        phases,
        parallel_rows,
        one: best[0],
        two: best[1],
        steal: [steal[0] / walls[0], steal[1] / walls[1]],
        two_copies: 2.0 * alone / pair,
        kernel,
    }))
}

/// The solve alone on one step's rows: seconds per row update of `SWEEPS` sweeps from the
/// step's converged state (perturbed as in `grainflow bench kernel`), best of `REPS_ALONE`:
/// the sequential [`solver::sweep`], the plan on one thread, the plan on two.
fn solve_alone(world: &World) -> [f64; 6] {
    const SWEEPS: u32 = 40;
    const REPS_ALONE: usize = 15;
    let Some(plan) = world.solver_plan() else {
        return [f64::NAN; 6];
    };
    let plan = plan.clone();
    let rows0 = world.solver_rows().to_vec();
    let mut bodies0 = world.solver_bodies().to_vec();
    let mut rng = grainflow_sim::rng::Rng::new(3, 0);
    for b in &mut bodies0 {
        b.vx += 1e-3 * rng.normal();
        b.vy += 1e-3 * rng.normal();
    }
    let updates = f64::from(SWEEPS) * rows0.len() as f64;
    let (twin_plan, twin_rows, twin_bodies) = plan.twin(&rows0, &bodies0);
    let mut best = [f64::INFINITY; 6];
    let mut pool = parallel::Pool::default();
    for _ in 0..REPS_ALONE {
        for (k, best) in best.iter_mut().enumerate() {
            let (mut rows, mut bodies) = (rows0.clone(), bodies0.clone());
            let ctl = Controller::fixed(1.0, 0.0, SWEEPS);
            let t0 = Instant::now();
            match k {
                0 => {
                    solver::solve(&mut rows, &mut bodies, 1.0, 0.0, SWEEPS);
                }
                4 | 5 => {
                    // The twin system: twice the updates (padding rows aside), no body shared.
                    let (mut r, mut b) = (twin_rows.clone(), twin_bodies.clone());
                    let t0 = Instant::now();
                    parallel::solve(&twin_plan, &mut r, &mut b, ctl, k - 3, &mut pool);
                    *best = best.min(t0.elapsed().as_secs_f64() / (2.0 * updates));
                    continue;
                }
                3 => {
                    let (mut r2, mut b2) = (rows0.clone(), bodies0.clone());
                    let t0 = Instant::now();
                    std::thread::scope(|s| {
                        s.spawn(|| solver::solve(&mut r2, &mut b2, 1.0, 0.0, SWEEPS));
                        solver::solve(&mut rows, &mut bodies, 1.0, 0.0, SWEEPS);
                    });
                    *best = best.min(t0.elapsed().as_secs_f64() / (2.0 * updates));
                    continue;
                }
                _ => {
                    parallel::solve(&plan, &mut rows, &mut bodies, ctl, k, &mut pool);
                }
            }
            *best = best.min(t0.elapsed().as_secs_f64() / updates);
        }
    }
    best
}

/// Recording beside the solver threads: the paired overhead of `grainflow bench sim` (blocks
/// recorded and unrecorded, adjacent in time) on 1 and 2 solver threads.
fn recording(ctx: &Ctx) -> Result<String> {
    let n = if ctx.quick { 4000 } else { 16000 };
    // 6 blocks of 20 steps after 0.05 strain (until 2026-12-21) gave two-thread steps of 0.94 ×
    // and 2.0 × the one-thread step in two runs of the same build: too short to read.
    let (blocks, block_steps) = if ctx.quick { (2, 5) } else { (10, 40) };
    let spec = Spec::sheared(n, 0.8, 0.5, 1e-3, if ctx.quick { 0.01 } else { 0.1 });
    let text = spec.toml();
    let scene = spec.resolve()?;
    let mut world = World::new(&scene)?;
    world.set_threads(1);
    run_until(&mut world, scene.total_steps, 0, &mut NullSink, None)?;
    let path = TempPath::recording();
    let mut t = Table::new(&[
        "solver threads",
        "unrecorded (ms/step)",
        "recorded × unrecorded",
        "median block ×",
    ]);
    for threads in [1, 2] {
        let mut w = world.clone();
        w.set_threads(threads);
        let o = paired_overhead(
            &w,
            &scene,
            &text,
            &writer_options(&scene),
            &path.0,
            blocks,
            block_steps,
        )?;
        t.row(vec![
            threads.to_string(),
            sig(o.seconds_per_step * 1e3, 3),
            format!("{} ± {}", sig(o.ratio, 3), sig(o.error, 1)),
            sig(o.median, 3),
        ]);
    }
    Ok(format!(
        "## Recording beside the solver threads\n\nN = {n}, ν = 0.8, e = 0.5, Δt·γ̇ = 10⁻³, the \
         default recording (compact, zstd 1 on a worker thread of the writer, the recorder on a \
         thread of its own): {blocks} blocks of {block_steps} steps recorded, each beside the \
         same block unrecorded (`grainflow bench sim`'s paired method).\n\n{}\n",
        t.markdown()
    ))
}

/// Runs the benchmark and writes `parallel.md` and `parallel.json`.
pub fn run(ctx: &Ctx) -> Result<()> {
    let ns: &[usize] = if ctx.quick { &[4000] } else { &[4000, 16000] };
    let scenes: &[(f64, f64)] = if ctx.quick {
        &[(0.8, 0.0)]
    } else {
        &[(0.8, 0.0), (0.8, 0.5), (0.82, 0.0), (0.7, 0.5)]
    };
    let (mut points, mut sequential) = (Vec::new(), Vec::new());
    for &n in ns {
        for &(nu, e) in scenes {
            errln!("parallel: N = {n}, ν = {nu}, e = {e}");
            match measure(ctx, n, nu, e)? {
                Ok(p) => points.push(p),
                Err(rows) => sequential.push(format!("N = {n}, ν = {nu}, e = {e} ({rows} rows)")),
            }
        }
    }
    let mut md = report::header(
        "Parallel solve: one and two threads",
        &ctx.command("parallel"),
        ctx.quick,
    );
    md.push_str(&format!(
        "The sweeps of a step share the threads colour class by colour class \
         (docs/simulator.md, \"Parallel solve\"); everything else in a step runs on one thread. \
         Δt·γ̇ = 10⁻³, tolerance 10⁻⁴, bidisperse 1:1.4, seed 1; each scene warmed up to strain \
         0.1 on one thread, then the same block of steps run {REPS} times per thread count, \
         alternating; best block per count. Every block ended in the same state bits as the \
         one-thread block (positions, velocities, impulses, residual, sweeps): the run checks \
         it and fails otherwise.\n\n"
    ));
    let mut t = Table::new(&[
        "N",
        "ν",
        "e",
        "rows",
        "sweeps",
        "shared phases / all",
        "rows shared",
        "ms/step, 1 thread",
        "solve share f",
        "solve ×, 2 threads",
        "step ×, 2 threads",
        "loss per phase (µs)",
        "two copies at once ×",
        "steal, 1 / 2 threads",
    ]);
    for p in &points {
        t.row(vec![
            p.n.to_string(),
            p.nu.to_string(),
            p.e.to_string(),
            sig(p.rows, 3),
            sig(p.sweeps, 3),
            format!("{} / {}", p.parallel_phases, p.phases),
            format!("{} %", sig(100.0 * p.parallel_rows, 3)),
            sig(p.one.step_s * 1e3, 3),
            sig(p.solve_fraction(), 2),
            sig(p.one.solve_s / p.two.solve_s, 3),
            format!("**{}**", sig(p.one.step_s / p.two.step_s, 3)),
            sig(p.loss_per_phase_s() * 1e6, 2),
            sig(p.two_copies, 3),
            format!("{} / {}", sig(p.steal[0], 2), sig(p.steal[1], 2)),
        ]);
    }
    md.push_str(&t.markdown());
    if !sequential.is_empty() {
        md.push_str(&format!(
            "\nBelow the parallel solve's {} rows, hence solved sequentially on any thread count \
             and not in the table: {}.\n",
            parallel::PARALLEL_MIN_ROWS,
            sequential.join("; ")
        ));
    }
    md.push_str(
        "\n*rows*: contacts in the system per step; *shared phases*: colour classes of at least \
         64 rows, divided among the threads (runs of smaller ones are swept by one thread); *solve \
         share f*: the sweeps' share of a one-thread step; *loss per phase*: the two-thread \
         solve's time beyond an ideal division (shared rows halved, serial phases as on one \
         thread), per phase of a sweep: the barrier, the rows across the threads' bands whose \
         bodies move between the cores' caches, and whatever the machine's second core lacks \
         (below); *two copies at once*: throughput of two independent one-thread copies of the \
         block run at once, over one copy alone; *steal*: the time the hypervisor took from \
         the machine's CPUs during all blocks on one and on two threads, as a share of their \
         wall time (1 = one CPU's worth, `/proc/stat` in 10 ms ticks): on a virtual machine \
         whose host is busy, the second core's work can cost the first its time.\n\n## Scaling model\n\nAmdahl's law with \
         the measured parallel fraction (the solve's share f times its rows in shared phases): \
         a step on p threads with the solve divided at no cost, S(p) = 1/((1 − f) + f/p). It \
         is an upper bound: the measured two-thread step is below it by the loss per phase \
         above, which this machine cannot separate into the barrier, the border traffic and \
         the second core's shortfall. No machine here has more than two cores: every column \
         but the first is the model's.\n\n",
    );
    let mut m = Table::new(&["N", "ν", "e", "2 (measured)", "2", "4", "16", "64", "∞"]);
    for p in &points {
        m.row(vec![
            p.n.to_string(),
            p.nu.to_string(),
            p.e.to_string(),
            sig(p.one.step_s / p.two.step_s, 3),
            sig(p.amdahl(2.0), 3),
            sig(p.amdahl(4.0), 3),
            sig(p.amdahl(16.0), 3),
            sig(p.amdahl(64.0), 3),
            sig(p.amdahl(f64::INFINITY), 3),
        ]);
    }
    md.push_str(&m.markdown());
    md.push_str(
        "\n## The solve alone\n\nOne step's rows (the step after the warm-up) swept 40 times from \
         its converged state with the velocities perturbed by 10⁻³ (as in `grainflow bench \
         kernel`), best of 15, nanoseconds of wall time per row update: the sequential sweep \
         (as smaller systems run it) on the same rows, the plan on one and on two threads, and two independent copies \
         of the sequential sweep at once on two threads (the machine's ceiling for this \
         kernel: nothing shared but the machine). *Twin*: two disjoint copies of the system in \
         one plan, the same phases and barriers, each thread owning one copy, so no row \
         crosses the threads' bands (`Plan::twin`; per update of the real rows, the padding \
         rows that align the second copy to a chunk not counted): what the division costs \
         without the border traffic.\n\n",
    );
    let mut k = Table::new(&[
        "N",
        "ν",
        "e",
        "sequential",
        "plan, 1 thread",
        "plan, 2 threads",
        "two copies at once",
        "plan 2 / 1 ×",
        "copies ×",
        "twin, 1 thread",
        "twin, 2 threads",
        "twin 2 / 1 ×",
    ]);
    for p in &points {
        let [seq, one, two, copies, twin1, twin2] = p.kernel;
        k.row(vec![
            p.n.to_string(),
            p.nu.to_string(),
            p.e.to_string(),
            sig(seq * 1e9, 3),
            sig(one * 1e9, 3),
            sig(two * 1e9, 3),
            sig(copies * 1e9, 3),
            sig(one / two, 3),
            sig(seq / copies, 3),
            sig(twin1 * 1e9, 3),
            sig(twin2 * 1e9, 3),
            sig(twin1 / twin2, 3),
        ]);
    }
    md.push_str(&k.markdown());
    md.push('\n');
    md.push_str(&recording(ctx)?);
    md.push_str(&format!(
        "\n1-minute load average {} at the end.\n",
        sig(report::load_average(), 2)
    ));
    report::write(&ctx.out, "parallel.md", &md)?;
    report::write(
        &ctx.out,
        "parallel.json",
        &serde_json::to_string_pretty(&points)?,
    )?;
    Ok(())
}
