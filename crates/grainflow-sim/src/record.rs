//! Recording runs through `grainflow-format`: the MCAP sink, the run header, fresh runs and
//! resumption from a (possibly truncated) recording.
//!
//! Resumption: the recording is its own checkpoint. The state after a step is exactly
//! (step index, x, y, v_x, v_y, impulses of the active contacts keyed by (i, j)), all of which
//! every recorded step holds. [`resume`] checks that the scene resolves to the header's scene,
//! restarts the world from the last complete step, and writes a new complete recording (the
//! readable steps copied, then the continuation) under the target's temporary name
//! ([`grainflow_format::partial_path`]), renamed over it at the first complete chunk that holds
//! a new step ([`grainflow_format::PublishGate`]): a resume that is killed or fails before that
//! loses nothing the old file held, and one killed after it keeps its progress.

use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;
use std::time::Duration;

use grainflow_format::{
    DamagedChunk, Encoding, Flushed, FormatError, Publish, Recording, RecordingWriter, StepRange,
    WriterOptions, proto,
};

use crate::run::{Progress, RunError, RunSummary, emit_current, run_scene};
use crate::scene::{
    Activation, NORM_NAME, Placement, RecordScene, ResolvedScene, Scene, SceneError,
    SolverSettings, Stepping,
};
use crate::sink::{ControlFlow, RunEnd, StepSink, StepView};
use crate::solver::RelaxationRule;
use crate::world::{SimError, World};

/// Errors of a recorded run.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// Scene problem.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// Engine problem.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// Recording problem.
    #[error(transparent)]
    Format(#[from] FormatError),
    /// The recording cannot be resumed with this scene.
    #[error("cannot resume {path}: {what}")]
    Resume {
        /// The recording.
        path: PathBuf,
        /// Why.
        what: String,
    },
    /// The run failed before its first complete chunk; the file it would have replaced was
    /// left as it was.
    #[error(
        "the run failed before its first chunk was complete, so the existing {path} was left \
         unchanged"
    )]
    KeptExisting {
        /// The recording left unchanged.
        path: PathBuf,
        /// The run's error.
        source: Box<RecordError>,
    },
    /// File system problem outside the format (temporary file, rename).
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
}

impl From<RunError<FormatError>> for RecordError {
    fn from(e: RunError<FormatError>) -> Self {
        match e {
            RunError::Sim(s) => RecordError::Sim(s),
            RunError::Sink(f) => RecordError::Format(f),
        }
    }
}

/// The header's resolved scene for `scene`.
pub fn resolved_scene_proto(scene: &ResolvedScene) -> proto::ResolvedScene {
    // Destructured field by field: a field added to the resolved scene does not compile here
    // until it is recorded in the header (or named as left out).
    let ResolvedScene {
        diameter,
        mass,
        box_x,
        box_y,
        packing_fraction,
        restitution,
        shear_rate,
        dt,
        stepping,
        end_time,
        seed,
        total_steps,
        warmup_steps,
        areal_density,
        distribution,
        placement,
        initial_temperature,
        solver,
        // How the file is written, not what was simulated: not part of the header.
        record: _,
    } = scene;
    let SolverSettings {
        tolerance,
        max_sweeps,
        relaxation,
        relaxation_rule,
        activation,
    } = solver;
    proto::ResolvedScene {
        grain_count: diameter.len() as u32,
        diameter: diameter.clone(),
        mass: mass.clone(),
        box_x: *box_x,
        box_y: *box_y,
        packing_fraction: *packing_fraction,
        restitution: *restitution,
        shear_rate: *shear_rate,
        dt: *dt,
        seed: *seed,
        total_steps: *total_steps,
        warmup_steps: *warmup_steps,
        areal_density: *areal_density,
        size_distribution: distribution.describe(),
        initial_temperature: *initial_temperature,
        solver: Some(proto::SolverSettings {
            tolerance: *tolerance,
            max_sweeps: *max_sweeps,
            relaxation: *relaxation,
            norm: NORM_NAME.to_string(),
            activation: match activation {
                Activation::Overlap => proto::Activation::Overlap,
                Activation::Predictive => proto::Activation::Predictive,
            } as i32,
            relaxation_rule: match relaxation_rule {
                RelaxationRule::Fixed => proto::RelaxationRule::RelaxationFixed,
                RelaxationRule::Adaptive => proto::RelaxationRule::RelaxationAdaptive,
            } as i32,
        }),
        initial_placement: placement.to_proto() as i32,
        stepping: match stepping {
            Stepping::Fixed => None,
            Stepping::Adaptive { max_approach } => Some(proto::AdaptiveStepping {
                max_approach: *max_approach,
                end_time: *end_time,
            }),
        },
    }
}

