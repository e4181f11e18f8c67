//! `grainflow bench`: the reproducible speed and accuracy reports behind `docs/performance.md`
//! (issues 3 and 6). Every report is a Markdown file (plus JSON data and PNG plots) written to
//! `--out` (default `docs/bench`), headed by the command that regenerates it and the machine it
//! ran on. Timings are wall-clock, release build, one simulation per thread.
//!
//! - `sim`: throughput at N = 1000 over ν × e in steady state, scaling with N, recording
//!   overhead, independent runs on 2 threads;
//! - `kernel`: the contact update against this machine's limits (micro-benchmark);
//! - `error`: speed against error over a grid of Δt·γ̇ and solver tolerance;
//! - `stability`: the hard cases of rigid-grain solvers;
//! - `convergence`: every paper observable against Δt·γ̇, episode and per-step definitions side
//!   by side (simulated, recorded, analysed from the recording);
//! - `accuracy`: at which Δt·γ̇ each scene of the paper's range (ν × e) reaches 2 % in T,
//!   p^s, s^s and the episode ω, p^bc, s^bc, with errors from independent seeds;
//! - `format`: full against compact recordings (bytes per step and per column, writer
//!   overhead, analysis throughput, key-frame interval, bit-identity);
//! - `sweeps`: sweeps per step of the normal-impulse solve at matched per-step error, for
//!   over-relaxation, symmetric sweeps and sweep order against the engine's Gauss–Seidel;
//! - `all`: the eight in turn.
//!
//! A crate of its own so that the product CLI stays the product (the harness was three quarters
//! of it), with a thin `grainflow bench` entry so that the one command the docs name keeps
//! working; the examples that need the simulator and the analysis together live here too. It is
//! a harness, not a library API: like the binary that calls it, it reports errors with
//! `anyhow` (its `run` is the command).

/// `eprintln!` that never panics on a closed stderr (a failed write is dropped): progress lines
/// are a report, the files written are the point.
macro_rules! errln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($arg)*);
    }};
}

mod accuracy;
mod convergence;
mod error;
mod format;
mod kernel;
mod parallel;
mod plot;
mod probe;
mod recorded;
mod report;
pub mod sched;
mod sim;
mod stability;
mod sweeps;

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Subcommand};

/// Arguments of `grainflow bench`.
#[derive(Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    what: What,
    /// Directory the reports (Markdown, JSON, PNG) are written to.
    #[arg(long, default_value = "docs/bench", global = true)]
    out: PathBuf,
    /// Small systems and short runs: checks that the command works in seconds; the numbers are
    /// not for publication (the report says so).
    #[arg(long, global = true)]
    quick: bool,
    /// `error`, `convergence`, `accuracy` and `sweeps`: re-draw the Markdown report (and the
    /// PNG) from the JSON data an earlier run wrote to `--out`, without simulating.
    #[arg(long, global = true)]
    from_data: bool,
    /// `accuracy`: take the runs of an `accuracy.json` already in `--out` whose settings match
    /// instead of simulating them again (to extend a study or redo its second stage after a
    /// change of the report; not after a change of the simulator or the analysis).
    #[arg(long, global = true)]
    reuse: bool,
    /// Threads running independent simulations at once (error study, stability suite,
    /// convergence study).
    #[arg(long, default_value_t = 2, global = true, value_parser = clap::value_parser!(u32).range(1..=64))]
    jobs: u32,
    /// `stability`: run every case with this `solver.relaxation_rule` instead of the scene
    /// default (the suite a rule must pass before it becomes the default).
    #[arg(long, global = true, value_parser = ["fixed", "adaptive"])]
    relaxation_rule: Option<String>,
}

