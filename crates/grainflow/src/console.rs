//! Standard output and error that never panic and never stop the job.
//!
//! `println!` panics when stdout is closed (`grainflow run | head -1`: the reader exits after
//! one line), which would abort a simulation or an analysis half-way and lose its files. Every
//! line the binary prints goes through [`out`] and [`err`] instead (the `outln!`, `out!` and
//! `errln!` macros of `main.rs`): a write that fails is dropped, a broken pipe marks the stream
//! closed so that nothing more is tried on it, and the command finishes its work and exits as
//! it would have (0 on success) — the files it writes are the point, the text is a report.
//! Rust ignores SIGPIPE, so a closed pipe arrives here as an `EPIPE` error, not a signal.

use std::fmt;
use std::io::{self, Write};
use std::sync::atomic::{AtomicBool, Ordering};

static STDOUT_CLOSED: AtomicBool = AtomicBool::new(false);
static STDERR_CLOSED: AtomicBool = AtomicBool::new(false);

fn write(closed: &AtomicBool, w: &mut dyn Write, args: fmt::Arguments<'_>) {
    if closed.load(Ordering::Relaxed) {
        return;
    }
    if let Err(e) = w.write_fmt(args).and_then(|()| w.flush())
        && e.kind() == io::ErrorKind::BrokenPipe
    {
        closed.store(true, Ordering::Relaxed);
    }
}

/// Writes `args` to stdout; failures are dropped (see the module doc).
pub fn out(args: fmt::Arguments<'_>) {
    write(&STDOUT_CLOSED, &mut io::stdout().lock(), args);
}

/// Writes `args` to stderr; failures are dropped (see the module doc).
pub fn err(args: fmt::Arguments<'_>) {
    write(&STDERR_CLOSED, &mut io::stderr().lock(), args);
}

/// Whether `e`'s chain holds a broken pipe (an error that only says the reader went away).
pub fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<io::Error>()
            .is_some_and(|io| io.kind() == io::ErrorKind::BrokenPipe)
    })
}