impl Placement {
    /// The header's value for this placement (`ResolvedScene.initial_placement`).
    pub fn to_proto(self) -> proto::InitialPlacement {
        match self {
            Placement::Uniform => proto::InitialPlacement::Uniform,
            Placement::Stratified => proto::InitialPlacement::Stratified,
        }
    }

    /// The placement a header records (older headers, without the field, read uniform).
    pub fn from_proto(p: proto::InitialPlacement) -> Placement {
        match p {
            proto::InitialPlacement::Uniform => Placement::Uniform,
            proto::InitialPlacement::Stratified => Placement::Stratified,
        }
    }
}

/// The lowest schema minor version whose fields a recording of `scene` uses, so that files
/// that use no newer field stay byte-identical to older ones: for full recordings 1.0 (fixed
/// steps, overlap activation, fixed ω, uniform placement), 1.1 (adaptive steps or predictive
/// activation), 1.2 (the adaptive relaxation rule), 1.3 (stratified placement); for compact
/// ones 2.0 (every field of 1.1), 2.1 (the adaptive relaxation rule) or 2.2 (stratified
/// placement).
pub fn schema_minor(scene: &ResolvedScene) -> u32 {
    let stratified = scene.placement == Placement::Stratified;
    let adaptive_relaxation = scene.solver.relaxation_rule == RelaxationRule::Adaptive;
    match scene.record.encoding() {
        Encoding::Compact if stratified => grainflow_format::SCHEMA_MINOR_COMPACT,
        Encoding::Compact if adaptive_relaxation => {
            grainflow_format::SCHEMA_MINOR_COMPACT_RELAXATION
        }
        Encoding::Compact => grainflow_format::SCHEMA_MINOR_BASE,
        Encoding::Full if stratified => grainflow_format::SCHEMA_MINOR,
        Encoding::Full if adaptive_relaxation => grainflow_format::SCHEMA_MINOR_RELAXATION,
        Encoding::Full
            if scene.stepping == Stepping::Fixed
                && scene.solver.activation == Activation::Overlap =>
        {
            grainflow_format::SCHEMA_MINOR_BASE
        }
        Encoding::Full => grainflow_format::SCHEMA_MINOR_ACTIVATION,
    }
}

/// The run header of a fresh recording of `scene` (`scene_toml` = the scene text as given).
pub fn run_header(scene: &ResolvedScene, scene_toml: &str) -> proto::RunHeader {
    proto::RunHeader {
        schema_major: scene.record.encoding().schema_major(),
        schema_minor: schema_minor(scene),
        software: grainflow_format::software_version(),
        scene_toml: scene_toml.to_string(),
        scene: Some(resolved_scene_proto(scene)),
        first_step: 0,
    }
}

/// Writer options from the scene's `[record]` table (format defaults otherwise).
pub fn writer_options(scene: &ResolvedScene) -> WriterOptions {
    let mut o = WriterOptions::default();
    let RecordScene {
        // Where, not how: the CLI's output path.
        path: _,
        chunk_size,
        compression_level,
        flush_every_steps,
        flush_interval_seconds,
        // In the header (its schema major version), not in the writer's options.
        encoding: _,
        key_frame_interval,
    } = &scene.record;
    if let Some(k) = *key_frame_interval {
        o.key_frame_interval = k;
    }
    if let Some(c) = *chunk_size {
        o.chunk_size = Some(c);
    }
    if let Some(l) = *compression_level {
        o.compression_level = l;
    }
    if let Some(f) = *flush_every_steps {
        o.flush_every_steps = f;
    }
    if let Some(s) = *flush_interval_seconds {
        o.flush_interval = Some(Duration::from_secs_f64(s));
    }
    o
}

