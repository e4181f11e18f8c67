//! Replay benchmark (docs/replay.md, "Performance"): times [`grainflow_replay::replay`] of one
//! recording to an `.rrd` file, every step (`--stride 1`) and with the default automatic
//! stride, interleaved in one run so that both see the same machine load, and prints a
//! markdown table: conversion speed (recorded steps per second), .rrd bytes per step and per
//! frame, and where the time went.
//!
//! ```sh
//! cargo run --release -p grainflow-replay --example replay_bench -- REC.mcap [--repeat 3]
//! ```

use std::path::PathBuf;
use std::time::Instant;

use grainflow_format::Recording;
use grainflow_replay::{ColourBy, ReplayOptions, ReplaySummary, Target, Timings, replay};

struct Run {
    summary: ReplaySummary,
    seconds: f64,
    bytes: u64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let mut path = None;
    let mut repeat = 3usize;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--repeat" => repeat = args.next().ok_or("--repeat needs a number")?.parse()?,
            "-h" | "--help" => {
                eprintln!("usage: bench REC.mcap [--repeat K]");
                return Ok(());
            }
            _ => path = Some(PathBuf::from(a)),
        }
    }
    let path = path.ok_or("usage: bench REC.mcap [--repeat K]")?;
    let repeat = repeat.max(1);
    let rec = Recording::open(&path)?;
    let scene = rec.header().scene.clone().unwrap_or_default();
    let dir = tempfile::tempdir()?;
    // The third configuration isolates the cost of the network colouring (union–find over the
    // window) from the rest of the frame.
    let configs = [
        ("every step", Some(1), ColourBy::Network),
        ("default (automatic)", None, ColourBy::Network),
        ("every step, colour by speed", Some(1), ColourBy::Speed),
    ];
    let mut runs: Vec<Vec<Run>> = configs.iter().map(|_| Vec::new()).collect();
    // Interleaved: stride 1, default, stride 1, default, ... so that load changes hit both.
    for r in 0..repeat {
        for (k, (_, stride, colour_by)) in configs.iter().enumerate() {
            let out = dir.path().join(format!("c{k}-r{r}.rrd"));
            let opts = ReplayOptions {
                stride: *stride,
                colour_by: *colour_by,
                ..ReplayOptions::default()
            };
            let t = Instant::now();
            let summary = replay(&rec, &Target::Save(out.clone()), &opts)?;
            let seconds = t.elapsed().as_secs_f64();
            let bytes = std::fs::metadata(&out)?.len();
            std::fs::remove_file(&out)?;
            runs[k].push(Run {
                summary,
                seconds,
                bytes,
            });
        }
    }
    println!(
        "recording `{}`: N = {}, {} steps, {} bytes ({} bytes/step); median of {repeat} runs \
         per configuration, interleaved; {} cores available",
        path.display(),
        scene.grain_count,
        rec.step_count(),
        rec.file_bytes(),
        rec.file_bytes() / rec.step_count().max(1),
        cores(),
    );
    println!();
    println!(
        "| stride | frames | wall s | steps/s | frames/s | .rrd bytes | bytes/step | bytes/frame |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    let mut speeds = Vec::new();
    for ((name, _, _), rs) in configs.iter().zip(&runs) {
        let s = &rs[0].summary;
        let secs = median(rs.iter().map(|r| r.seconds).collect());
        let bytes = rs[0].bytes;
        let steps_per_s = s.steps as f64 / secs;
        speeds.push(steps_per_s);
        println!(
            "| {} = {name} | {} | {secs:.3} | {steps_per_s:.0} | {:.0} | {bytes} | {} | {} |",
            s.stride,
            s.frames,
            s.frames as f64 / secs,
            bytes / s.steps.max(1),
            bytes / s.frames.max(1),
        );
    }
    println!();
    println!(
        "speed ratio default / every step: {:.2}",
        speeds[1] / speeds[0]
    );
    println!();
    println!("Where the time went (median per stage, seconds):");
    println!();
    println!(
        "| stride | decode | batches | series (analysis) | draw frames | log frames | series + flush | sum | wall |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for ((name, _, _), rs) in configs.iter().zip(&runs) {
        let stage =
            |f: fn(&Timings) -> f64| median(rs.iter().map(|r| f(&r.summary.timings)).collect());
        println!(
            "| {name} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |",
            stage(|t| t.decode),
            stage(|t| t.frames),
            stage(|t| t.series),
            stage(|t| t.draw),
            stage(|t| t.log),
            stage(|t| t.flush),
            stage(Timings::total),
            median(rs.iter().map(|r| r.seconds).collect()),
        );
    }
    Ok(())
}

fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, std::num::NonZero::get)
}
