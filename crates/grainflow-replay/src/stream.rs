//! The replay driver: reads a recording step by step and logs frames and series to rerun.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::time::Instant;

use grainflow_analysis::episodes::key_pair;
use grainflow_analysis::frames::{FrameBuilder, StepData};
use grainflow_analysis::observables::networks::UnionFind;
use grainflow_analysis::options::{WINDOW_SLACK, window_rate};
use grainflow_analysis::{AnalysisOptions, RunContext, Selection};
use grainflow_format::{PartialFile, Recording, StepRange, proto};
use rerun::blueprint::{Blueprint, Horizontal, Spatial2DView, TimeSeriesView, Vertical};
use rerun::{Boxes2D, LineStrips2D, Points2D, RecordingStream, Scalars, TimeColumn};

use crate::colour::{self, ColourBy};
use crate::error::ReplayError;
use crate::scene::{self, Cell};
use crate::series::{self, Series};

/// Where the rerun stream goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Target {
    /// Write an `.rrd` file.
    Save(PathBuf),
    /// Spawn a `rerun` viewer from PATH, listening on 127.0.0.1 only.
    Spawn,
    /// Stream to a running viewer, e.g. `rerun+http://127.0.0.1:9876/proxy`.
    Connect(String),
}

/// What to replay and how.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// Steps to consider.
    pub range: StepRange,
    /// Log every k-th step as a frame; `None` picks the stride from `max_frames`.
    pub stride: Option<u64>,
    /// Colour of the grains.
    pub colour_by: ColourBy,
    /// Window of the contact networks in strain (time units without shear): the frame's step
    /// and the steps before it less than this strain earlier (0 = the frame's step alone), as
    /// in the analysis (`AnalysisOptions::network_window`).
    pub network_window: f64,
    /// With an automatic stride, the most frames to log (keeps the .rrd at a sensible size:
    /// about 19 kB per frame at N = 1000, so at most ≈ 40 MB; docs/replay.md).
    pub max_frames: u64,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self {
            range: StepRange::all(),
            stride: None,
            colour_by: ColourBy::Network,
            network_window: grainflow_analysis::options::NETWORK_WINDOW_DEFAULT,
            max_frames: 2000,
        }
    }
}

/// What a replay did.
#[derive(Debug, Clone)]
pub struct ReplaySummary {
    /// Frames logged.
    pub frames: u64,
    /// Stride used.
    pub stride: u64,
    /// Whether the stride was chosen automatically.
    pub auto_stride: bool,
    /// Steps read (series points).
    pub steps: u64,
    /// First and last step of the replayed range.
    pub span: (u64, u64),
    /// Set when the recording was truncated (the replay stops at the truncation).
    pub truncated: Option<String>,
    /// The time series as logged (see [`series`]).
    pub series: Series,
    /// Where the wall time went.
    pub timings: Timings,
}

/// Wall time of the stages of a replay, in seconds (simple timers, for the benchmark).
#[derive(Debug, Clone, Copy, Default)]
pub struct Timings {
    /// Reading and decoding the recording's chunks.
    pub decode: f64,
    /// Building the analysis crate's polars batches.
    pub frames: f64,
    /// Evaluating the series (the analysis' stress and temperature observables).
    pub series: f64,
    /// Preparing the frames: network labels, colours, periodic images, contact segments.
    pub draw: f64,
    /// Building the frames' rerun archetypes (serialised to arrow on construction) and logging
    /// them.
    pub log: f64,
    /// Logging the series columns and waiting for the stream to flush (encoding, writing).
    pub flush: f64,
}

impl Timings {
    /// Sum of the stages.
    pub fn total(&self) -> f64 {
        self.decode + self.frames + self.series + self.draw + self.log + self.flush
    }
}