/// Steps handed to the writer thread at once. A channel round trip per step to a thread that
/// did nothing else slowed an N = 1000 run by × 1.14–1.18 (ν = 0.8, e = 0.5) and × 1.44–1.46
/// (ν = 0.7, e = 0.92: 0.17 ms steps) on this 2-core machine (`cargo run --release -p
/// grainflow-bench --example recorder_cost`, docs/format.md "Compact recordings"); batches of 8
/// wake the writer an eighth as often. The steps of an unsent batch are in no complete chunk
/// yet, so a kill loses nothing more than before.
const BATCH: usize = 8;
/// Batches in flight between the simulation and the writer thread (bounds the memory a slow
/// disk can make the sink hold: 8 × 8 steps).
const IN_FLIGHT: usize = 8;

/// A file recording's sink.
pub type FileSink = McapSink<BufWriter<File>>;

impl FileSink {
    /// [`McapSink::new`] for a file recording, keeping its flush counters for
    /// [`flushed`](Self::flushed).
    pub fn for_file(writer: RecordingWriter<BufWriter<File>>) -> Result<FileSink, FormatError> {
        let flushed = writer.flushed();
        let mut sink = McapSink::new(writer)?;
        sink.flushed = flushed;
        Ok(sink)
    }

    /// Steps and bytes the writer has handed to the operating system.
    pub fn flushed(&self) -> Option<Arc<Flushed>> {
        self.flushed.clone()
    }
}

/// How the writer thread closed the recording.
enum Closed<W> {
    /// Finished after a successful run.
    Done(W),
    /// Closed after a failed run; whether the steps written are at the destination.
    Failed { published: bool },
}

/// A sink writing every step into a grainflow recording.
///
/// Each step is copied on the caller's thread (into recycled buffers) and handed to a writer
/// thread that encodes it (deriving what a compact recording leaves out), does the MCAP
/// framing, the zstd compression and the file I/O, so that recording overlaps simulation on a
/// second core. The file holds exactly the bytes a direct [`RecordingWriter::write_step`]
/// would write, in the same order.
pub struct McapSink<W: Write + Seek + Send + 'static> {
    tx: Option<SyncSender<Vec<proto::Step>>>,
    spare: Receiver<Vec<proto::Step>>,
    /// The batch being filled (its first `filled` steps are current; the rest are recycled
    /// buffers).
    batch: Vec<proto::Step>,
    filled: usize,
    writer: Option<JoinHandle<Result<Closed<W>, FormatError>>>,
    failed: Arc<AtomicBool>,
    flushed: Option<Arc<Flushed>>,
    path: PathBuf,
    /// How [`StepSink::finish`] closed the recording.
    closed: Option<Closed<W>>,
}

