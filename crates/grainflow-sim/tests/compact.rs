//! Compact recordings (schema 2) decode to exactly the steps the simulator handed over: every
//! field of every step bit for bit, in sheared runs where grains wrap across the sheared
//! boundary and contacts reach across it, with fixed and adaptive steps and both activation
//! laws; the derivation actually replaces the stored columns (it is not a silent fallback to
//! storing them); truncated compact files read to their last complete chunk.

use grainflow_format::{Encoding, Recording, StepParts, StepRange, bitwise_eq, proto};
use grainflow_sim::record::record_to_file;
use grainflow_sim::run::run_scene;
use grainflow_sim::sink::MemorySink;
use grainflow_sim::{ResolvedScene, Scene, World};
use prost::Message;

mod common;

/// A dense sheared scene (ν = 0.8: contacts on every step, many across the sheared boundary;
/// γ̇ = 1 with fluctuations: grains cross it), small chunks so that many key frames occur.
fn scene_text(extra: &str) -> String {
    format!(
        "seed = 11\n[grains]\ncount = 150\n[flow]\npacking_fraction = 0.8\nrestitution = 0.5\n\
         [time]\ndt = 1e-3\nstrain = 0.6\n{extra}\n[record]\nflush_every_steps = 97\n"
    )
}

fn simulated(scene: &ResolvedScene) -> Vec<proto::Step> {
    let mut world = World::new(scene).unwrap();
    let mut sink = MemorySink::new();
    grainflow_sim::run::emit_current(&world, &mut sink).unwrap();
    run_scene(&mut world, scene, &mut sink, None).unwrap();
    sink.steps
}

fn recorded(path: &std::path::Path) -> Vec<proto::Step> {
    let rec = Recording::open(path).unwrap();
    rec.steps(StepRange::all()).map(|s| s.unwrap()).collect()
}

/// The raw messages of a recording, as stored (not expanded): what a third-party reader sees.
fn stored_messages(path: &std::path::Path) -> Vec<proto::Step> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == grainflow_format::STEP_TOPIC)
        .map(|m| proto::Step::decode(&m.data[..]).unwrap())
        .collect()
}

fn check_scene(extra: &str) {
    let text = scene_text(extra);
    let scene = common::scene(&text);
    assert_eq!(scene.record.encoding(), Encoding::Compact, "the default");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("compact.mcap");
    record_to_file(&scene, &text, &path, None).unwrap();
    let rec = Recording::open(&path).unwrap();
    assert_eq!(rec.encoding(), Encoding::Compact);
    assert_eq!(
        rec.header().schema_major,
        grainflow_format::SCHEMA_MAJOR_COMPACT
    );

    let want = simulated(&scene);
    let got = recorded(&path);
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(&want) {
        assert!(bitwise_eq(g, w), "{extra}: step {} differs", w.step);
    }
    // Read without the contacts (a temperature-only pass): the same steps less their
    // contacts, whose bytes were skipped and whose geometry was not derived.
    let grains_only: Vec<proto::Step> = rec
        .step_batches_of(StepRange::all(), 2, StepParts::GRAINS)
        .flat_map(|b| b.unwrap())
        .collect();
    assert_eq!(grains_only.len(), want.len());
    for (g, w) in grains_only.iter().zip(&want) {
        assert!(
            g.contacts.is_none(),
            "{extra}: step {} has contacts",
            w.step
        );
        let w = proto::Step {
            contacts: None,
            ..w.clone()
        };
        assert!(bitwise_eq(g, &w), "{extra}: step {} differs", w.step);
    }

    // What the file stores: key frames with every column, derived steps without positions and
    // contact geometry, a few stored positions (grains wrapped across the sheared boundary).
    let stored = stored_messages(&path);
    let (mut key, mut derived, mut stored_positions, mut geometry_stored) = (0, 0, 0, 0);
    let mut derived_across_boundary = 0;
    for s in &stored {
        let (g, c) = (
            s.grains.clone().unwrap_or_default(),
            s.contacts.clone().unwrap_or_default(),
        );
        match g.derived_positions {
            None => {
                key += 1;
                assert_eq!(g.x.len(), 150);
            }
            Some(d) => {
                derived += 1;
                assert!(g.x.is_empty() && g.y.is_empty());
                stored_positions += d.index.len();
            }
        }
        if c.derived_geometry {
            assert!(c.nx.is_empty() && c.gap.is_empty() && c.normal_velocity_pre.is_empty());
            derived_across_boundary += c.image_y.iter().filter(|&&k| k != 0).count();
        } else if !c.i.is_empty() {
            geometry_stored += 1;
        }
    }
    let steps = stored.len();
    // Step 0 and the first step of every chunk of 97 steps are key frames.
    assert_eq!(key, steps.div_ceil(97), "{extra}");
    assert_eq!(derived, steps - key);
    assert_eq!(
        geometry_stored,
        key - 1,
        "{extra}: only key frames store geometry"
    );
    assert!(
        derived_across_boundary > 100,
        "{extra}: {derived_across_boundary}"
    );
    // Fluctuations carry grains across the sheared boundary now and then: their positions are
    // stored (a handful per hundred steps at N = 150), the rest derived.
    assert!(
        stored_positions > 0,
        "{extra}: no grain crossed the boundary?"
    );
    assert!(
        stored_positions < derived * 150 / 50,
        "{extra}: {stored_positions} positions stored in {derived} derived steps"
    );
}

