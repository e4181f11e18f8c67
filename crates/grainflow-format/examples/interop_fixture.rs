//! Writes a small recording and the values it holds as JSON, for the third-party reader check
//! `tests/interop/check_mcap.py` (Python `mcap` + `mcap-protobuf-support`, schema from the file).
//!
//! Usage: `cargo run -p grainflow-format --example interop_fixture -- OUT_DIR`

use std::path::PathBuf;

use grainflow_format::{RecordingWriter, StepView, WriterOptions, proto};
use serde_json::json;

/// splitmix64, so the fixture is the same on every machine.
fn next(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Finite values spanning many magnitudes and both signs (JSON cannot carry NaN).
fn value(state: &mut u64) -> f64 {
    let u = (next(state) >> 11) as f64 / (1u64 << 53) as f64;
    let scale = 10f64.powi((next(state) % 40) as i32 - 20);
    (u - 0.5) * scale
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .ok_or("usage: interop_fixture OUT_DIR")?,
    );
    std::fs::create_dir_all(&dir)?;
    let n = 37usize;
    let mut s = 2024u64;
    let header = proto::RunHeader {
        schema_major: grainflow_format::SCHEMA_MAJOR,
        schema_minor: grainflow_format::SCHEMA_MINOR,
        software: grainflow_format::software_version(),
        scene_toml: "# interop fixture\n[grains]\ncount = 37\n".into(),
        scene: Some(proto::ResolvedScene {
            grain_count: n as u32,
            diameter: (0..n)
                .map(|k| if k % 2 == 0 { 1.0 / 1.2 } else { 1.4 / 1.2 })
                .collect(),
            mass: (0..n).map(|_| value(&mut s).abs()).collect(),
            box_x: 7.5,
            box_y: 8.25,
            packing_fraction: 0.8,
            restitution: 0.92,
            shear_rate: 1.0,
            dt: 1e-3,
            seed: 99,
            total_steps: 40,
            warmup_steps: 5,
            areal_density: 1.0,
            size_distribution: "bidisperse(ratio=1.4,fraction=0.5)".into(),
            initial_temperature: 0.0,
            solver: Some(proto::SolverSettings {
                tolerance: 1e-6,
                max_sweeps: 500,
                relaxation: 1.0,
                norm: "quad".into(),
                activation: 0,
                relaxation_rule: 0,
            }),
            stepping: None,
            initial_placement: proto::InitialPlacement::Stratified as i32,
        }),
        first_step: 0,
    };
    let path = dir.join("interop.mcap");
    // Small chunks so the Python reader crosses chunk boundaries.
    let opts = WriterOptions {
        chunk_size: Some(4096),
        ..WriterOptions::default()
    };
    let mut w = RecordingWriter::create(&path, &header, opts)?;
    let mut expected = Vec::new();
    for k in 0..=40u64 {
        let c = (k % 5) as usize * 3;
        let v = |s: &mut u64, m: usize| (0..m).map(|_| value(s)).collect::<Vec<f64>>();
        let step = proto::Step {
            step: k,
            time: k as f64 * 1e-3,
            strain: k as f64 * 1e-3,
            lees_edwards_offset: (k as f64 * 8.25e-3) % 7.5,
            grains: Some(proto::Grains {
                x: v(&mut s, n),
                y: v(&mut s, n),
                vx: v(&mut s, n),
                vy: v(&mut s, n),
                derived_positions: None,
            }),
            contacts: Some(proto::Contacts {
                i: (0..c).map(|q| q as u32).collect(),
                j: (0..c).map(|q| (q + 1) as u32).collect(),
                nx: v(&mut s, c),
                ny: v(&mut s, c),
                gap: v(&mut s, c),
                impulse: v(&mut s, c),
                normal_velocity_pre: v(&mut s, c),
                image_x: (0..c).map(|q| (q % 3) as i32 - 1).collect(),
                image_y: (0..c).map(|q| 1 - (q % 3) as i32).collect(),
                derived_geometry: false,
            }),
            solver: Some(proto::SolverStats {
                sweeps: k as u32 * 7,
                residual: value(&mut s).abs(),
                converged: k % 3 != 0,
                candidates: c as u32 + 2,
                max_overlap: value(&mut s).abs(),
                mean_overlap: value(&mut s).abs(),
            }),
            diagnostics: Some(proto::Diagnostics {
                static_xx: value(&mut s),
                static_xy: value(&mut s),
                static_yy: value(&mut s),
                collisional_xx: value(&mut s),
                collisional_xy: value(&mut s),
                collisional_yy: value(&mut s),
                kinetic_energy: value(&mut s).abs(),
            }),
            // Δt_n as an adaptive run records it (0 in fixed-step runs).
            dt: value(&mut s).abs(),
        };
        w.write_step(&StepView::of(&step))?;
        // Destructured field by field, so that a field added to the schema is a compile error
        // here until the third-party reader is asked to decode it too.
        let proto::Step {
            step: k,
            time,
            strain,
            lees_edwards_offset,
            grains,
            contacts,
            solver,
            diagnostics,
            dt,
        } = &step;
        let proto::Grains {
            x,
            y,
            vx,
            vy,
            // A full recording (schema 1) has no compact markers: tests/interop/check_compact.py
            // reads compact ones.
            derived_positions: _,
        } = grains.as_ref().ok_or("grains")?;
        let proto::Contacts {
            i,
            j,
            nx,
            ny,
            gap,
            impulse,
            normal_velocity_pre,
            image_x,
            image_y,
            derived_geometry: _,
        } = contacts.as_ref().ok_or("contacts")?;
        let proto::SolverStats {
            sweeps,
            residual,
            converged,
            candidates,
            max_overlap,
            mean_overlap,
        } = solver.unwrap_or_default();
        let proto::Diagnostics {
            static_xx,
            static_xy,
            static_yy,
            collisional_xx,
            collisional_xy,
            collisional_yy,
            kinetic_energy,
        } = diagnostics.unwrap_or_default();
        expected.push(json!({
            "step": k, "time": time, "strain": strain,
            "lees_edwards_offset": lees_edwards_offset, "dt": dt,
            "grains": {"x": x, "y": y, "vx": vx, "vy": vy},
            "contacts": {"i": i, "j": j, "nx": nx, "ny": ny, "gap": gap,
                         "impulse": impulse, "normal_velocity_pre": normal_velocity_pre,
                         "image_x": image_x, "image_y": image_y},
            "solver": {"sweeps": sweeps, "residual": residual, "converged": converged,
                       "candidates": candidates, "max_overlap": max_overlap, "mean_overlap": mean_overlap},
            "diagnostics": {"static_xx": static_xx, "static_xy": static_xy, "static_yy": static_yy,
                            "collisional_xx": collisional_xx, "collisional_xy": collisional_xy,
                            "collisional_yy": collisional_yy, "kinetic_energy": kinetic_energy},
        }));
    }
    w.finish()?;
    let sc = header.scene.as_ref().ok_or("scene")?;
    let doc = json!({
        "header": {
            "schema_major": header.schema_major, "schema_minor": header.schema_minor,
            "software": header.software, "scene_toml": header.scene_toml,
            "scene": {"grain_count": sc.grain_count, "diameter": sc.diameter, "mass": sc.mass,
                      "box_x": sc.box_x, "box_y": sc.box_y, "restitution": sc.restitution,
                      "dt": sc.dt, "seed": sc.seed, "size_distribution": sc.size_distribution},
        },
        "steps": expected,
    });
    std::fs::write(dir.join("expected.json"), serde_json::to_string(&doc)?)?;
    println!("{}", path.display());
    Ok(())
}
