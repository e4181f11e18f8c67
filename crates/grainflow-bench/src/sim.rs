//! `grainflow bench sim`: simulator throughput in steady state (issue 3's table), scaling
//! with N, recording overhead, and independent runs on two threads.
//!
//! Steady state: every run is first sheared over a warm-up strain that is not timed, then
//! timed over a measured strain. Contact updates are counted exactly (Σ over steps of
//! sweeps × contacts in the system).

use std::time::Instant;

use anyhow::{Context, Result};
use grainflow_format::WriterOptions;
use grainflow_sim::record::writer_options;
use grainflow_sim::{FnSink, NullSink, ResolvedScene, StepView, World, run_until};

use super::Ctx;
use super::plot::{self, Series};
use super::recorded::{TempPath, paired_overhead, timed_run};
use super::report::{self, Spec, Table, sig};

/// Timed part of one run.
#[derive(Clone, Copy, Debug, Default)]
struct Timed {
    wall: f64,
    steps: u64,
    sweeps: u64,
    updates: u64,
    contacts: u64,
    unconverged: u64,
    max_overlap: f64,
    /// Searches from scratch of the contact search (the Verlet list's builds).
    builds: u64,
}

/// Warms `world` up to step `warm` untimed, then times it to step `until`.
fn timed(world: &mut World, warm: u64, until: u64) -> Result<Timed> {
    run_until(world, warm, 0, &mut NullSink, None)?;
    let mut t = Timed::default();
    let builds = world.search_builds();
    let start = Instant::now();
    run_until(
        world,
        until,
        0,
        &mut FnSink(|s: &StepView<'_>| {
            t.steps += 1;
            t.sweeps += u64::from(s.solver.sweeps);
            t.updates += u64::from(s.solver.sweeps) * u64::from(s.solver.candidates);
            t.contacts += s.contacts.i.len() as u64;
            t.unconverged += u64::from(!s.solver.converged);
            t.max_overlap = t.max_overlap.max(s.solver.max_overlap);
        }),
        None,
    )?;
    t.wall = start.elapsed().as_secs_f64();
    t.builds = world.search_builds() - builds;
    Ok(t)
}

fn steps(strain: f64, dt: f64) -> u64 {
    (strain / dt).round() as u64
}