impl<W: Write + Seek + Send + 'static> McapSink<W> {
    /// Starts the writer thread on an open writer.
    pub fn new(mut writer: RecordingWriter<W>) -> Result<Self, FormatError> {
        let path = writer.path().to_owned();
        let (tx, rx) = sync_channel::<Vec<proto::Step>>(IN_FLIGHT);
        let (back, spare) = sync_channel::<Vec<proto::Step>>(IN_FLIGHT);
        let failed = Arc::new(AtomicBool::new(false));
        let failed_thread = Arc::clone(&failed);
        let handle = std::thread::Builder::new()
            .name("grainflow-recorder".into())
            .spawn(move || {
                for batch in rx {
                    for step in &batch {
                        writer.write_step(&StepView::of(step))?;
                    }
                    let _ = back.try_send(batch);
                }
                if failed_thread.load(Ordering::Acquire) {
                    writer
                        .finish_failed()
                        .map(|published| Closed::Failed { published })
                } else {
                    writer.finish().map(Closed::Done)
                }
            })
            .map_err(|source| FormatError::Io {
                path: path.clone(),
                source,
            })?;
        Ok(McapSink {
            tx: Some(tx),
            spare,
            batch: Vec::with_capacity(BATCH),
            filled: 0,
            writer: Some(handle),
            failed,
            flushed: None,
            path,
            closed: None,
        })
    }

    /// The underlying sink of a recording closed after a completed or stopped run (by
    /// [`StepSink::finish`], or here if the sink was driven by hand): waits for the writer
    /// thread, which writes the summary.
    pub fn close(mut self) -> Result<W, FormatError> {
        let closed = match self.closed.take() {
            Some(c) => c,
            None => self.join()?,
        };
        match closed {
            Closed::Done(w) => Ok(w),
            Closed::Failed { .. } => Err(self.thread_error("the recording was closed as failed")),
        }
    }

    /// Whether the run failed before the recording's first complete chunk, so that an existing
    /// file at the destination was left as it was ([`RecordingWriter::finish_failed`]).
    pub fn kept_existing(&self) -> bool {
        matches!(self.closed, Some(Closed::Failed { published: false }))
    }

    /// Hands the filled part of the current batch to the writer thread; false if it stopped.
    fn send_batch(&mut self) -> bool {
        if self.filled == 0 {
            return true;
        }
        let mut batch = std::mem::replace(
            &mut self.batch,
            self.spare
                .try_recv()
                .unwrap_or_else(|_| Vec::with_capacity(BATCH)),
        );
        batch.truncate(self.filled);
        self.filled = 0;
        self.tx.as_ref().is_some_and(|tx| tx.send(batch).is_ok())
    }

    fn join(&mut self) -> Result<Closed<W>, FormatError> {
        // The steps not yet handed over belong to the file (also after a failed run).
        self.send_batch();
        self.tx = None;
        match self.writer.take().map(JoinHandle::join) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(self.thread_error("the recording thread panicked")),
            None => Err(self.thread_error("the recording thread already stopped on an error")),
        }
    }

    fn thread_error(&self, what: &str) -> FormatError {
        FormatError::Io {
            path: self.path.clone(),
            source: std::io::Error::other(what.to_string()),
        }
    }
}

impl<W: Write + Seek + Send + 'static> StepSink for McapSink<W> {
    type Error = FormatError;
    fn step(&mut self, s: &StepView<'_>) -> Result<ControlFlow<()>, FormatError> {
        s.validate()?;
        if self.batch.len() == self.filled {
            self.batch.push(proto::Step::default());
        }
        s.copy_into(&mut self.batch[self.filled]);
        self.filled += 1;
        let sent = self.filled < BATCH || self.send_batch();
        if sent {
            Ok(ControlFlow::Continue(()))
        } else {
            // The writer thread stopped: report its error.
            match self.join() {
                Err(e) => Err(e),
                Ok(_) => Err(self.thread_error("the recording thread stopped early")),
            }
        }
    }

    /// Closes the recording: after a completed or stopped run, the summary is written and the
    /// file published; after a failed one, the file is closed cleanly with every step up to the
    /// failure, except that a run failing before its first complete chunk leaves an existing
    /// file at the destination untouched ([`kept_existing`](Self::kept_existing)).
    fn finish(&mut self, end: RunEnd) -> Result<(), FormatError> {
        if self.closed.is_some() || (self.writer.is_none() && end != RunEnd::Failed) {
            return Ok(());
        }
        if end != RunEnd::Failed {
            self.closed = Some(self.join()?);
            return Ok(());
        }
        self.failed.store(true, Ordering::Release);
        let published = match self.join() {
            Ok(Closed::Failed { published }) => published,
            Ok(Closed::Done(_)) => true,
            // The writer itself failed (a full disk, say) and removed its unpublished
            // temporary file: an existing file at the destination is the old one.
            Err(_) => {
                !(self.flushed.as_ref().is_some_and(|f| !f.published()) && self.path.exists())
            }
        };
        self.closed = Some(Closed::Failed { published });
        Ok(())
    }
}