/// Replays `rec` to `target`.
///
/// Steps are read chunk by chunk and turned into the analysis crate's polars batches; the
/// series come from the analysis' observables on those batches (see [`series`]), the frames
/// from the same batches. A truncated recording replays up to its last complete chunk and
/// says so in [`ReplaySummary::truncated`].
pub fn replay(
    rec: &Recording,
    target: &Target,
    opts: &ReplayOptions,
) -> Result<ReplaySummary, ReplayError> {
    let path = rec.path().display().to_string();
    let empty = || ReplayError::EmptyRange {
        path: path.clone(),
        range: opts.range.to_string(),
        available: rec
            .step_span()
            .map_or_else(|| "no steps".into(), |(a, b)| format!("steps {a}..={b}")),
    };
    let (a, b) = rec.step_span().ok_or_else(empty)?;
    let first = a.max(opts.range.start);
    let last = b.min(opts.range.end.saturating_sub(1));
    if first > last || opts.range.start >= opts.range.end {
        return Err(empty());
    }
    let count = last - first + 1;
    let (stride, auto_stride) = match opts.stride {
        Some(0) => return Err(ReplayError::ZeroStride),
        Some(s) => (s, false),
        None => (count.div_ceil(opts.max_frames.max(1)).max(1), true),
    };
    let scene = rec.header().scene.clone().unwrap_or_default();
    // The window in strain (or time), and the steps it reaches back.
    let rate = window_rate(scene.shear_rate);
    let window = opts.network_window * (1.0 - WINDOW_SLACK);
    if !(window.is_finite() && window >= 0.0) {
        return Err(ReplayError::NetworkWindow(opts.network_window));
    }
    let back = if scene.dt > 0.0 {
        (window / (rate * scene.dt)).ceil().min(1e12) as u64
    } else {
        0
    };
    let read = StepRange::new(first.saturating_sub(back), last + 1);
    let analysis = AnalysisOptions {
        selection: Selection::Steps(read.start, read.end),
        include_warmup: true,
        figures: false,
        ..AnalysisOptions::default()
    };
    let ctx = RunContext::new(rec, &analysis)?;
    let (stream, partial) = open(target)?;
    let cell = Cell {
        box_x: scene.box_x,
        box_y: scene.box_y,
    };
    log_static(&stream, &scene)?;
    send_blueprint(&stream)?;

    let mut recent: VecDeque<(f64, Vec<u64>)> = VecDeque::new();
    let mut series = Series::default();
    let mut evaluator = series::Evaluator::default();
    let mut builder = FrameBuilder::default();
    let mut timings = Timings::default();
    let mut frames = 0;
    let mut batches = rec.step_batches(read, analysis.decode_window());
    loop {
        let t = Instant::now();
        let Some(steps) = batches.next() else { break };
        let steps = steps?;
        timings.decode += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let solver: Vec<[f64; 2]> = steps.iter().map(series::solver_row).collect();
        let batch = builder.build(steps, &ctx)?;
        timings.frames += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let values = evaluator.evaluate(&batch, &ctx)?;
        timings.series += t.elapsed().as_secs_f64();
        for (k, (v, s)) in values.iter().zip(&solver).enumerate() {
            let sd = batch.step(k);
            // Pairs engaged in a collision episode, over the window.
            let now = rate * sd.time;
            while recent.front().is_some_and(|(t, _)| now - t >= window) {
                recent.pop_front();
            }
            recent.push_back((now, sd.engaged.to_vec()));
            if sd.step < first {
                continue;
            }
            series.push(sd.step, sd.strain, [v[0], v[1], v[2], v[3], s[0], s[1]]);
            if (sd.step - first).is_multiple_of(stride) {
                log_frame(
                    &stream,
                    &sd,
                    &ctx,
                    cell,
                    opts.colour_by,
                    &recent,
                    &mut timings,
                )?;
                frames += 1;
            }
        }
    }
    let t = Instant::now();
    log_series(&stream, &series)?;
    stream
        .flush_blocking()
        .map_err(|e| ReplayError::Rerun(e.to_string()))?;
    // The last handle: dropping it joins the file sink, which writes the footer; only then
    // does the .rrd appear under its name.
    drop(stream);
    if let Some(partial) = partial {
        let dest = partial.dest().to_owned();
        partial
            .publish()
            .map_err(|source| ReplayError::Io { path: dest, source })?;
    }
    timings.flush += t.elapsed().as_secs_f64();
    Ok(ReplaySummary {
        frames,
        stride,
        auto_stride,
        steps: series.step.len() as u64,
        span: (first, last),
        truncated: rec.truncation().map(ToString::to_string),
        series,
        timings,
    })
}

