//! `grainflow bench format`: what full and compact recordings cost (issue 16): bytes per step
//! per column and in total, the writer's overhead against an unrecorded run, the analysis
//! throughput on each, the key-frame interval (chunk size) trade, and the check that both
//! recordings hold the same steps bit for bit and analyse to the same tables.
//!
//! Every scene is warmed up unrecorded, then the same stretch is run from the same state into a
//! full and into a compact recording; the writer's overhead comes from adjacent pairs of
//! recorded and unrecorded blocks ([`paired_overhead`]), so that ratios come from one run on
//! one machine and the machine's drifts cancel.

use std::io::Cursor;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, ensure};
use grainflow_analysis::{AnalysisOptions, analyze_run};
use grainflow_format::{
    Encoding, Recording, RecordingWriter, StepRange, StepView, WriterOptions, bitwise_eq, proto,
};
use grainflow_sim::record::{run_header, writer_options};
use grainflow_sim::{NullSink, ResolvedScene, World, run_until};
use serde_json::json;

use super::Ctx;
use super::recorded::{PairedOverhead, TempPath, paired_overhead, timed_run, with_encoding};
use super::report::{self, Spec, Table, sig};

/// A scene of N grains at (ν, e, Δt·γ̇) warmed up unrecorded over `warm` strain, to be run
/// over `meas` more.
struct Warmed {
    text: String,
    scene: ResolvedScene,
    world: World,
    /// Steps a recording of the measured stretch holds (its first state included).
    steps_recorded: u64,
}

impl Warmed {
    fn new(n: usize, nu: f64, e: f64, dt: f64, warm: f64, meas: f64) -> Result<Warmed> {
        let spec = Spec::sheared(n, nu, e, dt, warm + meas);
        let text = spec.toml();
        let scene = spec.resolve()?;
        let warm_steps = (warm / dt).round() as u64;
        let mut world = World::new(&scene)?;
        run_until(&mut world, warm_steps, 0, &mut NullSink, None)?;
        let steps_recorded = scene.total_steps - warm_steps + 1;
        Ok(Warmed {
            text,
            scene,
            world,
            steps_recorded,
        })
    }
}

/// zstd level 1 of `bytes`, in bytes.
fn zstd1(bytes: &[u8]) -> Result<usize> {
    Ok(zstd::bulk::compress(bytes, 1)
        .context("zstd compression")?
        .len())
}

