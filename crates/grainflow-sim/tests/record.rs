//! Recording through grainflow-format: the header describes the resolved scene, every step is
//! recorded, and kill-and-resume from a truncated file reproduces the uninterrupted recording
//! bit for bit.

use grainflow_format::{Recording, StepRange};
use grainflow_sim::Scene;
use grainflow_sim::record::{record_to_file, resume};
use prost::Message;

const SCENE: &str = "seed = 5\n[grains]\ncount = 120\n[flow]\npacking_fraction = 0.8\nrestitution = 0.3\n\
[time]\ndt = 1e-3\nstrain = 0.4\nwarmup_strain = 0.1\n[record]\nflush_every_steps = 25\n";

fn encoded_steps(path: &std::path::Path) -> Vec<Vec<u8>> {
    let rec = Recording::open(path).unwrap();
    rec.steps(StepRange::all())
        .map(|s| s.unwrap().encode_to_vec())
        .collect()
}

#[test]
fn header_and_steps_are_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let scene = Scene::from_toml(SCENE).unwrap().resolve().unwrap();
    let summary = record_to_file(&scene, SCENE, &path, None).unwrap();
    assert_eq!(summary.steps, 400);
    let rec = Recording::open(&path).unwrap();
    assert!(rec.truncation().is_none());
    let h = rec.header();
    assert_eq!(h.scene_toml, SCENE);
    let s = h.scene.as_ref().unwrap();
    assert_eq!(s.grain_count, 120);
    assert_eq!(s.diameter, scene.diameter);
    assert_eq!(s.total_steps, 400);
    assert_eq!(s.warmup_steps, 100);
    assert_eq!(s.solver.as_ref().unwrap().norm, "quad");
    let steps: Vec<_> = rec.steps(StepRange::all()).map(|s| s.unwrap()).collect();
    assert_eq!(steps.len(), 401);
    assert!(steps[0].contacts.as_ref().is_none_or(|c| c.i.is_empty()));
    let with_contacts = steps
        .iter()
        .filter(|s| s.contacts.as_ref().is_some_and(|c| !c.i.is_empty()))
        .count();
    assert!(with_contacts > 300);
    for (k, s) in steps.iter().enumerate() {
        assert_eq!(s.step, k as u64);
        assert_eq!(s.time.to_bits(), (k as f64 * scene.dt).to_bits());
    }
}

#[test]
fn kill_and_resume_equals_uninterrupted() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.mcap");
    let scene = Scene::from_toml(SCENE).unwrap().resolve().unwrap();
    record_to_file(&scene, SCENE, &full, None).unwrap();
    let reference = encoded_steps(&full);
    let bytes = std::fs::read(&full).unwrap();
    for cut in [0.35, 0.8] {
        // A killed writer leaves a prefix of the file on disk (the writer is deterministic).
        let part = dir.path().join(format!("part-{cut}.mcap"));
        std::fs::write(&part, &bytes[..(bytes.len() as f64 * cut) as usize]).unwrap();
        let rec = Recording::open(&part).unwrap();
        assert!(rec.truncation().is_some());
        drop(rec);
        let r = resume(&part, None, None).unwrap();
        assert!(r.was_truncated);
        assert!(
            r.resumed_from > 0 && r.resumed_from < 400,
            "resumed from {}",
            r.resumed_from
        );
        assert_eq!(r.run.steps, 400 - r.resumed_from);
        let rec = Recording::open(&part).unwrap();
        assert!(
            rec.truncation().is_none(),
            "the resumed recording is complete"
        );
        let resumed = encoded_steps(&part);
        assert_eq!(resumed.len(), reference.len());
        for (k, (a, b)) in resumed.iter().zip(&reference).enumerate() {
            assert!(
                a == b,
                "cut {cut}: step {k} differs from the uninterrupted run"
            );
        }
    }
}

/// Cuts the recording `full` (400 steps) in half as a kill would, resumes the cut file and
/// checks that it equals the uninterrupted recording step for step; returns that recording's
/// encoded steps.
fn resume_of_its_first_half_is_bitwise(full: &std::path::Path) -> Vec<Vec<u8>> {
    let reference = encoded_steps(full);
    let bytes = std::fs::read(full).unwrap();
    let part = full.with_file_name("part.mcap");
    std::fs::write(&part, &bytes[..bytes.len() / 2]).unwrap();
    let r = resume(&part, None, None).unwrap();
    assert!(r.resumed_from > 0 && r.resumed_from < 400);
    let resumed = encoded_steps(&part);
    assert_eq!(resumed.len(), reference.len());
    for (k, (a, b)) in resumed.iter().zip(&reference).enumerate() {
        assert!(a == b, "step {k} differs from the uninterrupted run");
    }
    reference
}