/// The stream to `target`; a file is written under its temporary name ([`PartialFile`]),
/// published by the caller once the stream is closed.
fn open(target: &Target) -> Result<(RecordingStream, Option<PartialFile>), ReplayError> {
    let builder = rerun::RecordingStreamBuilder::new("grainflow");
    Ok(match target {
        Target::Save(path) => {
            let partial = PartialFile::new(path);
            (builder.save(partial.path())?, Some(partial))
        }
        Target::Connect(url) => (builder.connect_grpc_opts(url.clone())?, None),
        Target::Spawn => {
            if !on_path("rerun") {
                return Err(ReplayError::NoViewer);
            }
            // The viewer listens on all interfaces by default: keep it on loopback.
            let opts = rerun::SpawnOptions {
                extra_args: vec!["--bind".into(), "127.0.0.1".into()],
                ..Default::default()
            };
            (builder.spawn_opts(&opts)?, None)
        }
    })
}

fn on_path(exe: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(exe).is_file()))
}

fn log_static(stream: &RecordingStream, scene: &proto::ResolvedScene) -> Result<(), ReplayError> {
    let (lx, ly) = (scene.box_x as f32, scene.box_y as f32);
    stream.log_static(
        "cell",
        &Boxes2D::from_mins_and_sizes([(0.0, 0.0)], [(lx, ly)]),
    )?;
    let radii: Vec<f32> = scene.diameter.iter().map(|d| (0.5 * d) as f32).collect();
    stream.log_static("grains", &Points2D::update_fields().with_radii(radii))?;
    Ok(())
}

fn send_blueprint(stream: &RecordingStream) -> Result<(), ReplayError> {
    let plots: Vec<rerun::blueprint::ContainerLike> = series::NAMES
        .iter()
        .map(|name| {
            TimeSeriesView::new(*name)
                .with_origin(format!("/series/{name}"))
                .into()
        })
        .collect();
    let bp = Blueprint::new(
        Horizontal::new([
            Spatial2DView::new("grains")
                .with_origin("/")
                .with_contents(["/cell", "/grains/**", "/contacts"])
                .into(),
            Vertical::new(plots).into(),
        ])
        .with_column_shares([3.0, 2.0]),
    );
    bp.send(stream, rerun::blueprint::BlueprintActivation::default())?;
    Ok(())
}