/// Runs the benchmark and writes `sim.md` and `scaling.png`.
pub fn run(ctx: &Ctx) -> Result<()> {
    let q = ctx.quick;
    let mut md = report::header(
        "Simulator throughput",
        &format!("grainflow bench sim{}", if q { " --quick" } else { "" }),
        q,
    );
    let dt = 1e-3;

    // 1. N = 1000 over ν × e.
    let (n, warm, meas) = if q {
        (200, 0.02, 0.02)
    } else {
        (1000, 0.5, 0.25)
    };
    md.push_str(&format!(
        "## Throughput at N = {n}\n\nBidisperse 1.4, Δt·γ̇ = 10⁻³, tolerance 10⁻⁴ (the defaults), one thread, no \
         recording. Warm-up strain {warm} (untimed), then {meas} strain timed. Contact updates = \
         Σ sweeps × contacts in the solver's system; *steps per list build*: steps over searches \
         from scratch of the contact search's Verlet list (docs/simulator.md).\n\n"
    ));
    let mut t = Table::new(&[
        "ν",
        "e",
        "packing (s)",
        "steps/s",
        "grain-steps/s",
        "contact updates/s",
        "sweeps/step",
        "contacts/step",
        "steps per list build",
        "s per unit strain",
        "max overlap (σ)",
    ]);
    for nu in [0.5, 0.7, 0.8, 0.82] {
        for e in [0.0, 0.5, 0.92] {
            let scene = Spec::sheared(n, nu, e, dt, warm + meas).resolve()?;
            let t0 = Instant::now();
            let mut w = World::new(&scene)?;
            let pack = t0.elapsed().as_secs_f64();
            let r = timed(&mut w, steps(warm, dt), scene.total_steps)?;
            errln!(
                "sim: ν = {nu}, e = {e}: {:.0} steps/s",
                r.steps as f64 / r.wall
            );
            t.row(vec![
                format!("{nu}"),
                format!("{e}"),
                sig(pack, 2),
                sig(r.steps as f64 / r.wall, 3),
                sig(r.steps as f64 * n as f64 / r.wall, 3),
                sig(r.updates as f64 / r.wall, 3),
                sig(r.sweeps as f64 / r.steps as f64, 3),
                sig(r.contacts as f64 / r.steps as f64, 3),
                sig(r.steps as f64 / r.builds.max(1) as f64, 3),
                sig(r.wall / meas, 3),
                sig(r.max_overlap, 2),
            ]);
        }
    }
    md.push_str(&t.markdown());

    // 2. Scaling with N.
    let (ns, warm, meas): (Vec<usize>, f64, f64) = if q {
        (vec![100, 200, 400], 0.01, 0.01)
    } else {
        (vec![250, 1000, 4000, 16000, 64000], 0.2, 0.05)
    };
    md.push_str(&format!(
        "\n## Scaling with N\n\nν = 0.8, e = 0.5, Δt·γ̇ = 10⁻³, warm-up strain {warm}, {meas} \
         strain timed.\n\n"
    ));
    let mut t = Table::new(&[
        "N",
        "steps/s",
        "grain-steps/s",
        "contact updates/s",
        "sweeps/step",
        "s per unit strain",
    ]);
    let mut cost = Vec::new();
    let mut sweeps = Vec::new();
    for &n in &ns {
        let scene = Spec::sheared(n, 0.8, 0.5, dt, warm + meas).resolve()?;
        let mut w = World::new(&scene)?;
        let r = timed(&mut w, steps(warm, dt), scene.total_steps)?;
        errln!("sim: N = {n}: {:.0} steps/s", r.steps as f64 / r.wall);
        let spst = r.sweeps as f64 / r.steps as f64;
        t.row(vec![
            n.to_string(),
            sig(r.steps as f64 / r.wall, 3),
            sig(r.steps as f64 * n as f64 / r.wall, 3),
            sig(r.updates as f64 / r.wall, 3),
            sig(spst, 3),
            sig(r.wall / meas, 3),
        ]);
        cost.push((n as f64, r.wall / meas));
        sweeps.push((n as f64, spst));
    }
    md.push_str(&t.markdown());
    let (a_cost, a_sweeps) = (slope(&cost), slope(&sweeps));
    md.push_str(&format!(
        "\nLeast-squares log–log slopes: cost per unit strain ∝ N^{a_cost:.2}, sweeps per step ∝ \
         N^{a_sweeps:.2} (so the cost per sweep and grain is ∝ N^{:.2}).\n\n![scaling](scaling.png)\n",
        a_cost - a_sweeps - 1.0
    ));
    plot::loglog(
        &ctx.out.join("scaling.png"),
        &format!("Cost per unit strain against N (slope {a_cost:.2})"),
        "N (grains)",
        "wall seconds per unit strain",
        &[Series {
            name: "ν = 0.8, e = 0.5, Δt·γ̇ = 1e-3".into(),
            points: cost.clone(),
            line: true,
            hollow: false,
            colour: None,
        }],
    )?;

    md.push_str(&label_order(ctx)?);

    // 3. Recording overhead.
    md.push_str(&recording_overhead(ctx)?);

    // 4. Independent runs on two threads.
    md.push_str(&threads(ctx)?);

    // 5. The pipeline on one recording: simulate + record, analyse, replay.
    md.push_str(&pipeline(ctx)?);
    report::write(&ctx.out, "sim.md", &md)?;
    Ok(())
}

/// The world in `w`'s state with the grains relabelled: label k takes grain `from[k]`
/// (positions, velocities, warm-start impulses). Built by `World::from_state` also for the
/// identity, so that every variant starts from the same kind of world.
fn relabelled(scene: &ResolvedScene, w: &World, from: &[usize]) -> Result<World> {
    let v = w.view();
    let pick = |a: &[f64]| from.iter().map(|&f| a[f]).collect::<Vec<f64>>();
    let mut to = vec![0u32; from.len()];
    for (k, &f) in from.iter().enumerate() {
        to[f] = k as u32;
    }
    let warm: Vec<(u32, u32, f64)> = w
        .warm_start()
        .into_iter()
        .map(|(i, j, p)| {
            let (a, b) = (to[i as usize], to[j as usize]);
            (a.min(b), a.max(b), p)
        })
        .collect();
    let g = v.grains;
    Ok(World::from_state(
        scene,
        w.step_index(),
        w.time(),
        pick(g.x),
        pick(g.y),
        pick(g.vx),
        pick(g.vy),
        &warm,
    )?)
}

