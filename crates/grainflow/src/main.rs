//! `grainflow`: simulate, inspect, analyse and replay 2D granular shear flows.
//!
//! Each subcommand is a thin layer over one library crate; errors from the libraries are typed
//! (`thiserror`) and reported here with context (`anyhow`).

/// `println!` that never panics (see [`console`]).
macro_rules! outln {
    () => { $crate::console::out(format_args!("\n")) };
    ($($arg:tt)*) => { $crate::console::out(format_args!("{}\n", format_args!($($arg)*))) };
}
/// `print!` that never panics (see [`console`]).
macro_rules! out {
    ($($arg:tt)*) => { $crate::console::out(format_args!($($arg)*)) };
}
/// `eprintln!` that never panics (see [`console`]).
macro_rules! errln {
    () => { $crate::console::err(format_args!("\n")) };
    ($($arg:tt)*) => { $crate::console::err(format_args!("{}\n", format_args!($($arg)*))) };
}

mod analyze;
mod combine;
mod console;
mod export;
mod inspect;
mod pipeline;
mod replay;
mod selection;
mod simulate;

use clap::{Parser, Subcommand};

/// Record-and-analyse pipeline for granular shear flow (Contact Dynamics, Lees–Edwards).
#[derive(Parser)]
#[command(name = "grainflow", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The main job: simulate a scene, analyse the recording, print the summary table.
    Run(pipeline::RunArgs),
    /// Simulate a scene (the embedded default if none is given) and record every step.
    Simulate(simulate::SimulateArgs),
    /// Summarise a recording: header, steps, time and strain range, size, compression, status.
    Inspect(inspect::InspectArgs),
    /// Analyse recordings: stresses, kinetic-theory tests, correlations, clusters, figures.
    Analyze(analyze::AnalyzeArgs),
    /// Stack per-run summary tables into the cross-run table and figures (N_c across runs).
    Combine(combine::CombineArgs),
    /// Write a recording's frames (grains, contacts) as Parquet.
    Export(export::ExportArgs),
    /// Watch a recording in the rerun viewer (or save it as .rrd).
    Replay(replay::ReplayArgs),
    /// Regenerate the speed and accuracy reports (docs/bench): sim, kernel, error, stability.
    Bench(grainflow_bench::BenchArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Run(args) => pipeline::run(args),
        Command::Simulate(args) => simulate::run(args),
        Command::Inspect(args) => inspect::run(args),
        Command::Analyze(args) => analyze::run(args),
        Command::Combine(args) => combine::run(args),
        Command::Export(args) => export::run(args),
        Command::Replay(args) => replay::run(args),
        Command::Bench(args) => grainflow_bench::run(args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        // The reader of our output went away (`| head`): nothing to report to, nothing lost.
        Err(err) if console::is_broken_pipe(&err) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            errln!("error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
