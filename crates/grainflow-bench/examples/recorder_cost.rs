//! Where the recording overhead goes: the same stretch of a warmed-up run timed with no sink,
//! with a sink that only copies each step (what the simulator thread does for the recorder),
//! and with the recorder writing compact and full recordings to a file, compressed or not,
//! interleaved, best of `REPS`.
//!
//! `cargo run --release -p grainflow-bench --example recorder_cost -- [N NU E]`

use std::time::Instant;

use grainflow_format::{Encoding, RecordingWriter, StepView, WriterOptions, proto};
use grainflow_sim::record::{McapSink, run_header, writer_options};
use grainflow_sim::{FnSink, NullSink, Scene, World, emit_current, run_until};

const REPS: usize = 3;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let get = |k: usize, d: &str| a.get(k).cloned().unwrap_or_else(|| d.to_string());
    let (n, nu, e) = (get(0, "1000"), get(1, "0.8"), get(2, "0.5"));
    let text = format!(
        "[grains]\ncount = {n}\n[flow]\npacking_fraction = {nu}\nrestitution = {e}\n[time]\ndt = 1e-3\nstrain = 1.5\nwarmup_strain = 0\n"
    );
    let scene = Scene::from_toml(&text)?.resolve()?;
    let mut world = World::new(&scene)?;
    run_until(&mut world, 500, 0, &mut NullSink, None)?;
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
    ];
    let mut best = [f64::INFINITY; 8];
    for _ in 0..REPS {
        for (k, best_k) in best.iter_mut().enumerate() {
            let mut w = world.clone();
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
                    let enc = if k < 4 {
                        Encoding::Compact
                    } else {
                        Encoding::Full
                    };
                    let mut sc = scene.clone();
                    sc.record.encoding = Some(enc.name().into());
                    let opts = WriterOptions {
                        compression_level: if k % 2 == 0 { 1 } else { 0 },
                        ..writer_options(&sc)
                    };
                    let writer = RecordingWriter::create(&path, &run_header(&sc, &text), opts)?;
                    let mut sink = McapSink::new(writer)?;
                    emit_current(&w, &mut sink)?;
                    run_until(&mut w, scene.total_steps, 0, &mut sink, None)?;
                    sink.close()?;
                }
            }
            *best_k = best_k.min(t0.elapsed().as_secs_f64());
        }
    }
    let _ = std::fs::remove_file(&path);
    println!("N = {n}, ν = {nu}, e = {e}, 1000 steps after 500, best of {REPS}:");
    for (name, t) in names.iter().zip(best) {
        println!("  {name:<28} {t:.4} s  × {:.3}", t / best[0]);
    }
    Ok(())
}
