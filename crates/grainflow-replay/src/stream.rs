//! The replay driver: reads a recording step by step and logs frames and series to rerun.

use std::collections::VecDeque;
use std::path::PathBuf;

use grainflow_analysis::observables::networks::UnionFind;
use grainflow_format::{Recording, StepRange, proto};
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
    /// Window of the contact networks, in steps (the frame's step and the k − 1 before it).
    pub network_window: u64,
    /// With an automatic stride, the most frames to log (keeps the .rrd at a sensible size:
    /// about 60 kB per frame at N = 1000).
    pub max_frames: u64,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self {
            range: StepRange::all(),
            stride: None,
            colour_by: ColourBy::Network,
            network_window: 10,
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
}

/// Replays `rec` to `target`.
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
    let stream = open(target)?;
    let scene = rec.header().scene.clone().unwrap_or_default();
    let cell = Cell {
        box_x: scene.box_x,
        box_y: scene.box_y,
    };
    log_static(&stream, &scene)?;
    send_blueprint(&stream)?;

    let window = opts.network_window.max(1);
    let mut recent: VecDeque<Vec<(u32, u32)>> = VecDeque::with_capacity(window as usize);
    let mut series = Series::default();
    let mut frames = 0;
    let read_from = first.saturating_sub(window - 1);
    for step in rec.steps(StepRange::new(read_from, last + 1)) {
        let step = step?;
        let pairs = step
            .contacts
            .as_ref()
            .map(|c| c.i.iter().copied().zip(c.j.iter().copied()).collect())
            .unwrap_or_default();
        if recent.len() == window as usize {
            recent.pop_front();
        }
        recent.push_back(pairs);
        if step.step < first {
            continue;
        }
        series.push(&step, &scene);
        if (step.step - first).is_multiple_of(stride) {
            log_frame(&stream, &step, &scene, cell, opts.colour_by, &recent)?;
            frames += 1;
        }
    }
    log_series(&stream, &series)?;
    stream
        .flush_blocking()
        .map_err(|e| ReplayError::Rerun(e.to_string()))?;
    Ok(ReplaySummary {
        frames,
        stride,
        auto_stride,
        steps: series.step.len() as u64,
        span: (first, last),
        truncated: rec.truncation().map(ToString::to_string),
    })
}

fn open(target: &Target) -> Result<RecordingStream, ReplayError> {
    let builder = rerun::RecordingStreamBuilder::new("grainflow");
    Ok(match target {
        Target::Save(path) => builder.save(path)?,
        Target::Connect(url) => builder.connect_grpc_opts(url.clone())?,
        Target::Spawn => {
            if !on_path("rerun") {
                return Err(ReplayError::NoViewer);
            }
            // The viewer listens on all interfaces by default: keep it on loopback.
            let opts = rerun::SpawnOptions {
                extra_args: vec!["--bind".into(), "127.0.0.1".into()],
                ..Default::default()
            };
            builder.spawn_opts(&opts)?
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
    step: &proto::Step,
    scene: &proto::ResolvedScene,
    cell: Cell,
    colour_by: ColourBy,
    recent: &VecDeque<Vec<(u32, u32)>>,
) -> Result<(), ReplayError> {
    let g = step.grains.clone().unwrap_or_default();
    let contacts = step.contacts.clone().unwrap_or_default();
    let n = g.x.len();
    stream.set_time_sequence("step", i64::try_from(step.step).unwrap_or(i64::MAX));
    stream.set_duration_secs("strain", step.strain);
    let forces = scene::force_magnitudes(&contacts, n, scene.dt);
    let colours = match colour_by {
        ColourBy::Network => {
            // The analysis crate's definition (paper Fig. 2): grains connected when in contact
            // at any step of the window; components of ≥ 2 grains are networks.
            let mut uf = UnionFind::new(n);
            for pairs in recent {
                for &(i, j) in pairs {
                    if (i as usize) < n && (j as usize) < n {
                        uf.union(i as usize, j as usize);
                    }
                }
            }
            let (labels, sizes) = uf.labels();
            // Colour a network by its smallest grain index, which is stable from frame to frame
            // (the analysis numbers networks by size, which is not).
            let mut first = vec![u32::MAX; sizes.len()];
            for (g, &l) in labels.iter().enumerate() {
                if let Ok(l) = usize::try_from(l) {
                    first[l] = first[l].min(g as u32);
                }
            }
            labels
                .iter()
                .map(|&l| {
                    usize::try_from(l)
                        .map_or_else(|_| colour::idle(), |l| colour::network_colour(first[l]))
                })
                .collect()
        }
        ColourBy::Speed => {
            let speed: Vec<f64> = (0..n)
                .map(|k| (g.vx[k] - scene.shear_rate * (g.y[k] - 0.5 * scene.box_y)).hypot(g.vy[k]))
                .collect();
            colour::by_magnitude(&speed, 3.0 * rms(&speed))
        }
        ColourBy::Force => colour::by_magnitude(&forces, 3.0 * rms(&forces)),
    };
    let flip = |p: [f32; 2]| [p[0], (scene.box_y as f32) - p[1]];
    let positions: Vec<[f32; 2]> =
        g.x.iter()
            .zip(&g.y)
            .map(|(x, y)| flip([*x as f32, *y as f32]))
            .collect();
    stream.log(
        "grains",
        &Points2D::update_fields()
            .with_positions(positions)
            .with_colors(colours.clone()),
    )?;
    let margin = scene.diameter.iter().copied().fold(0.0, f64::max);
    let (img_pos, img_of) = scene::images(cell, step.lees_edwards_offset, &g.x, &g.y, margin);
    let img_pos: Vec<[f32; 2]> = img_pos.into_iter().map(flip).collect();
    let img_radii: Vec<f32> = img_of
        .iter()
        .map(|&k| (0.5 * scene.diameter.get(k as usize).copied().unwrap_or(1.0)) as f32)
        .collect();
    let img_colours: Vec<rerun::Color> = img_of.iter().map(|&k| colours[k as usize]).collect();
    stream.log(
        "grains/images",
        &Points2D::new(img_pos)
            .with_radii(img_radii)
            .with_colors(img_colours),
    )?;
    // Force chains: line width ∝ contact force, 0.15 σ at the mean force.
    let segments: Vec<[[f32; 2]; 2]> =
        scene::contact_segments(&contacts, &g.x, &g.y, &scene.diameter)
            .into_iter()
            .map(|[a, b]| [flip(a), flip(b)])
            .collect();
    let mean_impulse = contacts.impulse.iter().sum::<f64>() / contacts.impulse.len().max(1) as f64;
    let widths: Vec<f32> = contacts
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
    stream.log(
        "contacts",
        &LineStrips2D::new(segments)
            .with_radii(widths)
            .with_colors([rerun::Color::from_rgb(30, 30, 30)]),
    )?;
    Ok(())
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

fn log_series(stream: &RecordingStream, s: &Series) -> Result<(), ReplayError> {
    for (name, values) in series::NAMES.iter().zip(&s.values) {
        let steps = TimeColumn::new_sequence("step", s.step.iter().copied());
        let strain = TimeColumn::new_duration_secs("strain", s.strain.iter().copied());
        stream.send_columns(
            format!("series/{name}"),
            [steps, strain],
            Scalars::new(values.iter().copied()).columns_of_unit_batches()?,
        )?;
    }
    Ok(())
}
