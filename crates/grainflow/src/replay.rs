//! `grainflow replay REC.mcap`: watch a recording in the rerun viewer.

use std::path::PathBuf;

use anyhow::Context as _;
use grainflow_format::{Recording, StepRange};
use grainflow_replay::{ColourBy, ReplayOptions, Target};

/// Arguments of `grainflow replay`.
#[derive(clap::Args)]
pub struct ReplayArgs {
    /// Recording to replay.
    pub recording: PathBuf,
    /// Write an .rrd file instead of spawning a viewer (open it later with `rerun FILE.rrd`).
    #[arg(long, value_name = "OUT.rrd", conflicts_with = "connect")]
    pub save: Option<PathBuf>,
    /// Stream to a running viewer, e.g. rerun+http://127.0.0.1:9876/proxy.
    #[arg(long, value_name = "URL")]
    pub connect: Option<String>,
    /// First step to replay.
    #[arg(long)]
    pub from_step: Option<u64>,
    /// Last step to replay (inclusive).
    #[arg(long)]
    pub to_step: Option<u64>,
    /// First strain to replay (γ̇ t); converted to a step with the recording's Δt and γ̇.
    #[arg(long, conflicts_with = "from_step")]
    pub from_strain: Option<f64>,
    /// Last strain to replay (inclusive).
    #[arg(long, conflicts_with = "to_step")]
    pub to_strain: Option<f64>,
    /// Log every k-th step (default: chosen so that at most --max-frames frames are logged).
    #[arg(long)]
    pub stride: Option<u64>,
    /// With the automatic stride, the most frames to log.
    #[arg(long, default_value_t = 2000)]
    pub max_frames: u64,
    /// Grain colour: contact networks, fluctuating speed, or total contact force.
    #[arg(long, value_enum, default_value_t = Colour::Network)]
    pub colour: Colour,
    /// Window of the contact networks in strain (time units without shear); 0 = one step.
    #[arg(long, default_value_t = grainflow_analysis::options::NETWORK_WINDOW_DEFAULT)]
    pub network_window: f64,
    /// Skip chunks that cannot be read (see `grainflow inspect --verify`), with a warning naming
    /// the steps lost, instead of failing.
    #[arg(long)]
    pub skip_damaged: bool,
}

/// Grain colouring choices.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum Colour {
    /// Contact networks (the paper's Fig. 2).
    Network,
    /// |δv|.
    Speed,
    /// Total contact force.
    Force,
}

/// Runs `grainflow replay`.
pub fn run(args: &ReplayArgs) -> anyhow::Result<()> {
    let mut rec = Recording::open(&args.recording)
        .with_context(|| format!("cannot replay {}", args.recording.display()))?;
    rec.skip_damaged(args.skip_damaged);
    if let Some(t) = rec.truncation() {
        errln!(
            "warning: {}: {t}; replaying up to the truncation",
            args.recording.display()
        );
    }
    let scene = rec.header().scene.clone().unwrap_or_default();
    let strain_to_step = |g: f64, name: &str| -> anyhow::Result<u64> {
        let per_step = scene.shear_rate * scene.dt;
        anyhow::ensure!(
            per_step > 0.0,
            "--{name} needs a sheared recording (γ̇ Δt > 0); use step ranges instead"
        );
        anyhow::ensure!(
            g.is_finite() && g >= 0.0,
            "--{name} must be a finite strain ≥ 0 (got {g})"
        );
        Ok((g / per_step).round() as u64)
    };
    let start = match (args.from_step, args.from_strain) {
        (Some(s), _) => s,
        (None, Some(g)) => strain_to_step(g, "from-strain")?,
        (None, None) => 0,
    };
    let end = match (args.to_step, args.to_strain) {
        (Some(s), _) => s.saturating_add(1),
        (None, Some(g)) => strain_to_step(g, "to-strain")?.saturating_add(1),
        (None, None) => u64::MAX,
    };
    let target = match (&args.save, &args.connect) {
        (Some(p), _) => Target::Save(p.clone()),
        (None, Some(url)) => Target::Connect(url.clone()),
        (None, None) => Target::Spawn,
    };
    let opts = ReplayOptions {
        range: StepRange::new(start, end),
        stride: args.stride,
        colour_by: match args.colour {
            Colour::Network => ColourBy::Network,
            Colour::Speed => ColourBy::Speed,
            Colour::Force => ColourBy::Force,
        },
        network_window: args.network_window,
        max_frames: args.max_frames,
    };
    let summary = grainflow_replay::replay(&rec, &target, &opts)?;
    for w in grainflow_analysis::run::damage_warnings(&rec) {
        errln!("warning: {}: {w}", args.recording.display());
    }
    let how = if summary.auto_stride {
        format!(
            "stride {} (automatic: at most {} frames; set --stride to change)",
            summary.stride, args.max_frames
        )
    } else {
        format!("stride {}", summary.stride)
    };
    errln!(
        "replayed steps {}..={}: {} frames, {how}, {} series points",
        summary.span.0,
        summary.span.1,
        summary.frames,
        summary.steps
    );
    if let Target::Save(p) = &target {
        errln!(
            "wrote {} (open it with `rerun {}`)",
            p.display(),
            p.display()
        );
    }
    Ok(())
}
