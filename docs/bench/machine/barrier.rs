//! What one barrier costs two threads on this machine, when nothing else is in the way
//! (docs/performance.md, "Parallel solve").
//!
//! Two threads do equal shares of register-only floating-point work (no memory traffic), then
//! meet at the parallel solve's barrier (`crates/grainflow-sim/src/parallel.rs`: a generation
//! counter, spinning with `spin_loop` — PAUSE on x86 — then yielding), phase after phase. The
//! same total work on one thread is the reference. Printed per phase size: the two-thread
//! speed-up, and the loss per phase, (two-thread time − one-thread time / 2) / phases, with
//! the barrier as the solver has it and with a spin that omits PAUSE (which a hypervisor's
//! pause-loop exiting could otherwise turn into exits).
//!
//! `rustc -O -o /tmp/barrier docs/bench/machine/barrier.rs && /tmp/barrier 300 1000 3000 10000`
//! (work units per phase; about 2.3, 7.7, 23 and 75 µs on one thread here).

use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

struct Barrier {
    threads: usize,
    arrived: AtomicUsize,
    generation: AtomicUsize,
    pause: bool,
}

impl Barrier {
    fn wait(&self) {
        let g = self.generation.load(Ordering::Acquire);
        if self.arrived.fetch_add(1, Ordering::AcqRel) + 1 == self.threads {
            self.arrived.store(0, Ordering::Relaxed);
            self.generation.fetch_add(1, Ordering::Release);
            return;
        }
        let mut spins = 0u32;
        while self.generation.load(Ordering::Acquire) == g {
            if spins < 1 << 14 {
                spins += 1;
                if self.pause {
                    std::hint::spin_loop();
                }
            } else {
                std::thread::yield_now();
            }
        }
    }
}

#[inline(never)]
fn work(n: u64, x: &mut f64) {
    for i in 0..n {
        *x = (*x * 1.000_000_1 + i as f64).sqrt();
    }
}

fn run(threads: usize, phases: u64, per_phase: u64, pause: bool) -> f64 {
    let b = Barrier {
        threads,
        arrived: AtomicUsize::new(0),
        generation: AtomicUsize::new(0),
        pause,
    };
    let t0 = Instant::now();
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| {
                let mut x = 1.0;
                for _ in 0..phases {
                    work(per_phase / threads as u64, &mut x);
                    b.wait();
                }
                std::hint::black_box(x);
            });
        }
    });
    t0.elapsed().as_secs_f64()
}

fn main() {
    for arg in std::env::args().skip(1) {
        let per_phase: u64 = arg.parse().expect("work units per phase");
        let phases = 200_000_000 / per_phase;
        for rep in 0..3 {
            let t1 = run(1, phases, per_phase, true);
            let t2 = run(2, phases, per_phase, true);
            let t2n = run(2, phases, per_phase, false);
            let loss = |t: f64| (t - t1 / 2.0) / phases as f64 * 1e6;
            println!(
                "phase of {:.2} µs on one thread, rep {rep}: two threads {:.2} × (loss per phase \
                 {:.2} µs); without PAUSE {:.2} × ({:.2} µs)",
                t1 / phases as f64 * 1e6,
                t1 / t2,
                loss(t2),
                t1 / t2n,
                loss(t2n)
            );
        }
    }
}