#[test]
fn compact_recordings_decode_to_the_simulated_steps_bit_for_bit() {
    check_scene("");
}

#[test]
fn compact_recordings_are_exact_with_adaptive_steps_and_predictive_activation() {
    check_scene(
        "stepping = \"adaptive\"\nmax_approach = 0.002\n[solver]\nactivation = \"predictive\"",
    );
}

#[test]
fn full_and_compact_recordings_of_a_run_hold_the_same_steps_and_compact_is_smaller() {
    let dir = tempfile::tempdir().unwrap();
    let mut sizes = Vec::new();
    let mut steps = Vec::new();
    for enc in ["full", "compact"] {
        let text = scene_text("") + &format!("encoding = \"{enc}\"\n");
        let scene = Scene::from_toml(&text).unwrap().resolve().unwrap();
        let path = dir.path().join(format!("{enc}.mcap"));
        record_to_file(&scene, &text, &path, None).unwrap();
        sizes.push(std::fs::metadata(&path).unwrap().len());
        steps.push(recorded(&path));
        let major = Recording::open(&path).unwrap().header().schema_major;
        assert_eq!(major, if enc == "full" { 1 } else { 2 });
    }
    assert_eq!(steps[0].len(), steps[1].len());
    assert!(
        steps[0]
            .iter()
            .zip(&steps[1])
            .all(|(a, b)| bitwise_eq(a, b))
    );
    // Positions and contact geometry are about two thirds of a dense step's compressed bytes
    // (docs/format.md); at this small N the fixed costs weigh more, so only ≥ 2× is asserted.
    assert!(
        sizes[0] > 2 * sizes[1],
        "full {} B, compact {} B",
        sizes[0],
        sizes[1]
    );
}

#[test]
fn a_truncated_compact_recording_reads_to_its_last_complete_chunk() {
    let text = scene_text("");
    let scene = common::scene(&text);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    record_to_file(&scene, &text, &path, None).unwrap();
    let want = recorded(&path);
    let bytes = std::fs::read(&path).unwrap();
    for cut in [0.3, 0.55, 0.9] {
        let cut_path = dir.path().join("cut.mcap");
        std::fs::write(&cut_path, &bytes[..(bytes.len() as f64 * cut) as usize]).unwrap();
        let rec = Recording::open(&cut_path).unwrap();
        assert!(rec.truncation().is_some());
        let got = recorded(&cut_path);
        assert!(!got.is_empty());
        // Whole chunks only, each decoded from its own key frame.
        assert_eq!(got.len() % 97, 0, "cut {cut}: {} steps", got.len());
        assert!(
            got.iter().zip(&want).all(|(a, b)| bitwise_eq(a, b)),
            "cut {cut}"
        );
        // Random access inside a chunk decodes from the chunk's key frame.
        let k = got.len() as u64 - 5;
        assert!(bitwise_eq(&rec.read_step(k).unwrap(), &want[k as usize]));
    }
}