impl<W: Write + Seek + Send + 'static> Drop for McapSink<W> {
    fn drop(&mut self) {
        // Unfinished (an error path): still close the file cleanly, as a failed run.
        if self.writer.is_some() {
            self.failed.store(true, Ordering::Release);
            let _ = self.join();
        }
    }
}

/// Runs `world` to the end of `scene` into the recorder (an ordinary sink: the run closes it
/// through [`StepSink::finish`], completed or failed) and turns a failure that left an existing
/// file untouched into [`RecordError::KeptExisting`].
fn run_recorded<W: Write + Seek + Send + 'static>(
    world: &mut World,
    scene: &ResolvedScene,
    mut sink: McapSink<W>,
    progress: Option<&mut Progress>,
) -> Result<(RunSummary, W), RecordError> {
    match run_scene(world, scene, &mut sink, progress) {
        Ok(mut summary) => {
            let flushed = sink.flushed.clone();
            let out = sink.close()?;
            summary.longest_chunk_interval = flushed.map(|f| f.longest_gap());
            Ok((summary, out))
        }
        Err(e) if sink.kept_existing() => Err(RecordError::KeptExisting {
            path: sink.path.clone(),
            source: Box::new(e.into()),
        }),
        Err(e) => Err(e.into()),
    }
}

/// Records a fresh run of `scene` into any seekable sink (files: [`record_to_file`]).
pub fn record<W: Write + Seek + Send + 'static>(
    scene: &ResolvedScene,
    scene_toml: &str,
    out: W,
    progress: Option<&mut Progress>,
) -> Result<(RunSummary, World), RecordError> {
    let mut world = World::new(scene)?;
    let writer = RecordingWriter::new(out, &run_header(scene, scene_toml), writer_options(scene))?;
    let mut sink = McapSink::new(writer)?;
    emit_current(&world, &mut sink)?;
    let (summary, _) = run_recorded(&mut world, scene, sink, progress)?;
    Ok((summary, world))
}

/// Records a fresh run of `scene` into the file `path`.
pub fn record_to_file(
    scene: &ResolvedScene,
    scene_toml: &str,
    path: &Path,
    progress: Option<&mut Progress>,
) -> Result<RunSummary, RecordError> {
    let mut world = World::new(scene)?;
    let writer =
        RecordingWriter::create(path, &run_header(scene, scene_toml), writer_options(scene))?;
    let mut sink = FileSink::for_file(writer)?;
    emit_current(&world, &mut sink)?;
    let progress = progress.map(|p| {
        p.watch_recording(
            sink.flushed(),
            crate::budget::recorded_steps(scene).unwrap_or(0),
            parent_dir(path),
        )
    });
    run_recorded(&mut world, scene, sink, progress).map(|(summary, _)| summary)
}

/// The directory holding `path` (`""` for a bare file name: the working directory).
fn parent_dir(path: &Path) -> PathBuf {
    path.parent().map(Path::to_path_buf).unwrap_or_default()
}

/// What [`resume`] did.
#[derive(Clone, Debug, PartialEq)]
pub struct ResumeSummary {
    /// Last complete step found in the recording.
    pub resumed_from: u64,
    /// Whether the recording had been truncated.
    pub was_truncated: bool,
    /// The first damaged chunk, when a salvage ([`resume_with`] with `skip_damaged`) left it
    /// and everything after it out.
    pub damaged: Option<DamagedChunk>,
    /// Statistics of the continuation.
    pub run: RunSummary,
}

/// Where a resumed scene differs from the recording's header: the resolved field, the scene
/// keys it comes from, and both values where they are short.
#[derive(Debug, Clone, PartialEq)]
struct Difference {
    field: &'static str,
    keys: &'static str,
    values: Option<(String, String)>,
}

impl std::fmt::Display for Difference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} differs (resolved field `{}`", self.keys, self.field)?;
        if let Some((have, want)) = &self.values {
            write!(f, ": {have} in the recording, {want} in the scene")?;
        }
        write!(f, ")")
    }
}

