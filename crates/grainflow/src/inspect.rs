//! `grainflow inspect REC.mcap`: what a recording holds, read from its summary and header only.

use std::path::PathBuf;

use anyhow::Context as _;
use grainflow_format::{DataCrc, Inspection, Recording, Verification, proto};
use serde_json::json;

/// Arguments of `grainflow inspect`.
#[derive(clap::Args)]
pub struct InspectArgs {
    /// Recording to inspect (an MCAP file written by `grainflow simulate`).
    pub recording: PathBuf,
    /// Print one JSON object instead of the human-readable table.
    #[arg(long)]
    pub json: bool,
    /// Also read every chunk (decompression, chunk CRC, every message) and check the CRC of
    /// the whole data section; list the damaged chunks with their steps and byte offsets, and
    /// exit with an error if any.
    #[arg(long)]
    pub verify: bool,
}

/// Runs `grainflow inspect`.
pub fn run(args: &InspectArgs) -> anyhow::Result<()> {
    let rec = Recording::open(&args.recording)
        .with_context(|| format!("cannot inspect {}", args.recording.display()))?;
    let ins = Inspection::of(&rec);
    let verification = if args.verify {
        Some(
            rec.verify()
                .with_context(|| format!("cannot verify {}", args.recording.display()))?,
        )
    } else {
        None
    };
    if args.json {
        let mut doc = to_json(&args.recording, &ins);
        if let Some(v) = &verification {
            doc["verify"] = verify_json(v);
        }
        outln!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        print_table(&args.recording, &ins);
        if let Some(v) = &verification {
            print_verification(v);
        }
    }
    match verification {
        Some(v) if !v.is_ok() => anyhow::bail!(
            "{} is damaged: {} of {} chunks cannot be read{} (`analyze`, `export` and `replay` \
             read the rest with --skip-damaged; `simulate --resume --skip-damaged` continues \
             from the last step before the first damaged chunk)",
            args.recording.display(),
            v.damaged.len(),
            v.chunks,
            if matches!(v.data_crc, DataCrc::Mismatch { .. }) {
                ", and the data-section CRC does not match"
            } else {
                ""
            }
        ),
        _ => Ok(()),
    }
}

fn data_crc_text(c: DataCrc) -> String {
    match c {
        DataCrc::Matches => "matches".into(),
        DataCrc::Mismatch { stored, computed } => {
            format!("MISMATCH (stored {stored:#010x}, computed {computed:#010x})")
        }
        DataCrc::NotStored => "not stored by the writer".into(),
        DataCrc::Absent => "absent (the file was not closed cleanly)".into(),
    }
}

fn verify_json(v: &Verification) -> serde_json::Value {
    json!({
        "ok": v.is_ok(),
        "chunks": v.chunks,
        "data_crc": data_crc_text(v.data_crc),
        "damaged": v.damaged.iter().map(|d| json!({
            "offset": d.offset, "first_step": d.steps.0, "last_step": d.steps.1, "what": d.what,
        })).collect::<Vec<_>>(),
    })
}

fn print_verification(v: &Verification) {
    outln!(
        "{:<12} {} chunks read, {} damaged; data-section CRC {}",
        "verify",
        v.chunks,
        v.damaged.len(),
        data_crc_text(v.data_crc)
    );
    for d in &v.damaged {
        outln!("{:<12} {d}", "  damaged");
    }
}

fn to_json(path: &std::path::Path, i: &Inspection) -> serde_json::Value {
    let s = &i.scene;
    let solver = s.solver.clone().unwrap_or_default();
    json!({
        "path": path.display().to_string(),
        "file_bytes": i.file_bytes,
        "closed_cleanly": i.truncation.is_none(),
        "truncation": i.truncation.as_ref().map(|t| json!({
            "valid_bytes": t.valid_bytes, "file_bytes": t.file_bytes, "reason": t.reason,
        })),
        "software": i.software,
        "schema": i.schema,
        "encoding": i.encoding.name(),
        "scene": {
            "grain_count": s.grain_count,
            "size_distribution": s.size_distribution,
            "packing_fraction": s.packing_fraction,
            "restitution": s.restitution,
            "shear_rate": s.shear_rate,
            "dt": s.dt,
            "box_x": s.box_x,
            "box_y": s.box_y,
            "areal_density": s.areal_density,
            "initial_temperature": s.initial_temperature,
            "initial_placement": placement_name(s),
            "seed": s.seed,
            "total_steps": s.total_steps,
            "warmup_steps": s.warmup_steps,
            "solver": {"tolerance": solver.tolerance, "max_sweeps": solver.max_sweeps,
                       "relaxation": solver.relaxation,
                       "relaxation_rule": relaxation_rule_name(&solver), "norm": solver.norm},
        },
        "topics": i.topics.iter().map(|(t, s)| json!({"topic": t, "schema": s})).collect::<Vec<_>>(),
        "attachments": i.attachments,
        "step_count": i.step_count,
        "step_span": i.step_span.map(|(a, b)| [a, b]),
        "time_span": i.time_span.map(|(a, b)| [a, b]),
        "strain_span": i.strain_span.map(|(a, b)| [a, b]),
        "complete": i.complete,
        "chunks": i.chunks,
        "compressed_bytes": i.compressed_bytes,
        "uncompressed_bytes": i.uncompressed_bytes,
        "compression_ratio": i.compression_ratio(),
        "bytes_per_step": i.bytes_per_step(),
    })
}