#[derive(Subcommand, Clone, Copy, PartialEq, Eq)]
enum What {
    /// Simulator throughput (N = 1000, ν × e), scaling with N, recording overhead, threads.
    Sim,
    /// Contact-update micro-benchmark against the machine's throughput and latency limits.
    Kernel,
    /// Speed against error: grid of Δt·γ̇ × tolerance on three reference scenes.
    Error,
    /// Stability on the hard cases of rigid-grain solvers.
    Stability,
    /// Every paper observable against Δt·γ̇ at ν = 0.8, e ∈ {0, 0.9}: episode and per-step
    /// definitions side by side.
    Convergence,
    /// At which Δt·γ̇ each scene (ν ∈ {0.7, 0.8, 0.82} × e ∈ {0, 0.5, 0.9}) reaches 2 % in
    /// T, p^s, s^s and the episode ω, p^bc, s^bc, errors from independent seeds.
    Accuracy,
    /// Full against compact recordings: bytes per step per column, writer overhead, analysis
    /// throughput, key-frame interval, bit-identity (N = 1000 and 16 000, dense and dilute).
    Format,
    /// Sweeps per step at matched per-step error: over-relaxation, symmetric sweeps and sweep
    /// order against the engine's Gauss–Seidel (ν ∈ {0.7, 0.8, 0.82} × e ∈ {0, 0.5, 0.9}).
    Sweeps,
    /// The colour-parallel solve on 1 and 2 threads (N = 4000 and 16 000, dense): speed-up,
    /// parallel fraction, scaling model, recording beside the solver threads.
    Parallel,
    /// Everything above, in turn.
    All,
}

/// Settings every report shares.
pub(crate) struct Ctx {
    pub out: PathBuf,
    pub quick: bool,
    pub jobs: usize,
}

impl Ctx {
    /// The command that regenerates the report `what` with these settings, for its header:
    /// `grainflow bench what [--quick] --jobs N`.
    pub fn command(&self, what: &str) -> String {
        format!(
            "grainflow bench {what}{} --jobs {}",
            if self.quick { " --quick" } else { "" },
            self.jobs
        )
    }
}

/// `f` over `items` on `jobs` threads (each thread takes the next item when it is done), the
/// results in item order. The runs are independent, so they are bitwise those of a sequential
/// loop.
pub(crate) fn parallel_map<T: Sync, R: Send>(
    jobs: usize,
    items: &[T],
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    let next = std::sync::atomic::AtomicUsize::new(0);
    let out: std::sync::Mutex<Vec<Option<R>>> =
        std::sync::Mutex::new((0..items.len()).map(|_| None).collect());
    std::thread::scope(|sc| {
        for _ in 0..jobs.clamp(1, items.len().max(1)) {
            sc.spawn(|| {
                loop {
                    let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(item) = items.get(k) else { break };
                    let r = f(item);
                    out.lock().expect("no worker panicked")[k] = Some(r);
                }
            });
        }
    });
    out.into_inner()
        .expect("no worker panicked")
        .into_iter()
        .map(|r| r.expect("every item ran"))
        .collect()
}

/// Runs `grainflow bench`.
pub fn run(args: &BenchArgs) -> Result<()> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create the output directory {}", args.out.display()))?;
    let ctx = Ctx {
        out: args.out.clone(),
        quick: args.quick,
        jobs: args.jobs as usize,
    };
    let all = args.what == What::All;
    if all || args.what == What::Kernel {
        kernel::run(&ctx)?;
    }
    if all || args.what == What::Sim {
        sim::run(&ctx)?;
    }
    if all || args.what == What::Stability {
        let rule = match args.relaxation_rule.as_deref() {
            Some("fixed") => Some("fixed"),
            Some("adaptive") => Some("adaptive"),
            _ => None,
        };
        stability::run(&ctx, rule)?;
    }
    if all || args.what == What::Error {
        if args.from_data {
            error::render_from_data(&ctx)?;
        } else {
            error::run(&ctx)?;
        }
    }
    if all || args.what == What::Convergence {
        if args.from_data {
            convergence::render_from_data(&ctx)?;
        } else {
            convergence::run(&ctx)?;
        }
    }
    if all || args.what == What::Format {
        format::run(&ctx)?;
    }
    if all || args.what == What::Sweeps {
        if args.from_data {
            sweeps::render_from_data(&ctx)?;
        } else {
            sweeps::run(&ctx)?;
        }
    }
    if all || args.what == What::Parallel {
        parallel::run(&ctx)?;
    }
    if all || args.what == What::Accuracy {
        if args.from_data {
            accuracy::render_from_data(&ctx)?;
        } else {
            accuracy::run(&ctx, args.reuse)?;
        }
    }
    Ok(())
}