/// The first field where two resolved scenes differ, named by the scene keys it comes from.
/// `a` is destructured exhaustively: a new header field does not compile until it is compared
/// here.
fn first_difference(a: &proto::ResolvedScene, b: &proto::ResolvedScene) -> Option<Difference> {
    let proto::ResolvedScene {
        grain_count,
        diameter,
        mass,
        box_x,
        box_y,
        packing_fraction,
        restitution,
        shear_rate,
        dt,
        seed,
        total_steps,
        warmup_steps,
        areal_density,
        size_distribution,
        initial_temperature,
        solver,
        stepping,
        initial_placement,
    } = a;
    // (equal, field, scene keys, both values): the field's name is its identifier, so the
    // two cannot disagree; `-` for fields whose values are too long to print.
    macro_rules! field {
        ($f:ident, $keys:expr) => {
            (
                *$f == b.$f,
                stringify!($f),
                $keys,
                Some(($f.to_string(), b.$f.to_string())),
            )
        };
        ($f:ident, $keys:expr, -) => {
            (*$f == b.$f, stringify!($f), $keys, None)
        };
    }
    let fields = [
        field!(grain_count, "grains.count"),
        field!(diameter, "the [grains] size distribution or seed", -),
        field!(mass, "grains.areal_density or the size distribution", -),
        field!(box_x, "flow.packing_fraction or grains.count"),
        field!(box_y, "flow.packing_fraction or grains.count"),
        field!(packing_fraction, "flow.packing_fraction"),
        field!(restitution, "flow.restitution"),
        field!(shear_rate, "flow.shear_rate"),
        field!(dt, "time.dt"),
        field!(seed, "seed"),
        field!(total_steps, "time.strain or time.duration"),
        field!(warmup_steps, "time.warmup_strain or time.warmup_time"),
        field!(areal_density, "grains.areal_density"),
        field!(size_distribution, "grains.distribution and its parameters"),
        field!(initial_temperature, "flow.initial_temperature"),
        field!(solver, "the [solver] table", -),
        field!(stepping, "time.stepping, time.max_approach or the run length", -),
        field!(initial_placement, "grains.placement"),
    ];
    fields
        .into_iter()
        .find(|f| !f.0)
        .map(|(_, field, keys, values)| Difference {
            field,
            keys,
            values,
        })
}

/// `scene` with the defaults of the run recorded under `header`, where they have changed
/// since: a scene naming neither `solver.relaxation_rule` nor `solver.relaxation` was run with
/// the fixed rule before the adaptive rule became the default (2026-12-21), and its header
/// records that rule; it continues with it. Likewise a scene not naming `grains.placement`
/// was placed uniformly before stratified placement became the default (2026-12-21, schema
/// 1.3 / 2.2: older headers read `INITIAL_PLACEMENT_UNIFORM`). (Whatever a scene leaves unset
/// resolves to the default of the day otherwise, and the comparison with the header then
/// refuses the resume.)
fn recorded_defaults(mut scene: Scene, header: &proto::ResolvedScene) -> Scene {
    let solver = &mut scene.solver;
    let recorded_fixed = header
        .solver
        .as_ref()
        .is_some_and(|s| s.relaxation_rule() == proto::RelaxationRule::RelaxationFixed);
    if solver.relaxation_rule.is_none() && solver.relaxation.is_none() && recorded_fixed {
        solver.relaxation_rule = Some("fixed".into());
    }
    let grains = &mut scene.grains;
    let recorded = Placement::from_proto(header.initial_placement());
    if grains.placement.is_none() && recorded == Placement::Uniform {
        grains.placement = Some(Placement::Uniform.name().into());
    }
    scene
}

/// Continues the run recorded in `path` from its last complete step, to the scene's total
/// steps. `scene_toml` overrides the scene text stored in the header (it must resolve to the
/// same scene). The resumed recording is bitwise identical, step for step, to an
/// uninterrupted one.
pub fn resume(
    path: &Path,
    scene_toml: Option<&str>,
    progress: Option<&mut Progress>,
) -> Result<ResumeSummary, RecordError> {
    resume_with(path, scene_toml, progress, false)
}