/// A random relabelling within each class (the labels of uniformly placed grains).
fn shuffled(class: &[u64], seed: u64) -> Vec<usize> {
    let mut rng = grainflow_sim::rng::Rng::new(seed, 0);
    let mut from: Vec<usize> = (0..class.len()).collect();
    let mut members: std::collections::BTreeMap<u64, Vec<usize>> = Default::default();
    for (i, &c) in class.iter().enumerate() {
        members.entry(c).or_default().push(i);
    }
    for ids in members.values() {
        let mut perm = ids.clone();
        for k in (1..perm.len()).rev() {
            let r = (rng.uniform() * (k + 1) as f64) as usize;
            perm.swap(k, r.min(k));
        }
        for (&to, &f) in ids.iter().zip(&perm) {
            from[to] = f;
        }
    }
    from
}

/// How much the grains' labels in space order (`packing::space_order`, given at packing
/// time) are worth, and how a long run wears them: from one state, the run's own labels,
/// the labels put in space order afresh, and random labels within each size (what the
/// packing gave before it ordered them), timed in turn.
fn label_order(ctx: &Ctx) -> Result<String> {
    let dt = 1e-3;
    let (cases, meas, reps): (Vec<(usize, f64)>, f64, usize) = if ctx.quick {
        (vec![(400, 0.05)], 0.01, 1)
    } else {
        (vec![(4000, 0.2), (16000, 10.0), (64000, 0.2)], 0.05, 3)
    };
    let mut md = format!(
        "\n### Grain labels in space order\n\nν = 0.8, e = 0.5, Δt·γ̇ = 10⁻³. From {} grains on, \
         the packing labels the grains of each size in space order (strips of one largest \
         diameter, then x; `packing::space_order`); below, at random. From the state after the strain given, three copies that \
         differ only in the labels are timed over {meas} strain each, in turn, {reps} times: the \
         run's own labels (worn by the run), the labels put in space order again, and random \
         labels within each size (the order before 2026-12-21). Contact updates per second, \
         medians.\n\n",
        grainflow_sim::packing::SPACE_ORDER_MIN_GRAINS
    );
    let mut t = Table::new(&[
        "N",
        "after strain",
        "run's labels",
        "space order afresh",
        "random labels",
        "run's / afresh",
        "random / afresh",
    ]);
    for &(n, strain) in &cases {
        let scene =
            Spec::sheared(n, 0.8, 0.5, dt, strain + meas * (reps as f64 + 1.0)).resolve()?;
        let mut w = World::new(&scene)?;
        run_until(&mut w, steps(strain, dt), 0, &mut NullSink, None)?;
        let class = scene.distribution.exchange_classes(&scene.diameter);
        let v = w.view();
        let strip = scene.max_diameter();
        let orders = [
            (0..n).collect::<Vec<usize>>(),
            grainflow_sim::packing::space_order(v.grains.x, v.grains.y, &class, strip),
            shuffled(&class, 5),
        ];
        let worlds: Vec<World> = orders
            .iter()
            .map(|from| relabelled(&scene, &w, from))
            .collect::<Result<_>>()?;
        let mut rate: Vec<Vec<f64>> = vec![Vec::new(); worlds.len()];
        let start = w.step_index();
        for _ in 0..reps {
            for (k, base) in worlds.iter().enumerate() {
                let mut c = base.clone();
                let r = timed(&mut c, start, start + steps(meas, dt))?;
                rate[k].push(r.updates as f64 / r.wall);
            }
        }
        let med: Vec<f64> = rate.iter_mut().map(|r| median(r)).collect();
        errln!(
            "sim: labels at N = {n} after {strain} strain: run's {:.3e}, afresh {:.3e}, random {:.3e} updates/s",
            med[0],
            med[1],
            med[2]
        );
        t.row(vec![
            n.to_string(),
            format!("{strain}"),
            sig(med[0], 3),
            sig(med[1], 3),
            sig(med[2], 3),
            format!("{:.2}", med[0] / med[1]),
            format!("{:.2}", med[2] / med[1]),
        ]);
    }
    md.push_str(&t.markdown());
    Ok(md)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

/// Least-squares slope of log y against log x.
fn slope(p: &[(f64, f64)]) -> f64 {
    let n = p.len() as f64;
    let (mx, my) = p.iter().fold((0.0, 0.0), |a, &(x, y)| {
        (a.0 + x.ln() / n, a.1 + y.ln() / n)
    });
    let (sxy, sxx) = p.iter().fold((0.0, 0.0), |a, &(x, y)| {
        (
            a.0 + (x.ln() - mx) * (y.ln() - my),
            a.1 + (x.ln() - mx).powi(2),
        )
    });
    sxy / sxx
}

/// Runs a copy of `world` to step `until`, unrecorded (`level` `None`) or recorded at zstd
/// `level` into `path`; returns the wall time and the file's bytes.
fn record_run(
    world: &World,
    scene: &ResolvedScene,
    text: &str,
    until: u64,
    level: Option<i32>,
    path: &TempPath,
) -> Result<(f64, u64)> {
    let opts = level.map(|l| WriterOptions {
        compression_level: l,
        ..writer_options(scene)
    });
    let encoding = level.map(|_| scene.record.encoding());
    let wall = timed_run(world, scene, text, until, encoding, opts.as_ref(), &path.0)?;
    let bytes = if level.is_some() {
        std::fs::metadata(&path.0)
            .with_context(|| format!("{}", path.0.display()))?
            .len()
    } else {
        0
    };
    Ok((wall, bytes))
}

fn recording_overhead(ctx: &Ctx) -> Result<String> {
    let (n, warm, blocks, block_steps) = if ctx.quick {
        (200, 0.02, 4, 50)
    } else {
        (1000, 0.3, 16, 200)
    };
    let dt = 1e-3;
    let mut md = format!(
        "\n## Recording overhead\n\nFrom the same state (N = {n}, after {warm} strain), one \
         recording of every step (the default compact encoding and chunks, zstd on one \
         background thread) of {blocks} blocks of {block_steps} steps, and beside each block the \
         same block again without a sink, the two adjacent in time (which goes first \
         alternates; the method of `grainflow bench format`, docs/format.md \"Writer \
         overhead\"), at three compression levels. × = Σ recorded / Σ unrecorded block time, ± \
         the standard error from the blocks' spread. The simulating thread's CPU × is the same \
         ratio of that thread's time on a core (what recording costs it itself: the copy of \
         each step, and whatever slows its instructions while the recorder runs beside it); \
         steal is the time the hypervisor took from the machine's CPUs during the blocks, as a \
         share of their wall time (1 = one CPU's worth; `/proc/stat`, 10 ms ticks), which the \
         thread's CPU time leaves out. Where the wall-time ratio exceeds the thread's CPU ratio, \
         the thread was off its core for the rest: stolen by the hypervisor, waiting for a \
         core, or blocked on a full channel to the recorder.\n\n"
    );
    let mut t = Table::new(&[
        "scene",
        "writer",
        "unrecorded (ms/step)",
        "× no recording",
        "median block ×",
        "simulating thread's CPU ×",
        "steal, recorded / unrecorded",
        "bytes/step",
    ]);
    for (nu, e) in [(0.8, 0.5), (0.7, 0.92)] {
        let spec = Spec::sheared(n, nu, e, dt, warm);
        let text = spec.toml();
        let scene = spec.resolve()?;
        let mut world = World::new(&scene)?;
        run_until(&mut world, steps(warm, dt), 0, &mut NullSink, None)?;
        let path = TempPath::recording();
        for (name, level) in [("zstd 1 (default)", 1), ("zstd 3", 3), ("uncompressed", 0)] {
            let opts = WriterOptions {
                compression_level: level,
                ..writer_options(&scene)
            };
            let o = paired_overhead(&world, &scene, &text, &opts, &path.0, blocks, block_steps)?;
            t.row(vec![
                format!("ν = {nu}, e = {e}"),
                name.into(),
                sig(o.seconds_per_step * 1e3, 3),
                format!("{} ± {}", sig(o.ratio, 3), sig(o.error, 1)),
                sig(o.median, 3),
                sig(o.thread_cpu_ratio, 3),
                format!(
                    "{} / {}",
                    sig(o.steal_recorded, 2),
                    sig(o.steal_unrecorded, 2)
                ),
                sig(o.bytes_per_step, 3),
            ]);
        }
    }
    md.push_str(&t.markdown());
    Ok(md)
}

fn threads(ctx: &Ctx) -> Result<String> {
    let (n, strain) = if ctx.quick { (200, 0.02) } else { (1000, 0.2) };
    let specs: Vec<Spec> = (1..=2)
        .map(|seed| {
            let mut s = Spec::sheared(n, 0.8, 0.5, 1e-3, strain);
            s.seed = seed;
            s
        })
        .collect();
    let scenes: Vec<ResolvedScene> = specs.iter().map(Spec::resolve).collect::<Result<_>>()?;
    let worlds: Vec<World> = scenes.iter().map(World::new).collect::<Result<_, _>>()?;
    let run_one = |w: &World, s: &ResolvedScene| -> Result<World> {
        let mut w = w.clone();
        run_until(&mut w, s.total_steps, 0, &mut NullSink, None)?;
        Ok(w)
    };
    let t0 = Instant::now();
    let seq: Vec<World> = worlds
        .iter()
        .zip(&scenes)
        .map(|(w, s)| run_one(w, s))
        .collect::<Result<_>>()?;
    let t_seq = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let jobs: Vec<(&World, &ResolvedScene)> = worlds.iter().zip(&scenes).collect();
    let par: Vec<World> = super::parallel_map(2, &jobs, |&(w, s)| run_one(w, s))
        .into_iter()
        .collect::<Result<_>>()?;
    let t_par = t0.elapsed().as_secs_f64();
    let same = seq.iter().zip(&par).all(|(a, b)| {
        let (a, b) = (a.view(), b.view());
        a.grains
            .x
            .iter()
            .zip(b.grains.x)
            .all(|(p, q)| p.to_bits() == q.to_bits())
            && a.grains
                .vx
                .iter()
                .zip(b.grains.vx)
                .all(|(p, q)| p.to_bits() == q.to_bits())
    });
    Ok(format!(
        "\n## Threads\n\nA run uses one thread unless `--threads` divides the sweeps of a \
         large system (at least 4096 contacts; `grainflow bench parallel` measures it; on 2 \
         cores it gains little). What parallelises well is \
         independent runs (seeds, grid points of `grainflow bench error`, scenes of a study), \
         and analysis/compression next to a run. Two runs (N = {n}, {strain} strain, seeds 1 \
         and 2): sequential {} s, on two threads at once {} s, speed-up **{}** on this machine \
         (2 cores; other jobs share them). Final states of the threaded runs bitwise equal to the \
         sequential ones: **{}**.\n",
        sig(t_seq, 3),
        sig(t_par, 3),
        sig(t_seq / t_par, 3),
        if same { "yes" } else { "NO" }
    ))
}

/// Simulation (with and without recording), analysis and replay of the same run, timed in one
/// process one after the other: for three flows (dense inelastic, the sample's, dilute nearly
/// elastic), since the simulator's cost per step varies several-fold between them and the
/// analysis's much less (measured: 5× against 3×).
fn pipeline(ctx: &Ctx) -> Result<String> {
    let (n, warm, meas) = if ctx.quick {
        (200, 0.02, 0.05)
    } else {
        (1000, 0.3, 1.0)
    };
    let dt = 1e-3;
    let stem =
        std::env::temp_dir().join(format!("grainflow-bench-pipeline-{}", std::process::id()));
    let rec_path = TempPath(stem.with_extension("mcap"));
    let rrd_path = TempPath(stem.with_extension("rrd"));
    let mut t = Table::new(&[
        "flow",
        "stage",
        "wall (s)",
        "steps/s",
        "× simulation with recording",
    ]);
    let mut sample_line = String::new();
    for (nu, e) in [(0.8, 0.0), (0.8, 0.5), (0.7, 0.92)] {
        let spec = Spec::sheared(n, nu, e, dt, warm + meas);
        let text = spec.toml();
        let scene = spec.resolve()?;
        let mut world = World::new(&scene)?;
        run_until(&mut world, steps(warm, dt), 0, &mut NullSink, None)?;
        let (t_null, _) = record_run(&world, &scene, &text, scene.total_steps, None, &rec_path)?;
        let (t_rec, bytes) =
            record_run(&world, &scene, &text, scene.total_steps, Some(1), &rec_path)?;
        let recorded = scene.total_steps - steps(warm, dt) + 1;

        let opts = grainflow_analysis::AnalysisOptions::default();
        let analyse = || -> Result<(f64, u64)> {
            let t0 = Instant::now();
            let run = grainflow_analysis::analyze_run(&rec_path.0, &opts)?;
            Ok((t0.elapsed().as_secs_f64(), run.steps_analysed))
        };
        let (t_an, analysed) = analyse()?;
        // The same run stored uncompressed (`compression_level = 0`), analysed again.
        let (t_rec0, bytes0) =
            record_run(&world, &scene, &text, scene.total_steps, Some(0), &rec_path)?;
        let (t_an0, _) = analyse()?;
        let mut rows = vec![
            ("simulate, no recording".to_owned(), t_null, recorded),
            ("simulate + record (zstd 1)".to_owned(), t_rec, recorded),
            (
                "analyse (all observables, 2 threads)".to_owned(),
                t_an,
                analysed,
            ),
            (
                format!(
                    "simulate + record uncompressed ({} bytes/step)",
                    sig(bytes0 as f64 / recorded as f64, 3)
                ),
                t_rec0,
                recorded,
            ),
            (
                "analyse the uncompressed recording".to_owned(),
                t_an0,
                analysed,
            ),
        ];
        if e == 0.5 {
            // The replay reads the default (zstd 1) recording, written again.
            record_run(&world, &scene, &text, scene.total_steps, Some(1), &rec_path)?;
            let rec = grainflow_format::Recording::open(&rec_path.0)?;
            let t0 = Instant::now();
            let rs = grainflow_replay::replay(
                &rec,
                &grainflow_replay::Target::Save(rrd_path.0.clone()),
                &grainflow_replay::ReplayOptions::default(),
            )?;
            let t_re = t0.elapsed().as_secs_f64();
            let rrd_bytes = std::fs::metadata(&rrd_path.0).map_or(0, |m| m.len());
            rows.push(("replay to .rrd (default stride)".to_owned(), t_re, rs.steps));
            sample_line = format!(
                " The replay (ν = 0.8, e = 0.5 only) writes {} frames at stride {}, {} bytes/frame.",
                rs.frames,
                rs.stride,
                sig(rrd_bytes as f64 / rs.frames.max(1) as f64, 3),
            );
        }
        for (name, wall, count) in rows {
            t.row(vec![
                format!(
                    "ν = {nu}, e = {e} ({} bytes/step)",
                    sig(bytes as f64 / recorded as f64, 3)
                ),
                name,
                sig(wall, 3),
                sig(count as f64 / wall, 3),
                sig(wall / t_rec, 3),
            ]);
        }
    }
    Ok(format!(
        "\n## Simulate, analyse, replay\n\nOne recording per flow (N = {n}, {} steps after {warm} \
         strain of warm-up), then `analyze_run` with the default options (velocity correlation \
         every 5 steps, C(ℓ) every 10) and `replay` to an .rrd with the default options, one \
         after the other in this process. The simulator runs on one thread (plus the recorder \
         thread when recording), the analysis on two.{sample_line}\n\n{}",
        steps(meas, dt) + 1,
        t.markdown()
    ))
}
