//! Encode+write and read+decode throughput of a synthetic step stream at N = 1000 grains and
//! 2000 contacts, compressed (zstd, default level) and not; plus the chunk-size × level sweep
//! behind the `WriterOptions` defaults. Run: `cargo bench -p grainflow-format --bench format`.
//! Figures are reported in docs/performance.md.
#![allow(missing_docs)] // criterion_group! generates undocumented items

use std::hint::black_box;
use std::io::Cursor;
use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use grainflow_format::{Recording, RecordingWriter, StepRange, StepView, WriterOptions, proto};

/// Grains per step.
const N: usize = 1000;
/// Contacts per step.
const C: usize = 2000;
/// Steps per stream.
const STEPS: u64 = 200;

struct Rng(u64);
impl Rng {
    fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A physically shaped step: positions in a 28σ box moving slightly each step, velocities of
/// order 1, unit normals, exponential impulses, sorted contact pairs with neighbouring indices.
fn steps() -> Vec<proto::Step> {
    let mut r = Rng(5);
    let l = 28.0;
    let mut x: Vec<f64> = (0..N).map(|_| r.unit() * l).collect();
    let mut y: Vec<f64> = (0..N).map(|_| r.unit() * l).collect();
    (0..STEPS)
        .map(|k| {
            let vx: Vec<f64> = (0..N)
                .map(|g| y[g] - l / 2.0 + (r.unit() - 0.5) * 0.3)
                .collect();
            let vy: Vec<f64> = (0..N).map(|_| (r.unit() - 0.5) * 0.3).collect();
            for g in 0..N {
                x[g] = (x[g] + 1e-3 * vx[g]).rem_euclid(l);
                y[g] = (y[g] + 1e-3 * vy[g]).rem_euclid(l);
            }
            let angle: Vec<f64> = (0..C).map(|_| r.unit() * std::f64::consts::TAU).collect();
            proto::Step {
                step: k,
                time: k as f64 * 1e-3,
                strain: k as f64 * 1e-3,
                lees_edwards_offset: (k as f64 * 1e-3 * l) % l,
                grains: Some(proto::Grains {
                    x: x.clone(),
                    y: y.clone(),
                    vx,
                    vy,
                    derived_positions: None,
                }),
                contacts: Some(proto::Contacts {
                    i: (0..C).map(|c| (c / 2) as u32).collect(),
                    j: (0..C).map(|c| ((c / 2 + 1 + c % 7) % N) as u32).collect(),
                    nx: angle.iter().map(|a| a.cos()).collect(),
                    ny: angle.iter().map(|a| a.sin()).collect(),
                    gap: (0..C).map(|_| -1e-4 * r.unit()).collect(),
                    impulse: (0..C).map(|_| -1e-3 * r.unit().max(1e-12).ln()).collect(),
                    normal_velocity_pre: (0..C).map(|_| -(r.unit() * 0.2)).collect(),
                    image_x: vec![0; C],
                    image_y: (0..C).map(|c| i32::from(c % 40 == 0)).collect(),
                    derived_geometry: false,
                }),
                solver: Some(proto::SolverStats {
                    sweeps: 40,
                    residual: 1e-7,
                    converged: true,
                    candidates: C as u32,
                    max_overlap: 1e-4,
                    mean_overlap: 1e-5,
                }),
                diagnostics: Some(proto::Diagnostics::default()),
                dt: 0.0,
            }
        })
        .collect()
}

fn header() -> proto::RunHeader {
    proto::RunHeader {
        schema_major: 1,
        scene: Some(proto::ResolvedScene {
            grain_count: N as u32,
            ..Default::default()
        }),
        ..Default::default()
    }
}

fn write(steps: &[proto::Step], opts: &WriterOptions) -> Vec<u8> {
    let mut w = RecordingWriter::new(Cursor::new(Vec::new()), &header(), opts.clone()).unwrap();
    for s in steps {
        w.write_step(&StepView::of(s)).unwrap();
    }
    w.finish().unwrap().into_inner()
}

fn raw_bytes(steps: &[proto::Step]) -> u64 {
    steps
        .iter()
        .map(|s| prost::Message::encoded_len(s) as u64)
        .sum()
}

fn bench(c: &mut Criterion) {
    let steps = steps();
    let raw = raw_bytes(&steps);
    let dir = tempfile::tempdir().unwrap();
    let mut g = c.benchmark_group("format");
    g.sample_size(10).measurement_time(Duration::from_secs(4));
    g.throughput(Throughput::Bytes(raw));
    for (name, level) in [("zstd3", 3), ("uncompressed", 0)] {
        let opts = WriterOptions {
            compression_level: level,
            ..WriterOptions::default()
        };
        g.bench_function(format!("encode_write_{name}"), |b| {
            b.iter(|| black_box(write(&steps, &opts)));
        });
        let bytes = write(&steps, &opts);
        let path = dir.path().join(format!("{name}.mcap"));
        std::fs::write(&path, &bytes).unwrap();
        println!(
            "{name}: {} bytes/step in the file ({} bytes/step raw protobuf)",
            bytes.len() as u64 / STEPS,
            raw / STEPS
        );
        g.bench_function(format!("read_decode_{name}"), |b| {
            b.iter(|| {
                let rec = Recording::open(&path).unwrap();
                let n = rec
                    .steps(StepRange::all())
                    .map(|s| s.unwrap().grains.map_or(0, |g| g.x.len()))
                    .sum::<usize>();
                black_box(n)
            });
        });
        g.bench_function(format!("read_decode_parallel_{name}"), |b| {
            b.iter(|| {
                let rec = Recording::open(&path).unwrap();
                let n: usize = rec
                    .step_batches(StepRange::all(), 4)
                    .map(|v| v.unwrap().len())
                    .sum();
                black_box(n)
            });
        });
    }
    g.finish();
}

/// The sweep behind the defaults: bytes per step and write/read speed per (chunk, level).
fn sweep(_: &mut Criterion) {
    let steps = steps();
    let raw = raw_bytes(&steps) as f64;
    println!(
        "\nchunk-size × level sweep ({STEPS} steps, N = {N}, {C} contacts, raw {:.0} B/step)",
        raw / STEPS as f64
    );
    println!("| chunk | level | bytes/step | ratio | write MB/s (raw) | read MB/s (raw) |");
    println!("|---|---|---|---|---|---|");
    let dir = tempfile::tempdir().unwrap();
    for chunk in [1u64 << 20, 4 << 20, 16 << 20] {
        for level in [1, 3, 9] {
            let opts = WriterOptions {
                chunk_size: Some(chunk),
                compression_level: level,
                ..WriterOptions::default()
            };
            let t = Instant::now();
            let bytes = write(&steps, &opts);
            let tw = t.elapsed().as_secs_f64();
            let path = dir.path().join("s.mcap");
            std::fs::write(&path, &bytes).unwrap();
            let t = Instant::now();
            let rec = Recording::open(&path).unwrap();
            let n = rec.steps(StepRange::all()).count();
            let tr = t.elapsed().as_secs_f64();
            assert_eq!(n as u64, STEPS);
            println!(
                "| {} MiB | {level} | {} | {:.3} | {:.0} | {:.0} |",
                chunk >> 20,
                bytes.len() as u64 / STEPS,
                raw / bytes.len() as f64,
                raw / tw / 1e6,
                raw / tr / 1e6
            );
        }
    }
}

criterion_group!(benches, bench, sweep);
criterion_main!(benches);