/// A run recorded before the adaptive rule became the default, from a scene naming neither
/// `solver.relaxation_rule` nor `solver.relaxation`, was solved with the fixed rule, which its
/// header records. `--resume` continues it with that rule, bit for bit, instead of resolving
/// the scene text to today's default and refusing it as a different scene.
#[test]
fn a_run_of_the_former_default_rule_resumes_with_it() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.mcap");
    assert!(!SCENE.contains("relaxation"));
    let fixed = Scene::from_toml(&format!("{SCENE}[solver]\nrelaxation_rule = \"fixed\"\n"))
        .unwrap()
        .resolve()
        .unwrap();
    // The header stores the scene text as the former default left it: without the rule.
    record_to_file(&fixed, SCENE, &full, None).unwrap();
    resume_of_its_first_half_is_bitwise(&full);
    // Today's default for the same text is the adaptive rule: a different run.
    let today = Scene::from_toml(SCENE).unwrap().resolve().unwrap();
    assert_ne!(today.solver.relaxation_rule, fixed.solver.relaxation_rule);
}

/// A run recorded before stratified placement became the default, from a scene not naming
/// `grains.placement`, was placed uniformly; its header (schema < 1.3 / 2.2) reads
/// `INITIAL_PLACEMENT_UNIFORM`. `--resume` continues it as such, bit for bit, instead of
/// resolving the scene text to today's default and refusing it as a different scene.
#[test]
fn a_run_of_the_former_default_placement_resumes_with_it() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.mcap");
    assert!(!SCENE.contains("placement"));
    let uniform =
        Scene::from_toml(&SCENE.replace("count = 120\n", "count = 120\nplacement = \"uniform\"\n"))
            .unwrap()
            .resolve()
            .unwrap();
    // The header stores the scene text as the former default left it: without the placement.
    record_to_file(&uniform, SCENE, &full, None).unwrap();
    let h = Recording::open(&full).unwrap().header().clone();
    assert_eq!(
        h.scene.as_ref().unwrap().initial_placement(),
        grainflow_format::proto::InitialPlacement::Uniform
    );
    let reference = resume_of_its_first_half_is_bitwise(&full);
    // Today's default for the same text is stratified placement: another initial state.
    let today = Scene::from_toml(SCENE).unwrap().resolve().unwrap();
    assert_eq!(today.placement, grainflow_sim::scene::Placement::Stratified);
    let fresh = dir.path().join("fresh.mcap");
    record_to_file(&today, SCENE, &fresh, None).unwrap();
    assert_ne!(encoded_steps(&fresh)[0], reference[0]);
}

#[test]
fn resume_refuses_a_different_scene() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let short = SCENE
        .replace("strain = 0.4", "strain = 0.05")
        .replace("warmup_strain = 0.1", "warmup_strain = 0.01");
    let scene = Scene::from_toml(&short).unwrap().resolve().unwrap();
    record_to_file(&scene, &short, &path, None).unwrap();
    let other = short.replace("restitution = 0.3", "restitution = 0.4");
    let err = resume(&path, Some(&other), None).unwrap_err().to_string();
    assert!(
        err.contains("flow.restitution") && err.contains("0.3 in the recording, 0.4 in the scene"),
        "{err}"
    );
    // A longer run is named by the scene key, not by the derived step count.
    let longer = short.replace("strain = 0.05", "strain = 0.06");
    let err = resume(&path, Some(&longer), None).unwrap_err().to_string();
    assert!(
        err.contains("time.strain or time.duration") && err.contains("50 in the recording, 60"),
        "{err}"
    );
    // A complete recording resumes to itself (nothing left to do).
    let before = encoded_steps(&path);
    let r = resume(&path, None, None).unwrap();
    assert_eq!(r.run.steps, 0);
    assert_eq!(encoded_steps(&path), before);
}