/// Raw and zstd-1 bytes per step of each column group over `steps`, each group's values
/// concatenated over the steps and compressed as one stream (an estimate of its share: the
/// file compresses the columns interleaved within chunks).
fn column_bytes(steps: &[proto::Step]) -> Result<Vec<(&'static str, bool, f64, f64)>> {
    type Take = fn(&proto::Grains, &proto::Contacts, &mut Vec<u8>);
    fn doubles(out: &mut Vec<u8>, cols: &[&[f64]]) {
        for c in cols {
            for v in *c {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    fn varints(out: &mut Vec<u8>, cols: &[Vec<u64>]) {
        for c in cols {
            for &v in c {
                prost::encoding::encode_varint(v, out);
            }
        }
    }
    let groups: [(&'static str, bool, Take); 7] = [
        ("grains x, y", true, |g, _, o| {
            doubles(o, &[&g.x, &g.y]);
        }),
        ("grains vx, vy", false, |g, _, o| {
            doubles(o, &[&g.vx, &g.vy]);
        }),
        ("contacts nx, ny", true, |_, c, o| {
            doubles(o, &[&c.nx, &c.ny]);
        }),
        ("contacts gap", true, |_, c, o| {
            doubles(o, &[&c.gap]);
        }),
        ("contacts normal_velocity_pre", true, |_, c, o| {
            doubles(o, &[&c.normal_velocity_pre]);
        }),
        ("contacts impulse", false, |_, c, o| {
            doubles(o, &[&c.impulse]);
        }),
        ("contacts i, j, image_x, image_y", false, |_, c, o| {
            let zig = |v: &[i32]| -> Vec<u64> {
                v.iter()
                    .map(|&k| u64::from(((k << 1) ^ (k >> 31)) as u32))
                    .collect()
            };
            varints(
                o,
                &[
                    c.i.iter().map(|&v| u64::from(v)).collect(),
                    c.j.iter().map(|&v| u64::from(v)).collect(),
                    zig(&c.image_x),
                    zig(&c.image_y),
                ],
            );
        }),
    ];
    let n = steps.len().max(1) as f64;
    let mut out = Vec::new();
    for (name, derived, take) in groups {
        let mut bytes = Vec::new();
        for s in steps {
            let (no_grains, no_contacts) = (proto::Grains::default(), proto::Contacts::default());
            let g = s.grains.as_ref().unwrap_or(&no_grains);
            let c = s.contacts.as_ref().unwrap_or(&no_contacts);
            take(g, c, &mut bytes);
        }
        out.push((
            name,
            derived,
            bytes.len() as f64 / n,
            zstd1(&bytes)? as f64 / n,
        ));
    }
    Ok(out)
}

fn read_all(path: &Path) -> Result<Vec<proto::Step>> {
    let rec = Recording::open(path)?;
    rec.steps(StepRange::all())
        .collect::<grainflow_format::Result<Vec<_>>>()
        .with_context(|| format!("reading {}", path.display()))
}

/// Best of `reps` wall times of `f`.
/// Blocks × steps per block of the paired overhead measurement (quick: [`QUICK_BLOCKS`]).
const BLOCKS: (usize, u64) = (16, 200);
const QUICK_BLOCKS: (usize, u64) = (4, 50);

/// A paired overhead as "ratio ± error".
fn pm(o: &PairedOverhead) -> String {
    format!("{} ± {}", sig(o.ratio, 3), sig(o.error, 1))
}

fn best_of<T>(reps: usize, mut f: impl FnMut() -> Result<T>) -> Result<(f64, T)> {
    let mut best = f64::INFINITY;
    let mut last = None;
    for _ in 0..reps {
        let t0 = Instant::now();
        let r = f()?;
        best = best.min(t0.elapsed().as_secs_f64());
        last = Some(r);
    }
    Ok((best, last.expect("reps ≥ 1")))
}

/// Whether two analyses of the same run agree exactly: every estimate (value and error, as
/// bits), the time series and every extra table.
fn same_analysis(a: &grainflow_analysis::RunResult, b: &grainflow_analysis::RunResult) -> bool {
    let est = |r: &grainflow_analysis::RunResult| {
        r.estimates
            .iter()
            .map(|e| {
                (
                    e.name.clone(),
                    e.value.map(f64::to_bits),
                    e.error.map(f64::to_bits),
                )
            })
            .collect::<Vec<_>>()
    };
    est(a) == est(b)
        && a.timeseries.equals_missing(&b.timeseries)
        && a.tables.len() == b.tables.len()
        && a.tables
            .iter()
            .zip(&b.tables)
            .all(|((na, ta), (nb, tb))| na == nb && ta.equals_missing(tb))
}

/// Runs the benchmark and writes `format.md` and `format.json`.
pub fn run(ctx: &Ctx) -> Result<()> {
    let dt = 1e-3;
    let (blocks, block_steps) = if ctx.quick { QUICK_BLOCKS } else { BLOCKS };
    // (N, ν, e, warm-up strain, measured strain)
    let scenes: Vec<(usize, f64, f64, f64, f64)> = if ctx.quick {
        vec![(200, 0.8, 0.5, 0.05, 0.1), (200, 0.7, 0.92, 0.05, 0.1)]
    } else {
        vec![
            (1000, 0.8, 0.5, 1.0, 1.0),
            (1000, 0.7, 0.92, 1.0, 1.0),
            (16000, 0.8, 0.5, 0.3, 0.2),
            (16000, 0.7, 0.92, 0.3, 0.2),
        ]
    };
    let mut md = report::header(
        "Recording format: full and compact recordings",
        &ctx.command("format"),
        ctx.quick,
    );
    md.push_str(&format!(
        "Each scene (bidisperse 1:1.4, γ̇ = 1, Δt·γ̇ = {dt:e}, tolerance 10⁻⁴, the format's default \
         writer options: chunks of {} MiB (full) and {} MiB (compact) or 1000 steps, zstd 1 on one \
         background thread) is warmed up unrecorded, \
         then the same stretch is run from the same state into a full recording (schema 1) and \
         into a compact one (schema 2). The simulator runs on one thread, the recorder on a \
         second.\n\nThe writer's overhead is measured so that the machine's drifts cancel (whole \
         runs timed a minute apart varied by ± 25 % here): one continuous recording of {} blocks \
         of {} steps, and beside each block the same block run again from the same state without \
         a recording, the two adjacent in time (which goes first alternates; 20 ms pause before \
         each, so the writer thread drains the previous block's steps). Opening and closing the \
         file are left out.\n\n",
        grainflow_format::writer::default_chunk_size(Encoding::Full) >> 20,
        grainflow_format::writer::default_chunk_size(Encoding::Compact) >> 20,
        blocks,
        block_steps,
    ));
    let mut totals = Table::new(&[
        "scene",
        "steps",
        "full B/step",
        "compact B/step",
        "full / compact",
        "no recording (ms/step)",
        "× full",
        "× compact",
        "× compact, zstd inline",
        "analyse full (s)",
        "analyse compact (s)",
        "compact / full",
        "bit-identical",
    ]);
    let mut columns_md = String::new();
    let mut data = Vec::new();
    for &(n, nu, e, warm, meas) in &scenes {
        errln!("format: N = {n}, ν = {nu}, e = {e}: warm-up {warm} strain");
        let Warmed {
            text,
            scene,
            world,
            steps_recorded,
        } = Warmed::new(n, nu, e, dt, warm, meas)?;
        let full = TempPath::recording();
        let compact = TempPath::recording();
        let compact_inline = TempPath::recording();
        // zstd on the recorder thread itself instead of a worker of its own (two threads on
        // two cores instead of three).
        let inline = WriterOptions {
            compression_threads: 0,
            ..writer_options(&with_encoding(&scene, Encoding::Compact))
        };
        // One run of each writer makes the recordings measured below (their times are not
        // used: the overhead is measured in pairs of blocks next).
        for (enc, opts, path) in [
            (Encoding::Full, None, &full.0),
            (Encoding::Compact, None, &compact.0),
            (Encoding::Compact, Some(&inline), &compact_inline.0),
        ] {
            timed_run(
                &world,
                &scene,
                &text,
                scene.total_steps,
                Some(enc),
                opts,
                path,
            )?;
        }
        // The writer's overhead, in adjacent pairs of blocks (recorded / not).
        let overhead = |enc: Encoding, opts: Option<&WriterOptions>| -> Result<PairedOverhead> {
            let sc = with_encoding(&scene, enc);
            let o = opts.cloned().unwrap_or_else(|| writer_options(&sc));
            let tmp = TempPath::recording();
            paired_overhead(&world, &sc, &text, &o, &tmp.0, blocks, block_steps)
        };
        let over = [
            overhead(Encoding::Full, None)?,
            overhead(Encoding::Compact, None)?,
            overhead(Encoding::Compact, Some(&inline))?,
        ];
        let inline_bytes = std::fs::metadata(&compact_inline.0)?.len();
        let bytes_full = std::fs::metadata(&full.0)?.len();
        let bytes_compact = std::fs::metadata(&compact.0)?.len();
        // Same steps, bit for bit.
        let steps_full = read_all(&full.0)?;
        let steps_compact = read_all(&compact.0)?;
        ensure!(
            steps_full.len() == steps_compact.len(),
            "full and compact recordings hold {} and {} steps",
            steps_full.len(),
            steps_compact.len()
        );
        let identical_steps = steps_full
            .iter()
            .zip(&steps_compact)
            .all(|(a, b)| bitwise_eq(a, b));
        // What the compact writer stored, from the full steps written again in memory.
        let mut w = RecordingWriter::new(
            Cursor::new(Vec::new()),
            &run_header(&with_encoding(&scene, Encoding::Compact), &text),
            writer_options(&scene),
        )?;
        for s in &steps_full {
            w.write_step(&StepView::of(s))?;
        }
        let stats = w.compact_stats().context("a compact writer has stats")?;
        w.finish()?;
        // Analysis of each, best of two.
        let opts = AnalysisOptions {
            include_warmup: true,
            ..AnalysisOptions::default()
        };
        let (t_an_full, an_full) = best_of(2, || Ok(analyze_run(&full.0, &opts)?))?;
        let (t_an_compact, an_compact) = best_of(2, || Ok(analyze_run(&compact.0, &opts)?))?;
        let identical_analysis = same_analysis(&an_full, &an_compact);
        let identical = identical_steps && identical_analysis;
        let label = format!("N = {n}, ν = {nu}, e = {e}");
        totals.row(vec![
            label.clone(),
            steps_recorded.to_string(),
            sig(bytes_full as f64 / steps_recorded as f64, 3),
            sig(bytes_compact as f64 / steps_recorded as f64, 3),
            format!("{:.2}×", bytes_full as f64 / bytes_compact as f64),
            sig(over[1].seconds_per_step * 1e3, 3),
            pm(&over[0]),
            pm(&over[1]),
            pm(&over[2]),
            sig(t_an_full, 3),
            sig(t_an_compact, 3),
            sig(t_an_compact / t_an_full, 3),
            if identical { "yes" } else { "**NO**" }.into(),
        ]);
        // Columns of the last 200 steps (steady state).
        let tail = &steps_full[steps_full.len().saturating_sub(200)..];
        let cols = column_bytes(tail)?;
        let contacts_per_step = tail
            .iter()
            .map(|s| s.contacts.as_ref().map_or(0, |c| c.i.len()))
            .sum::<usize>() as f64
            / tail.len().max(1) as f64;
        let mut t = Table::new(&["column", "compact", "raw B/step", "zstd 1 B/step"]);
        for (name, derived, raw, z) in &cols {
            t.row(vec![
                (*name).into(),
                if *derived { "derived" } else { "stored" }.into(),
                sig(*raw, 3),
                sig(*z, 3),
            ]);
        }
        let derived_steps = stats.derived_steps.max(1) as f64;
        columns_md.push_str(&format!(
            "\n### {label}\n\n{} contacts per step on average. The compact writer wrote {} key \
             frame(s) and {} derived steps; it stored {} positions per derived step (grains across \
             the sheared boundary) and the contact geometry of {} derived steps.\n\n{}",
            sig(contacts_per_step, 3),
            stats.key_frames,
            stats.derived_steps,
            sig(stats.stored_positions as f64 / derived_steps, 3),
            stats.stored_geometry_steps,
            t.markdown()
        ));
        data.push(json!({
            "n": n, "nu": nu, "e": e, "dt": dt, "warmup_strain": warm, "strain": meas,
            "steps": steps_recorded, "bytes_full": bytes_full, "bytes_compact": bytes_compact,
            "overhead": over.iter().zip(["full", "compact", "compact_zstd_inline"]).map(|(o, name)| json!({
                "writer": name, "ratio": o.ratio, "error": o.error, "median": o.median,
                "blocks": o.blocks, "block_steps": block_steps,
                "seconds_per_step_unrecorded": o.seconds_per_step})).collect::<Vec<_>>(),
            "bytes_compact_zstd_inline": inline_bytes,
            "analyse_seconds_full": t_an_full, "analyse_seconds_compact": t_an_compact,
            "decode_seconds_full": an_full.timings.decode,
            "decode_seconds_compact": an_compact.timings.decode,
            "identical_steps": identical_steps, "identical_analysis": identical_analysis,
            "key_frames": stats.key_frames, "derived_steps": stats.derived_steps,
            "stored_positions": stats.stored_positions,
            "stored_geometry_steps": stats.stored_geometry_steps,
            "columns": cols.iter().map(|(name, derived, raw, z)| json!({
                "column": name, "derived": derived, "raw": raw, "zstd1": z})).collect::<Vec<_>>(),
        }));
        errln!(
            "format: {label}: {:.2}× fewer bytes, writer × {:.3} / × {:.3}, analysis × {:.3}, identical {identical}",
            bytes_full as f64 / bytes_compact as f64,
            over[0].ratio,
            over[1].ratio,
            t_an_compact / t_an_full
        );
    }
    md.push_str("## Totals\n\n");
    md.push_str(&totals.markdown());
    md.push_str(
        "\nB/step: file bytes / steps recorded (header and summary included). × full, × compact: \
         the writer's overhead, Σ wall time of recorded blocks / Σ of the same blocks unrecorded, \
         measured in adjacent pairs (± the standard error from the blocks' spread; see above); \
         \"zstd inline\": compact with `compression_threads = 0` (zstd on the recorder thread, \
         not on a worker of its own: two threads on the two cores instead of three). Analyse: `analyze_run` with every \
         observable, warm-up included, best of two (two analysis threads). Bit-identical: every \
         step of the two recordings equal field by field as bits, and the two analyses equal in \
         every estimate (value and error as bits), the time series and every table.\n",
    );
    md.push_str(
        "\n## Where the bytes go\n\nPer column group of the full recording over its last 200 \
         steps: raw bytes as stored and zstd level 1 of that column group's values over the 200 \
         steps as one stream (an estimate of each group's share; the file compresses the columns \
         interleaved within chunks). \"derived\": left out of compact steps between key \
         frames.\n",
    );
    md.push_str(&columns_md);
    md.push_str(&chunk_size_section(ctx, &mut data)?);
    report::write(&ctx.out, "format.md", &md)?;
    report::write(
        &ctx.out,
        "format.json",
        &serde_json::to_string_pretty(&json!({ "scenes": data }))?,
    )?;
    Ok(())
}

/// Bytes per step of compact recordings against the chunk size (the key-frame interval): each
/// chunk starts with a key frame that stores every column.
fn chunk_size_section(ctx: &Ctx, data: &mut Vec<serde_json::Value>) -> Result<String> {
    let (n, warm, meas) = if ctx.quick {
        (400, 0.05, 0.1)
    } else {
        (16000, 0.3, 0.3)
    };
    let (nu, e, dt) = (0.8, 0.5, 1e-3);
    let Warmed {
        text,
        scene,
        world,
        steps_recorded,
    } = Warmed::new(n, nu, e, dt, warm, meas)?;
    let path = TempPath::recording();
    let mut t = Table::new(&[
        "encoding",
        "chunk size (MiB)",
        "steps per chunk",
        "B/step",
        "× full (4 MiB)",
    ]);
    let mut full_bytes = 0.0;
    for (enc, mib) in [
        (Encoding::Full, 4u64),
        (Encoding::Compact, 4),
        (Encoding::Compact, 16),
        (Encoding::Compact, 32),
        (Encoding::Compact, 64),
    ] {
        let o = WriterOptions {
            chunk_size: Some(mib << 20),
            ..WriterOptions::default()
        };
        timed_run(
            &world,
            &scene,
            &text,
            scene.total_steps,
            Some(enc),
            Some(&o),
            &path.0,
        )?;
        let rec = Recording::open(&path.0)?;
        // Chunks holding steps (the run header has a chunk of its own).
        let chunks = rec.step_batches(StepRange::all(), 1).count();
        let bytes = std::fs::metadata(&path.0)?.len() as f64 / steps_recorded as f64;
        if enc == Encoding::Full {
            full_bytes = bytes;
        }
        t.row(vec![
            enc.name().into(),
            mib.to_string(),
            sig(steps_recorded as f64 / chunks.max(1) as f64, 3),
            sig(bytes, 3),
            format!("{:.2}", full_bytes / bytes),
        ]);
        data.push(
            json!({"chunk_size_mib": mib, "encoding": enc.name(), "n": n, "nu": nu,
            "e": e, "steps": steps_recorded, "chunks": chunks, "bytes_per_step": bytes}),
        );
    }
    let by_bytes = t.markdown();
    // The interval in steps against bytes and re-analysis time, at N = 1000.
    let (n, warm, meas) = if ctx.quick {
        (200, 0.05, 0.2)
    } else {
        (1000, 0.5, 1.0)
    };
    let Warmed {
        text,
        scene,
        world,
        steps_recorded: steps_n1000,
    } = Warmed::new(n, nu, e, dt, warm, meas)?;
    let mut t = Table::new(&[
        "key_frame_interval (steps)",
        "B/step",
        "analyse (s, best of 3)",
        "× interval 100",
    ]);
    let compact_scene = with_encoding(&scene, Encoding::Compact);
    let mut rows = Vec::new();
    for k in [25u64, 100, 250, 1000] {
        let o = WriterOptions {
            key_frame_interval: k,
            ..writer_options(&compact_scene)
        };
        timed_run(
            &world,
            &scene,
            &text,
            scene.total_steps,
            Some(Encoding::Compact),
            Some(&o),
            &path.0,
        )?;
        let bytes = std::fs::metadata(&path.0)?.len() as f64 / steps_n1000 as f64;
        let opts = AnalysisOptions {
            include_warmup: true,
            ..AnalysisOptions::default()
        };
        let (secs, _) = best_of(3, || Ok(analyze_run(&path.0, &opts)?))?;
        rows.push((k, bytes, secs));
        data.push(json!({"key_frame_interval": k, "n": n, "nu": nu, "e": e,
            "steps": steps_n1000, "bytes_per_step": bytes, "analyse_seconds": secs}));
    }
    let at100 = rows.iter().find(|r| r.0 == 100).map_or(f64::NAN, |r| r.2);
    for (k, bytes, secs) in rows {
        t.row(vec![
            k.to_string(),
            sig(bytes, 4),
            sig(secs, 3),
            sig(secs / at100, 3),
        ]);
    }
    Ok(format!(
        "\n## Key-frame interval\n\nA compact chunk starts with a key frame (every column). \
         **In bytes**: the chunk size sets how many compact steps share a key frame at large N. \
         N = 16000, ν = {nu}, e = {e}, {steps_recorded} steps after 0.3 strain (chunks also close \
         after the default key-frame interval of 100 steps, which bounds the 64 MiB row).\n\n\
         {by_bytes}\n**In steps**: at N = {n} the interval in steps closes chunks first; a chunk's \
         steps are derived one after the other and chunks decode in parallel, so long intervals \
         slow re-analysis down. N = {n}, ν = {nu}, e = {e}, {steps_n1000} steps after {warm} \
         strain, compact, `analyze_run` with every observable.\n\n{}",
        t.markdown()
    ))
}