fn mb(bytes: u64) -> String {
    format!("{:.2} MB", bytes as f64 / 1e6)
}

fn print_table(path: &std::path::Path, i: &Inspection) {
    let s = &i.scene;
    let row = |k: &str, v: String| outln!("{k:<12} {v}");
    row(
        "recording",
        format!("{} ({})", path.display(), mb(i.file_bytes)),
    );
    row(
        "status",
        match &i.truncation {
            None => "closed cleanly (summary, indexes and CRCs present)".to_owned(),
            Some(t) => format!(
                "TRUNCATED: {t}; {} complete steps (`grainflow simulate --resume {}` continues \
                 a killed run)",
                i.step_count,
                path.display()
            ),
        },
    );
    row(
        "software",
        format!(
            "{}, schema {} ({})",
            i.software,
            i.schema,
            i.encoding.name()
        ),
    );
    row(
        "scene",
        format!(
            "N = {} {}, ν = {:.4}, e = {}, γ̇ = {}, Δt = {:e}, box {:.3} × {:.3} σ, seed {}, \
             {} placement",
            s.grain_count,
            s.size_distribution,
            s.packing_fraction,
            s.restitution,
            s.shear_rate,
            s.dt,
            s.box_x,
            s.box_y,
            s.seed,
            placement_name(s)
        ),
    );
    if let Some(solver) = &s.solver {
        row(
            "solver",
            format!(
                "{} norm, tolerance {:e}, max {} sweeps, relaxation {}",
                solver.norm,
                solver.tolerance,
                solver.max_sweeps,
                match solver.relaxation_rule() {
                    proto::RelaxationRule::RelaxationFixed => format!("{}", solver.relaxation),
                    proto::RelaxationRule::RelaxationAdaptive => "adaptive".to_owned(),
                }
            ),
        );
    }
    let span = i
        .step_span
        .map_or_else(|| "none".to_owned(), |(a, b)| format!("{a}..={b}"));
    let status = if i.complete { "complete" } else { "incomplete" };
    row(
        "steps",
        format!(
            "{} recorded (steps {span}) of {} planned: {status}; warm-up < step {}",
            i.step_count, s.total_steps, s.warmup_steps
        ),
    );
    if let (Some((t0, t1)), Some((g0, g1))) = (i.time_span, i.strain_span) {
        row("time", format!("{t0} … {t1} (scene time units)"));
        row("strain", format!("{g0} … {g1} (γ̇ t)"));
    }
    let topics: Vec<String> = i.topics.iter().map(|(t, s)| format!("{t} ({s})")).collect();
    row("topics", topics.join(", "));
    if !i.attachments.is_empty() {
        row("attachments", i.attachments.join(", "));
    }
    row(
        "chunks",
        format!(
            "{} zstd chunks: {} compressed, {} raw, ratio {:.3}",
            i.chunks,
            mb(i.compressed_bytes),
            mb(i.uncompressed_bytes),
            i.compression_ratio()
        ),
    );
    row(
        "bytes/step",
        if i.truncation.is_some() {
            format!(
                "{:.0} (readable bytes / readable steps; the unreadable {} at the end not counted)",
                i.bytes_per_step(),
                mb(i.file_bytes - i.readable_bytes())
            )
        } else {
            format!("{:.0} (file bytes / recorded steps)", i.bytes_per_step())
        },
    );
}

/// The scene-file spelling of the recorded initial placement (`grains.placement`).
fn placement_name(s: &proto::ResolvedScene) -> &'static str {
    grainflow_sim::scene::Placement::from_proto(s.initial_placement()).name()
}

/// The scene name of a recording's relaxation rule (`solver.relaxation_rule`).
fn relaxation_rule_name(solver: &proto::SolverSettings) -> &'static str {
    match solver.relaxation_rule() {
        proto::RelaxationRule::RelaxationFixed => "fixed",
        proto::RelaxationRule::RelaxationAdaptive => "adaptive",
    }
}
