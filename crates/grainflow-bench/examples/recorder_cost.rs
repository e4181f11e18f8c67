//! Where the recording overhead goes: the same stretch of a warmed-up run timed with no sink,
//! with a sink that only copies each step (what the simulator thread does for the recorder),
//! and with the recorder writing compact and full recordings to a file, compressed or not,
//! interleaved, best of REPS repetitions. First, the recorder's own work per step, alone: the
//! same steps collected, then written into memory with nothing else running.
//!
//! Beside each wall time: the CPU time of the whole process; the simulating thread's time on a
//! core (`CLOCK_THREAD_CPUTIME_ID`) and waiting for one (`/proc/thread-self/schedstat`), its
//! migrations, voluntary and involuntary switches, minor faults and system ticks
//! (`/proc/thread-self/sched`, `stat`);
//! and each CPU's steal ticks (`/proc/stat`: time the hypervisor ran something else while the
//! CPU wanted to run). Wall time minus time on a core and in the run queue is time the thread
//! slept (a full channel) or lost to steal; with `RC_PIN=1` the simulating thread runs on CPU
//! 0 and every other thread on CPU 1, so that CPU 0's steal is the simulating thread's.
//!
//! `cargo run --release -p grainflow-bench --example recorder_cost -- [N NU E [STEPS [REPS]]]`
//! (defaults 1000 0.8 0.5 1000 3). The variants run in a different order in every repetition
//! (rotated), so that a drift of the machine's speed does not favour one of them.

use std::time::Instant;

