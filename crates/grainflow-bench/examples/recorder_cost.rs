//! Where the recording overhead goes: the same stretch of a warmed-up run timed with no sink,
//! with a sink that only copies each step (what the simulator thread does for the recorder),
//! and with the recorder writing compact and full recordings to a file, compressed or not,
//! interleaved, best of REPS repetitions. Beside each wall time: the CPU time of the whole process and the
//! time the simulating thread spent waiting for a core (its run-queue wait, from
//! `/proc/thread-self/schedstat`), which tells sharing the cores from work on the simulating
//! thread itself.
//!
//! `cargo run --release -p grainflow-bench --example recorder_cost -- [N NU E [STEPS [REPS]]]`
//! (defaults 1000 0.8 0.5 1000 3). The variants run in a different order in every repetition
//! (rotated), so that a drift of the machine's speed does not favour one of them.

use std::time::Instant;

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
    ];
    let mut best = [(f64::INFINITY, 0.0, 0.0); 10];
    for rep in 0..reps {
        for i in 0..best.len() {
            let k = (i + rep) % best.len();
            let mut w = world.clone();
            let (cpu0, wait0) = (process_cpu_s(), run_queue_wait_s());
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
                6 => {
                    // The recorder's channel pair, with a thread that only returns the buffers.
                    let (tx, rx) = std::sync::mpsc::sync_channel::<proto::Step>(64);
                    let (back, spare) = std::sync::mpsc::sync_channel::<proto::Step>(64);
                    let h = std::thread::spawn(move || {
                        for s in rx {
                            let _ = back.try_send(s);
                        }
                    });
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
                    emit_current(&w, &mut sink)?;
                    run_until(&mut w, scene.total_steps, 0, &mut sink, None)?;
                    sink.close()?;
                }
            }
            let wall = t0.elapsed().as_secs_f64();
            if wall < best[k].0 {
                best[k] = (wall, process_cpu_s() - cpu0, run_queue_wait_s() - wait0);
            }
        }
    }
    let _ = std::fs::remove_file(&path);
    println!("N = {n}, ν = {nu}, e = {e}, {steps} steps after 500, best of {reps} (wall):");
    println!(
        "  {:<36} {:>8} {:>7} {:>9} {:>14}",
        "", "wall s", "ratio", "CPU s", "sim thread waits s"
    );
    for (name, (t, cpu, wait)) in names.iter().zip(best) {
        println!(
            "  {name:<36} {t:>8.4} {:>7.3} {cpu:>9.2} {wait:>14.4}",
            t / best[0].0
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
