//! `grainflow simulate`: run a scene (or the embedded default scene) and record every step.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context as _;
use grainflow_sim::budget::{self, human_bytes};
use grainflow_sim::record::{record_to_file, resume_with};
use grainflow_sim::{DEFAULT_SCENE, Progress, ResolvedScene, RunSummary, Scene, with_overrides};

/// Arguments of `grainflow simulate`.
#[derive(clap::Args, Debug)]
pub struct SimulateArgs {
    /// Scene file (TOML). Without it, the embedded default scene runs (500 grains, ν = 0.8,
    /// e = 0.5, 3 units of strain).
    pub scene: Option<PathBuf>,
    /// Output recording (default: the scene's `record.path`, else `<scene name>.mcap`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// No progress display on stderr.
    #[arg(long)]
    pub quiet: bool,
    /// Continue the run recorded in this file from its last complete step (the file is
    /// rewritten in place, complete). A scene file, if given, must match the recorded scene.
    #[arg(long, conflicts_with = "out")]
    pub resume: Option<PathBuf>,
    /// Override a field of the scene, `KEY=VALUE` with a dotted key (`--set flow.restitution=0.5
    /// --set grains.count=1000`); repeatable. The recording stores the scene as run, so
    /// `--resume` needs no `--set`.
    #[arg(long = "set", value_name = "KEY=VALUE", conflicts_with = "resume")]
    pub sets: Vec<String>,
    /// Replace an existing recording at the output path (without it, an existing file is
    /// refused: a recording is never replaced silently).
    #[arg(long, conflicts_with = "resume")]
    pub overwrite: bool,
    /// Start even if the recording's estimated size exceeds the free space of its file system.
    #[arg(long)]
    pub force: bool,
    /// With --resume: if a chunk of the recording is damaged (`grainflow inspect --verify`),
    /// continue from the last step before the first damaged chunk; that chunk and every step
    /// after it are left out of the resumed file.
    #[arg(long, requires = "resume")]
    pub skip_damaged: bool,
    /// Solver threads. The recording is the same bits whatever the count (docs/simulator.md,
    /// "Parallel solve"); systems below 4096 contacts solve on one thread anyway.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub threads: u32,
}

fn print_summary(s: &RunSummary, out: &Path) {
    let first = s
        .first_unconverged
        .map(|k| format!(" (first at step {k})"))
        .unwrap_or_default();
    outln!("steps              {}", s.steps);
    outln!("unconverged steps  {}{first}", s.unconverged_steps);
    outln!("max overlap        {:.3e} σ", s.max_overlap);
    outln!(
        "mean sweeps        {:.1}",
        s.total_sweeps as f64 / s.steps.max(1) as f64
    );
    if s.measured_steps > 0 {
        outln!(
            "mean p^s           {:.6e} m/t² (after warm-up, {} steps)",
            s.mean_static_pressure(),
            s.measured_steps
        );
    } else {
        outln!("mean p^s           - (no step after warm-up)");
    }
    outln!("wall time          {:.2} s", s.wall.as_secs_f64());
    if let Some(gap) = s.longest_chunk_interval {
        outln!(
            "chunk interval     ≤ {:.3} s of wall time (the most a kill could have lost)",
            gap.as_secs_f64()
        );
    }
    outln!("output             {}", out.display());
    if s.unconverged_steps > 0 {
        errln!(
            "warning: {} step(s) did not converge within solver.max_sweeps; they are flagged \
             (converged = false) in the recording",
            s.unconverged_steps
        );
    }
}

/// Checks the estimated size of the recording of `scene` at `out` against the free space of
/// its file system: prints both (unless `quiet`), refuses when the estimate exceeds the free
/// space (unless `force`) and warns when it exceeds half of it.
fn check_disk(scene: &ResolvedScene, out: &Path, quiet: bool, force: bool) -> anyhow::Result<()> {
    let est = budget::estimate(scene);
    let dir = out.parent().unwrap_or(Path::new(""));
    let shown = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    let total = est.total_bytes();
    let size = format!(
        "{}{} ({} steps × {} per step, assuming {:.2} active contacts per grain)",
        if est.at_least { "at least " } else { "" },
        human_bytes(total),
        est.steps,
        human_bytes(est.bytes_per_step),
        est.contacts_per_grain
    );
    let free = match budget::available_space(dir) {
        Ok(free) => free,
        Err(e) => {
            errln!(
                "warning: estimated recording size {size}; the free space of {} is unknown ({e})",
                shown.display()
            );
            return Ok(());
        }
    };
    // A replaced recording frees its space once the new one is published.
    let replaced = std::fs::metadata(out).map(|m| m.len()).unwrap_or(0);
    let room = (free + replaced) as f64;
    if !quiet {
        errln!(
            "recording: estimated {size}; {} free in {}",
            human_bytes(free as f64),
            shown.display()
        );
    }
    if total > room && !force {
        anyhow::bail!(
            "{} would not fit: its estimated size is {size}, but only {} is free in {} \
             (free space, or a shorter run, a smaller N, or another --out; --force starts anyway)",
            out.display(),
            human_bytes(room),
            shown.display()
        );
    }
    if total > 0.5 * room {
        errln!(
            "warning: the recording is estimated to fill more than half of the {} free in {}",
            human_bytes(room),
            shown.display()
        );
    }
    Ok(())
}