#[test]
fn the_recorder_thread_writes_the_bytes_of_a_direct_write() {
    // McapSink encodes on the simulation thread and writes on its own thread; the file must
    // be byte for byte what writing each step directly with RecordingWriter gives (same
    // messages, same order, same chunking), or recordings would depend on thread timing.
    use grainflow_format::RecordingWriter;
    use grainflow_sim::record::{run_header, writer_options};
    use grainflow_sim::{FnSink, World, run_until};
    let text = "seed = 4\n[grains]\ncount = 60\n[flow]\npacking_fraction = 0.75\nrestitution = 0.5\n\
                [time]\nstrain = 0.3\n[record]\nflush_every_steps = 37\n";
    let scene = Scene::from_toml(text).unwrap().resolve().unwrap();
    // The threaded file, through the public API.
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("threaded.mcap");
    record_to_file(&scene, text, &a, None).unwrap();
    // The same run written directly, step by step.
    let b = dir.path().join("direct.mcap");
    let mut w =
        RecordingWriter::create(&b, &run_header(&scene, text), writer_options(&scene)).unwrap();
    let mut world = World::new(&scene).unwrap();
    w.write_step(&world.view()).unwrap();
    let mut err = None;
    run_until(
        &mut world,
        scene.total_steps,
        0,
        &mut FnSink(|s: &grainflow_sim::StepView<'_>| {
            if let Err(e) = w.write_step(s) {
                err.get_or_insert(e);
            }
        }),
        None,
    )
    .unwrap();
    assert!(err.is_none());
    w.finish().unwrap();
    let (fa, fb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert!(fa.len() > 10_000, "a real recording ({} bytes)", fa.len());
    assert!(
        fa == fb,
        "threaded and direct recordings differ ({} vs {} bytes)",
        fa.len(),
        fb.len()
    );
}

#[test]
fn the_committed_sample_regenerates_byte_for_byte() {
    // recordings/README.md: the sample is a full (schema 1) recording written by an earlier
    // grainflow, kept as the proof that older files stay readable. Its scene text run by
    // `record_to_file` with `record.encoding = "full"` writes no field added after schema 1.0
    // (Step.dt = 0 is not encoded, the header's minor version stays 0, the compact markers are
    // absent), so every message of the committed file must come out byte-identical. The file
    // as a whole differs only in the embedded schema descriptors (those of the schema it was
    // written with). And the default, compact, recording of the same scene decodes to the
    // committed file's steps bit for bit. The sample was placed uniformly, the only placement
    // before stratified placement became the default (2026-12-21): its header reads
    // INITIAL_PLACEMENT_UNIFORM, and uniform placement writes no field added after 1.0 either.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let toml = std::fs::read_to_string(root.join("recordings/sample-nu080-e050.toml")).unwrap();
    let committed_path = root.join("recordings/sample-nu080-e050.mcap");
    let committed = std::fs::read(&committed_path).unwrap();
    let mut scene = Scene::from_toml(&toml).unwrap().resolve().unwrap();
    let header = Recording::open(&committed_path).unwrap().header().clone();
    assert_eq!(
        header.scene.as_ref().unwrap().initial_placement(),
        grainflow_format::proto::InitialPlacement::Uniform
    );
    scene.placement = grainflow_sim::scene::Placement::Uniform;
    assert_eq!(scene.record.encoding(), grainflow_format::Encoding::Compact);
    let dir = tempfile::tempdir().unwrap();
    let compact_path = dir.path().join("compact.mcap");
    record_to_file(&scene, &toml, &compact_path, None).unwrap();
    scene.record.encoding = Some("full".into());
    let path = dir.path().join("sample.mcap");
    record_to_file(&scene, &toml, &path, None).unwrap();
    let fresh = std::fs::read(&path).unwrap();
    type Msg = (String, u64, u64, u32, Vec<u8>);
    let messages = |b: &[u8]| -> Vec<Msg> {
        mcap::MessageStream::new(b)
            .unwrap()
            .map(|m| {
                let m = m.unwrap();
                let topic = m.channel.topic.clone();
                (
                    topic,
                    m.log_time,
                    m.publish_time,
                    m.sequence,
                    m.data.into_owned(),
                )
            })
            .collect()
    };
    let (a, b) = (messages(&fresh), messages(&committed));
    assert_eq!(a.len(), 302, "header + steps 0..=300");
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!(x == y, "message {} at log time {} differs", x.0, x.1);
    }
    let old = Recording::open(&committed_path).unwrap();
    assert_eq!(old.encoding(), grainflow_format::Encoding::Full);
    let compact = Recording::open(&compact_path).unwrap();
    assert_eq!(compact.encoding(), grainflow_format::Encoding::Compact);
    let steps =
        |r: &Recording| -> Vec<_> { r.steps(StepRange::all()).map(|s| s.unwrap()).collect() };
    let (old_steps, compact_steps) = (steps(&old), steps(&compact));
    assert_eq!(old_steps.len(), 301);
    assert_eq!(old_steps.len(), compact_steps.len());
    for (o, c) in old_steps.iter().zip(&compact_steps) {
        assert!(
            grainflow_format::bitwise_eq(o, c),
            "step {} differs",
            o.step
        );
    }
    assert!(
        compact.file_bytes() * 3 < old.file_bytes(),
        "compact is ≥ 3× smaller"
    );
}