fn log_frame(
    stream: &RecordingStream,
    sd: &StepData<'_>,
    ctx: &RunContext,
    cell: Cell,
    colour_by: ColourBy,
    recent: &VecDeque<(f64, Vec<u64>)>,
    timings: &mut Timings,
) -> Result<(), ReplayError> {
    let t = Instant::now();
    let n = sd.x.len();
    let colours = match colour_by {
        ColourBy::Network => network_colours(n, recent),
        ColourBy::Speed => {
            let speed: Vec<f64> = (0..n)
                .map(|k| (sd.vx[k] - ctx.bx.affine_vx(sd.y[k])).hypot(sd.vy[k]))
                .collect();
            colour::by_magnitude(&speed, 3.0 * rms(&speed))
        }
        ColourBy::Force => {
            let forces = scene::force_magnitudes(sd, n, sd.dt);
            colour::by_magnitude(&forces, 3.0 * rms(&forces))
        }
    };
    let box_y = cell.box_y as f32;
    let flip = |p: [f32; 2]| [p[0], box_y - p[1]];
    let positions: Vec<[f32; 2]> =
        sd.x.iter()
            .zip(sd.y)
            .map(|(x, y)| flip([*x as f32, *y as f32]))
            .collect();
    let margin = ctx.diameter.iter().copied().fold(0.0, f64::max);
    let (img_pos, img_of) = scene::images(cell, sd.lees_edwards_offset, sd.x, sd.y, margin);
    let img_pos: Vec<[f32; 2]> = img_pos.into_iter().map(flip).collect();
    let img_radii: Vec<f32> = img_of
        .iter()
        .map(|&k| (0.5 * ctx.diameter.get(k as usize).copied().unwrap_or(1.0)) as f32)
        .collect();
    let img_colours: Vec<rerun::Color> = img_of.iter().map(|&k| colours[k as usize]).collect();
    // Force chains: line width ∝ contact force, 0.15 σ at the mean force.
    let segments: Vec<[[f32; 2]; 2]> = scene::contact_segments(sd, &ctx.diameter)
        .into_iter()
        .map(|[a, b]| [flip(a), flip(b)])
        .collect();
    let mean_impulse = sd.impulse.iter().sum::<f64>() / sd.impulse.len().max(1) as f64;
    let widths: Vec<f32> = sd
        .impulse
        .iter()
        .map(|p| {
            if mean_impulse > 0.0 {
                (0.075 * p / mean_impulse).min(0.4) as f32
            } else {
                0.05
            }
        })
        .collect();
    timings.draw += t.elapsed().as_secs_f64();
    // rerun serialises to arrow when an archetype is built, so building belongs to `log`.
    let t = Instant::now();
    let grains = Points2D::update_fields()
        .with_positions(positions)
        .with_colors(colours);
    let images = Points2D::new(img_pos)
        .with_radii(img_radii)
        .with_colors(img_colours);
    let chains = LineStrips2D::new(segments)
        .with_radii(widths)
        .with_colors([rerun::Color::from_rgb(30, 30, 30)]);
    stream.set_time_sequence("step", i64::try_from(sd.step).unwrap_or(i64::MAX));
    stream.set_time_sequence(MICROSTRAIN, microstrain(sd.strain));
    stream.log("grains", &grains)?;
    stream.log("grains/images", &images)?;
    stream.log("contacts", &chains)?;
    timings.log += t.elapsed().as_secs_f64();
    Ok(())
}

/// Network colours (the analysis crate's definition, paper Fig. 2): grains connected when
/// engaged in a common collision episode at any step of the window (impulse, or not yet
/// separated by the episode threshold); components of ≥ 2 grains are networks, each coloured by
/// its smallest grain index, which is stable from frame to frame (the analysis numbers
/// networks by size, which is not); grains in no contact are grey.
fn network_colours(n: usize, recent: &VecDeque<(f64, Vec<u64>)>) -> Vec<rerun::Color> {
    let mut uf = UnionFind::new(n);
    for (_, pairs) in recent {
        for (i, j) in pairs.iter().map(|&k| key_pair(k)) {
            if (i as usize) < n && (j as usize) < n {
                uf.union(i as usize, j as usize);
            }
        }
    }
    let (labels, sizes) = uf.labels();
    let mut first = vec![u32::MAX; sizes.len()];
    for (g, &l) in labels.iter().enumerate() {
        if let Ok(l) = usize::try_from(l) {
            first[l] = first[l].min(g as u32);
        }
    }
    labels
        .iter()
        .map(|&l| {
            usize::try_from(l).map_or_else(|_| colour::idle(), |l| colour::network_colour(first[l]))
        })
        .collect()
}

/// The strain timeline: rerun's timelines are integer sequences or times, and strain is
/// neither a time nor — as the viewer would label a duration — seconds; so it is logged as an
/// integer, the strain in units of 10⁻⁶ (0.3 strain reads `#300000`).
const MICROSTRAIN: &str = "microstrain";

/// γ̇t × 10⁶, rounded (exact for any strain step ≥ 10⁻⁶).
fn microstrain(strain: f64) -> i64 {
    (strain * 1e6).round() as i64
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

fn log_series(stream: &RecordingStream, s: &Series) -> Result<(), ReplayError> {
    for (name, values) in series::NAMES.iter().zip(&s.values) {
        let steps = TimeColumn::new_sequence("step", s.step.iter().copied());
        let strain =
            TimeColumn::new_sequence(MICROSTRAIN, s.strain.iter().map(|&g| microstrain(g)));
        stream.send_columns(
            format!("series/{name}"),
            [steps, strain],
            Scalars::new(values.iter().copied()).columns_of_unit_batches()?,
        )?;
    }
    Ok(())
}