/// Runs `grainflow simulate`.
pub fn run(args: &SimulateArgs) -> anyhow::Result<()> {
    grainflow_sim::parallel::set_threads(args.threads as usize);
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
    if args.threads as usize > cores {
        errln!(
            "warning: --threads {} on {cores} cores: the solver's threads wait for each other at \
             every phase of a sweep, so more threads than cores slow the run (its recording is \
             the same)",
            args.threads
        );
    }
    let scene_text = match &args.scene {
        Some(p) => Some(
            std::fs::read_to_string(p).with_context(|| format!("reading scene {}", p.display()))?,
        ),
        None => None,
    };
    let mut progress = Progress::new(Duration::from_millis(500));
    let progress_ref = if args.quiet {
        None
    } else {
        Some(&mut progress)
    };

    if let Some(rec) = &args.resume {
        let r = resume_with(rec, scene_text.as_deref(), progress_ref, args.skip_damaged)
            .with_context(|| format!("resuming {}", rec.display()))?;
        if let Some(d) = &r.damaged {
            errln!(
                "warning: {}: {d}; resumed from step {}, the steps from {} on were left out \
                 (--skip-damaged)",
                rec.display(),
                r.resumed_from,
                d.steps.0
            );
        }
        outln!(
            "resumed from step {}{}",
            r.resumed_from,
            if r.was_truncated {
                " (the recording was truncated)"
            } else {
                ""
            }
        );
        print_summary(&r.run, rec);
        return Ok(());
    }

    let (text, name) = match (&scene_text, &args.scene) {
        (Some(t), Some(p)) => (t.as_str(), p.display().to_string()),
        _ => (DEFAULT_SCENE, "the default scene".to_string()),
    };
    let overridden = with_overrides(text, &args.sets).with_context(|| format!("scene {name}"))?;
    let text = overridden.as_str();
    let scene = Scene::from_toml(text)
        .and_then(|s| s.resolve())
        .with_context(|| format!("scene {name}"))?;
    let out = match (&args.out, &scene.record.path, &args.scene) {
        (Some(o), _, _) => o.clone(),
        (None, Some(p), _) => PathBuf::from(p),
        (None, None, Some(s)) => {
            PathBuf::from(s.file_stem().unwrap_or_default()).with_extension("mcap")
        }
        (None, None, None) => PathBuf::from("grainflow-default.mcap"),
    };
    if out.exists() && !args.overwrite {
        anyhow::bail!(
            "{} already exists and is not replaced: continue that run with `grainflow simulate \
             --resume {0}`, or replace it with --overwrite (the path is relative to the working \
             directory, like the scene's record.path)",
            out.display()
        );
    }
    check_disk(&scene, &out, args.quiet, args.force)?;
    if !args.quiet {
        let steps = match scene.stepping {
            grainflow_sim::scene::Stepping::Fixed => {
                format!("Δt = {}, {} steps", scene.dt, scene.total_steps)
            }
            grainflow_sim::scene::Stepping::Adaptive { max_approach } => format!(
                "adaptive Δt ≤ {} (approach ≤ {max_approach} σ per step) up to t = {}",
                scene.dt, scene.end_time
            ),
        };
        errln!(
            "simulating {name}: N = {}, ν = {}, e = {}, γ̇ = {}, {steps} → {}",
            scene.grain_count(),
            scene.packing_fraction,
            scene.restitution,
            scene.shear_rate,
            out.display()
        );
    }
    let summary = record_to_file(&scene, text, &out, progress_ref)
        .with_context(|| format!("simulating {name} into {}", out.display()))?;
    print_summary(&summary, &out);
    Ok(())
}