/// [`resume`], and with `skip_damaged` a salvage: a recording with a damaged chunk (see
/// `Recording::verify`) continues from the last step before its first damaged chunk; the steps
/// from that chunk on are not in the resumed file ([`ResumeSummary::damaged`] names it).
pub fn resume_with(
    path: &Path,
    scene_toml: Option<&str>,
    progress: Option<&mut Progress>,
    skip_damaged: bool,
) -> Result<ResumeSummary, RecordError> {
    let mut rec = Recording::open(path)?;
    let header = rec.header().clone();
    let bad = |what: String| RecordError::Resume {
        path: path.to_owned(),
        what,
    };
    let text = scene_toml.unwrap_or(&header.scene_toml);
    if text.is_empty() {
        return Err(bad(
            "the header holds no scene text (programmatic scene); give the scene file".into(),
        ));
    }
    let have = header.scene.clone().unwrap_or_default();
    let scene = recorded_defaults(Scene::from_toml(text)?, &have).resolve()?;
    let want = resolved_scene_proto(&scene);
    if let Some(d) = first_difference(&have, &want) {
        return Err(bad(format!(
            "the scene does not match the recording's header: {d}"
        )));
    }
    if header.first_step != 0 {
        return Err(bad(format!(
            "the recording starts at step {}, not 0",
            header.first_step
        )));
    }
    let was_truncated = rec.truncation().is_some();
    if rec.step_count() == 0 {
        // Not even the initial state: start over.
        drop(rec);
        let run = record_to_file(&scene, text, path, progress)?;
        return Ok(ResumeSummary {
            resumed_from: 0,
            was_truncated,
            damaged: None,
            run,
        });
    }
    // Written under the temporary name and published only at the end: until then the old
    // file holds every step it held. The readable steps are copied in order; the last one
    // copied is the state the run continues from.
    let writer =
        RecordingWriter::create_with(path, &header, writer_options(&scene), Publish::AtFinish)?;
    let gate = writer.publish_gate();
    let mut sink = FileSink::for_file(writer)?;
    let mut last: Option<proto::Step> = None;
    // With skip_damaged the reader skips a damaged chunk (and notes it); the gap it leaves
    // ends the copy: the run continues from the last step before the first damage.
    rec.skip_damaged(skip_damaged);
    let batches = rec.step_batches(StepRange::all(), 1);
    'copy: for batch in batches {
        for s in batch? {
            let expected = last.as_ref().map_or(0, |l| l.step + 1);
            if s.step != expected {
                if !rec.skipped().is_empty() {
                    break 'copy;
                }
                return Err(bad(format!(
                    "step {expected} is missing (found {})",
                    s.step
                )));
            }
            // The recorder never stops a run: its flow is always Continue.
            let _ = sink.step(&StepView::of(&s))?;
            last = Some(s);
        }
    }
    let damaged = rec.skipped().into_iter().next();
    // Everything readable is copied: from the first chunk holding a new step on, the new file
    // holds more than the old one, so it replaces it then (a resume killed later keeps its
    // progress).
    if let (Some(gate), Some(l)) = (&gate, &last) {
        gate.after_steps(l.step + 2);
    }
    drop(rec);
    let Some(last) = last else {
        return Err(bad(
            "its first chunk of steps is damaged: nothing to continue from".into(),
        ));
    };
    let g = last.grains.clone().unwrap_or_default();
    let c = last.contacts.clone().unwrap_or_default();
    let warm: Vec<(u32, u32, f64)> = (0..c.i.len())
        .map(|k| (c.i[k], c.j[k], c.impulse[k]))
        .collect();
    let mut world = World::from_state(&scene, last.step, last.time, g.x, g.y, g.vx, g.vy, &warm)
        .map_err(|e| bad(format!("last step {} is not a valid state: {e}", last.step)))?;
    let progress = progress.map(|p| {
        p.watch_recording(
            sink.flushed(),
            crate::budget::recorded_steps(&scene).unwrap_or(0),
            parent_dir(path),
        )
    });
    let (run, _) = run_recorded(&mut world, &scene, sink, progress)?;
    Ok(ResumeSummary {
        resumed_from: last.step,
        was_truncated,
        damaged,
        run,
    })
}