use grainflow_bench::sched::{cpu_steal_s, thread_on_cpu_s};
use grainflow_format::{Encoding, RecordingWriter, StepView, WriterOptions, proto};
use grainflow_sim::record::{McapSink, run_header, writer_options};
use grainflow_sim::{FnSink, NullSink, Scene, World, emit_current, run_until};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let get = |k: usize, d: &str| a.get(k).cloned().unwrap_or_else(|| d.to_string());
    let (n, nu, e) = (get(0, "1000"), get(1, "0.8"), get(2, "0.5"));
    let steps: u64 = get(3, "1000").parse()?;
    let reps: usize = get(4, "3").parse()?;
    let text = format!(
        "[grains]\ncount = {n}\n[flow]\npacking_fraction = {nu}\nrestitution = {e}\n[time]\ndt = 1e-3\nstrain = {}\nwarmup_strain = 0\n",
        (500 + steps) as f64 * 1e-3
    );
    let scene = Scene::from_toml(&text)?.resolve()?;
    if pinned() {
        pin(&this_tid(), 0);
    }
    let mut world = World::new(&scene)?;
    run_until(&mut world, 500, 0, &mut NullSink, None)?;
    // What the simulating thread does per step for the recorder, timed alone on one step.
    {
        let v = world.view();
        let mut owned = proto::Step::default();
        let reps: u32 = 200;
        let t0 = Instant::now();
        for _ in 0..reps {
            v.validate()?;
        }
        let t_validate = t0.elapsed().as_secs_f64() / f64::from(reps);
        let t0 = Instant::now();
        for _ in 0..reps {
            v.copy_into(&mut owned);
        }
        let t_copy = t0.elapsed().as_secs_f64() / f64::from(reps);
        println!(
            "per step on the simulating thread: validate {:.1} µs, copy {:.1} µs",
            t_validate * 1e6,
            t_copy * 1e6
        );
    }
    // The recorder thread's work alone: the same steps collected first, then written into
    // memory on this thread with nothing else running (compact; zstd on its worker or not at
    // all). If this takes longer per step than the simulation, the recorder sets the pace.
    {
        let mut w = world.clone();
        let mut steps: Vec<proto::Step> = Vec::new();
        let mut sink = FnSink(|s: &StepView<'_>| {
            let mut owned = proto::Step::default();
            s.copy_into(&mut owned);
            steps.push(owned);
        });
        let t0 = Instant::now();
        run_until(&mut w, scene.total_steps, 0, &mut sink, None)?;
        let t_sim = t0.elapsed().as_secs_f64() / steps.len() as f64;
        println!(
            "simulation with a collecting sink: {:.1} µs per step",
            t_sim * 1e6
        );
        for (label, enc, level) in [
            ("compact, zstd 1 on its worker", Encoding::Compact, 1),
            ("compact, uncompressed", Encoding::Compact, 0),
            ("full, uncompressed", Encoding::Full, 0),
        ] {
            let mut best = f64::INFINITY;
            for _ in 0..reps {
                let mut sc = scene.clone();
                sc.record.encoding = Some(enc.name().into());
                let opts = WriterOptions {
                    compression_level: level,
                    ..writer_options(&sc)
                };
                let mut writer = RecordingWriter::new(
                    std::io::Cursor::new(Vec::new()),
                    &run_header(&sc, &text),
                    opts,
                )?;
                let t0 = Instant::now();
                for s in &steps {
                    writer.write_step(&StepView::of(s))?;
                }
                writer.finish()?;
                best = best.min(t0.elapsed().as_secs_f64() / steps.len() as f64);
            }
            println!("recorder alone, {label}: {:.1} µs per step", best * 1e6);
        }
    }
    let path = std::env::temp_dir().join(format!("recorder-cost-{}.mcap", std::process::id()));
    let names = [
        "no sink",
        "copy only",
        "compact, zstd 1 (default)",
        "compact, uncompressed",
        "full, zstd 1",
        "full, uncompressed",
        "hand-off to a thread only",
        "compact, into memory",
        "compact, zstd on the recorder thread",
        "a closure doing nothing",
        "no sink, a busy thread beside it",
    ];
    let mut best = [(f64::INFINITY, 0.0, 0.0, 0.0, Counts::default()); 11];
    for rep in 0..reps {
        for i in 0..best.len() {
            let k = (i + rep) % best.len();
            let mut w = world.clone();
            let (cpu0, wait0, on0, mig0) = (
                process_cpu_s(),
                run_queue_wait_s(),
                thread_on_cpu_s(),
                sched_counts(),
            );
            let t0 = Instant::now();
            match k {
                0 => {
                    run_until(&mut w, scene.total_steps, 0, &mut NullSink, None)?;
                }
                1 => {
                    let mut owned = proto::Step::default();
                    let mut sink = FnSink(|s: &StepView<'_>| s.copy_into(&mut owned));
                    run_until(&mut w, scene.total_steps, 0, &mut sink, None)?;
                }
                9 => {
                    let mut sink = FnSink(|_: &StepView<'_>| {});
                    run_until(&mut w, scene.total_steps, 0, &mut sink, None)?;
                }
                10 => {
                    // The control: no recording, but a thread that shares no data with the
                    // simulation keeps the other core busy (floating-point work in registers):
                    // what merely running something beside the simulation costs it here.
                    let stop = std::sync::atomic::AtomicBool::new(false);
                    std::thread::scope(|sc| -> Result<(), Box<dyn std::error::Error>> {
                        let busy = sc.spawn(|| {
                            let mut x = 1.0f64;
                            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                                for i in 0..1000 {
                                    x = (x * 1.000_000_1 + f64::from(i)).sqrt();
                                }
                            }
                            std::hint::black_box(x);
                        });
                        pin_others();
                        let r = run_until(&mut w, scene.total_steps, 0, &mut NullSink, None);
                        stop.store(true, std::sync::atomic::Ordering::Relaxed);
                        let _ = busy.join();
                        r?;
                        Ok(())
                    })?;
                }
                6 => {
                    // The recorder's channel pair, with a thread that only returns the buffers.
                    let (tx, rx) = std::sync::mpsc::sync_channel::<proto::Step>(64);
                    let (back, spare) = std::sync::mpsc::sync_channel::<proto::Step>(64);
                    let h = std::thread::spawn(move || {
                        for s in rx {
                            let _ = back.try_send(s);
                        }
                    });
                    pin_others();
                    let mut sink = FnSink(move |s: &StepView<'_>| {
                        let mut owned = spare.try_recv().unwrap_or_default();
                        s.copy_into(&mut owned);
                        tx.send(owned).expect("the thread runs");
                    });
                    run_until(&mut w, scene.total_steps, 0, &mut sink, None)?;
                    drop(sink);
                    h.join().expect("no panic");
                }
                7 => {
                    let mut sc = scene.clone();
                    sc.record.encoding = Some(Encoding::Compact.name().into());
                    let writer = RecordingWriter::new(
                        std::io::Cursor::new(Vec::new()),
                        &run_header(&sc, &text),
                        writer_options(&sc),
                    )?;
                    let mut sink = McapSink::new(writer)?;
                    pin_others();
                    emit_current(&w, &mut sink)?;
                    run_until(&mut w, scene.total_steps, 0, &mut sink, None)?;
                    sink.close()?;
                }
                _ => {
                    let enc = if k < 4 || k == 8 {
                        Encoding::Compact
                    } else {
                        Encoding::Full
                    };
                    let mut sc = scene.clone();
                    sc.record.encoding = Some(enc.name().into());
                    let opts = WriterOptions {
                        compression_level: if k % 2 == 0 || k == 8 { 1 } else { 0 },
                        compression_threads: if k == 8 { 0 } else { 1 },
                        ..writer_options(&sc)
                    };
                    let writer = RecordingWriter::create(&path, &run_header(&sc, &text), opts)?;
                    let mut sink = McapSink::new(writer)?;
                    pin_others();
                    emit_current(&w, &mut sink)?;
                    run_until(&mut w, scene.total_steps, 0, &mut sink, None)?;
                    sink.close()?;
                }
            }
            let wall = t0.elapsed().as_secs_f64();
            if wall < best[k].0 {
                best[k] = (
                    wall,
                    process_cpu_s() - cpu0,
                    run_queue_wait_s() - wait0,
                    thread_on_cpu_s() - on0,
                    sched_counts().map2(mig0, |a, b| a - b),
                );
            }
        }
    }
    let _ = std::fs::remove_file(&path);
    println!("N = {n}, ν = {nu}, e = {e}, {steps} steps after 500, best of {reps} (wall):");
    println!(
        "  {:<36} {:>8} {:>7} {:>9} {:>14} {:>10} {:>11} {:>9} {:>9} {:>7} {:>9} {:>11} {:>11}",
        "",
        "wall s",
        "ratio",
        "CPU s",
        "sim thread on",
        "sim waits",
        "migrations",
        "sleeps",
        "preempted",
        "minflt",
        "sys ticks",
        "steal cpu0",
        "steal cpu1"
    );
    for (name, (t, cpu, wait, on, c)) in names.iter().zip(best) {
        println!(
            "  {name:<36} {t:>8.4} {:>7.3} {cpu:>9.2} {on:>14.4} {wait:>10.4} {:>11} {:>9} {:>9} {:>7} {:>9} {:>11} {:>11}",
            t / best[0].0,
            c.0[0],
            c.0[1],
            c.0[2],
            c.0[3],
            c.0[4],
            c.0[5],
            c.0[6]
        );
    }
    Ok(())
}

/// User + system CPU time of the whole process, all threads (`/proc/self/stat`, in ticks of
/// 10 ms); 0 where /proc is not there.
fn process_cpu_s() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the command name (which is in parentheses and may hold spaces).
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<f64> = rest
        .split_whitespace()
        .filter_map(|x| x.parse().ok())
        .collect();
    // utime, stime are fields 14, 15 of the line: 12th, 13th after the name and state.
    f.get(10)
        .zip(f.get(11))
        .map_or(0.0, |(u, s)| (u + s) / 100.0)
}

/// Time this thread has spent runnable but waiting for a core (`/proc/thread-self/schedstat`,
/// second field, ns); 0 where /proc is not there.
fn run_queue_wait_s() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().nth(1)?.parse::<f64>().ok())
        .map_or(0.0, |ns| ns * 1e-9)
}

/// The simulating thread's migrations between cores, voluntary and involuntary context
/// switches (`/proc/thread-self/sched`; zeros where the kernel does not show them).
#[derive(Clone, Copy, Debug, Default)]
struct Counts([i64; 7]);

impl Counts {
    fn map2(self, o: Counts, f: impl Fn(i64, i64) -> i64) -> Counts {
        Counts(std::array::from_fn(|i| f(self.0[i], o.0[i])))
    }
}

fn sched_counts() -> Counts {
    let text = std::fs::read_to_string("/proc/thread-self/sched").unwrap_or_default();
    let get = |key: &str| {
        text.lines()
            .find(|l| l.split(':').next().is_some_and(|k| k.trim() == key))
            .and_then(|l| l.rsplit(':').next()?.trim().parse::<i64>().ok())
            .unwrap_or(0)
    };
    // minflt (10th field of stat) and stime (15th) of this thread, in faults and ticks.
    let stat = std::fs::read_to_string("/proc/thread-self/stat").unwrap_or_default();
    let rest: Vec<i64> = stat
        .rsplit_once(')')
        .map_or("", |(_, r)| r)
        .split_whitespace()
        .skip(1)
        .map(|x| x.parse().unwrap_or(0))
        .collect();
    Counts([
        get("se.nr_migrations"),
        get("nr_voluntary_switches"),
        get("nr_involuntary_switches"),
        rest.get(6).copied().unwrap_or(0),
        rest.get(11).copied().unwrap_or(0),
        // Each CPU's steal, in ticks of 10 ms.
        (cpu_steal_s(0) * 100.0).round() as i64,
        (cpu_steal_s(1) * 100.0).round() as i64,
    ])
}

/// With `RC_PIN=1`: the simulating thread on CPU 0, every other thread of the process on CPU 1
/// (so that each CPU's steal is one side's).
fn pinned() -> bool {
    std::env::var("RC_PIN").is_ok_and(|v| v == "1")
}

fn this_tid() -> String {
    std::fs::read_link("/proc/thread-self")
        .ok()
        .and_then(|p| p.file_name().map(|f| f.to_string_lossy().into_owned()))
        .unwrap_or_default()
}

fn pin(tid: &str, cpu: u32) {
    let _ = std::process::Command::new("taskset")
        .args(["-p", "-c", &cpu.to_string(), tid])
        .output();
}

fn pin_others() {
    if !pinned() {
        return;
    }
    let me = this_tid();
    for e in std::fs::read_dir("/proc/self/task")
        .into_iter()
        .flatten()
        .flatten()
    {
        let tid = e.file_name().to_string_lossy().into_owned();
        if tid != me {
            pin(&tid, 1);
        }
    }
}
